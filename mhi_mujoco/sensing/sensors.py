"""Multirate, quantized sensing: the arm's encoders and the platform's odometry.

Defaults are the paper's (Table 1 and section 2): encoders every TH = 1 ms with a
quantum δH = 0.01 mm, odometry every TM = 10 ms with δM = 1 mm, held constant
between updates inside the haptic loop.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Annotated

import numpy as np

from mhi_mujoco.core.pose import wrap_angle
from mhi_mujoco.core.validation import (
    Positive,
    Range,
    check_fields,
)
from mhi_mujoco.kernels import encoders_law, odometry_law, quantize_rows, wheel_law
from mhi_mujoco.kernels import quantize as quantize_ufunc
from mhi_mujoco.kernels.fuse import CompiledLaw
from mhi_mujoco.sensing.base import sample_due
from mhi_mujoco.sensing.timing import integer_ratio
from mhi_mujoco.sensing.tracker import TrackerCfg

if TYPE_CHECKING:  # annotations only
    from mhi_mujoco.sensing.base import SensorContext


@dataclasses.dataclass(frozen=True, kw_only=True)
class SensingCfg:
    """Quantization and corruption of the two sensors.

    Attributes:
      encoder_quantum_m: δH, quantum of the arm-relative end-effector position [m].
      odometry_quantum_m: δM, quantum of the platform's x and y odometry [m].
      odometry_yaw_quantum_rad: quantum of the odometry heading [rad]
        (default 0.1°, the resolution at which mobile-robot odometry commonly reports
        heading; the paper gives none).
      odometry_noise_m: standard deviation of white noise added to x and y before
        quantization [m] (0: none).
      odometry_yaw_noise_rad: same for the heading [rad].
      odometry_drift_m_per_s: speed of a slow odometry drift in a per-trial random
        horizontal direction [m/s] (0: none).
      odometry_yaw_wrap: report the heading wrapped to (−π, π], as robots do.
      wheel_velocity_period_s: period of the wheel-velocity sensor [s]; 0 (the
        default) means the odometry's TM. A multiple of TH.
      wheel_encoder_quantum_m: platform travel per wheel-encoder count [m]. The sensor
        reports the counts accumulated over its period, so its velocity quantum is this
        divided by the period. Default 0.01 mm: a 2,000-line encoder read in quadrature
        (8,000 counts per turn) on a 100 mm wheel behind a 4:1 gearbox moves the platform
        0.0098 mm per count, typical of research platforms' drive encoders; at TM = 10 ms
        it resolves 1 mm/s. It is much finer than δM because odometry is reported in
        coarse units while the drive counts every encoder edge.
      wheel_encoder_yaw_quantum_rad: heading change per count [rad]; default 3e-5 rad,
        the travel quantum over a 0.33 m wheel lever.
      wheel_velocity_noise_m_per_s, wheel_yaw_rate_noise_rad_per_s: white noise on each
        sample [m/s], [rad/s] (0: none).
      odometry_scale_error: relative error of the distance the odometry integrates
        (its translation, not its rotation, integrated this fraction too long; 0: none;
        the wheel-velocity sensor counts the true travel). With it, or with
        ``odometry_yaw_drift_rad_per_m``, the odometry dead-reckons the platform's travel
        between its samples, so that the errors grow with the distance walked
        (Borenstein & Feng 1996's systematic odometry errors).
      odometry_yaw_drift_rad_per_m: heading error the odometry gains per metre travelled
        [rad/m]; the heading error turns every later step, so the position error grows
        with the square of the distance.
      tracker: the absolute localization sensor, ``[sensing.tracker]`` (off by default).
    """

    encoder_quantum_m: Annotated[float, Positive(), Range(1e-12, 0.01)] = 1e-5
    odometry_quantum_m: Annotated[float, Positive(), Range(1e-12, 0.1)] = 1e-3
    odometry_yaw_quantum_rad: Annotated[float, Positive(), Range(1e-12, 0.5)] = float(
        np.deg2rad(0.1)
    )
    odometry_noise_m: Annotated[float, Range(0.0, 0.1)] = 0.0
    odometry_yaw_noise_rad: Annotated[float, Range(0.0, 0.5)] = 0.0
    odometry_drift_m_per_s: Annotated[float, Range(0.0, 1.0)] = 0.0
    odometry_yaw_wrap: bool = True
    wheel_velocity_period_s: Annotated[float, Range(0.0, 1.0)] = 0.0
    wheel_encoder_quantum_m: Annotated[float, Range(1e-12, 0.01)] = 1e-5
    wheel_encoder_yaw_quantum_rad: Annotated[float, Range(1e-12, 0.1)] = 3e-5
    wheel_velocity_noise_m_per_s: Annotated[float, Range(0.0, 1.0)] = 0.0
    wheel_yaw_rate_noise_rad_per_s: Annotated[float, Range(0.0, 1.0)] = 0.0
    odometry_scale_error: Annotated[float, Range(-0.5, 0.5)] = 0.0
    odometry_yaw_drift_rad_per_m: Annotated[float, Range(-0.5, 0.5)] = 0.0
    tracker: TrackerCfg = dataclasses.field(default_factory=TrackerCfg)

    def __post_init__(self) -> None:
        check_fields(self, "sensing.")

    def wheel_period_s(self, timing) -> float:
        """The wheel-velocity sensor's period [s]: its own, or TM."""
        return self.wheel_velocity_period_s or timing.platform_period_s


def quantize(
    value: np.ndarray, quantum: np.ndarray | float, out: np.ndarray | None = None
) -> np.ndarray:
    """Round to the nearest multiple of ``quantum`` (mid-tread quantizer, error ≤ q/2).

    Args:
      value: any shape.
      quantum: broadcastable against ``value``.
      out: optional buffer (may be ``value`` itself).
    """
    if out is None:
        return np.asarray(quantize_ufunc(value, quantum), dtype=float)
    return quantize_ufunc(value, quantum, out=out)


class Encoders:
    """The arm's encoders: the end-effector in the device frame, quantized to δH every TH.

    Args:
      source: the simulator's arm-relative end-effector position, (nsim, 3) [m], a view
        that stays current.
      quantum_m: δH [m].
    """

    def __init__(self, source: np.ndarray, quantum_m: float):
        self.source = source
        self.quantum = quantum_m
        self.reading = np.empty(source.shape)  # x̂H, (nsim, 3) [m], the same object always

    @classmethod
    def from_context(cls, context: SensorContext) -> Encoders:
        """The encoders of the trials' device (``sensing.encoder_quantum_m``)."""
        return cls(context.arm_position, context.scenarios[0].sensing.encoder_quantum_m)

    def read(self) -> np.ndarray:
        """Sample now; return x̂H (``reading``)."""
        quantize_rows(self.source, self.quantum, self.reading)  # every tick: no ufunc layer
        return self.reading

    def sense(self, tick: int, time_s: float, pose: np.ndarray) -> bool:
        """Every tick: read (the :class:`~mhi_mujoco.sensing.base.Sensor` contract)."""
        quantize_rows(self.source, self.quantum, self.reading)
        return True

    def compiled_law(self, pose: np.ndarray) -> CompiledLaw:
        """``sense`` as a step law of the compiled tick (the sensor contract)."""
        return CompiledLaw(encoders_law, (self.source, self.quantum, self.reading), "encoders")


class SampleHold:
    """Zero-order hold: the last sample, constant until the next one."""

    def __init__(self, value: np.ndarray):
        self.value = np.array(value, dtype=float)

    def reset(self, value: np.ndarray) -> None:
        self.value[...] = value

    def sample(self, value: np.ndarray) -> np.ndarray:
        self.value[...] = value
        return self.value


class Odometry:
    """Platform odometry: sampled pose (x, y, yaw), corrupted, quantized, then held.

    Args:
      cfg: the sensing configuration.
      seeds: one seed per trial, (nsim,): noise and drift direction are per trial, so a
        trial's odometry does not depend on which other trials share its batch.
      pose: initial true pose, (nsim, 3); odometry starts from it.
      nsamples: number of samples the run will take (noise is drawn up front).
      history_samples: the dead-reckoning errors kept, for delayed samples.
      ticks_per_sample: m, haptic ticks per sample (``sense`` samples every m-th tick).

    Attributes:
      held: the odometry the haptic loop sees, (nsim, 3); the same array always.
      new: whether the last call to ``sample`` brought a new value, per trial, (nsim,).
      time_s: when the pose the held sample reports was true, (nsim,) [s].
    """

    def __init__(
        self,
        cfg: SensingCfg,
        seeds: np.ndarray,
        pose: np.ndarray,
        nsamples: int,
        history_samples: int = 2,
        ticks_per_sample: int = 1,
    ):
        self.cfg = cfg
        self.every = ticks_per_sample
        self.quantum = np.array(
            [cfg.odometry_quantum_m, cfg.odometry_quantum_m, cfg.odometry_yaw_quantum_rad]
        )
        self._noise_std = np.array(
            [cfg.odometry_noise_m, cfg.odometry_noise_m, cfg.odometry_yaw_noise_rad]
        )
        rngs = [np.random.default_rng([int(s), 1]) for s in seeds]
        angle = np.array([rng.uniform(0.0, 2 * np.pi) for rng in rngs])
        self._noise = None
        if self._noise_std.any():
            # (nsim, nsamples, 3), drawn once so the hot path has no per-trial loop.
            self._noise = np.stack([rng.standard_normal((nsamples, 3)) for rng in rngs])
            self._noise *= self._noise_std
        self._count = np.zeros(
            1, dtype=np.int64
        )  # samples taken (an array: the compiled law's too)
        self._drift = np.zeros((len(seeds), 3))
        self._drift[:, 0] = cfg.odometry_drift_m_per_s * np.cos(angle)
        self._drift[:, 1] = cfg.odometry_drift_m_per_s * np.sin(angle)
        self._dead_reckoned = bool(cfg.odometry_scale_error or cfg.odometry_yaw_drift_rad_per_m)
        self._integrated = np.array(pose, dtype=float)  # the odometry's own pose
        self._last_true = np.array(pose, dtype=float)
        # The dead-reckoning error (odometry − truth) at the last ``history_samples``
        # advances, for samples that report an older pose (delayed odometry).
        self._error_time = np.full(max(history_samples, 2), -np.inf)
        self._error = np.zeros((len(self._error_time), len(seeds), 3))
        self._advances = 0
        self._hold = SampleHold(self._report(pose))
        self.new = np.ones(len(seeds), dtype=bool)
        self.time_s = np.zeros(len(seeds))

    @classmethod
    def from_context(cls, context: SensorContext) -> Odometry:
        """The platform's odometry every TM, with the history a delayed sample needs."""
        first = context.scenarios[0]
        timing, faults = first.timing, first.faults
        m = timing.ticks_per_platform_tick
        late = faults.odometry_delay_s + faults.odometry_jitter_s
        delayed = -(-late // timing.platform_period_s)
        return cls(
            first.sensing,
            context.seeds,
            context.start_pose,
            -(-context.nticks // m),
            int(delayed) + 2,
            ticks_per_sample=m,
        )

    @property
    def held(self) -> np.ndarray:
        """The odometry the haptic loop sees, (nsim, 3)."""
        return self._hold.value

    def reset(self, pose: np.ndarray) -> None:
        """Start again from the true pose ``pose`` (nsim, 3), with the same noise draws;
        every array keeps its identity."""
        self._count[0] = 0
        self._integrated[:] = pose
        self._last_true[:] = pose
        self._error_time[:] = -np.inf
        self._error_time[0] = 0.0
        self._error[:] = 0.0
        self._advances = 1
        self._hold.reset(self._report(pose))
        self.new[:] = True
        self.time_s[:] = 0.0

    def _report(self, measured: np.ndarray) -> np.ndarray:
        value = quantize(measured, self.quantum)
        if self.cfg.odometry_yaw_wrap:
            wrap_angle(value[:, 2], out=value[:, 2])
        return value

    def sample(
        self, pose: np.ndarray, time_s: float | np.ndarray, missed: np.ndarray | None = None
    ) -> np.ndarray:
        """Take a new sample of the true pose (nsim, 3) at ``time_s`` [s].

        Args:
          pose: the pose the sample reports, (nsim, 3).
          time_s: when that pose was true [s] (per trial, (nsim,), for delayed samples).
          missed: trials whose sample is lost, (nsim,) bool; they keep the held one.
        """
        if self._dead_reckoned:  # the error the odometry had when the pose was true
            pose = pose + self._error_at(np.broadcast_to(time_s, (len(pose),)))
        measured = pose + self._drift * np.reshape(time_s, (-1, 1))
        if self._noise is not None:
            measured = measured + self._noise[:, self._count[0] % self._noise.shape[1]]
        self._count[0] += 1
        value = self._report(measured)
        if missed is None:
            self.new[:] = True
            self.time_s[:] = time_s
        else:
            value = np.where(missed[:, None], self._hold.value, value)
            np.logical_not(missed, out=self.new)
            self.time_s[:] = np.where(missed, self.time_s, time_s)
        return self._hold.sample(value)

    def sense(self, tick: int, time_s: float, pose: np.ndarray) -> bool:
        """Every m-th tick: dead-reckon to the true ``pose`` and sample it (the
        :class:`~mhi_mujoco.sensing.base.Sensor` contract)."""
        if not sample_due(tick, self.every, self.new):
            return False
        self.advance(pose, time_s)
        self.sample(pose, time_s)
        return True

    def compiled_law(self, pose: np.ndarray) -> CompiledLaw | None:
        """``sense`` as a step law of the compiled tick (the sensor contract); None with
        dead reckoning (scale or yaw-drift errors), which stays in Python."""
        if self._dead_reckoned:
            return None
        noise = self._noise if self._noise is not None else np.zeros((len(self.new), 0, 3))
        args = (
            self.every, pose, self._drift, noise, self._count, self.quantum,
            bool(self.cfg.odometry_yaw_wrap), self.held, self.new, self.time_s,
        )  # fmt: skip
        return CompiledLaw(odometry_law, args, "odometry")

    def advance(self, true_pose: np.ndarray, time_s: float) -> None:
        """Dead-reckon the platform's travel up to now (call every TM, before ``sample``,
        with the true pose now): the errors grow with the distance walked, whatever
        delay the samples report with (faults apply to the reported pose after it)."""
        if not self._dead_reckoned:
            return
        self._integrate(true_pose)
        slot = self._advances % len(self._error_time)
        self._error_time[slot] = time_s
        np.subtract(self._integrated, true_pose, out=self._error[slot])
        self._error[slot, :, 2] = wrap_angle(self._error[slot, :, 2])
        self._advances += 1

    def _error_at(self, time_s: np.ndarray) -> np.ndarray:
        """The dead-reckoning error at the latest advance no later than ``time_s``, per
        trial, (nsim, 3) (the oldest kept one for older times)."""
        known = self._error_time[None, :] <= time_s[:, None] + 1e-12
        times = np.where(known, self._error_time[None, :], -np.inf)
        latest = np.argmax(times, axis=1)
        oldest = int(np.argmin(np.where(np.isfinite(self._error_time), self._error_time, np.inf)))
        latest = np.where(known.any(axis=1), latest, oldest)
        return self._error[latest, np.arange(len(time_s))]

    def _integrate(self, pose: np.ndarray) -> None:
        """Move the odometry's dead-reckoned pose as the platform moved to ``pose``: each
        step in the platform's frame, scaled by 1 + the scale error, turned by the heading
        error gained so far (which grows by the yaw drift per metre of the step)."""
        cfg = self.cfg
        step = pose - self._last_true
        step[:, 2] = wrap_angle(step[:, 2])
        heading = self._last_true[:, 2]
        c, s = np.cos(heading), np.sin(heading)
        forward = c * step[:, 0] + s * step[:, 1]  # the step in the platform's frame
        left = -s * step[:, 0] + c * step[:, 1]
        distance = np.hypot(forward, left)
        error = self._integrated[:, 2] - heading  # the heading error so far
        error = error + cfg.odometry_yaw_drift_rad_per_m * distance
        believed = heading + error
        scale = 1.0 + cfg.odometry_scale_error
        cb, sb = np.cos(believed), np.sin(believed)
        self._integrated[:, 0] += scale * (cb * forward - sb * left)
        self._integrated[:, 1] += scale * (sb * forward + cb * left)
        self._integrated[:, 2] = pose[:, 2] + error
        self._last_true[:] = pose


class WheelVelocity:
    """The platform's velocity as its wheel encoders measure it: the counts accumulated
    over each period, times the travel per count, over the period; held in between.

    The counts are those of the platform's true travel (x, y and heading, world frame),
    so the error is the quantization of the count (the velocity quantum is the travel
    per count over the period), plus optional white noise; drift and wheel-slip faults
    corrupt the integrated odometry only.

    Args:
      cfg: the sensing configuration (``wheel_*`` fields).
      period_s: the sensor's period [s].
      seeds: one per trial, (nsim,).
      pose: the true pose at the start, (nsim, 3).
      nsamples: samples the run will take (noise is drawn up front).
      ticks_per_sample: haptic ticks per sample (``sense`` samples every one of them).

    Attributes:
      value: the held velocity (vx, vy, yaw rate), (nsim, 3) [m/s, m/s, rad/s].
      new: whether the last tick brought a sample, (nsim,).
    """

    @classmethod
    def from_context(cls, context: SensorContext) -> WheelVelocity:
        """The wheel encoders every ``sensing.wheel_velocity_period_s`` (a multiple of TH)."""
        timing, sensing = context.scenarios[0].timing, context.scenarios[0].sensing
        ticks = integer_ratio(
            "sensing.wheel_velocity_period_s",
            sensing.wheel_period_s(timing),
            "timing.haptic_period_s",
            timing.haptic_period_s,
        )
        return cls(
            sensing,
            sensing.wheel_period_s(timing),
            context.seeds,
            context.start_pose,
            -(-context.nticks // ticks),
            ticks_per_sample=ticks,
        )

    def __init__(
        self,
        cfg: SensingCfg,
        period_s: float,
        seeds: np.ndarray,
        pose: np.ndarray,
        nsamples: int,
        ticks_per_sample: int = 1,
    ):
        self.every = ticks_per_sample
        self.quantum = np.array(
            [
                cfg.wheel_encoder_quantum_m,
                cfg.wheel_encoder_quantum_m,
                cfg.wheel_encoder_yaw_quantum_rad,
            ]
        )
        self.period_s = period_s
        self._counts = np.round(np.asarray(pose, dtype=float) / self.quantum)
        self.value = np.zeros((len(seeds), 3))
        self.new = np.zeros(len(seeds), dtype=bool)
        std = np.array(
            [
                cfg.wheel_velocity_noise_m_per_s,
                cfg.wheel_velocity_noise_m_per_s,
                cfg.wheel_yaw_rate_noise_rad_per_s,
            ]
        )
        self._noise = None
        if std.any():
            rngs = [np.random.default_rng([int(s), 3]) for s in seeds]
            self._noise = np.stack([rng.standard_normal((nsamples, 3)) for rng in rngs]) * std
        self._count = np.zeros(
            1, dtype=np.int64
        )  # samples taken (an array: the compiled law's too)

    def reset(self, pose: np.ndarray) -> None:
        """Start again at the true pose ``pose`` (nsim, 3), at rest; arrays keep their identity."""
        self._counts[...] = np.round(np.asarray(pose, dtype=float) / self.quantum)
        self.value[:] = 0.0
        self.new[:] = False
        self._count[0] = 0

    def sense(self, tick: int, time_s: float, pose: np.ndarray) -> bool:
        """On its ticks, a sample from the true ``pose`` (the
        :class:`~mhi_mujoco.sensing.base.Sensor` contract)."""
        if not sample_due(tick, self.every, self.new):
            return False
        self.sample(pose)
        return True

    def compiled_law(self, pose: np.ndarray) -> CompiledLaw:
        """``sense`` as a step law of the compiled tick (the sensor contract)."""
        noise = self._noise if self._noise is not None else np.zeros((len(self.new), 0, 3))
        args = (
            self.every, pose, self.quantum, self.quantum / self.period_s, self._counts,
            noise, self._count, self.value, self.new,
        )  # fmt: skip
        return CompiledLaw(wheel_law, args, "wheel_velocity")

    def sample(self, pose: np.ndarray) -> np.ndarray:
        """A new sample from the true pose now, (nsim, 3); returns ``value``."""
        counts = np.round(pose / self.quantum)
        np.multiply(counts - self._counts, self.quantum / self.period_s, out=self.value)
        self._counts[...] = counts  # in place: the compiled law holds this array
        if self._noise is not None:
            self.value += self._noise[:, self._count[0] % self._noise.shape[1]]
        self._count[0] += 1
        self.new[:] = True
        return self.value
