"""The closed loop: a scenario's configuration, its components composed and stepped as one
mujoco.batch batch, and the trace it records.
"""
