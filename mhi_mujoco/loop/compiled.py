"""The compiled tick: the whole haptic tick between physics steps in one compiled call.

Every component kind's contract may offer its per-tick work as a step law
(``compiled_law``, a ``numba.njit`` function of ``(tick, time_s, *args)``, see
:mod:`mhi_mujoco.kernels.laws`): the sensors, the estimators, the renderer, and the
loop's own steps (composition, safety, the command in the device frame, the hand's
servos and the metrics' folding). When every component of a run offers one,
:func:`compiled_tick` fuses them, in the order of the Python tick
(``ClosedLoop._ticker``), into one function (:func:`mhi_mujoco.kernels.fuse.fuse`);
the Python tick then only calls it, the platform's controllers on the odometry's ticks
(every TM), the copies of the series a trace keeps, and the physics step. A run where
any component offers none, or with faults, a tracker, the stale-odometry fade or the
truth's rendering, keeps the Python tick: that stays the
reference, and the tests assert that both give the same traces, bit for bit.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mujoco
import mujoco.batch
import numpy as np

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.kernels import (
    age_law,
    cache_dir,
    command_law,
    compose_law,
    finite_law,
    hand_law,
    quiet_law,
)
from mhi_mujoco.kernels.fuse import CompiledLaw, PerCall, fuse

# How a run picks its tick: the compiled one where every component offers a law
# ("auto"), always the Python one, or the compiled one (refused, with the reason, where
# a component offers none).
TICK_MODES = ("auto", "python", "compiled")

# The environment variable that sets the tick of the runs that do not choose one.
TICK_VARIABLE = "MHI_MUJOCO_TICK"


def tick_mode(tick: str | None) -> str:
    """``tick``, or (None) the environment's :data:`TICK_VARIABLE`, else "auto".

    Raises:
      ScenarioError: a value that is not one of :data:`TICK_MODES`, naming where it came
        from.
    """
    where = "tick"
    if tick is None:
        tick, where = os.environ.get(TICK_VARIABLE, "auto"), TICK_VARIABLE
    if tick not in TICK_MODES:
        raise ScenarioError(f"{where} = {tick!r}: must be one of {TICK_MODES}")
    return tick


@dataclasses.dataclass(frozen=True)
class CompiledTick:
    """A run's fused tick: one compiled function over three segments of laws, called
    whole or in the cuts the Python tick needs (``function(tick, time_s, target, phase,
    first, last, state)``, :func:`mhi_mujoco.kernels.fuse.fuse`).

    Segment 0 is MuJoCo's warnings (a guard), the encoders and the odometry: on an
    odometry tick, the platform's command comes after it. Segment 1 is the other
    sensors, the estimators and the finiteness of their poses (a guard). Segment 2 is
    the composition onwards: after a non-finite estimate, the bank hands the odometry on
    and the tick ends with it.

    Attributes:
      function: the fused function; ``state``: its bound arguments.
      every: m, the odometry's ticks per sample.
    """

    function: Callable[..., int]
    state: Any
    every: int


def compiled_tick(loop: Any, run: Any) -> tuple[CompiledTick | None, str]:
    """The fused tick of this run of ``loop`` (a ``ClosedLoop`` after ``_reset``, ``run``
    its ``_Run``), or None with the reason it keeps the Python tick."""
    reason = _python_only(loop, run)
    if reason:
        return None, reason
    sensors: list[CompiledLaw] = []
    sources = [loop.encoders, loop.odometry, loop.wheel, *loop.extra_sensors.values()]
    names = ["encoders", "odometry", "wheel_velocity", *loop.extra_sensors]
    for name, sensor in zip(names, sources, strict=True):
        law = _offer(sensor, loop.pose_true)
        if law is None:
            return None, f"sensor {name!r} has no compiled law"
        sensors.append(law)
    estimate, reason = loop.estimators.compiled_laws()
    if estimate is None:
        return None, reason
    render = _offer(loop.renderer, loop.ee)
    if render is None:
        return None, f"renderer {loop.scenarios[0].renderer_name()!r} has no compiled law"
    protect = loop.safety.compiled_law(loop.renderer.force)
    if protect is None:
        return None, "the odometry can go stale (the fade stays in Python)"
    out = loop.estimators.output
    after = [
        CompiledLaw(
            compose_law,
            (out, run.height, loop.encoders.reading, run.arm_base, run.cos, run.sin, loop.ee),
        ),
        render,
        *(
            [CompiledLaw(age_law, (loop.odometry.time_s, run.recorder.age))]
            if run.track_age
            else []
        ),
        protect,
        CompiledLaw(command_law, (loop.renderer.force, run.cos, run.sin, loop.arm_ctrl)),
        CompiledLaw(hand_law, (PerCall("target"), loop.hand_ctrl)),
    ]
    reducer = run.recorder.reducer
    if reducer is not None:
        after.append(reducer_law(loop, run))
    # MuJoCo's warnings since the last step (the Python tick checks them after it).
    quiet = CompiledLaw(quiet_law, (run.warning_counts,), "warnings", guard=True)
    finite = CompiledLaw(finite_law, (out,), "finite estimate", guard=True)
    function, state = fuse(
        [[quiet, *sensors[:2]], [*sensors[2:], *estimate, finite], after], _cache()
    )
    return CompiledTick(function, state, loop.odometry.every), ""


def reducer_law(loop: Any, run: Any) -> CompiledLaw:
    """The metrics' folding as the recorder does it on a flat wall."""
    return run.recorder.reducer.compiled_law(
        loop.renderer.force,
        loop.ee,
        run.ee_true,
        loop.pose_true,
        loop.renderer.depth,
        loop.arm_ctrl,
        run.recorder.holds,
    )


def _cache() -> Path:
    """The kernels' folder, hashed once per process."""
    if not _CACHE:
        _CACHE.append(cache_dir())
    return _CACHE[0]


def _offer(component: Any, array: Any) -> CompiledLaw | None:
    offer = getattr(component, "compiled_law", None)
    return None if offer is None else offer(array)


def _python_only(loop: Any, run: Any) -> str:
    """Why this run keeps the Python tick whatever its components offer ('' if not)."""
    if loop.fault_plan is not None:
        return "faults are injected"
    if run.tracked:
        return "the tracker is on"
    if loop.true_renderer is not None:
        return "the renderer also renders the true end-effector"
    return ""


def compiled_ticker(loop: Any, run: Any, fused: CompiledTick) -> Callable[[int], None]:
    """The haptic tick of ``loop``'s run with the fused laws: what ``ClosedLoop._ticker``
    does, the laws in one call (two on an odometry tick, around the platform's command).

    A guard that stops the fused call hands the run to the Python tick (every state is
    shared, so it goes on where the laws left off): MuJoCo warned at the last step (the
    trials are checked, as the Python tick checks them after its step, and this tick
    runs in Python), or an estimate is not finite (the bank breaks that estimator's
    group, its trials fail and the odometry is handed on; the tick's end runs fused).
    """
    dt, time_s, every = loop.timing.haptic_period_s, run.time_s, fused.every
    fused_tick, state = fused.function, fused.state
    script, reducer, last = run.script, run.recorder.reducer, loop.nticks - 1
    hand_target, warnings, reduce = script.hand_target, run.warning_counts, np.add.reduce
    step, substeps, stage = loop.batch.step, loop.timing.substeps_per_tick, _STAGE
    kept = None if run.recorder.bare() else run.recorder.record_kept
    python: list[Callable[[int], None]] = []

    def hand_over(i: int) -> None:  # the Python tick from tick ``i`` on
        if reducer is not None:
            reducer.folded(i)
        python.append(loop._python_ticker(run))

    def tick(i: int) -> None:
        if python:
            python[0](i)
            return
        t = time_s[i]
        target = hand_target(i)
        phase = script.phase[:, script.k]
        finite = True
        if i % every == 0:  # the platform's command between the odometry and the rest
            warned = fused_tick(i, t, target, phase, 0, 0, state) >= 0
            if not warned:
                loop._command_platform(i, t, run)
                finite = fused_tick(i, t, target, phase, 1, 2, state) < 0
        else:
            stopped = fused_tick(i, t, target, phase, 0, 2, state)
            warned, finite = stopped == 0, stopped < 0
        if warned:  # MuJoCo warned at the last step: check, then this tick in Python
            loop._check(i, time_s[i - 1] + dt if i else t)
            hand_over(i)
            python[0](i)
            return
        if not finite:  # the bank breaks the group, the tick's end runs fused
            _broken_estimate(loop, fused, i, t, target, phase)
            hand_over(i + 1)
        heading = script.heading_target()
        if heading is not None:
            loop.yaw_reference = heading
        if kept is not None:  # the series asked for and the display frames
            kept(i, script)
        try:
            step(ids=loop._active_ids, nstep=substeps, stage=stage)
        except mujoco.batch.SimulationError as error:
            loop._step_failed(error, i + 1, t + dt)
        if i == last:
            if reducer is not None and not python:
                reducer.folded(i + 1)
            if reduce(warnings, axis=None):
                loop._check(i + 1, t + dt)

    return tick


def _broken_estimate(loop, fused: CompiledTick, i: int, t: float, target, phase) -> None:
    """The tick's end after a non-finite estimate (see :func:`compiled_ticker`)."""
    bank = loop.estimators
    bank.check_finite(t)
    loop._fail(bank.take_failures(), i, t, source="estimator")
    fused.function(i, t, target, phase, 2, 2, fused.state)


_STAGE = mujoco.mjtStage.mjSTAGE_VEL
_CACHE: list[Path] = []
