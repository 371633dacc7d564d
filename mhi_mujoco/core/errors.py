"""The project's exceptions: one root, subclasses a caller may want to catch apart."""


class MhiError(Exception):
    """Root of every error mhi-mujoco raises on purpose.

    The message is one line: what was wrong, the value seen, and what is accepted.
    The CLI prints it as it is and exits non-zero.
    """


class ScenarioError(MhiError):
    """A scenario file, a `--set` override or a configuration value is invalid."""


class ModelError(MhiError):
    """The MJCF model is missing, unreadable, or lacks a name the engine needs."""


class SimulationError(MhiError):
    """The simulation diverged (NaN or Inf in the state, or a MuJoCo warning)."""


class OutputError(MhiError):
    """An output folder or file cannot be written."""


class EstimatorError(MhiError):
    """An estimator is unknown, badly configured, or broke its contract while running."""


class PhysicsWarning(UserWarning):
    """A scenario's physics (step and integrator) biases what it measures: a sampled
    wall's stability boundary moves by more than the tolerance (see
    :func:`mhi_mujoco.sensing.timing.boundary_bias`). The CLI prints it in one line."""
