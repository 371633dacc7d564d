"""The trials' plan: the panel and every presentation (``Trial``) in each subject's random
order, each trial's scenario, and the subjects whose trials are recorded, all chosen before
anything runs.
"""

from __future__ import annotations

import dataclasses
import zlib
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from mhi_mujoco.loop.scenario import Scenario
from mhi_mujoco.perception.panel import Subject, draw_panel

if TYPE_CHECKING:  # for annotations only: at run time it would lengthen the chains of imports
    from mhi_mujoco.physics.failures import Failure
    from mhi_mujoco.studies.experiment.config import ExperimentCfg


@dataclasses.dataclass(frozen=True)
class Trial:
    """One presentation."""

    subject: int
    condition: str
    stiffness_index: int
    stiffness_n_per_mm: float
    order: int  # 1-based position in the subject's presentation sequence
    seed: int
    report_draw: float = 0.5  # the uniform draw u of the report: reported when u < p


def report_draw(seed: int, subject: int, condition: str, stiffness_index: int) -> float:
    """The report's uniform draw for one (subject, condition, stiffness): independent
    across conditions (the subject decides afresh), and the same whichever other
    conditions the protocol has."""
    key = [int(seed), 19, subject, zlib.crc32(condition.encode()), stiffness_index]
    return float(np.random.default_rng(key).random())


def plan_trials(cfg: ExperimentCfg) -> tuple[list[Subject], list[Trial]]:
    """The panel and every trial, ordered by subject, then presentation order."""
    protocol = cfg.protocol
    subjects = draw_panel(cfg.panel, protocol.subjects, protocol.seed)
    grid = protocol.stiffness_grid()
    trials = []
    for subject in subjects:
        cells = [(c, j) for c in protocol.conditions for j in range(len(grid))]
        rng = np.random.default_rng([protocol.seed, 11, subject.index])
        for order, cell in enumerate(rng.permutation(len(cells)), start=1):
            condition, j = cells[cell]
            # One seed per (subject, stiffness): the same touch in every condition.
            seed = int(
                np.random.default_rng([protocol.seed, 13, subject.index, j]).integers(0, 2**62)
            )
            draw = report_draw(protocol.seed, subject.index, condition, j)
            trials.append(Trial(subject.index, condition, j, float(grid[j]), order, seed, draw))
    return subjects, trials


def trial_scenario(cfg: ExperimentCfg, subject: Subject, trial: Trial) -> Scenario:
    """The scenario of one trial: the base scenario with the subject and the stimulus."""
    base = cfg.scenario
    operator = dataclasses.replace(
        base.operator,
        hand_mass_kg=subject.hand_mass_kg,
        arm_stiffness_n_per_m=subject.arm_stiffness_n_per_m,
        arm_damping_n_s_per_m=subject.arm_damping_n_s_per_m,
        approach_speed_m_per_s=subject.approach_speed_m_per_s,
        press_force_n=subject.press_force_n,
        slide_speed_m_per_s=subject.slide_speed_m_per_s,
        variability=cfg.panel.trial_variability,
    )
    return dataclasses.replace(
        base,
        name=f"s{subject.index:02d}_{trial.condition}_k{trial.stiffness_index:02d}",
        duration_s=cfg.protocol.trial_s,
        seed=trial.seed,
        estimator=dataclasses.replace(base.estimator, name=trial.condition),
        wall=dataclasses.replace(base.wall, stiffness_n_per_mm=trial.stiffness_n_per_mm),
        operator=operator,
    )


def representative_subjects(subjects: Sequence[Subject], count: int) -> list[int]:
    """Subjects to record, chosen before anything runs: those whose sensitivity sits at
    evenly spaced ranks of the panel (for two: the first and second terciles)."""
    if count <= 0:
        return []
    order = np.argsort([s.sensitivity for s in subjects], kind="stable")
    if count >= len(order):
        return sorted(int(i) for i in order)
    picks = np.linspace(0, len(order) - 1, count + 2)[1:-1]
    return sorted({int(order[round(p)]) for p in picks})


@dataclasses.dataclass(frozen=True)
class TrialMeasures:
    """Per-trial measures of a whole experiment, (ntrials,) each.

    Attributes:
      detected: each measured detector's measure, by name (``measured_detectors``).
      force_max_n: the largest force of each trial [N].
    """

    detected: dict[str, np.ndarray]
    force_max_n: np.ndarray
    force_n: dict[int, np.ndarray]  # |F| per tick (T,), float32, of the recorded trials only
    period_s: float
    wall_time_s: float
    floor_wall_time_s: float | None
    failures: list[Failure]  # trials that diverged (their measures are NaN)

    @property
    def felt_vibration_n(self) -> np.ndarray:
        """The ``felt`` detector's measure [N, 250 Hz-equivalent]."""
        return self.detected["felt"]

    @property
    def vibration_rms_n(self) -> np.ndarray:
        """The ``flat_band_20_500hz`` detector's measure [N rms]."""
        return self.detected["flat_band_20_500hz"]

    @property
    def vibration_above_100hz_rms_n(self) -> np.ndarray:
        """The ``above_100hz`` detector's measure [N rms]."""
        return self.detected["above_100hz"]

    @property
    def force_jump_max_n(self) -> np.ndarray:
        """The ``force_step`` detector's measure [N]."""
        return self.detected["force_step"]
