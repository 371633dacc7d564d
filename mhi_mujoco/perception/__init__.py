"""Perception: what a person feels (annoyance measures) and the statistics of a perceptual
experiment.
"""
