"""The ``mhi-mujoco`` command."""

from mhi_mujoco.cli.app import main

__all__ = ["main"]
