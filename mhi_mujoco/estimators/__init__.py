"""Estimators of the platform pose between the odometry and the impedance controller.

One module per estimator, each a class following the contract of :mod:`.base`, and
each registered here by name through :func:`register_estimator`, the same function a
user's script calls (installed plug-ins join through the entry-point group
``mhi_mujoco.estimators``; see :mod:`.registry`).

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

from mhi_mujoco.estimators.alpha_beta import AlphaBetaTracker
from mhi_mujoco.estimators.base import (
    Estimator,
    EstimatorBase,
    EstimatorContext,
    EstimatorInput,
    parse_params,
)
from mhi_mujoco.estimators.config import EstimatorCfg
from mhi_mujoco.estimators.fusion import TrackerFusion
from mhi_mujoco.estimators.interpolate import LinearInterpolation
from mhi_mujoco.estimators.kalman import ConstantVelocityKalman
from mhi_mujoco.estimators.oracle import Oracle
from mhi_mujoco.estimators.predict import DeadReckoningPredictor
from mhi_mujoco.estimators.raw import RawOdometry
from mhi_mujoco.estimators.registry import (
    ENTRY_POINT_GROUP,
    _register_builtin,
    builtin_estimators,
    get_estimator,
    refresh_plugins,
    register_estimator,
    registered_estimators,
)
from mhi_mujoco.estimators.smoother import OdometrySmoother
from mhi_mujoco.estimators.smoother_predict import PredictiveSmoother

# --- built-ins, in their documented order ---
_register_builtin("raw", RawOdometry)
_register_builtin("smoother", OdometrySmoother)
_register_builtin("interpolate", LinearInterpolation)
_register_builtin("predict", DeadReckoningPredictor)
_register_builtin("smoother_predict", PredictiveSmoother)
_register_builtin("alpha_beta", AlphaBetaTracker)
_register_builtin("kalman", ConstantVelocityKalman)
_register_builtin("fusion", TrackerFusion)
_register_builtin("oracle", Oracle)
# --- end of built-ins ---

__all__ = [
    "ENTRY_POINT_GROUP",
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
