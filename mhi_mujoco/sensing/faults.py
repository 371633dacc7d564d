"""Sensor faults a scenario can inject, and the controller's safety behaviour.

Faults (all off by default, all seeded per trial):

- odometry dropouts: an odometry sample is missed with a given probability, and an
  outage window can stop odometry entirely; the last sample stays held;
- delayed and jittered odometry: a sample describes the platform as it was a fixed
  delay plus a random jitter earlier;
- encoder spikes: on a tick, with a given probability, the arm reading jumps by a given
  distance in a random direction (for that tick only);
- wheel slip: at random instants (a Poisson process) the odometry gains a lasting offset
  of a given size in a random horizontal direction (odometry drift is in ``sensing``).

Safety (always on, with defaults that never act in a healthy run):

- stale odometry: once the held sample describes the platform more than
  ``stale_odometry_s`` ago, the rendered force ramps linearly to zero over
  ``stale_ramp_s`` rather than keep pushing on a stale estimate; it comes back the same
  way when odometry returns;
- the device force limit (``wall.force_limit_n``) is never exceeded;
- slew limit: the rendered force changes by at most ``force_slew_n_per_s`` × TH between
  two ticks, so that no spike can kick the hand.
"""

from __future__ import annotations

import dataclasses
from typing import Annotated

import numpy as np

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.validation import Range, check_fields, require_range
from mhi_mujoco.kernels import slew_law, slew_rows
from mhi_mujoco.kernels.fuse import CompiledLaw
from mhi_mujoco.sensing.base import sample_due


@dataclasses.dataclass(frozen=True, kw_only=True)
class FaultsCfg:
    """Injected sensor faults.

    Attributes:
      odometry_dropout_probability: chance that an odometry sample is missed.
      odometry_outage_s: a window (start, end) [s] without any odometry; (0, 0): none.
      odometry_delay_s: age of the pose an odometry sample reports [s].
      odometry_jitter_s: extra random age, uniform in [0, jitter] per sample [s].
      encoder_spike_probability: chance per tick of an encoder spike.
      encoder_spike_m: size of a spike [m].
      wheel_slip_rate_per_s: mean number of wheel-slip jumps per second.
      wheel_slip_m: size of a slip jump [m].
    """

    odometry_dropout_probability: Annotated[float, Range(0.0, 1.0)] = 0.0
    odometry_outage_s: tuple[float, float] = (0.0, 0.0)
    odometry_delay_s: Annotated[float, Range(0.0, 1.0)] = 0.0
    odometry_jitter_s: Annotated[float, Range(0.0, 1.0)] = 0.0
    encoder_spike_probability: Annotated[float, Range(0.0, 1.0)] = 0.0
    encoder_spike_m: Annotated[float, Range(0.0, 0.1)] = 0.0
    wheel_slip_rate_per_s: Annotated[float, Range(0.0, 100.0)] = 0.0
    wheel_slip_m: Annotated[float, Range(0.0, 1.0)] = 0.0

    def __post_init__(self) -> None:
        check_fields(self, "faults.")
        start, end = self.odometry_outage_s
        require_range("faults.odometry_outage_s[0]", start, 0.0, 3600.0)
        require_range("faults.odometry_outage_s[1]", end, 0.0, 3600.0)
        if end < start:
            raise ScenarioError(
                f"faults.odometry_outage_s = {[start, end]}: the end must not come before the start"
            )

    @property
    def odometry_faulty(self) -> bool:
        return bool(
            self.odometry_dropout_probability
            or self.odometry_outage_s[1] > self.odometry_outage_s[0]
            or self.odometry_delay_s
            or self.odometry_jitter_s
            or (self.wheel_slip_rate_per_s and self.wheel_slip_m)
        )

    @property
    def encoder_faulty(self) -> bool:
        return bool(self.encoder_spike_probability and self.encoder_spike_m)


@dataclasses.dataclass(frozen=True, kw_only=True)
class SafetyCfg:
    """What the impedance controller does when its inputs go bad.

    Attributes:
      stale_odometry_s: age of the odometry beyond which the force fades out [s].
      stale_ramp_s: time the force takes to fade to zero (and back) [s].
      force_slew_n_per_s: largest rate of change of the rendered force [N/s].
    """

    stale_odometry_s: Annotated[float, Range(1e-4, 60.0)] = 0.05
    stale_ramp_s: Annotated[float, Range(1e-4, 60.0)] = 0.05
    force_slew_n_per_s: Annotated[float, Range(1.0, 1e7)] = 5000.0

    def __post_init__(self) -> None:
        check_fields(self, "safety.")


def stale_gain(age_s: np.ndarray, cfg: SafetyCfg) -> np.ndarray:
    """Force scale for odometry of age ``age_s`` [s]: 1 while fresh, then a linear ramp
    to 0 over ``stale_ramp_s`` once older than ``stale_odometry_s``."""
    return np.clip(1.0 - (age_s - cfg.stale_odometry_s) / cfg.stale_ramp_s, 0.0, 1.0)


@dataclasses.dataclass(frozen=True)
class FaultPlan:
    """Every trial's faults, drawn up front from its seed (so runs are reproducible).

    Attributes:
      dropped: odometry samples missed, (nsim, nsamples) bool.
      age_ticks: age in ticks of the pose each odometry sample reports, (nsim, nsamples).
      slip: cumulative wheel-slip offset at each sample, (nsim, nsamples, 3) [m, m, rad].
      spikes: encoder spikes as (tick, trial, offset (3,)), sorted by tick.
    """

    dropped: np.ndarray
    age_ticks: np.ndarray
    slip: np.ndarray
    spikes: list[tuple[int, int, np.ndarray]]


def plan_faults(
    cfg: FaultsCfg, seeds: np.ndarray, nticks: int, ticks_per_sample: int, haptic_period_s: float
) -> FaultPlan:
    """Draw the faults of every trial (trial i from its own seed only)."""
    nsim, nsamples = len(seeds), -(-nticks // ticks_per_sample)
    sample_time = np.arange(nsamples) * ticks_per_sample * haptic_period_s
    dropped = np.zeros((nsim, nsamples), dtype=bool)
    age = np.zeros((nsim, nsamples), dtype=np.int64)
    slip = np.zeros((nsim, nsamples, 3))
    spikes: list[tuple[int, int, np.ndarray]] = []
    start, end = cfg.odometry_outage_s
    delay = round(cfg.odometry_delay_s / haptic_period_s)
    jitter = round(cfg.odometry_jitter_s / haptic_period_s)
    for i, seed in enumerate(seeds):
        rng = np.random.default_rng([int(seed), 23])
        dropped[i] = rng.random(nsamples) < cfg.odometry_dropout_probability
        dropped[i] |= (sample_time >= start) & (sample_time < end)
        dropped[i, 0] = False  # the first sample is the known start pose
        age[i] = delay + (rng.integers(0, jitter + 1, nsamples) if jitter else 0)
        if cfg.wheel_slip_rate_per_s and cfg.wheel_slip_m:
            jumps = (
                rng.random(nsamples)
                < cfg.wheel_slip_rate_per_s * ticks_per_sample * haptic_period_s
            )
            angle = rng.uniform(0, 2 * np.pi, nsamples)
            step = cfg.wheel_slip_m * np.stack(
                [np.cos(angle), np.sin(angle), np.zeros(nsamples)], axis=1
            )
            slip[i] = np.cumsum(step * jumps[:, None], axis=0)
        if cfg.encoder_spike_probability and cfg.encoder_spike_m:
            for tick in np.flatnonzero(rng.random(nticks) < cfg.encoder_spike_probability):
                direction = rng.normal(size=3)
                direction /= np.linalg.norm(direction)
                spikes.append((int(tick), i, cfg.encoder_spike_m * direction))
    spikes.sort(key=lambda s: s[0])
    return FaultPlan(dropped, age, slip, spikes)


class FaultInjector:
    """Applies a :class:`FaultPlan` in the loop: delayed, dropped and slipped odometry
    samples, and encoder spikes.

    Args:
      plan: every trial's faults.
      pose: the true platform pose, (nsim, 3), a view that stays current.
      time_s: every tick's instant, (T,) [s].
      ticks_per_sample: haptic ticks per odometry sample (m).
    """

    def __init__(
        self, plan: FaultPlan, pose: np.ndarray, time_s: np.ndarray, ticks_per_sample: int
    ):
        self.plan = plan
        self._pose = pose
        self._time_s = time_s
        self._m = ticks_per_sample
        self._history_len = int(plan.age_ticks.max()) + 1
        # The true pose of the last ticks, for delayed samples: (history, nsim, 3).
        self._history = np.repeat(np.array(pose)[None], self._history_len, axis=0)
        self._rows = np.arange(pose.shape[0])
        self._next_spike = 0

    def remember(self, tick: int) -> None:
        """Keep this tick's true pose (call every tick, before any sample)."""
        self._history[tick % self._history_len] = self._pose

    def spike(self, tick: int, arm: np.ndarray) -> None:
        """Add this tick's encoder spikes to the reading ``arm`` (nsim, 3), in place."""
        spikes = self.plan.spikes
        while self._next_spike < len(spikes) and spikes[self._next_spike][0] == tick:
            _, trial, offset = spikes[self._next_spike]
            arm[trial] += offset  # this tick only: the next read overwrites it
            self._next_spike += 1

    def odometry_source(self, tick: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What the odometry sample at ``tick`` reports: the pose (nsim, 3), when it was
        true (nsim,) [s], and which trials miss it (nsim,) bool."""
        j = tick // self._m
        source = np.maximum(tick - self.plan.age_ticks[:, j], 0)
        pose = self._history[source % self._history_len, self._rows] + self.plan.slip[:, j]
        return pose, self._time_s[source], self.plan.dropped[:, j]


class SpikedEncoders:
    """The encoders with the plan's spikes added to their reading (a sensor).

    Args:
      encoders: the encoders.
      injector: the faults' injector.
    """

    def __init__(self, encoders, injector: FaultInjector):
        self.encoders, self.injector = encoders, injector

    def sense(self, tick: int, time_s: float, pose: np.ndarray) -> bool:
        self.encoders.sense(tick, time_s, pose)
        self.injector.spike(tick, self.encoders.reading)
        return True


class FaultyOdometry:
    """The odometry sampling what the plan makes it report: delayed, dropped or slipped
    samples (a sensor; its dead reckoning still follows the true travel).

    Args:
      odometry: the odometry.
      injector: the faults' injector.
    """

    def __init__(self, odometry, injector: FaultInjector):
        self.odometry, self.injector = odometry, injector

    def sense(self, tick: int, time_s: float, pose: np.ndarray) -> bool:
        self.injector.remember(tick)
        odometry = self.odometry
        if not sample_due(tick, odometry.every, odometry.new):
            return False
        odometry.advance(pose, time_s)
        odometry.sample(*self.injector.odometry_source(tick))
        return True


class Safety:
    """The controller's protection of the hand, on the rendered force (see the module doc):
    the stale-odometry fade, then the slew limit around the last force sent.

    The slew limit bounds the change of the force vector, |F(i) − F(i−1)| ≤ slew·TH.

    Args:
      cfg: the safety configuration.
      nsim: trials.
      haptic_period_s: TH [s].
      can_go_stale: whether the odometry can ever be older than ``stale_odometry_s``
        (without faults, and with TM below it, the fade never acts and is skipped).

    Attributes:
      gain: the last stale-odometry fade, 1 when fresh, (nsim,); the same array always.
    """

    def __init__(self, cfg: SafetyCfg, nsim: int, haptic_period_s: float, can_go_stale: bool):
        self.cfg = cfg
        self.max_step = cfg.force_slew_n_per_s * haptic_period_s
        self.can_go_stale = can_go_stale
        self.gain = np.ones(nsim)
        self._last = np.zeros((nsim, 3))

    def reset(self) -> None:
        self.gain[:] = 1.0
        self._last[:] = 0.0

    def protect(self, force: np.ndarray, odometry_age_s: np.ndarray) -> np.ndarray:
        """Apply the fade and the slew limit to ``force`` (nsim, 3) [N], in place."""
        if self.can_go_stale:
            self.gain[:] = stale_gain(odometry_age_s, self.cfg)  # in place: recorded by identity
            force *= self.gain[:, None]
        slew_rows(force, self._last, self.max_step)
        return force

    def compiled_law(self, force: np.ndarray) -> CompiledLaw | None:
        """``protect`` of ``force`` as a step law of the compiled tick; None where the
        odometry can go stale (the fade stays in Python)."""
        if self.can_go_stale:
            return None
        return CompiledLaw(slew_law, (force, self._last, self.max_step), "safety")
