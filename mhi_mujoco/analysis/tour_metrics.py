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

from typing import Any

import numpy as np

from mhi_mujoco.core.kernels import BOX, CAPSULE, CYLINDER
from mhi_mujoco.core.pose import wrap_angle
from mhi_mujoco.loop.metrics import contact_episodes, contact_stretches
from mhi_mujoco.loop.trace import Trace
from mhi_mujoco.rendering.environment import (
    KIND_NAMES,
    Primitives,
    primitives_near,
    signed_distance,
)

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
    primitives = trace.environment.primitives
    dt = trace.scenarios[0].timing.haptic_period_s
    walked = distance_walked(trace.platform_true)
    error = np.linalg.norm(trace.ee_estimate - trace.ee_true, axis=-1)
    contact = contact_episodes(trace.depth_true > 0.0, round(TOUCH_GAP_S / dt))
    legs = leg_of_phase(trace.phase_names)[np.maximum(trace.phase, 0)]  # (n, T)
    proxy_distance, _ = signed_distance(primitives, trace.proxy)
    _, touched_true = signed_distance(primitives, trace.proxy_true)
    force_error = np.linalg.norm(trace.force - trace.force_true, axis=-1)
    force_true = np.linalg.norm(trace.force_true, axis=-1)
    rendered_contact = trace.contacts > 0
    out = []
    failed = {f.trial for f in trace.failures}  # their data from the failure on is NaN
    for k in range(trace.nsim):
        if k in failed:
            out.append(None)
            continue
        starts, means = error_by_distance(walked[k], error[k], bin_m)
        odometry = trace.odometry[k, -1] - trace.platform_true[k, -1]
        total = float(walked[k, -1])
        drift = float(np.hypot(*odometry[:2]))
        touches = []
        # A touch: contact within one leg (a new leg in contact starts a new touch).
        starting = np.zeros(len(legs[k]), dtype=bool)
        starting[1:] = legs[k, 1:] != legs[k, :-1]
        _, begins, ends = contact_stretches((contact[k] & ~starting)[None])
        for begin, end in zip(begins, ends, strict=True):
            ticks = slice(int(begin), int(end))
            middle = (int(begin) + int(end)) // 2
            which = int(touched_true[k, middle])
            touching = sorted(
                {
                    j
                    for tick in np.linspace(begin, end - 1, 20).astype(np.int64)
                    for j in primitives_near(primitives, trace.proxy_true[k, tick], TOUCHING_M)
                }
            ) or [which]
            depth = float(
                np.max(np.linalg.norm(trace.proxy[k, ticks] - trace.ee_estimate[k, ticks], axis=-1))
            )
            touches.append(
                {
                    "surface": primitives.names[which],
                    "surfaces": [primitives.names[j] for j in touching],
                    "kind": KIND_NAMES[int(primitives.kinds[which])],
                    "leg": trace.phase_names[int(trace.phase[k, int(begin)])],
                    "leg_index": int(legs[k, int(begin)]) + 1,
                    "start_s": float(trace.time_s[int(begin)]),
                    "duration_s": float((int(end) - int(begin)) * dt),
                    "distance_walked_m": float(walked[k, int(begin)]),
                    "force_true_mean_n": float(force_true[k, ticks].mean()),
                    "force_error_rms_n": float(np.sqrt((force_error[k, ticks] ** 2).mean())),
                    "force_error_max_n": float(force_error[k, ticks].max()),
                    "penetration_rendered_max_m": depth,
                    "penalty_pop": bool(
                        depth > min(half_thickness(primitives, j) for j in touching)
                    ),
                }
            )
        inside = proxy_distance[k] < -INSIDE_M
        _, pops, _ = contact_stretches(inside[None])
        on = rendered_contact[k]
        gap = np.abs(proxy_distance[k, on])
        out.append(
            {
                "distance_walked_m": total,
                "estimate_error_mean_m": float(error[k].mean()),
                "estimate_error_max_m": float(error[k].max()),
                "estimate_error_end_m": float(error[k, -1]),
                "estimate_error_growth_m_per_m": _slope(walked[k], error[k]),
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
                "force_error_rms_n": _rms_over(force_error[k], contact[k]),
                "pop_through_count": len(pops),
                "penalty_pop_count": sum(t["penalty_pop"] for t in touches),
                "proxy_surface_distance_max_m": float(gap.max()) if gap.size else None,
                "proxy_surface_distance_mean_m": float(gap.mean()) if gap.size else None,
                "constraints_max": int(trace.contacts[k].max()),
            }
        )
    return out


def _slope(x: np.ndarray, y: np.ndarray) -> float | None:
    """The least-squares slope of y against x (None when x does not vary)."""
    if np.ptp(x) <= 0:
        return None
    return float(np.polyfit(x, y, 1)[0])


def _rms_over(values: np.ndarray, mask: np.ndarray) -> float | None:
    return float(np.sqrt((values[mask] ** 2).mean())) if mask.any() else None
