"""Everything a plug-in is written against, in one import.

A plug-in is one file in its own package, registered under an entry-point group (from
its ``pyproject.toml``) or, in a script or a notebook, with :func:`register`::

    from mhi_mujoco import plugins

    class Midpoint(plugins.EstimatorBase):
        @dataclasses.dataclass(frozen=True, kw_only=True)
        class Params:
            weight: Annotated[float, plugins.Range(0.0, 1.0)] = 0.5
        ...

    plugins.register("estimator", "midpoint", Midpoint)

Every kind's ``Params`` are read by the framework: unknown keys, types and the checks
declared beside the fields (:class:`Range`, :class:`Choice`, …, or a :class:`FieldCheck`
of your own) are refused in one line naming the full key
(``estimator.midpoint.weight``), without the plug-in writing its prefix. The smoother's
gain K is the field marked :class:`SmootherGain`, never a field merely called ``gain``.

A sensor, an estimator or a renderer may also offer its per-tick work as a compiled law
(``compiled_law`` returning a :class:`CompiledLaw`): when every component of a batch
does, the whole haptic tick runs as one compiled call (``mhi_mujoco.loop.compiled``),
the built-ins' laws and a plug-in's alike; the fixture ``mhi_compiled_tick`` checks that
it gives the Python tick's traces bit for bit.

:data:`KINDS` names every component kind, its entry-point group and its registry;
``mhi-mujoco list`` prints each kind's built-ins and installed plug-ins from it.
Names are imported on first use, so that ``import mhi_mujoco.plugins`` stays cheap.
"""

from __future__ import annotations

import dataclasses
import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the annotations this module's own code needs
    from mhi_mujoco.core.components import ComponentKind
    from mhi_mujoco.core.registry import Registry


@dataclasses.dataclass(frozen=True)
class Kind:
    """One kind of component.

    Attributes:
      name: the kind, as :func:`register` and ``mhi-mujoco list`` name it.
      plural: its heading in ``mhi-mujoco list``.
      registry: ``module:attribute`` of the kind's declaration (a scenario's component:
        a ``core.components.ComponentKind``, whose registry is the kind's), or of its
        :class:`Registry`; imported on first use.
      contract: the name, in this module, of what a component of the kind implements.
    """

    name: str
    plural: str
    registry: str
    contract: str

    def load(self) -> Registry:
        """The kind's registry."""
        declared = self.declaration()
        return declared.registry if declared is not None else self._target()

    def declaration(self) -> ComponentKind | None:
        """The kind's declaration, for a kind of a scenario's components; else None."""
        from mhi_mujoco.core.components import ComponentKind

        found = self._target()
        return found if isinstance(found, ComponentKind) else None

    def _target(self) -> Any:
        module, attribute = self.registry.split(":")
        return getattr(importlib.import_module(module), attribute)


KINDS: dict[str, Kind] = {
    kind.name: kind
    for kind in (
        # The kinds of a scenario's components: their declarations.
        Kind("estimator", "estimators", "mhi_mujoco.estimators.registry:ESTIMATOR", "Estimator"),
        Kind("renderer", "renderers", "mhi_mujoco.rendering.base:RENDERER", "Renderer"),
        Kind("operator", "operators", "mhi_mujoco.operators.base:OPERATOR", "Operator"),
        Kind(
            "controller",
            "platform controllers",
            "mhi_mujoco.control.base:CONTROLLER",
            "PlatformController",
        ),
        Kind("measure", "measures", "mhi_mujoco.perception.base:MEASURE", "Measure"),
        Kind("sensor", "sensors", "mhi_mujoco.sensing.base:SENSOR", "Sensor"),
        # The other kinds: their registries.
        Kind("study", "studies", "mhi_mujoco.core.kinds:STUDIES", "Study"),
        Kind("executor", "executors", "mhi_mujoco.studies.executors:EXECUTORS", "Executor"),
        Kind(
            "sweep_addon",
            "sweep add-ons",
            "mhi_mujoco.studies.sweep.addons:SWEEP_ADDONS",
            "SweepAddon",
        ),
    )
}


# Older names of a kind: a detector is a measure (its group mhi_mujoco.detectors is read).
_ALIASES = {"detector": "measure"}


def registry(kind: str) -> Registry:
    """The registry of component ``kind`` (one of :data:`KINDS`).

    Raises:
      ScenarioError: an unknown kind, listing the kinds.
    """
    found = KINDS.get(_ALIASES.get(kind, kind))
    if found is None:
        from mhi_mujoco.core.errors import ScenarioError

        raise ScenarioError(
            f"plug-in kind = {kind!r}: not a component kind; kinds: {', '.join(KINDS)}"
        )
    return found.load()


def register(kind: str, name: str, obj: Any, *, replace: bool = False) -> None:
    """Make ``obj`` selectable as component ``name`` of ``kind`` in this process (a script
    or a notebook; an installed package uses its entry-point group instead).

    Raises:
      ScenarioError: an unknown kind; the registry's own error for a bad name or an object
        that breaks the kind's contract.
    """
    registry(kind).register(name, obj, replace=replace)


def unregister(kind: str, name: str) -> None:
    """Undo :func:`register` (a script's or a test's registration)."""
    registry(kind).unregister(name)


_EXPORTS = {
    "MhiError": "mhi_mujoco.core.errors",
    "ScenarioError": "mhi_mujoco.core.errors",
    "EstimatorError": "mhi_mujoco.core.errors",
    "Registry": "mhi_mujoco.core.registry",
    "FieldCheck": "mhi_mujoco.core.validation",
    "Range": "mhi_mujoco.core.validation",
    "Positive": "mhi_mujoco.core.validation",
    "NonNegative": "mhi_mujoco.core.validation",
    "Finite": "mhi_mujoco.core.validation",
    "Choice": "mhi_mujoco.core.validation",
    "Name": "mhi_mujoco.core.validation",
    "OneLine": "mhi_mujoco.core.validation",
    "check_fields": "mhi_mujoco.core.validation",
    "SmootherGain": "mhi_mujoco.estimators.gain",
    "CompiledLaw": "mhi_mujoco.kernels.fuse",
    "PerCall": "mhi_mujoco.kernels.fuse",
    "Sensor": "mhi_mujoco.sensing.base",
    "SensorBase": "mhi_mujoco.sensing.base",
    "SensorContext": "mhi_mujoco.sensing.base",
    "SensorError": "mhi_mujoco.sensing.base",
    "sample_due": "mhi_mujoco.sensing.base",
    "SensorReading": "mhi_mujoco.estimators.base",
    "Estimator": "mhi_mujoco.estimators.base",
    "EstimatorBase": "mhi_mujoco.estimators.base",
    "EstimatorContext": "mhi_mujoco.estimators.base",
    "EstimatorInput": "mhi_mujoco.estimators.base",
    "Renderer": "mhi_mujoco.rendering.base",
    "RendererBase": "mhi_mujoco.rendering.base",
    "RendererContext": "mhi_mujoco.rendering.base",
    "RendererError": "mhi_mujoco.rendering.base",
    "DONE": "mhi_mujoco.operators.base",
    "Operator": "mhi_mujoco.operators.base",
    "OperatorBase": "mhi_mujoco.operators.base",
    "OperatorContext": "mhi_mujoco.operators.base",
    "OperatorError": "mhi_mujoco.operators.base",
    "PlatformController": "mhi_mujoco.control.base",
    "ControllerContext": "mhi_mujoco.control.base",
    "ControllerInput": "mhi_mujoco.control.base",
    "ControllerError": "mhi_mujoco.control.base",
    "Measure": "mhi_mujoco.perception.base",
    "MeasureInput": "mhi_mujoco.perception.base",
    "MeasureError": "mhi_mujoco.perception.base",
    "Detector": "mhi_mujoco.perception.base",
    "DetectorInput": "mhi_mujoco.perception.base",
    "DetectorError": "mhi_mujoco.perception.base",
    "Executor": "mhi_mujoco.studies.executors",
    "ExecutorError": "mhi_mujoco.studies.executors",
    "SweepAddon": "mhi_mujoco.studies.sweep.addons",
    "Study": "mhi_mujoco.studies.study",
    "StudyContext": "mhi_mujoco.studies.study",
    "StudyResult": "mhi_mujoco.studies.study",
    "StudyError": "mhi_mujoco.studies.study",
    "PlannedStudy": "mhi_mujoco.studies.study",
    "StudyRequest": "mhi_mujoco.studies.study",
    "StudyPlan": "mhi_mujoco.studies.study",
    "StudyOutcome": "mhi_mujoco.studies.study",
}

__all__ = ["KINDS", "Kind", "register", "registry", "unregister", *_EXPORTS]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'mhi_mujoco.plugins' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
