"""Operators: who moves the hand (a scripted press-and-slide, a tour of an environment)."""
