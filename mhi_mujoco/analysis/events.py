"""Events of a trial, found in its trace: what a user wants marked on the timeline.

Pure functions: each returns ``(tick, level, text)`` tuples in time order.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from mhi_mujoco.loop.metrics import (
    estimate_error,
    estimate_error_bound,
    quantization_error_bound,
)
from mhi_mujoco.loop.trace import Trace


class Event(NamedTuple):
    tick: int
    level: str  # Rerun's TextLog levels: INFO, WARN, ERROR
    text: str


def edges(flag: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ticks where a boolean series (T,) turns on, and where it turns off."""
    padded = np.concatenate([[False], flag, [False]]).astype(np.int8)
    change = np.diff(padded)
    return np.flatnonzero(change == 1), np.flatnonzero(change == -1)


# Spells of a condition closer than this are one episode [s]: a bound crossed and
# recrossed at every odometry update (10 ms) is one warning, not a hundred.
EPISODE_GAP_S = 0.25


def episodes(flag: np.ndarray, gap_ticks: int) -> tuple[np.ndarray, np.ndarray]:
    """Episodes of a boolean series (T,): its spells with gaps under ``gap_ticks`` merged.

    Returns:
      The tick each episode starts and the tick after its last True one, as :func:`edges`.
    """
    on, off = edges(flag)
    if len(on) < 2:
        return on, off
    keep = on[1:] - off[:-1] >= gap_ticks  # a gap long enough ends an episode
    return on[np.concatenate([[True], keep])], off[np.concatenate([keep, [True]])]


def trial_events(trace: Trace, trial: int) -> list[Event]:
    """Phase changes, contact make and break, force saturation, and the episodes of the
    estimate error above its bound (one line as one starts, one as it ends)."""
    assert trace.phase is not None and trace.force is not None
    bound = estimate_error_bound(trace)[trial] + quantization_error_bound(trace)[trial]
    return series_events(
        trace,
        trial,
        trace.phase[trial],
        np.linalg.norm(trace.force[trial], axis=1),
        estimate_error(trace)[trial],
        bound,
        None if trace.safety_gain is None else trace.safety_gain[trial] < 1.0,
    )


def series_events(
    trace: Trace,
    trial: int,
    phase: np.ndarray,
    force: np.ndarray,
    error: np.ndarray,
    bound: float,
    faded: np.ndarray | None,
) -> list[Event]:
    """:func:`trial_events` from the trial's per-tick series, (T,) each: its phase, |F|
    [N], the estimate error [m] and whether the safety faded the force (None: not
    recorded), and its bound VM·TM + quantization [m]; of ``trace`` only the scenarios,
    phase names, fault plan and failures are read (a chunked run's trace has no series)."""
    scenario = trace.scenarios[trial]
    events: list[Event] = []
    for tick in np.flatnonzero(np.diff(phase) != 0) + 1:
        events.append(Event(int(tick), "INFO", f"phase: {trace.phase_names[phase[tick]]}"))
    events.insert(0, Event(0, "INFO", f"phase: {trace.phase_names[phase[0]]}"))

    on, off = edges(force > 0.0)
    events += [Event(int(t), "INFO", "contact start") for t in on]
    events += [Event(int(t), "INFO", "contact end") for t in off if t < len(force)]

    limit = scenario.wall.force_limit_n
    on, off = edges(force >= limit * (1 - 1e-9))
    events += [
        Event(int(t), "WARN", f"force saturated at the device limit {limit:g} N") for t in on
    ]
    events += [
        Event(int(t), "INFO", "force below the device limit again") for t in off if t < len(force)
    ]

    gap = max(1, round(EPISODE_GAP_S / scenario.timing.haptic_period_s))
    on, off = episodes(error > bound, gap)
    for start, end in zip(on, off, strict=True):
        text = f"estimate error above VM·TM + quantization ({bound * 1e3:.2f} mm)"
        events.append(Event(int(start), "WARN", text))
        if end < len(error):
            duration_s = (end - start) * scenario.timing.haptic_period_s
            peak_mm = np.nanmax(error[start:end]) * 1e3
            text = f"estimate error back under the bound after {duration_s:.2f} s"
            events.append(Event(int(end), "INFO", f"{text} (peak {peak_mm:.2f} mm)"))
    events += fault_events(trace, trial, faded)
    for failure in trace.failures:
        if failure.trial == trial:
            events.append(
                Event(
                    min(failure.tick, len(force) - 1),
                    "ERROR",
                    f"trial failed: {failure.cause}; later data not used",
                )
            )
    return sorted(events, key=lambda e: e.tick)


def fault_events(trace: Trace, trial: int, faded: np.ndarray | None = None) -> list[Event]:
    """Injected faults and the safety behaviour they set off, for one trial (``faded``:
    the ticks where the safety faded the force, (T,); None: from ``trace.safety_gain``)."""
    if faded is None and trace.safety_gain is not None:
        faded = trace.safety_gain[trial] < 1.0
    events: list[Event] = []
    plan = trace.fault_plan
    if plan is not None:
        m = trace.scenarios[trial].timing.ticks_per_platform_tick
        on, off = edges(plan.dropped[trial])
        for start, end in zip(on, off, strict=True):
            count = end - start
            events.append(
                Event(
                    int(start * m),
                    "WARN",
                    f"odometry missing ({count} sample{'s' if count > 1 else ''})",
                )
            )
        jumps = np.flatnonzero(np.any(np.diff(plan.slip[trial], axis=0) != 0, axis=1)) + 1
        events += [Event(int(j * m), "WARN", "wheel slip: odometry jumped") for j in jumps]
        events += [
            Event(tick, "WARN", f"encoder spike of {np.linalg.norm(v) * 1e3:.1f} mm")
            for tick, k, v in plan.spikes
            if k == trial
        ]
    if faded is not None:
        on, off = edges(faded)
        events += [Event(int(t), "WARN", "odometry stale: force fading out") for t in on]
        events += [
            Event(int(t), "INFO", "odometry fresh again: force back") for t in off if t < len(faded)
        ]
    return events
