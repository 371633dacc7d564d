"""Metrics of a tour: what metres of walking do to the estimate and to the touch.

- the distance walked: the true platform's path length, tick by tick;
- the estimation error |x̂E − xE| against that distance, in bins of ``bin_m``;
- the odometry's drift at the end (position and heading), and per metre walked;
- every touch (true contact within one leg of the tour, its hold included, short gaps
  merged): the surfaces touched, the leg, and its force error |F − F_true|, F_true the
  force the true xE is rendered (the same proxy and safety on perfect localization);
- pop-throughs: episodes in which the rendered proxy got inside a solid (the
  god-object's promise is none), and the touches in which x̂E went deeper than the
  touched solid's half thickness, where a penalty renderer would have pushed it out of
  the far side;
- the proxy–surface distance while in contact (0 on flat faces; the tangent-plane
  error on curved ones).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from mhi_mujoco.core.pose import wrap_angle
from mhi_mujoco.kernels import BOX, CAPSULE, CYLINDER
from mhi_mujoco.loop.trace import Trace
from mhi_mujoco.rendering.environment import (
    KIND_NAMES,
    Primitives,
    primitives_near,
    signed_distance,
)
from mhi_mujoco.signals.contact import contact_episodes, contact_stretches

# A proxy this deep inside a solid has got through its surface [m].
INSIDE_M = 1e-4
# Gaps in contact shorter than this belong to one touch [s].
TOUCH_GAP_S = 0.05
# A surface this close to the true proxy is being touched [m].
TOUCHING_M = 1e-3
# Bin width of the error against distance walked [m].
BIN_M = 0.5


def distance_walked(platform: np.ndarray) -> np.ndarray:
    """Cumulative path length of the platform's (x, y), (n, T) [m]."""
    step = np.linalg.norm(np.diff(platform[..., :2], axis=-2), axis=-1)
    return np.concatenate([np.zeros((*step.shape[:-1], 1)), np.cumsum(step, axis=-1)], axis=-1)


def error_by_distance(
    distance: np.ndarray, error: np.ndarray, bin_m: float = BIN_M
) -> tuple[np.ndarray, np.ndarray]:
    """Mean error per bin of distance walked: bin starts (B,) [m], means (B,)."""
    bins = np.floor(distance / bin_m).astype(np.int64)
    count = np.bincount(bins)
    total = np.bincount(bins, weights=error)
    starts = np.arange(len(count)) * bin_m
    with np.errstate(invalid="ignore", divide="ignore"):
        return starts, np.where(count > 0, total / np.maximum(count, 1), np.nan)


def half_thickness(primitives: Primitives, index: int) -> float:
    """The smallest half extent of a primitive [m] (inf for a half-space)."""
    kind, size = int(primitives.kinds[index]), primitives.size[index]
    if kind == BOX:
        return float(size.min())
    if kind == CYLINDER:
        return float(min(size[0], size[1]))
    if kind == CAPSULE:
        return float(size[0])
    return float("inf")


def leg_of_phase(phase_names) -> np.ndarray:
    """Each phase's leg: a ``hold`` belongs to the leg before it, (P,)."""
    legs, current = [], -1
    for name in phase_names:
        if name != "hold" or current < 0:
            current += 1
        legs.append(current)
    return np.array(legs)


def tour_metrics(trace: Trace, bin_m: float = BIN_M) -> list[dict[str, Any] | None]:
    """The tour's metrics per trial, JSON-ready (see the module docstring); None for a
    trial that failed (its data is not used)."""
    if trace.environment is None or trace.proxy is None:
        raise ValueError("tour metrics need a trace of an environment, rendered by the proxy")
    signals = _tour_signals(trace)
    out: list[dict[str, Any] | None] = []
    failed = {f.trial for f in trace.failures}  # their data from the failure on is NaN
    for k in range(trace.nsim):
        if k in failed:
            out.append(None)
            continue
        begins, ends = _touch_stretches(signals.contact[k], signals.legs[k])
        touches = [
            _touch(trace, signals, k, begin, end) for begin, end in zip(begins, ends, strict=True)
        ]
        out.append(_trial_metrics(trace, signals, k, touches, bin_m))
    return out


@dataclasses.dataclass(frozen=True, kw_only=True)
class _TourSignals:
    """What a tour's metrics are read from, computed once for all its trials; arrays
    are (n, T), per trial and tick.

    Attributes:
      primitives: the environment's primitives.
      dt: the haptic period [s].
      walked: the distance walked (:func:`distance_walked`) [m].
      error: the estimation error |x̂E − xE| [m].
      contact: true contact, gaps shorter than ``TOUCH_GAP_S`` merged.
      legs: each tick's leg (:func:`leg_of_phase`).
      proxy_distance: the rendered proxy's signed distance to the environment [m].
      touched_true: the primitive nearest the true proxy.
      force_error: |F − F_true| [N].
      force_true: |F_true| [N].
      rendered_contact: whether the renderer held a constraint.
    """

    primitives: Primitives
    dt: float
    walked: np.ndarray
    error: np.ndarray
    contact: np.ndarray
    legs: np.ndarray
    proxy_distance: np.ndarray
    touched_true: np.ndarray
    force_error: np.ndarray
    force_true: np.ndarray
    rendered_contact: np.ndarray


def _tour_signals(trace: Trace) -> _TourSignals:
    """The :class:`_TourSignals` of a trace of an environment, rendered by the proxy."""
    assert trace.environment is not None and trace.proxy is not None
    assert trace.proxy_true is not None and trace.platform_true is not None
    assert trace.ee_estimate is not None and trace.ee_true is not None
    assert trace.depth_true is not None and trace.phase is not None
    assert trace.force is not None and trace.force_true is not None
    assert trace.contacts is not None
    primitives = trace.environment.primitives
    dt = trace.scenarios[0].timing.haptic_period_s
    proxy_distance, _ = signed_distance(primitives, trace.proxy)
    _, touched_true = signed_distance(primitives, trace.proxy_true)
    return _TourSignals(
        primitives=primitives,
        dt=dt,
        walked=distance_walked(trace.platform_true),
        error=np.linalg.norm(trace.ee_estimate - trace.ee_true, axis=-1),
        contact=contact_episodes(trace.depth_true > 0.0, round(TOUCH_GAP_S / dt)),
        legs=leg_of_phase(trace.phase_names)[np.maximum(trace.phase, 0)],
        proxy_distance=proxy_distance,
        touched_true=touched_true,
        force_error=np.linalg.norm(trace.force - trace.force_true, axis=-1),
        force_true=np.linalg.norm(trace.force_true, axis=-1),
        rendered_contact=trace.contacts > 0,
    )


def _touch_stretches(contact: np.ndarray, legs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The first and past-the-last ticks of one trial's touches, (C,) each, from its
    contact and legs (T,): a touch is contact within one leg (a new leg in contact
    starts a new touch)."""
    starting = np.zeros(len(legs), dtype=bool)
    starting[1:] = legs[1:] != legs[:-1]
    _, begins, ends = contact_stretches((contact & ~starting)[None])
    return begins, ends


def _surfaces_touched(
    primitives: Primitives, proxy_true: np.ndarray, begin: int, end: int
) -> list[int]:
    """The primitives within ``TOUCHING_M`` of one trial's true proxy (T, 3) at any of 20
    ticks across the touch [begin, end), ascending (empty when none is)."""
    return sorted(
        {
            j
            for tick in np.linspace(begin, end - 1, 20).astype(np.int64)
            for j in primitives_near(primitives, proxy_true[tick], TOUCHING_M)
        }
    )


def _touch(trace: Trace, signals: _TourSignals, k: int, begin: int, end: int) -> dict[str, Any]:
    """One touch of trial ``k``, ticks [begin, end): the surfaces touched, the leg, the
    force error, and whether x̂E went deeper than the thinnest surface's half thickness
    (``penalty_pop``)."""
    primitives = signals.primitives
    assert trace.proxy is not None and trace.proxy_true is not None
    assert trace.ee_estimate is not None and trace.phase is not None
    ticks = slice(int(begin), int(end))
    middle = (int(begin) + int(end)) // 2
    which = int(signals.touched_true[k, middle])
    touching = _surfaces_touched(primitives, trace.proxy_true[k], begin, end) or [which]
    depth = float(
        np.max(np.linalg.norm(trace.proxy[k, ticks] - trace.ee_estimate[k, ticks], axis=-1))
    )
    force_error = signals.force_error[k, ticks]
    return {
        "surface": primitives.names[which],
        "surfaces": [primitives.names[j] for j in touching],
        "kind": KIND_NAMES[int(primitives.kinds[which])],
        "leg": trace.phase_names[int(trace.phase[k, int(begin)])],
        "leg_index": int(signals.legs[k, int(begin)]) + 1,
        "start_s": float(trace.time_s[int(begin)]),
        "duration_s": float((int(end) - int(begin)) * signals.dt),
        "distance_walked_m": float(signals.walked[k, int(begin)]),
        "force_true_mean_n": float(signals.force_true[k, ticks].mean()),
        "force_error_rms_n": float(np.sqrt((force_error**2).mean())),
        "force_error_max_n": float(force_error.max()),
        "penetration_rendered_max_m": depth,
        "penalty_pop": bool(depth > min(half_thickness(primitives, j) for j in touching)),
    }


def _trial_metrics(
    trace: Trace, signals: _TourSignals, k: int, touches: list[dict[str, Any]], bin_m: float
) -> dict[str, Any]:
    """The metrics of trial ``k`` with its ``touches`` (:func:`_touch`)."""
    walked, error = signals.walked[k], signals.error[k]
    assert trace.odometry is not None and trace.platform_true is not None
    assert trace.contacts is not None
    starts, means = error_by_distance(walked, error, bin_m)
    odometry = trace.odometry[k, -1] - trace.platform_true[k, -1]
    total = float(walked[-1])
    drift = float(np.hypot(*odometry[:2]))
    inside = signals.proxy_distance[k] < -INSIDE_M
    _, pops, _ = contact_stretches(inside[None])
    gap = np.abs(signals.proxy_distance[k, signals.rendered_contact[k]])
    return {
        "distance_walked_m": total,
        "estimate_error_mean_m": float(error.mean()),
        "estimate_error_max_m": float(error.max()),
        "estimate_error_end_m": float(error[-1]),
        "estimate_error_growth_m_per_m": _slope(walked, error),
        "estimate_error_by_distance": {
            "bin_m": bin_m,
            "start_m": starts.tolist(),
            "mean_m": [None if np.isnan(v) else float(v) for v in means],
        },
        "odometry_drift_end_m": drift,
        "odometry_drift_percent_of_distance": 100 * drift / total if total > 0 else None,
        "odometry_heading_drift_end_deg": float(np.rad2deg(wrap_angle(odometry[2]))),
        "touches": touches,
        "touch_count": len(touches),
        "force_error_rms_n": _rms_over(signals.force_error[k], signals.contact[k]),
        "pop_through_count": len(pops),
        "penalty_pop_count": sum(t["penalty_pop"] for t in touches),
        "proxy_surface_distance_max_m": float(gap.max()) if gap.size else None,
        "proxy_surface_distance_mean_m": float(gap.mean()) if gap.size else None,
        "constraints_max": int(trace.contacts[k].max()),
    }


def _slope(x: np.ndarray, y: np.ndarray) -> float | None:
    """The least-squares slope of y against x (None when x does not vary)."""
    if np.ptp(x) <= 0:
        return None
    return float(np.polyfit(x, y, 1)[0])


def _rms_over(values: np.ndarray, mask: np.ndarray) -> float | None:
    return float(np.sqrt((values[mask] ** 2).mean())) if mask.any() else None
