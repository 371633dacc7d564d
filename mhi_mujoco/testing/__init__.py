"""What a lab's own tests use: the pytest plug-in (:mod:`mhi_mujoco.testing.pytest_plugin`,
loaded by pytest wherever mhi-mujoco is installed) and its fixtures ``mhi_baseline``,
``mhi_pin`` and ``mhi_run``."""
