"""Renderers: the force of a virtual wall or environment at the estimated end-effector position."""
