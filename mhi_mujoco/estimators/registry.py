"""Which estimators exist: the built-ins, those a script registers, and installed plug-ins.

An estimator is found by name in :data:`ESTIMATORS`, the registry of the kind's
declaration :data:`ESTIMATOR` (a :class:`~mhi_mujoco.core.components.ComponentKind`, as
every kind of component has). Built-ins are declared in it the way a plug-in's entry point
is (``"module:Class"``); a script calls :func:`register_estimator`; installed packages
join through the entry-point group ``mhi_mujoco.estimators``, whose entry points name the
class (``my_estimator = "my_package.module:MyEstimator"``), so that ``pip install`` makes
``--estimator my_estimator`` work with no edit to mhi-mujoco.
"""

from __future__ import annotations

import dataclasses

from mhi_mujoco.core.components import ComponentKind
from mhi_mujoco.core.errors import EstimatorError

ENTRY_POINT_GROUP = "mhi_mujoco.estimators"


def check_contract(name: str, cls: object, where: str = "") -> None:
    """Raise EstimatorError unless ``cls`` is a class with ``reset`` and ``update``."""
    if not isinstance(cls, type):
        raise EstimatorError(
            f"estimator {name!r}{where}: is {type(cls).__name__}, not a class constructed "
            "as cls(context)"
        )
    missing = [m for m in ("reset", "update") if not callable(getattr(cls, m, None))]
    if missing:
        raise EstimatorError(
            f"estimator {name!r}{where}: {cls.__module__}.{cls.__qualname__} has no "
            f"{' and no '.join(f'{m}(inputs)' for m in missing)} method; an estimator has "
            "reset(inputs) and update(inputs) -> (n, 3) (see mhi_mujoco.Estimator)"
        )
    params = getattr(cls, "Params", None)
    if params is not None and not dataclasses.is_dataclass(params):
        raise EstimatorError(
            f"estimator {name!r}{where}: its Params must be a dataclass, not {params!r}"
        )


ESTIMATOR: ComponentKind[type] = ComponentKind(
    name="estimator",
    group=ENTRY_POINT_GROUP,
    # The built-ins, in the order ``--estimator all`` runs them.
    builtins={
        "raw": "mhi_mujoco.estimators.raw:RawOdometry",
        "smoother": "mhi_mujoco.estimators.smoother:OdometrySmoother",
        "interpolate": "mhi_mujoco.estimators.interpolate:LinearInterpolation",
        "predict": "mhi_mujoco.estimators.predict:DeadReckoningPredictor",
        "smoother_predict": "mhi_mujoco.estimators.smoother_predict:PredictiveSmoother",
        "alpha_beta": "mhi_mujoco.estimators.alpha_beta:AlphaBetaTracker",
        "kalman": "mhi_mujoco.estimators.kalman:ConstantVelocityKalman",
        "fusion": "mhi_mujoco.estimators.fusion:TrackerFusion",
        "oracle": "mhi_mujoco.estimators.oracle:Oracle",
    },
    prefix="estimator.",
    # Made by the bank (mhi_mujoco.estimators.bank), one per group of trials of equal
    # parameters, from an estimators.base.EstimatorContext, every call of the contract
    # checked as it runs.
    context=None,
    error=EstimatorError,
    reserved=("name", "gain", "all"),  # keys of [estimator] that are not estimator tables
    check=check_contract,
)
ESTIMATORS = ESTIMATOR.registry


def register_estimator(name: str, cls: type, *, replace: bool = False) -> None:
    """Make ``cls`` selectable as ``estimator.name = name`` (and ``--estimator name``).

    Args:
      name: lower-case letters, digits and '_', starting with a letter.
      cls: a class following the :class:`~mhi_mujoco.Estimator` contract.
      replace: allow replacing an estimator registered under the same name.

    Raises:
      EstimatorError: a bad name, a name already taken, or a class that does not follow
        the contract.
    """
    ESTIMATORS.register(name, cls, replace=replace)


def builtin_estimators() -> tuple[str, ...]:
    """The built-in estimators' names, in their documented order."""
    return ESTIMATORS.builtin()


def registered_estimators() -> tuple[str, ...]:
    """Every selectable estimator's name: built-ins first, then the others by name."""
    return ESTIMATORS.names()


def get_estimator(name: str) -> type:
    """The class registered as ``name`` (importing its module on first use).

    Raises:
      ScenarioError: no estimator has that name (the message lists every one).
      EstimatorError: its plug-in cannot be imported or does not follow the contract.
    """
    return ESTIMATORS.get(name)


def require_registered(field: str, name: object) -> str:
    """``name`` if an estimator has it, else a ScenarioError listing them all."""
    return ESTIMATORS.require(field, name)


def refresh_plugins() -> None:
    """Scan the installed entry points again (after installing a plug-in in-process)."""
    ESTIMATORS.refresh()


def ignored_entry_points() -> dict[str, str]:
    """Installed entry points of the group that cannot be used, with the reason."""
    return ESTIMATORS.ignored()
