"""Estimators of the platform pose between the odometry and the impedance controller.

One module per estimator, each a class following the contract of :mod:`.base`, each
declared by name in :data:`.registry.ESTIMATORS` as a plug-in's entry point would be (a
script calls :func:`register_estimator`; installed plug-ins join through the entry-point
group ``mhi_mujoco.estimators``).

Built-ins, in the order ``--estimator all`` runs them:

- ``raw``: the held odometry (the paper's baseline).
- ``smoother``: the paper's equations 2–3.
- ``interpolate``: linear interpolation between the last two samples (one TM late).
- ``predict``: dead reckoning from the last sample with the commanded or wheel velocity.
- ``smoother_predict``: the paper's smoother on the dead-reckoned estimate's innovation.
- ``alpha_beta``: an α–β tracker per axis (Kalata 1984).
- ``kalman``: a constant-velocity Kalman filter per axis.
- ``fusion``: odometry corrected by the delayed absolute tracker (``[sensing.tracker]``),
  the delay compensated, then the paper's smoother.
- ``oracle``: the true pose, an unreachable bound.
"""

from mhi_mujoco.estimators.base import (
    Estimator,
    EstimatorBase,
    EstimatorContext,
    EstimatorInput,
    parse_params,
)
from mhi_mujoco.estimators.config import EstimatorCfg
from mhi_mujoco.estimators.registry import (
    ENTRY_POINT_GROUP,
    ESTIMATORS,
    builtin_estimators,
    get_estimator,
    refresh_plugins,
    register_estimator,
    registered_estimators,
)

__all__ = [
    "ENTRY_POINT_GROUP",
    "ESTIMATORS",
    "Estimator",
    "EstimatorBase",
    "EstimatorCfg",
    "EstimatorContext",
    "EstimatorInput",
    "builtin_estimators",
    "get_estimator",
    "parse_params",
    "refresh_plugins",
    "register_estimator",
    "registered_estimators",
]
