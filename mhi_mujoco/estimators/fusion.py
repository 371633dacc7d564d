"""``fusion``: odometry corrected by a delayed absolute tracker, then the paper's smoother.

Odometry is fast and drifts; a tracker (``[sensing.tracker]``) is slow, late and does
not. The estimate keeps a correction C, the rigid transform from the odometry's frame to
the world, so that pose = C ∘ x̂M. A tracker measurement z taken at t_c (it arrives a
latency later) is compared with the odometry *at t_c*, interpolated from a buffer of
past samples, not with the odometry now:

    C_z = z ∘ x̂M(t_c)⁻¹,        C ← C + g (C_z − C)   (heading wrapped)

Keeping the correction is buffer-and-replay in closed form: replaying the odometry's
steps since t_c on the corrected past pose gives C ∘ x̂M(now), since each step is the
same rigid motion (Satler et al., "Sensor fusion with variable delays for a Mobile
Haptic Interface", handle the delay by the same re-application of the later
odometry). Jittered delays need nothing more, as each measurement carries its time
stamp. ``latency = "ignore"`` compares z with the odometry now instead, the error the
compensation removes (about the platform's speed times the latency).

Each correction is a step, and steps buzz; the corrected pose therefore goes through the
paper's equation 2 with its gain K (equation 3 unless given), the same law as
``smoother``. Without a tracker C stays the identity and ``fusion`` is ``smoother``.
"""

from __future__ import annotations

import dataclasses
from typing import Annotated, Literal

import numpy as np

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.pose import wrap_angle
from mhi_mujoco.core.validation import Choice, Range, check_fields
from mhi_mujoco.estimators.base import (
    EstimatorBase,
    EstimatorContext,
    EstimatorInput,
    parse_params,
)
from mhi_mujoco.estimators.gain import SmootherGain
from mhi_mujoco.estimators.smoother import resolve_gain
from mhi_mujoco.estimators.smoothing import Smoother


@dataclasses.dataclass(frozen=True, kw_only=True)
class FusionParams:
    """Attributes:
    gain: the smoother's K in (0, 1]; 0 (the default) means equation 3.
    tracker_gain: g, the share of each measurement's innovation the correction takes
      (a complementary filter; 1 jumps to the measurement).
    history_s: how far back the odometry buffer reaches [s]; a measurement older than
      that is compared with the oldest sample.
    latency: "replay" (compare with the odometry when the measurement was taken) or
      "ignore" (with the odometry now: the uncompensated case).
    """

    gain: Annotated[float, SmootherGain()] = 0.0
    tracker_gain: Annotated[float, Range(1e-6, 1.0)] = 0.2
    history_s: Annotated[float, Range(0.01, 60.0)] = 1.0
    latency: Annotated[Literal["replay", "ignore"], Choice(("replay", "ignore"))] = "replay"

    def __post_init__(self) -> None:
        check_fields(self, "estimator.fusion.")


def compose_correction(correction: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """C ∘ x: the pose ``pose`` (n, 3) moved by the rigid transform C (n, 3)."""
    c, s = np.cos(correction[:, 2]), np.sin(correction[:, 2])
    out = np.empty_like(pose)
    out[:, 0] = c * pose[:, 0] - s * pose[:, 1] + correction[:, 0]
    out[:, 1] = s * pose[:, 0] + c * pose[:, 1] + correction[:, 1]
    out[:, 2] = wrap_angle(pose[:, 2] + correction[:, 2])
    return out


def correction_between(measured: np.ndarray, odometry: np.ndarray) -> np.ndarray:
    """C_z = z ∘ x⁻¹: the transform that takes the odometry pose to the measured one."""
    yaw = wrap_angle(measured[:, 2] - odometry[:, 2])
    c, s = np.cos(yaw), np.sin(yaw)
    out = np.empty_like(measured)
    out[:, 0] = measured[:, 0] - (c * odometry[:, 0] - s * odometry[:, 1])
    out[:, 1] = measured[:, 1] - (s * odometry[:, 0] + c * odometry[:, 1])
    out[:, 2] = yaw
    return out


class TrackerFusion(EstimatorBase):
    """Odometry with a latency-compensated tracker correction, smoothed by equation 2."""

    Params = FusionParams

    def __init__(self, context: EstimatorContext):
        params = parse_params(FusionParams, context)
        tracker = context.sensing.tracker
        oldest = tracker.latency_s + tracker.latency_jitter_s
        if tracker.enabled and params.history_s < oldest + context.timing.platform_period_s:
            raise ScenarioError(
                f"estimator.fusion.history_s = {params.history_s!r}: must reach back past "
                f"the tracker's latency and jitter ({oldest:g} s) and one TM"
            )
        self.params = params
        self.gain_K = resolve_gain(params.gain, context)
        self._smoother = Smoother(self.gain_K)
        n = context.nsim
        length = int(np.ceil(params.history_s / context.timing.platform_period_s)) + 2
        self._times = np.full((n, length), -np.inf)  # odometry samples' instants, a ring
        self._poses = np.zeros((n, length, 3))
        self._count = np.zeros(n, dtype=np.int64)
        self.correction = np.zeros((n, 3))

    def reset(self, inputs: EstimatorInput) -> None:
        self._times[:] = -np.inf
        self._count[:] = 0
        self.correction[:] = 0.0
        self._remember(inputs, np.ones(len(self._count), dtype=bool))
        self._smoother.reset(inputs.odometry)

    def _remember(self, inputs: EstimatorInput, which: np.ndarray) -> None:
        rows = np.flatnonzero(which)
        slot = self._count[rows] % self._times.shape[1]
        self._times[rows, slot] = inputs.odometry_time_s[rows]
        self._poses[rows, slot] = inputs.odometry[rows]
        self._count[rows] += 1

    def odometry_at(self, trials: np.ndarray, times_s: np.ndarray) -> np.ndarray:
        """The odometry of ``trials`` (r,) at ``times_s`` (r,), interpolated between the
        buffered samples that bracket each instant (the oldest before them; after the
        newest, its last step extrapolated: a tracker faster than the odometry's period),
        (r, 3)."""
        times, poses = self._times[trials], self._poses[trials]  # (r, L): a ring
        t = np.asarray(times_s, dtype=float)[:, None]
        rows = np.arange(len(trials))
        newest = times.max(axis=1, keepdims=True)
        later = np.where(times > t, times, np.inf)
        beyond = ~np.isfinite(later.min(axis=1))  # no sample after t
        # The bracketing pair: the last sample at or before t and the first after it;
        # beyond the newest, the newest and the one before it.
        first = np.where(beyond, np.argmax(times, axis=1), np.argmin(later, axis=1))
        before = np.where(beyond[:, None], times < newest, times <= t)
        start = np.where(before, times, -np.inf)
        known = np.isfinite(start.max(axis=1))  # none: t is older than every sample
        second = np.where(known, np.argmax(start, axis=1), first)
        t0, t1 = times[rows, second], times[rows, first]
        with np.errstate(invalid="ignore", divide="ignore"):
            w = np.where(t1 > t0, (t[:, 0] - t0) / (t1 - t0), 0.0)[:, None]
        p0, p1 = poses[rows, second], poses[rows, first]
        pose = p0 + w * (p1 - p0)
        pose[:, 2] = p0[:, 2] + w[:, 0] * wrap_angle(p1[:, 2] - p0[:, 2])
        return pose

    def update(self, inputs: EstimatorInput) -> np.ndarray:
        if inputs.odometry_new.any():
            self._remember(inputs, inputs.odometry_new)
        new = np.flatnonzero(inputs.tracker_new)
        if new.size:
            if self.params.latency == "replay":
                past = self.odometry_at(new, inputs.tracker_time_s[new])
            else:
                past = np.array(inputs.odometry[new], dtype=float)
            innovation = correction_between(inputs.tracker[new], past) - self.correction[new]
            innovation[:, 2] = wrap_angle(innovation[:, 2])
            corrected = self.correction[new] + self.params.tracker_gain * innovation
            corrected[:, 2] = wrap_angle(corrected[:, 2])
            self.correction[new] = corrected
        corrected = compose_correction(self.correction, np.asarray(inputs.odometry, dtype=float))
        return self._smoother.update(corrected)
