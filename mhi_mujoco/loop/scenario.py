"""Scenarios: TOML files that are nothing but the configuration dataclasses.

A scenario file's tables are the sections of :class:`Scenario`; every key is a field
of that section's dataclass. Loading checks keys (an unknown one is an error listing
the valid ones), types, and then each dataclass validates its own ranges. Dotted
overrides (``--set wall.stiffness_n_per_mm=0.8``) are applied before validation, so
they are checked the same way.
"""

from __future__ import annotations

import dataclasses
import functools
import typing
import warnings
from pathlib import Path
from typing import Annotated, Any

from mhi_mujoco.control.platform import PlatformCfg
from mhi_mujoco.core.config import build_config, unknown_key
from mhi_mujoco.core.errors import PhysicsWarning, ScenarioError
from mhi_mujoco.core.files import build_from_file, dump_toml, file_label, read_file
from mhi_mujoco.core.validation import (
    Name,
    OneLine,
    Range,
    check_fields,
)
from mhi_mujoco.estimators.config import EstimatorCfg
from mhi_mujoco.operators.hand import OperatorCfg
from mhi_mujoco.operators.tour import TourCfg
from mhi_mujoco.physics.device import DeviceCfg
from mhi_mujoco.physics.model import DEFAULT_MODEL
from mhi_mujoco.rendering.base import RendererCfg
from mhi_mujoco.rendering.environment import EnvironmentCfg
from mhi_mujoco.rendering.wall import WallCfg
from mhi_mujoco.sensing.base import SensorsCfg
from mhi_mujoco.sensing.faults import FaultsCfg, SafetyCfg
from mhi_mujoco.sensing.sensors import SensingCfg
from mhi_mujoco.sensing.timing import TimingCfg, integer_ratio

# Longest scenario accepted [s]: a guard against a typo'd duration filling the memory.
MAX_DURATION_S = 600.0


@dataclasses.dataclass(frozen=True, kw_only=True)
class Scenario:
    """Everything one trial needs.

    Attributes:
      name: short identifier (the file name by default).
      description: one line for ``mhi-mujoco list``.
      model: MJCF file, relative to the scenario file or a bundled model's name.
      duration_s: simulated time [s].
      seed: seeds the operator's variability and the odometry noise.
      timing, sensing, estimator, platform, wall, operator: the sections.
      faults, safety: injected sensor faults and the controller's safety behaviour.
      device: the haptic device's imperfections (friction, damping, a compliant mount).
      environment: the virtual environment (an MJCF room).
      renderer: the renderer (``[renderer]``, by name; see :func:`renderer_name`).
      sensors: the extra sensors every trial carries (``[sensors] extra``), by name.
      tour: a tour of the environment (``[[tour.leg]]``), replacing the operator's
        ``phases`` script when it has legs.
      source_dir: folder of the scenario file (not a TOML key), for ``model``.
    """

    name: Annotated[str, Name()] = "scenario"
    description: Annotated[str, OneLine()] = ""
    model: str = DEFAULT_MODEL
    duration_s: Annotated[float, Range(1e-6, MAX_DURATION_S)] = 5.0
    seed: int = 0
    timing: TimingCfg = dataclasses.field(default_factory=TimingCfg)
    sensing: SensingCfg = dataclasses.field(default_factory=SensingCfg)
    estimator: EstimatorCfg = dataclasses.field(default_factory=EstimatorCfg)
    platform: PlatformCfg = dataclasses.field(default_factory=PlatformCfg)
    wall: WallCfg = dataclasses.field(default_factory=WallCfg)
    operator: OperatorCfg = dataclasses.field(default_factory=OperatorCfg)
    faults: FaultsCfg = dataclasses.field(default_factory=FaultsCfg)
    safety: SafetyCfg = dataclasses.field(default_factory=SafetyCfg)
    device: DeviceCfg = dataclasses.field(default_factory=DeviceCfg)
    environment: EnvironmentCfg = dataclasses.field(default_factory=EnvironmentCfg)
    renderer: RendererCfg = dataclasses.field(default_factory=RendererCfg)
    sensors: SensorsCfg = dataclasses.field(default_factory=SensorsCfg)
    tour: TourCfg = dataclasses.field(default_factory=TourCfg)
    source_dir: Path | None = dataclasses.field(default=None, compare=False)

    def __post_init__(self) -> None:
        check_fields(self, "")
        if not self.model or len(self.model) > 4096 or "\x00" in self.model:
            raise ScenarioError(f"model = {self.model!r}: must be a file name or path")
        if not 0 <= self.seed < 2**63:
            raise ScenarioError(f"seed = {self.seed!r}: must be an integer in [0, 2**63)")
        self.device.check_timestep(self.timing.physics_timestep_s)
        self.sensing.tracker.check_timing(self.timing.haptic_period_s)
        if self.tour.enabled and not self.environment.file:
            raise ScenarioError(
                "tour.leg: a tour needs an environment to touch; set environment.file "
                "(a file, or room, corridor or table)"
            )
        self._check_components()
        if self.sensing.wheel_velocity_period_s:
            integer_ratio(
                "sensing.wheel_velocity_period_s",
                self.sensing.wheel_velocity_period_s,
                "timing.haptic_period_s",
                self.timing.haptic_period_s,
            )

    def _check_components(self) -> None:
        """The renderer and the operator against what they render and follow."""
        chosen, older = self.renderer.name, self.environment.renderer
        if chosen and older and chosen != older:
            raise ScenarioError(
                f"renderer.name = {chosen!r} and environment.renderer = {older!r} name two "
                "renderers; give one"
            )
        if chosen == "wall" and self.environment.file:
            raise ScenarioError(
                f"renderer.name = 'wall' with environment.file = {self.environment.file!r}: "
                "the wall's law renders one flat wall; an environment needs the proxy"
            )
        if self.operator.name == "tour" and not self.tour.enabled:
            raise ScenarioError("operator.name = 'tour': the scenario has no [[tour.leg]]")
        if self.tour.enabled and self.operator.name not in ("", "tour"):
            raise ScenarioError(
                f"operator.name = {self.operator.name!r} with [[tour.leg]]: the legs are the "
                "tour operator's; remove them or the name"
            )

    def renderer_name(self) -> str:
        """The renderer this scenario's trials use: ``renderer.name``, else
        ``environment.renderer``, else the proxy with an environment file and the wall's
        law without."""
        if self.renderer.name:
            return self.renderer.name
        return "proxy" if self.environment.uses_proxy else "wall"

    def operator_name(self) -> str:
        """The operator: ``operator.name``, else the tour with legs, else the script."""
        return self.operator.name or ("tour" if self.tour.enabled else "script")

    def with_estimator(self, name: str) -> Scenario:
        """The same scenario with another estimator (its gain setting kept)."""
        return dataclasses.replace(self, estimator=dataclasses.replace(self.estimator, name=name))

    def with_renderer(self, name: str) -> Scenario:
        """The same scenario rendered by renderer ``name`` (its parameters' tables kept)."""
        return dataclasses.replace(self, renderer=dataclasses.replace(self.renderer, name=name))

    def with_seed(self, seed: int) -> Scenario:
        """The same scenario with another seed (the operator's variability, the noise):
        ``load_scenario(name, ["seed=3"])`` and ``--seed 3`` do the same.

        Raises:
          ScenarioError: a seed outside [0, 2**63).
        """
        return dataclasses.replace(self, seed=seed)

    def to_dict(self) -> dict[str, Any]:
        """The scenario as plain data (TOML/JSON-ready), without ``source_dir``."""
        data = {
            f.name: _table(getattr(self, f.name))
            for f in dataclasses.fields(self)
            if f.name != "source_dir"
        }
        return _plain(data)

    def to_toml(self) -> str:
        """The fully resolved scenario as a TOML document."""
        return dump_toml(self.to_dict())


def _table(value: Any) -> Any:
    """A configuration as its TOML table: a component's ``params`` as sub-tables named
    after each component (the way ``from_table`` reads them)."""
    if isinstance(value, (list, tuple)):
        return [_table(v) for v in value]
    if not dataclasses.is_dataclass(value):
        return value
    data = {f.name: _table(getattr(value, f.name)) for f in dataclasses.fields(value)}
    params = data.pop("params", None)
    if isinstance(params, dict):
        data.update({k: dict(v) for k, v in params.items()})
    return data


def _plain(value: Any) -> Any:
    if isinstance(value, dict):  # an unset optional value (None) has no TOML spelling
        return {k: _plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def load_scenario(name_or_path: str, overrides: typing.Sequence[str] = ()) -> Scenario:
    """Read, override and validate a scenario.

    Args:
      name_or_path: a TOML file, or the name of a bundled scenario.
      overrides: ``dotted.key=value`` strings; values are TOML (bare words are strings).

    Raises:
      ScenarioError: on a syntax error, an unknown key, a wrong type or a bad value.
    """
    path, data = read_file(name_or_path, "scenario")
    data.setdefault("name", path.stem)
    build = functools.partial(scenario_from_dict, source_dir=path.resolve().parent)
    return build_from_file(build, data, overrides, file_label(name_or_path, path))


def scenario_from_dict(data: dict[str, Any], source_dir: Path | None = None) -> Scenario:
    """Validate plain data (as parsed from TOML) into a :class:`Scenario`."""
    if "source_dir" in data:
        raise ScenarioError(unknown_key("", "source_dir", Scenario))
    scenario = build_config(Scenario, data, "")
    warning = scenario.timing.physics_warning()
    if warning is not None:
        warnings.warn(f"scenario {scenario.name!r}: {warning}", PhysicsWarning, stacklevel=2)
    return dataclasses.replace(scenario, source_dir=source_dir)
