"""Multirate, quantized sensing: the arm's encoders and the platform's odometry.

Defaults are the paper's (Table 1 and section 2): encoders every TH = 1 ms with a
quantum δH = 0.01 mm, odometry every TM = 10 ms with δM = 1 mm, held constant
between updates inside the haptic loop.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mhi_mujoco.validation import require_positive, require_range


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
    """

    encoder_quantum_m: float = 1e-5
    odometry_quantum_m: float = 1e-3
    odometry_yaw_quantum_rad: float = float(np.deg2rad(0.1))
    odometry_noise_m: float = 0.0
    odometry_yaw_noise_rad: float = 0.0
    odometry_drift_m_per_s: float = 0.0

    def __post_init__(self) -> None:
        require_positive("sensing.encoder_quantum_m", self.encoder_quantum_m)
        require_positive("sensing.odometry_quantum_m", self.odometry_quantum_m)
        require_positive("sensing.odometry_yaw_quantum_rad", self.odometry_yaw_quantum_rad)
        require_range("sensing.encoder_quantum_m", self.encoder_quantum_m, 1e-12, 0.01)
        require_range("sensing.odometry_quantum_m", self.odometry_quantum_m, 1e-12, 0.1)
        require_range("sensing.odometry_yaw_quantum_rad", self.odometry_yaw_quantum_rad, 1e-12, 0.5)
        require_range("sensing.odometry_noise_m", self.odometry_noise_m, 0.0, 0.1)
        require_range("sensing.odometry_yaw_noise_rad", self.odometry_yaw_noise_rad, 0.0, 0.5)
        require_range("sensing.odometry_drift_m_per_s", self.odometry_drift_m_per_s, 0.0, 1.0)


def quantize(value: np.ndarray, quantum: np.ndarray | float) -> np.ndarray:
    """Round to the nearest multiple of ``quantum`` (mid-tread quantizer, error ≤ q/2)."""
    return np.round(value / quantum) * quantum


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
    """

    def __init__(self, cfg: SensingCfg, seeds: np.ndarray, pose: np.ndarray, nsamples: int):
        self.cfg = cfg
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
        self._count = 0
        self._drift = np.zeros((len(seeds), 3))
        self._drift[:, 0] = cfg.odometry_drift_m_per_s * np.cos(angle)
        self._drift[:, 1] = cfg.odometry_drift_m_per_s * np.sin(angle)
        self._hold = SampleHold(quantize(pose, self.quantum))

    @property
    def held(self) -> np.ndarray:
        """The odometry the haptic loop sees, (nsim, 3)."""
        return self._hold.value

    def sample(
        self, pose: np.ndarray, time_s: float | np.ndarray, missed: np.ndarray | None = None
    ) -> np.ndarray:
        """Take a new sample of the true pose (nsim, 3) at ``time_s`` [s].

        Args:
          pose: the pose the sample reports, (nsim, 3).
          time_s: when that pose was true [s] (per trial, (nsim,), for delayed samples).
          missed: trials whose sample is lost, (nsim,) bool; they keep the held one.
        """
        measured = pose + self._drift * np.reshape(time_s, (-1, 1))
        if self._noise is not None:
            measured = measured + self._noise[:, self._count % self._noise.shape[1]]
        self._count += 1
        value = quantize(measured, self.quantum)
        if missed is not None:
            value = np.where(missed[:, None], self._hold.value, value)
        return self._hold.sample(value)
