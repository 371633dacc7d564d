"""Metrics: one value per trial of a :class:`Trace`, by name (METRIC_NAMES).

:class:`StreamingMetrics` reduces a trace chunk by chunk as the loop runs;
:func:`summarize` replays a whole trace through it. The signal processing every metric
is made of is :mod:`mhi_mujoco.signals` (contact, vibration, energy, stability): its
docstrings give each measure's definition, its constants and the measurements they were
set from.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mhi_mujoco.kernels import fold_tick, jump_rows, metrics_law
from mhi_mujoco.kernels.fuse import CompiledLaw, PerCall
from mhi_mujoco.loop.trace import Trace
from mhi_mujoco.signals.contact import contact_breaks, force_magnitude
from mhi_mujoco.signals.energy import applied_force, device_force, non_passive, wall_energy
from mhi_mujoco.signals.stability import STABILITY_MEASURES, holding, stability
from mhi_mujoco.signals.vibration import vibration_measures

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
    "contact_breaks",
    "contact_breaks_per_s",
    "vibration_contact_rms_n",
    "wall_energy_max_j",
    "non_passive",
    *STABILITY_MEASURES,
    "verdict",
    "verdict_reason",
    "unstable",
)


# The metrics that are flags: a bool per trial (None where undefined), not a float.
FLAG_METRICS = frozenset({"non_passive", "unstable"})


# The metrics that are text: a str per trial (None where undefined).
TEXT_METRICS = frozenset({"verdict", "verdict_reason"})


def estimate_error(trace: Trace) -> np.ndarray:
    """|x̂E − xE| per tick, (n, T) [m]."""
    assert trace.ee_estimate is not None and trace.ee_true is not None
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
    assert trace.ee_true is not None and trace.platform_true is not None
    lever = np.linalg.norm(trace.ee_true[..., :2] - trace.platform_true[..., :2], axis=2).max(1)
    return quantization_terms(trace.scenarios, lever)


def trace_wall_energy(trace: Trace) -> np.ndarray:
    """:func:`wall_energy` of a trace's trials: the force the device applied (its command,
    R(−ψ̂)F, turned by the true heading) over the true end-effector motion, (n, T) [J]."""
    assert trace.force is not None and trace.estimate is not None
    assert trace.platform_true is not None and trace.ee_true is not None
    command = device_force(trace.force, trace.estimate[..., 2])
    return wall_energy(applied_force(command, trace.platform_true[..., 2]), trace.ee_true)


def summarize(trace: Trace) -> list[dict[str, float | bool | str | None]]:
    """The headline metrics of every trial, as JSON-ready dicts (NaN becomes None).

    The recorded trace is replayed, tick by tick, through :class:`StreamingMetrics`, the
    reducer the loop runs with ``metrics=True``: every metric has one implementation.
    Needs the trace's ``ee_estimate``, ``ee_true``, ``platform_true``, ``depth_*`` and
    ``force``. Without ``estimate`` the passivity observer's metrics are None (the
    device's command needs the heading it used); without ``phase`` no tick holds.
    """
    assert trace.force is not None and trace.ee_estimate is not None
    assert trace.ee_true is not None and trace.platform_true is not None
    assert trace.depth_estimate is not None
    nticks = trace.force.shape[1]
    reducer = StreamingMetrics(trace.scenarios, nticks, trace.wall_point, trace.wall_normal)
    magnitude = force_magnitude(trace.force)
    command = None if trace.estimate is None else device_force(trace.force, trace.estimate[..., 2])
    held = None if trace.phase is None else holding(trace.phase, trace.phase_names)
    # An environment's true penetration is the proxy's, recorded; the flat wall's comes
    # from the true end-effector, as the reducer computes it.
    depth_true = trace.depth_true if trace.environment is not None else None
    for k in range(nticks):
        reducer.update(
            k, trace.ee_estimate[:, k], trace.ee_true[:, k], trace.platform_true[:, k],
            trace.depth_estimate[:, k], magnitude[:, k],
            device_force=None if command is None else command[:, k],
            holding=None if held is None else held[:, k],
            depth_true=None if depth_true is None else depth_true[:, k],
            force=trace.force[:, k],
        )  # fmt: skip
    rows = reducer.finish()
    failed = {f.trial for f in trace.failures}  # their data from the failure on is NaN
    return [{k: None for k in row} if i in failed else row for i, row in enumerate(rows)]


class StreamingMetrics:
    """The metrics of :func:`summarize`, reduced tick by tick while a batch runs.

    Nothing per tick is kept but the force magnitude and the hand's true penetration
    (a float each per trial) and the script's hold (a bool), which the vibration,
    contact and stability measures need whole; memory is that of the per-trial results
    plus 2 (nsim, T) floats, instead of the full trace.

    Args:
      scenarios: the trials' scenarios.
      nticks: ticks the run will have.
      wall_point: a point of each wall, (n, 3) [m].
      normal: each wall's inward normal, (n, 3).
      workers: threads for the end-of-run vibration transforms (the batch's own: its
        physics is done by then); the metrics do not depend on it.
    """

    def __init__(
        self,
        scenarios,
        nticks: int,
        wall_point: np.ndarray,
        normal: np.ndarray,
        workers: int = 1,
    ):
        n = len(scenarios)
        self.scenarios = scenarios
        self.workers = workers
        self.normal = normal
        self.wall_offset = np.einsum("ij,ij->i", wall_point, normal)
        self.force_n = np.zeros((nticks, n))  # time-major: one contiguous row per tick
        self.depth_true = np.zeros((nticks, n))  # the hand's true penetration [m]
        self.holding = np.zeros((nticks, n), dtype=bool)  # the script's hold
        self.error_sq_sum = np.zeros(n)
        self.error_sq_max = np.zeros(n)
        self.depth_true_max = np.full(n, -np.inf)
        self.depth_rendered_max = np.full(n, -np.inf)
        self.lever_sq_max = np.zeros(n)
        # The passivity observer E and its maximum (E(0) = 0), the force last applied to
        # the hand and where the hand was then; unknown (None) unless every tick
        # passes its device force.
        self.energy = np.zeros(n)
        self.energy_max = np.zeros(n)
        self._force_prev, self._ee_prev = np.zeros((n, 3)), np.zeros((n, 3))
        self._no_force = np.zeros((n, 3))  # stands for a device force not given
        self._observed = True
        self._ticks = 0
        self._depth_true = np.full(n, -np.inf)  # its maximum, when given
        # The largest step of the force vector, when it is given at every tick.
        self._jump_max, self._force_last = np.zeros(n), np.zeros((n, 3))
        self._vector_force = True

    def update(
        self,
        tick: int,
        ee_estimate: np.ndarray,
        ee_true: np.ndarray,
        platform_pose: np.ndarray,
        depth_rendered: np.ndarray,
        force_magnitude: np.ndarray,
        *,
        device_force: np.ndarray | None = None,
        holding: np.ndarray | None = None,
        depth_true: np.ndarray | None = None,
        force: np.ndarray | None = None,
    ) -> None:
        """Fold in one tick (all arrays are the trials' current values).

        What can wait for the whole force series (its maximum, steps, contact time,
        breaks and ripple) is computed in ``finish``; per tick only the rest is folded
        in, in place.

        Args:
          tick: this tick's index (ticks come in order, from 0).
          ee_estimate: x̂E, (n, 3) [m].
          ee_true: the true end-effector position, (n, 3) [m].
          platform_pose: the true platform pose (x, y, ψ), (n, 3).
          depth_rendered: the rendered penetration Δ, (n,) [m].
          force_magnitude: |F| after the safety, (n,) [N].
          device_force: the force commanded in the device frame at this tick, R(−ψ̂)F,
            (n, 3) [N], for the passivity observer (without it, at any tick, the
            observer's metrics are None).
          holding: whether the operator's script holds still at this tick, (n,) bool
            (None: it does not).
          depth_true: the true penetration, (n,) [m], where it is not the flat wall's
            (an environment's, from the proxy on the true xE); given at every tick or
            at none.
          force: the force on the hand, (n, 3) [N] (after the safety), for the largest
            step of the force vector (without it, at any tick, the step is that of |F|,
            the same for a flat wall, whose force keeps its direction).
        """
        if device_force is None:
            self._observed = False
        if force is None:
            self._vector_force = False
        else:
            jump_rows(force, self._force_last, self._jump_max, self._ticks > 0)
        fold_tick(
            ee_estimate, ee_true, platform_pose, depth_rendered, self.normal, self.wall_offset,
            self.error_sq_sum, self.error_sq_max, self.depth_true_max, self.depth_rendered_max,
            self.lever_sq_max, self.depth_true[tick], force_magnitude, self.force_n[tick],
            self._ticks > 0, device_force is not None,
            self._no_force if device_force is None else device_force,
            self._ee_prev, self._force_prev, self.energy, self.energy_max,
        )  # fmt: skip
        if holding is not None:
            self.holding[tick] = holding
        if depth_true is not None:  # the environment's, not the wall's plane
            self.depth_true[tick] = depth_true
            np.maximum(self._depth_true, depth_true, out=self._depth_true)
        self._ticks += 1

    def compiled_law(
        self, force, ee_estimate, ee_true, platform_pose, depth_rendered, device_force, holds
    ) -> CompiledLaw:
        """``update`` as a step law of the compiled tick, for a flat wall (the arrays
        are the loop's, current at each call; ``holds``: whether each phase of the script
        holds still, by phase index). The law folds in the tick it is called with; say
        how many it folded with :meth:`folded`."""
        n = len(self.scenarios)
        args = (
            force, np.empty(n), self._force_last, self._jump_max, ee_estimate, ee_true,
            platform_pose, depth_rendered, self.normal, self.wall_offset, self.error_sq_sum,
            self.error_sq_max, self.depth_true_max, self.depth_rendered_max, self.lever_sq_max,
            self.depth_true, self.force_n, device_force, self._ee_prev, self._force_prev,
            self.energy, self.energy_max, holds, PerCall("phase"), self.holding,
        )  # fmt: skip
        return CompiledLaw(metrics_law, args, "metrics")

    def folded(self, ticks: int) -> None:
        """The compiled law has folded in every tick before ``ticks``."""
        self._ticks = ticks

    def finish(self) -> list[dict[str, float | bool | str | None]]:
        """The per-trial metrics, as :func:`summarize` gives them."""
        # Trial-major copies of the time-major series: the analysis runs along each row.
        force_n = np.ascontiguousarray(self.force_n[: self._ticks].T)
        jump = (
            self._jump_max
            if self._vector_force
            # Without the vectors: the flat wall's force keeps its direction (−n), so its
            # change between ticks is that of |F|.
            else np.abs(np.diff(force_n, axis=1)).max(axis=1, initial=0.0)
        )
        return _metric_rows(
            self.scenarios,
            error_max=np.sqrt(self.error_sq_max),
            error_rms=np.sqrt(self.error_sq_sum / self._ticks),
            quantization=quantization_terms(self.scenarios, np.sqrt(self.lever_sq_max)),
            depth_true_max=(
                self.depth_true_max - self.wall_offset
                if np.isneginf(self._depth_true).all()
                else self._depth_true
            ),
            depth_rendered_max=self.depth_rendered_max,
            force_n=force_n,
            jump=jump,
            energy_max=self.energy_max if self._observed else np.full(len(self.scenarios), np.nan),
            depth_true=np.ascontiguousarray(self.depth_true[: self._ticks].T),
            holding=np.ascontiguousarray(self.holding[: self._ticks].T),
            workers=self.workers,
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
    energy_max,
    depth_true,
    holding,
    workers=1,
) -> list[dict[str, float | bool | str | None]]:
    """The metrics dicts from the per-trial reductions both paths compute, (n,) each
    (``force_n``: the whole force magnitude series, (n, T); ``energy_max``: the
    passivity observer's maximum, NaN where unknown; ``depth_true``: the hand's true
    penetration, (n, T) [m]; ``holding``: ticks of the script's hold, (n, T) bool;
    ``workers``: threads for the vibration transforms)."""
    period = scenarios[0].timing.haptic_period_s
    vibration, vibration_high, vibration_contact = vibration_measures(
        force_n, period, workers=workers
    )
    contact = force_n > 0.0
    breaks = contact_breaks(contact).astype(float)
    energy_max = np.maximum(energy_max, 0.0)  # E(0) = 0; NaN stays NaN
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
        "contact_time_s": contact.sum(axis=1) * period,
        "contact_breaks": breaks,
        "contact_breaks_per_s": breaks / (force_n.shape[1] * period),
        "vibration_contact_rms_n": vibration_contact,
        "wall_energy_max_j": energy_max,
        "non_passive": np.where(np.isnan(energy_max), np.nan, non_passive(energy_max)),
        **stability(force_n, depth_true, holding, period),
    }
    return _rows(columns, len(scenarios))


def _rows(columns: dict[str, np.ndarray], n: int) -> list[dict[str, float | bool | str | None]]:
    """Per trial, every metric in the documented order: a float, a bool for the flags, a
    str for the text, None for NaN (and for text not given)."""

    def cell(name: str, value: Any) -> float | bool | str | None:
        if name in TEXT_METRICS:
            return None if value is None else str(value)
        if np.isnan(value):
            return None
        return bool(value) if name in FLAG_METRICS else float(value)

    return [{k: cell(k, columns[k][i]) for k in METRIC_NAMES} for i in range(n)]
