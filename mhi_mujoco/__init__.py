"""mhi-mujoco: a MuJoCo testbed for mobile haptic interfaces."""

__version__ = "0.1.0"
