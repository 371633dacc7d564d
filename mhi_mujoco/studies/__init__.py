"""Studies built on the loop: a run, sweeps, experiments, Z-width maps and the studies of
their uncertainty; each in its own module or subpackage with its report and figure.
"""
