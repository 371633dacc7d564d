"""Metrics: pure functions of a :class:`Trace`, one value per trial.

Vibration band. The rendered force is sampled at 1/TH (1 kHz in the paper), so it
holds nothing above 1/(2 TH) = 500 Hz. Its ripple is measured in 20–500 Hz: below
20 Hz lie the operator's own deliberate force changes (voluntary hand motion stays
under about 10 Hz), while from about 20 Hz up the skin's vibration channels take
over, the Pacinian one being most sensitive near 250 Hz with thresholds well under a
micrometre there (Verrillo, J. Acoust. Soc. Am. 35, 1963; Bolanowski et al., J.
Acoust. Soc. Am. 84, 1988). Odometry steps every TM = 10 ms put their 100 Hz
fundamental and harmonics right in that band, which is why users call them buzzing.

Not all of the ripple is at 100 Hz and above: a platform crossing one δM every
δM/v seconds, sampled every TM, steps at irregular instants whose pattern beats
between the two rates (at 0.13 m/s, 130 Hz against 100 Hz: about 30 Hz). That slow
sawtooth is a property of the odometry, and a first-order smoother with K ≈ 0.45
(a low-pass near 95 Hz at TH = 1 ms) leaves it mostly in place while it removes the
step edges. ``vibration_above_100hz_rms_n`` reports the 100–500 Hz part separately.
"""

from __future__ import annotations

import numpy as np

from mhi_mujoco.trace import Trace

VIBRATION_BAND_HZ = (20.0, 500.0)
# The upper part of that band, above the odometry rate of 100 Hz, where the Pacinian
# channel's sensitivity peaks: the content a first-order smoother can remove.
HIGH_BAND_HZ = (100.0, 500.0)
# Contact edges excluded from the ripple [s]: making and breaking contact are
# deliberate force changes whose broadband edges are not vibration.
CONTACT_EDGE_S = 0.05

# The per-trial metrics of ``summarize`` (and ``summary.json``), in their order.
METRIC_NAMES = (
    "estimate_error_max_m",
    "estimate_error_rms_m",
    "estimate_error_bound_m",
    "estimate_error_quantization_m",
    "penetration_max_m",
    "rendered_penetration_max_m",
    "force_max_n",
    "force_jump_max_n",
    "vibration_rms_n",
    "vibration_above_100hz_rms_n",
    "contact_time_s",
)


def estimate_error(trace: Trace) -> np.ndarray:
    """|x̂E − xE| per tick, (n, T) [m]."""
    return np.linalg.norm(trace.ee_estimate - trace.ee_true, axis=2)


def vm_tm(scenarios) -> np.ndarray:
    """The paper's bound on the estimation error, VM·TM per trial, (n,) [m]."""
    return np.array([s.platform.max_speed_m_per_s * s.timing.platform_period_s for s in scenarios])


def quantization_terms(scenarios, lever_m: np.ndarray) -> np.ndarray:
    """The quantization terms the paper's VM·TM leaves out, per trial, (n,) [m].

    Rounding errs by at most half a quantum per axis: δM/2 on x and y of the odometry
    (δM/√2 in the plane), δH/2 on each of the three encoder axes (δH √3/2), and half
    the heading quantum times the lever from the platform origin to the end-effector.

    Args:
      scenarios: the trials' scenarios.
      lever_m: largest horizontal distance from platform origin to end-effector, (n,) [m].
    """
    return np.array(
        [
            s.sensing.odometry_quantum_m / np.sqrt(2)
            + s.sensing.encoder_quantum_m * np.sqrt(3) / 2
            + s.sensing.odometry_yaw_quantum_rad / 2 * lever_m[i]
            for i, s in enumerate(scenarios)
        ]
    )


def estimate_error_bound(trace: Trace) -> np.ndarray:
    """:func:`vm_tm` of a trace's trials, (n,) [m]."""
    return vm_tm(trace.scenarios)


def quantization_error_bound(trace: Trace) -> np.ndarray:
    """:func:`quantization_terms` of a trace's trials, (n,) [m]."""
    lever = np.linalg.norm(trace.ee_true[..., :2] - trace.platform_true[..., :2], axis=2).max(1)
    return quantization_terms(trace.scenarios, lever)


def force_magnitude(force: np.ndarray) -> np.ndarray:
    """|F| per tick, (n, T) [N], of forces (n, T, 3)."""
    return np.linalg.norm(force, axis=2)


def force_jump_max(force: np.ndarray) -> np.ndarray:
    """Largest |F(i + 1) − F(i)| between two haptic ticks of forces (n, T, 3), (n,) [N]."""
    return np.linalg.norm(np.diff(force, axis=1), axis=2).max(axis=1)


def steady_contact(contact: np.ndarray, edge_ticks: int) -> np.ndarray:
    """Contact ticks at least ``edge_ticks`` away from any make or break, (n, T) bool.

    Args:
      contact: ticks with a rendered force, (n, T) bool.
      edge_ticks: ticks to drop on either side of every contact edge.
    """
    if edge_ticks <= 0:
        return contact.copy()
    w = edge_ticks
    # Erosion: keep a tick when all 2w + 1 ticks centred on it are in contact.
    padded = np.pad(contact.astype(np.int64), ((0, 0), (w, w)))
    csum = np.concatenate([np.zeros((contact.shape[0], 1), np.int64), padded.cumsum(1)], axis=1)
    return csum[:, 2 * w + 1 :] - csum[:, : -2 * w - 1] == 2 * w + 1


def vibration_rms(
    force_n: np.ndarray,
    period_s: float,
    band_hz: tuple[float, float] = VIBRATION_BAND_HZ,
    edge_s: float = CONTACT_EDGE_S,
) -> np.ndarray:
    """RMS of the band-limited force magnitude during steady contact, (n,) [N].

    Args:
      force_n: rendered force magnitude |F|, (n, T) [N]; contact is where it is > 0.
      period_s: haptic period [s].
      band_hz: vibration band [Hz].
      edge_s: time dropped around every make and break of contact [s].

    Returns:
      Ripple RMS per trial; NaN for a trial without steady contact (nothing to feel).
    """
    return vibration_rms_bands(force_n, period_s, (band_hz,), edge_s)[0]


def vibration_rms_bands(
    force_n: np.ndarray,
    period_s: float,
    bands_hz: tuple[tuple[float, float], ...],
    edge_s: float = CONTACT_EDGE_S,
) -> list[np.ndarray]:
    """:func:`vibration_rms` for several bands from one spectrum, one (n,) array each."""
    spectrum = np.fft.rfft(force_n - force_n.mean(axis=1, keepdims=True), axis=1)
    freq = np.fft.rfftfreq(force_n.shape[1], d=period_s)
    mask = steady_contact(force_n > 0.0, round(edge_s / period_s))
    count = mask.sum(axis=1)
    out = []
    for low, high in bands_hz:
        kept = np.where((freq >= low) & (freq <= high), spectrum, 0.0)
        ripple = np.fft.irfft(kept, n=force_n.shape[1], axis=1)
        power = np.where(mask, ripple**2, 0.0).sum(axis=1)
        out.append(np.where(count > 0, np.sqrt(power / np.maximum(count, 1)), np.nan))
    return out


def summarize(trace: Trace) -> list[dict[str, float | None]]:
    """The headline metrics of every trial, as JSON-ready dicts (NaN becomes None)."""
    error = estimate_error(trace)
    rows = _metric_rows(
        trace.scenarios,
        error_max=error.max(axis=1),
        error_rms=np.sqrt((error**2).mean(axis=1)),
        quantization=quantization_error_bound(trace),
        depth_true_max=trace.depth_true.max(axis=1),
        depth_rendered_max=trace.depth_estimate.max(axis=1),
        force_n=force_magnitude(trace.force),
        jump=force_jump_max(trace.force),
    )
    failed = {f.trial for f in trace.failures}  # their data from the failure on is NaN
    return [{k: None for k in row} if i in failed else row for i, row in enumerate(rows)]


class StreamingMetrics:
    """The metrics of :func:`summarize`, reduced tick by tick while a batch runs.

    Nothing per tick is kept but the force magnitude (one float per trial), which the
    vibration measures need whole; memory is that of the per-trial results plus
    (nsim, T) floats, instead of the full trace.

    Args:
      scenarios: the trials' scenarios.
      nticks: ticks the run will have.
      wall_point: a point of each wall, (n, 3) [m].
      normal: each wall's inward normal, (n, 3).
    """

    def __init__(self, scenarios, nticks: int, wall_point: np.ndarray, normal: np.ndarray):
        n = len(scenarios)
        self.scenarios = scenarios
        self.normal = normal
        self.wall_offset = np.einsum("ij,ij->i", wall_point, normal)
        self.force_n = np.zeros((nticks, n))  # time-major: one contiguous row per tick
        self.error_sq_sum = np.zeros(n)
        self.error_sq_max = np.zeros(n)
        self.depth_true_max = np.full(n, -np.inf)
        self.depth_rendered_max = np.full(n, -np.inf)
        self.lever_sq_max = np.zeros(n)
        self._ticks = 0
        self._scratch, self._error = np.empty(n), np.empty((n, 3))
        self._lever = np.empty((n, 2))

    def update(
        self,
        tick: int,
        ee_estimate: np.ndarray,
        ee_true: np.ndarray,
        platform_pose: np.ndarray,
        depth_rendered: np.ndarray,
        force_magnitude: np.ndarray,
    ) -> None:
        """Fold in one tick (all arrays are the trials' current values).

        What can wait for the whole force series (its maximum, steps, contact time) is
        computed in ``finish``; per tick only the rest is folded in, in place.
        """
        s, e = self._scratch, self._error
        np.subtract(ee_estimate, ee_true, out=e)
        np.einsum("ij,ij->i", e, e, out=s)
        self.error_sq_sum += s
        np.maximum(self.error_sq_max, s, out=self.error_sq_max)
        np.einsum("ij,ij->i", ee_true, self.normal, out=s)  # n·xE; the wall offset later
        np.maximum(self.depth_true_max, s, out=self.depth_true_max)
        np.maximum(self.depth_rendered_max, depth_rendered, out=self.depth_rendered_max)
        self.force_n[tick] = force_magnitude
        np.subtract(ee_true[:, :2], platform_pose[:, :2], out=self._lever)
        np.einsum("ij,ij->i", self._lever, self._lever, out=s)
        np.maximum(self.lever_sq_max, s, out=self.lever_sq_max)
        self._ticks += 1

    def finish(self) -> list[dict[str, float | None]]:
        """The per-trial metrics, as :func:`summarize` gives them."""
        force_n = self.force_n[: self._ticks].T
        # The force keeps its direction (−n), so its change between ticks is that of |F|.
        jump = np.abs(np.diff(force_n, axis=1)).max(axis=1, initial=0.0)
        return _metric_rows(
            self.scenarios,
            error_max=np.sqrt(self.error_sq_max),
            error_rms=np.sqrt(self.error_sq_sum / self._ticks),
            quantization=quantization_terms(self.scenarios, np.sqrt(self.lever_sq_max)),
            depth_true_max=self.depth_true_max - self.wall_offset,
            depth_rendered_max=self.depth_rendered_max,
            force_n=force_n,
            jump=jump,
        )


def _metric_rows(
    scenarios,
    *,
    error_max,
    error_rms,
    quantization,
    depth_true_max,
    depth_rendered_max,
    force_n,
    jump,
) -> list[dict[str, float | None]]:
    """The metrics dicts from the per-trial reductions both paths compute, (n,) each
    (``force_n``: the whole force magnitude series, (n, T))."""
    period = scenarios[0].timing.haptic_period_s
    vibration, vibration_high = vibration_rms_bands(
        force_n, period, (VIBRATION_BAND_HZ, HIGH_BAND_HZ)
    )
    columns = {
        "estimate_error_max_m": error_max,
        "estimate_error_rms_m": error_rms,
        "estimate_error_bound_m": vm_tm(scenarios),
        "estimate_error_quantization_m": quantization,
        "penetration_max_m": np.maximum(depth_true_max, 0.0),
        "rendered_penetration_max_m": np.maximum(depth_rendered_max, 0.0),
        "force_max_n": force_n.max(axis=1),
        "force_jump_max_n": jump,
        "vibration_rms_n": vibration,
        "vibration_above_100hz_rms_n": vibration_high,
        "contact_time_s": (force_n > 0.0).sum(axis=1) * period,
    }
    return _rows(columns, len(scenarios))


def _rows(columns: dict[str, np.ndarray], n: int) -> list[dict[str, float | None]]:
    values = [(k, columns[k]) for k in METRIC_NAMES]  # every metric, in the documented order
    return [{k: (None if np.isnan(v[i]) else float(v[i])) for k, v in values} for i in range(n)]
