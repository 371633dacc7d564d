"""An experiment file: what is shown to whom (``ProtocolCfg``), the panel, the detector and
the trials' base scenario (``ExperimentCfg``), read and validated by ``load_experiment``; and
the paper's Table 2, which the experiment reproduces.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any

import numpy as np

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.files import read_file, set_key
from mhi_mujoco.core.validation import Choice, Positive, Range, check_fields, require_range
from mhi_mujoco.estimators.registry import require_registered
from mhi_mujoco.loop.scenario import Scenario, build_config, scenario_from_dict
from mhi_mujoco.perception.annoyance import AnnoyanceCfg
from mhi_mujoco.perception.panel import PanelCfg
from mhi_mujoco.perception.thresholds import THRESHOLD_RULES

# Table 2 of the paper: mean ± standard error over 20 subjects [N/mm].
PAPER_TABLE_2 = {"raw": (0.525, 0.008), "smoother": (0.863, 0.010)}


@dataclasses.dataclass(frozen=True, kw_only=True)
class ProtocolCfg:
    """What is shown to whom.

    Attributes:
      stiffness_min_n_per_mm, stiffness_max_n_per_mm, stiffness_count: the evenly
        spaced stiffness grid [N/mm].
      trial_s: duration of one presentation [s].
      conditions: the estimators compared (any registered ones; the detector is fitted
        on ``raw`` only).
      subjects: size of the panel.
      seed: seeds the panel, the presentation orders and every trial.
      recorded_subjects: subjects whose trials go into the recording.
      chunk_trials: trials per batch (the whole experiment in one batch by default).
      threshold_rule: how a subject's reports make its threshold
        (``thresholds.THRESHOLD_RULES``): ``first_report``, the paper's procedure (the
        stiffness below the first annoying one) or ``largest_unreported``, its sentence
        read literally; the calibration aims the chosen rule's mean.
      panels: panels re-drawn for the predictive distribution of every headline number
        (``predictive``; 0: none).
    """

    stiffness_min_n_per_mm: Annotated[float, Range(1e-3, 100)] = 0.3
    stiffness_max_n_per_mm: float = 1.5
    stiffness_count: int = 30
    trial_s: Annotated[float, Positive(), Range(1e-3, 600.0)] = 3.0
    conditions: tuple[str, ...] = ("raw", "smoother")
    subjects: int = 20
    seed: int = 0
    recorded_subjects: int = 2
    chunk_trials: int = 1200
    threshold_rule: Annotated[str, Choice(THRESHOLD_RULES)] = "first_report"
    panels: Annotated[int, Range(0, 100_000)] = 200

    def __post_init__(self) -> None:
        check_fields(self, "protocol.")
        require_range(
            "protocol.stiffness_max_n_per_mm",
            self.stiffness_max_n_per_mm,
            self.stiffness_min_n_per_mm,
            100,
        )
        if self.stiffness_count < 1:
            raise ScenarioError(
                f"protocol.stiffness_count = {self.stiffness_count}: the stiffness grid is "
                "empty; give at least 1 value"
            )
        if self.stiffness_count > 1 and self.stiffness_max_n_per_mm == self.stiffness_min_n_per_mm:
            raise ScenarioError(
                "protocol.stiffness_max_n_per_mm must exceed the minimum when stiffness_count > 1"
            )
        if not self.conditions:
            raise ScenarioError("protocol.conditions = []: give at least one estimator")
        for name in self.conditions:
            require_registered("protocol.conditions", name)
        if len(set(self.conditions)) != len(self.conditions):
            raise ScenarioError("protocol.conditions: each estimator may appear once")
        if not 1 <= self.subjects <= 10_000:
            raise ScenarioError(
                f"protocol.subjects = {self.subjects}: need at least 1 subject (at most 10000)"
            )
        if self.stiffness_count > 10_000:
            raise ScenarioError(f"protocol.stiffness_count = {self.stiffness_count}: at most 10000")
        if not 0 <= self.seed < 2**63:
            raise ScenarioError(f"protocol.seed = {self.seed}: must be in [0, 2**63)")
        if not 0 <= self.recorded_subjects <= self.subjects:
            raise ScenarioError(
                f"protocol.recorded_subjects = {self.recorded_subjects}: "
                f"must be in [0, {self.subjects}]"
            )
        if not 1 <= self.chunk_trials <= 100_000:
            raise ScenarioError(
                f"protocol.chunk_trials = {self.chunk_trials}: must be in [1, 100000]"
            )

    def stiffness_grid(self) -> np.ndarray:
        """The stiffness values, ascending [N/mm]."""
        return np.linspace(
            self.stiffness_min_n_per_mm, self.stiffness_max_n_per_mm, self.stiffness_count
        )


@dataclasses.dataclass(frozen=True, kw_only=True)
class ExperimentCfg:
    """An experiment file: its protocol, panel, detector and the trials' base scenario
    (``source``: the file it was read from, not a TOML key)."""

    name: str = "experiment"
    description: str = ""
    protocol: ProtocolCfg = dataclasses.field(default_factory=ProtocolCfg)
    panel: PanelCfg = dataclasses.field(default_factory=PanelCfg)
    annoyance: AnnoyanceCfg = dataclasses.field(default_factory=AnnoyanceCfg)
    scenario: Scenario = dataclasses.field(default_factory=Scenario)
    source: Path | None = dataclasses.field(default=None, compare=False)


def load_experiment(
    name_or_path: str,
    overrides: Sequence[str] = (),
    pairs: Sequence[tuple[str, Any]] = (),
    where: str = "",
) -> ExperimentCfg:
    """Read and validate an experiment file.

    Args:
      name_or_path: a bundled experiment's name or a file.
      overrides: ``--set`` strings, as for scenarios (``protocol.subjects=3``).
      pairs: more overrides as (dotted key, plain value), applied after them.
      where: what gave ``pairs``, for the messages.
    """
    path, data = read_file(name_or_path, "experiment", overrides)
    for key, value in pairs:
        set_key(data, key.split("."), copy.deepcopy(value), f"{where}{key}")
    if "source" in data:
        raise ScenarioError(f"{path}: unknown key 'source' (it is not an experiment key)")
    data.setdefault("name", path.stem)
    scenario_data = data.pop("scenario", {})
    if not isinstance(scenario_data, dict):
        raise ScenarioError(f"scenario = {scenario_data!r}: must be a table")
    scenario_data = {"name": data["name"], **scenario_data}
    try:
        scenario = scenario_from_dict(scenario_data, source_dir=path.resolve().parent)
    except ScenarioError as error:
        raise ScenarioError(f"in [scenario]: {error}") from None
    cfg = build_config(ExperimentCfg, data)
    # Rules across tables, checked here so that a bad file fails before the first trial.
    if cfg.annoyance.level_n == 0.0 and "raw" not in cfg.protocol.conditions:
        raise ScenarioError(
            f"annoyance.level_n = 0 asks for a fit on the raw condition, but "
            f"protocol.conditions = {list(cfg.protocol.conditions)!r} has no raw; add raw "
            "or give annoyance.level_n"
        )
    return dataclasses.replace(cfg, scenario=scenario, source=path.resolve())


def resolved_dict(cfg: ExperimentCfg) -> dict[str, Any]:
    """The whole resolved experiment as plain data (what a checkpoint must match)."""
    return {
        "protocol": dataclasses.asdict(cfg.protocol),
        "panel": dataclasses.asdict(cfg.panel),
        "annoyance": dataclasses.asdict(cfg.annoyance),
        "scenario": cfg.scenario.to_dict(),
    }
