"""What a lab's own tests use: the pytest plug-in (:mod:`mhi_mujoco.testing.pytest_plugin`,
loaded by pytest wherever mhi-mujoco is installed) and its fixtures ``mhi_baseline``,
``mhi_pin``, ``mhi_run``, ``mhi_trace`` and ``mhi_compiled_tick``; and the comparison of
the compiled tick with the Python tick (:mod:`mhi_mujoco.testing.ticks`)."""
