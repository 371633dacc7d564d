"""An absolute localization sensor: a motion-capture or camera tracker of the platform.

It measures the platform's true pose at its own rate, and each measurement reaches the
controller a latency later (plus a random jitter, so that delays vary as in Satler et
al.'s "Sensor fusion with variable delays for a Mobile Haptic Interface"), with white
noise, and some measurements are lost. A measurement carries the instant it was taken
(trackers time-stamp their frames), so an estimator can put it where it belongs in its
past (:mod:`mhi_mujoco.estimators.fusion`). Measurements arrive in the order taken,
one a tick at most (several due at once come on the following ticks).

Estimators see it as ``inputs.tracker`` (the held pose), ``inputs.tracker_new`` and
``inputs.tracker_time_s`` (when the held pose was true). Before the first measurement
arrives the held pose is the known start pose, taken at t = 0, and ``tracker_new`` is
False; a scenario without a tracker (``rate_hz = 0``) never sets it.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Annotated

import numpy as np

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.pose import wrap_angle
from mhi_mujoco.core.validation import Range, check_fields, require_range

if TYPE_CHECKING:  # annotations only
    from mhi_mujoco.sensing.base import SensorContext


@dataclasses.dataclass(frozen=True, kw_only=True)
class TrackerCfg:
    """``[sensing.tracker]``: the absolute localization sensor (off by default).

    Attributes:
      rate_hz: measurements per second (0: no tracker; camera trackers run at 30–60 Hz,
        motion capture at 100–120 Hz or more).
      latency_s: time from a measurement to its arrival [s].
      latency_jitter_s: extra random delay, uniform in [0, jitter] per measurement [s].
      noise_m: standard deviation of the white noise on x and y [m].
      yaw_noise_rad: the same for the heading [rad].
      dropout_probability: chance that a measurement is lost.
    """

    rate_hz: float = 0.0
    latency_s: Annotated[float, Range(0.0, 2.0)] = 0.0
    latency_jitter_s: Annotated[float, Range(0.0, 1.0)] = 0.0
    noise_m: Annotated[float, Range(0.0, 0.5)] = 0.0
    yaw_noise_rad: Annotated[float, Range(0.0, 0.5)] = 0.0
    dropout_probability: Annotated[float, Range(0.0, 0.99)] = 0.0

    def __post_init__(self) -> None:
        if self.rate_hz != 0.0:
            require_range("sensing.tracker.rate_hz", self.rate_hz, 1.0, 1000.0)
        check_fields(self, "sensing.tracker.")

    @property
    def enabled(self) -> bool:
        return self.rate_hz > 0.0

    def check_timing(self, haptic_period_s: float) -> None:
        if self.enabled and 1.0 / self.rate_hz < haptic_period_s:
            raise ScenarioError(
                f"sensing.tracker.rate_hz = {self.rate_hz!r}: above the haptic rate "
                f"{1.0 / haptic_period_s:g} Hz"
            )


class Tracker:
    """The tracker of every trial of a batch, planned ahead from the trials' seeds.

    Args:
      cfg: the tracker's configuration (shared by the batch).
      haptic_period_s: TH [s].
      nticks: ticks the run will have.
      seeds: one per trial, (nsim,).
      start_pose: the platform's start pose, (nsim, 3).

    Attributes:
      held: the last measurement that arrived, (nsim, 3) [m, m, rad].
      new: a measurement arrived at this tick, (nsim,) bool.
      time_s: when the held measurement was taken, (nsim,) [s].
    """

    @classmethod
    def from_context(cls, context: SensorContext) -> Tracker:
        """The tracker of ``[sensing.tracker]`` (off unless its rate is set)."""
        first = context.scenarios[0]
        return cls(
            first.sensing.tracker,
            first.timing.haptic_period_s,
            context.nticks,
            context.seeds,
            context.start_pose,
        )

    def __init__(self, cfg: TrackerCfg, haptic_period_s: float, nticks: int, seeds, start_pose):
        self.cfg = cfg
        nsim = len(seeds)
        self.held = np.array(start_pose, dtype=float)
        self.new = np.zeros(nsim, dtype=bool)
        self.time_s = np.zeros(nsim)
        self._start = np.array(start_pose, dtype=float)
        self.period = haptic_period_s
        if not cfg.enabled:
            return
        taken = np.unique(
            np.round(np.arange(0.0, nticks * haptic_period_s, 1.0 / cfg.rate_hz) / haptic_period_s)
        ).astype(np.int64)
        taken = taken[taken < nticks]
        rngs = [np.random.default_rng([int(s), 5]) for s in seeds]
        jitter = np.stack([rng.uniform(0.0, cfg.latency_jitter_s, len(taken)) for rng in rngs])
        lost = np.stack([rng.random(len(taken)) < cfg.dropout_probability for rng in rngs])
        std = np.array([cfg.noise_m, cfg.noise_m, cfg.yaw_noise_rad])
        self._noise = np.stack([rng.standard_normal((len(taken), 3)) for rng in rngs]) * std
        delay_ticks = np.ceil((cfg.latency_s + jitter) / haptic_period_s - 1e-9).astype(np.int64)
        # Each trial's kept measurements in the order taken, padded with a tick that
        # never comes: a measurement waits for the kept one before it (a lost one holds
        # nothing back).
        never = np.iinfo(np.int64).max
        self._order = np.zeros((nsim, len(taken)), dtype=np.int64)  # into ``taken``
        self._arrive = np.full((nsim, len(taken) + 1), never, dtype=np.int64)
        for i in range(nsim):  # once, before the run
            kept = np.flatnonzero(~lost[i])
            self._order[i, : len(kept)] = kept
            self._arrive[i, : len(kept)] = np.maximum.accumulate(taken[kept] + delay_ticks[i, kept])
        self._taken = taken
        # The true pose of the last ticks, as far back as the longest delay reaches.
        self._ring = int(delay_ticks.max(initial=0)) + 2
        self._history = np.zeros((self._ring, nsim, 3))
        self._rows = np.arange(nsim)
        self._next = np.zeros(nsim, dtype=np.int64)  # each trial's next kept measurement
        self._due = int(self._arrive[:, 0].min())  # the earliest tick one arrives

    def reset(self) -> None:
        self.held[:] = self._start
        self.new[:] = False
        self.time_s[:] = 0.0
        if self.cfg.enabled:
            self._next[:] = 0
            self._due = int(self._arrive[:, 0].min())

    def sense(self, tick: int, time_s: float, pose: np.ndarray) -> bool:
        """The :class:`~mhi_mujoco.sensing.base.Sensor` contract: :meth:`update`."""
        return self.update(tick, pose)

    def update(self, tick: int, true_pose: np.ndarray) -> bool:
        """At ``tick``: remember the true pose; deliver what arrives now (one measurement
        a tick: several due at once, after a long jitter, come on the following ticks).
        Returns whether one arrived."""
        if not self.cfg.enabled:
            return False
        self._history[tick % self._ring] = true_pose
        if self.new.any():
            self.new[:] = False
        if tick < self._due:
            return False
        rows, k = self._rows, self._next
        arriving = rows[self._arrive[rows, k] <= tick]
        measurement = self._order[arriving, k[arriving]]
        taken = self._taken[measurement]
        self.held[arriving] = (
            self._history[taken % self._ring, arriving] + self._noise[arriving, measurement]
        )
        self.held[arriving, 2] = wrap_angle(self.held[arriving, 2])
        self.time_s[arriving] = taken * self.period
        self.new[arriving] = True
        k[arriving] += 1
        self._due = int(self._arrive[rows, k].min())
        return len(arriving) > 0
