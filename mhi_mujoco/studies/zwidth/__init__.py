"""The Z-width study: stability boundaries over stiffness and damping against the passivity
and exact bounds.
"""
