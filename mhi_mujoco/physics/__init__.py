"""The MuJoCo model of the platform and the haptic arm, the device's imperfections, and the
batch's physics faults.
"""
