"""The multirate closed loop, run for N trials at once on ``mujoco.batch.Batch``.

One haptic tick (every TH) is: read the encoders, advance the estimator with the
held odometry, compose x̂E, render the wall, command the arm, advance the operator's
script, record, and one ``batch.step(nstep=TH/dt)``. Every TM the odometry is
sampled and the platform controller runs. All of it is numpy over the trial axis.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Collection, Sequence

import mujoco
import mujoco.batch
import numpy as np

from mhi_mujoco.errors import ModelError, ScenarioError, SimulationError
from mhi_mujoco.estimators import EstimatorBank
from mhi_mujoco.failures import WARNING_COUNT, Failure, divergence_causes
from mhi_mujoco.faults import plan_faults, stale_gain
from mhi_mujoco.metrics import StreamingMetrics
from mhi_mujoco.model import MhiLayout, load_model, resolve_model_path
from mhi_mujoco.operator import ScriptedOperator
from mhi_mujoco.platform import platform_command
from mhi_mujoco.scenario import Scenario
from mhi_mujoco.sensors import Odometry
from mhi_mujoco.smoother import smoother_gain
from mhi_mujoco.trace import TRACE_FIELDS, Frames, Trace, display_ticks

# Fields every trial of one batch must share: they fix the model, the clock and the
# sizes of the arrays.
_SHARED = ("model", "duration_s", "timing", "sensing", "faults", "safety", "source_dir")


def trial_gain(scenario: Scenario) -> float:
    """The smoother gain K a scenario uses: its own, or equation 3's. NaN for ``raw``."""
    if scenario.estimator.name == "raw":
        return float("nan")
    if scenario.estimator.gain:
        return scenario.estimator.gain
    return smoother_gain(
        scenario.timing.haptic_period_s,
        scenario.timing.platform_period_s,
        scenario.platform.max_speed_m_per_s,
        scenario.sensing.encoder_quantum_m,
    )


def _check_shared(scenarios: Sequence[Scenario]) -> None:
    if not scenarios:
        raise ScenarioError("a batch needs at least one trial")
    first = scenarios[0]
    for i, other in enumerate(scenarios[1:], start=1):
        for name in _SHARED:
            if getattr(other, name) != getattr(first, name):
                raise ScenarioError(
                    f"trial {i}: {name} = {getattr(other, name)!r} differs from trial 0's "
                    f"{getattr(first, name)!r}; trials of one batch share {', '.join(_SHARED)}"
                )
        if other.operator.phases != first.operator.phases:
            raise ScenarioError(
                f"trial {i}: operator.phases differ from trial 0's; trials of one batch share them"
            )


def _wall_quat(normal: np.ndarray) -> np.ndarray:
    """Quaternions (w, x, y, z) turning the wall body's x axis onto each normal, (n, 4)."""
    half = 0.5 * np.arctan2(normal[:, 1], normal[:, 0])
    return np.stack([np.cos(half), np.zeros_like(half), np.zeros_like(half), np.sin(half)], 1)


def simulate(
    scenarios: Sequence[Scenario],
    *,
    nthread: int = 0,
    progress: bool = False,
    display_rate_hz: float | None = None,
    keep: Collection[str] | None = None,
    metrics: bool = False,
) -> Trace:
    """Run every scenario as one trial of a single batch and record the trace.

    Args:
      scenarios: one per trial; they must share model, duration, timing and sensing
        (vary the rest with ``dataclasses.replace``).
      nthread: batch threads (0: all cores).
      progress: show a progress bar on stderr.
      display_rate_hz: also record every body's pose at this rate, for the 3D scene.
      keep: the per-tick series to record (None: all of TRACE_FIELDS).
      metrics: also reduce the metrics while running (``Trace.metrics``).

    Raises:
      ScenarioError: trials that cannot share a batch, or an invalid smoother gain.
      ModelError: a missing or incomplete model.
      SimulationError: a trial diverged (NaN/Inf state or a MuJoCo warning).
    """
    loop = ClosedLoop(scenarios, nthread=nthread)
    return loop.run(progress=progress, display_rate_hz=display_rate_hz, keep=keep, metrics=metrics)


class ClosedLoop:
    """The batch of trials with its sensors, estimators, controllers and operator.

    Args:
      scenarios: one per trial, sharing model, duration, timing and sensing.
      nthread: batch threads (0: all cores).
    """

    def __init__(self, scenarios: Sequence[Scenario], nthread: int = 0):
        self.scenarios = scenarios = tuple(scenarios)
        _check_shared(scenarios)
        first = scenarios[0]
        self.timing, self.sensing = first.timing, first.sensing
        self.model_path = resolve_model_path(first.model, first.source_dir)
        model = load_model(self.model_path)
        self.layout = layout = MhiLayout.of(model)
        model.opt.timestep = self.timing.physics_timestep_s

        def column(get) -> np.ndarray:  # one value per trial, (nsim,)
            return np.array([get(s) for s in scenarios], dtype=float)

        self.max_speed = column(lambda s: s.platform.max_speed_m_per_s)
        for k in layout.platform_actuators[:2]:
            model.actuator_ctrlrange[k] = (-self.max_speed.max(), self.max_speed.max())
        self.gain = np.array([trial_gain(s) for s in scenarios])
        self.estimators = EstimatorBank([s.estimator.name for s in scenarios], self.gain)

        nsim = len(scenarios)
        self.batch = batch = mujoco.batch.Batch(model, nsim, nthread=nthread, persistent=True)
        arm_k = column(lambda s: s.operator.arm_stiffness_n_per_m)
        arm_b = column(lambda s: s.operator.arm_damping_n_s_per_m)
        gainprm, biasprm = batch.expand("actuator_gainprm"), batch.expand("actuator_biasprm")
        for k in layout.hand_actuators:  # position servo: kp (ctrl − length) − kv velocity
            gainprm[:, k, 0] = arm_k
            biasprm[:, k, 1] = -arm_k
            biasprm[:, k, 2] = -arm_b
        batch.expand("body_mass")[:, layout.hand_body] = column(lambda s: s.operator.hand_mass_kg)
        batch.set_const()
        # The hand follows r + (B_h / K_h) ṙ, so that K_h (r − x) + B_h (ṙ − ẋ) is rendered.
        self.feedforward_s = (arm_b / arm_k)[:, None]

        self.qpos, self.ctrl = batch.bind("qpos"), batch.bind("ctrl")
        self.sensordata = batch.bind("sensordata")
        self.start_pose = np.array([s.platform.start_pose for s in scenarios], dtype=float)
        self.normal = np.array([s.wall.normal for s in scenarios])
        self.stiffness = column(lambda s: s.wall.stiffness_n_per_m)
        self.damping = column(lambda s: s.wall.damping_n_s_per_m)
        self.force_limit = column(lambda s: s.wall.force_limit_n)
        self.tracking_gain = column(lambda s: s.platform.tracking_gain_per_s)
        self.yaw_gain = column(lambda s: s.platform.yaw_gain_per_s)
        self.max_yaw_rate = column(lambda s: s.platform.max_yaw_rate_rad_per_s)
        self.distance = column(lambda s: s.wall.distance_m)
        self.seeds = np.array([s.seed for s in scenarios])
        self.nticks = self.timing.ticks(first.duration_s)
        q0 = layout.platform_qpos[0]
        self._platform_q = slice(q0, q0 + 3)

    def _reset(self) -> None:
        """Initial state: platform at its start pose, arm at its workspace centre, wall placed."""
        layout, batch = self.layout, self.batch
        batch.reset()
        self.qpos[:, self._platform_q] = self.start_pose
        batch.forward()
        self.ee_start = self.sensordata[:, layout.ee_world].copy()
        self.wall_point = self.ee_start + self.distance[:, None] * self.normal
        batch.bind("mocap_pos")[:, layout.wall_mocap] = self.wall_point
        batch.bind("mocap_quat")[:, layout.wall_mocap] = _wall_quat(self.normal)
        self.ctrl[:] = 0.0
        self.ctrl[:, layout.hand_actuators] = self.ee_start
        batch.forward()
        m = self.timing.ticks_per_platform_tick
        self.odometry = Odometry(self.sensing, self.seeds, self.start_pose, -(-self.nticks // m))
        faults = self.scenarios[0].faults
        self.fault_plan = (
            plan_faults(faults, self.seeds, self.nticks, m, self.timing.haptic_period_s)
            if faults.odometry_faulty or faults.encoder_faulty
            else None
        )
        self.estimators.reset(self.odometry.held)
        self.operator = ScriptedOperator(
            [s.operator for s in self.scenarios],
            self.normal,
            self.ee_start,
            self.distance,
            self.stiffness,
            self.seeds,
        )

    def run(
        self,
        progress: bool = False,
        display_rate_hz: float | None = None,
        keep: Collection[str] | None = None,
        metrics: bool = False,
    ) -> Trace:
        """Simulate from the initial state to the end; return the recorded trace.

        Args:
          progress: show a progress bar on stderr.
          display_rate_hz: also record body poses at this rate (None: don't).
          keep: the per-tick series to record (see TRACE_FIELDS; None: all). The others
            are None in the trace, which keeps large batches small.
          metrics: reduce the metrics while running (``Trace.metrics``), so that they
            need no recorded series.
        """
        if keep is not None:
            unknown = set(keep) - set(TRACE_FIELDS)
            if unknown:
                raise ValueError(f"keep: unknown series {sorted(unknown)}; valid: {TRACE_FIELDS}")
        if display_rate_hz is not None and not (0 < display_rate_hz <= 1e4):
            raise ScenarioError(f"display rate = {display_rate_hz!r} Hz: must be in (0, 10000]")
        self._reset()
        layout, timing, nsim, nticks = self.layout, self.timing, len(self.scenarios), self.nticks
        qpos, sensordata = self.qpos, self.sensordata
        odometry, operator, warning = self.odometry, self.operator, self.batch.warning
        qvel = self.batch.bind("qvel")
        self._failures: list[Failure] = []
        self._active = np.ones(nsim, dtype=bool)
        self._active_ids: np.ndarray | None = None  # None: step every trial
        m, dt = timing.ticks_per_platform_tick, timing.haptic_period_s
        time_s = np.arange(nticks) * dt
        odometry_update = np.arange(nticks) % m == 0
        # Recorded time-major, (T, nsim, ...), so that each tick writes one contiguous
        # block; the trace gets (nsim, T, ...) views of them.
        rec = {
            name: np.zeros((nticks, nsim, *TRACE_FIELDS[name]), dtype=np.float64)
            for name in (TRACE_FIELDS if keep is None else keep)
        }
        frames = None if display_rate_hz is None else self._frame_recorder(display_rate_hz)
        bar = _progress(nticks, self.scenarios[0].name) if progress else None

        # The hot loop works in place on views and preallocated buffers: at small nsim
        # the cost is the number of numpy calls, not their size. It computes what the pure
        # functions (pose.compose, wall.penetration, wall.wall_force, pose.rotate_z) do,
        # which the tests check against the trace.
        ctrl = self.ctrl
        platform_ctrl = ctrl[:, _span(layout.platform_actuators)]
        arm_ctrl = ctrl[:, _span(layout.arm_actuators)]
        hand_ctrl = ctrl[:, _span(layout.hand_actuators)]
        ee_rel = sensordata[:, layout.ee_in_arm_base]
        ee_world = sensordata[:, layout.ee_world]
        pose_true = qpos[:, self._platform_q]
        inverse_quantum = 1.0 / self.sensing.encoder_quantum_m
        offset, height = layout.arm_base_in_platform, layout.platform_height_m
        normal = self.normal
        wall_offset = np.einsum("ij,ij->i", self.wall_point, normal)  # n·p_wall, (nsim,)
        stiffness, damping, limit = self.stiffness, self.damping, self.force_limit
        damped = bool(np.any(damping > 0))
        arm, local, ee = np.empty((nsim, 3)), np.empty((nsim, 3)), np.empty((nsim, 3))
        force, push, depth = np.empty((nsim, 3)), np.empty(nsim), np.empty(nsim)
        depth_prev, tmp = np.empty(nsim), np.empty(nsim)

        def estimate_ee(estimate: np.ndarray, cos: np.ndarray, sin: np.ndarray) -> None:
            # ee = estimated pose ∘ (offset + arm): rotate by the estimated yaw, translate.
            np.add(arm, offset, out=local)
            np.multiply(cos, local[:, 0], out=ee[:, 0])
            np.multiply(sin, local[:, 1], out=tmp)
            ee[:, 0] -= tmp
            ee[:, 0] += estimate[:, 0]
            np.multiply(sin, local[:, 0], out=ee[:, 1])
            np.multiply(cos, local[:, 1], out=tmp)
            ee[:, 1] += tmp
            ee[:, 1] += estimate[:, 1]
            np.add(local[:, 2], height, out=ee[:, 2])
            np.einsum("ij,ij->i", ee, normal, out=depth)
            np.subtract(depth, wall_offset, out=depth)

        np.multiply(ee_rel, inverse_quantum, out=arm)
        np.round(arm, out=arm)
        arm *= self.sensing.encoder_quantum_m
        yaw = odometry.held[:, 2]
        estimate_ee(odometry.held, np.cos(yaw), np.sin(yaw))
        depth_prev[:] = depth

        reducer = (
            StreamingMetrics(self.scenarios, nticks, self.wall_point, normal) if metrics else None
        )
        # Faults and safety (faults.py). The stale-odometry fade is computed only when
        # odometry can go stale; the slew limit always applies.
        faults, safety = self.scenarios[0].faults, self.scenarios[0].safety
        plan = self.fault_plan
        max_step = safety.force_slew_n_per_s * dt
        low, high = np.full(nsim, -max_step), np.full(nsim, max_step)  # the slew window
        info_time = np.zeros(nsim)  # when the pose the held odometry reports was true
        age, gain = np.zeros(nsim), np.ones(nsim)
        # Healthy odometry is at most TM − TH old: it can only go stale with faults.
        can_go_stale = faults.odometry_faulty or timing.platform_period_s > safety.stale_odometry_s
        track_age = can_go_stale or "odometry_age" in rec
        if plan is not None:
            history_len = int(plan.age_ticks.max()) + 1
            history = np.repeat(np.array(pose_true)[None], history_len, axis=0)
            spikes, next_spike = plan.spikes, 0
        rows = np.arange(nsim)
        warning_counts = warning[:, :, WARNING_COUNT]

        # The series whose source arrays stay the same objects from tick to tick (views
        # and buffers updated in place) are copied through a fixed list of pairs.
        sources = {
            "platform_true": pose_true,
            "odometry": odometry.held,
            "arm_measured": arm,
            "ee_estimate": ee,
            "ee_true": ee_world,
            "force": force,
            "depth_estimate": depth,
            "odometry_age": age,
            "safety_gain": gain,
            "estimate": self.estimators.output,
        }
        recorded = [(rec[name], source) for name, source in sources.items() if name in rec]
        record_script = "reference" in rec or "phase" in rec

        block = _OPERATOR_BLOCK_TICKS
        started = time.perf_counter()
        with _mujoco_warnings_captured():
            for i in range(nticks):
                k = i % block
                if k == 0:  # the open-loop script, a block of ticks at a time
                    reference, velocity, phase = operator.references(time_s[i : i + block])
                    hand_block = reference + self.feedforward_s[:, None] * velocity
                np.multiply(ee_rel, inverse_quantum, out=arm)  # encoders: quantize to δH
                np.round(arm, out=arm)
                arm *= self.sensing.encoder_quantum_m
                if plan is not None:
                    history[i % history_len] = pose_true
                    while next_spike < len(spikes) and spikes[next_spike][0] == i:
                        arm[spikes[next_spike][1]] += spikes[next_spike][2]  # this tick only
                        next_spike += 1
                if odometry_update[i] and plan is not None:
                    j = i // m
                    source = np.maximum(i - plan.age_ticks[:, j], 0)
                    missed = plan.dropped[:, j]
                    held = odometry.sample(
                        history[source % history_len, rows] + plan.slip[:, j],
                        time_s[source],
                        missed,
                    )
                    info_time = np.where(missed, info_time, time_s[source])
                elif odometry_update[i]:
                    held = odometry.sample(pose_true, time_s[i])
                    info_time[:] = time_s[i]
                if odometry_update[i]:
                    platform_ctrl[:] = platform_command(
                        arm,
                        layout.workspace_centre,
                        held[:, 2],
                        self.start_pose[:, 2],
                        self.tracking_gain,
                        self.yaw_gain,
                        self.max_speed,
                        self.max_yaw_rate,
                    )
                    self._fail(divergence_causes(qpos, qvel, warning), i, time_s[i])
                    if bar is not None and i % (100 * m) == 0:
                        bar.update(min(100 * m, nticks - bar.n))
                estimate = self.estimators.update(odometry.held)
                cos, sin = np.cos(estimate[:, 2]), np.sin(estimate[:, 2])
                estimate_ee(estimate, cos, sin)
                # The wall: F = −push·n with push = Kve Δ (+ Bve Δ̇) in [0, limit] inside.
                np.multiply(stiffness, depth, out=push)
                if damped:
                    np.subtract(depth, depth_prev, out=tmp)
                    tmp *= damping / dt
                    push += tmp
                    push[depth <= 0.0] = 0.0
                    depth_prev[:] = depth
                # (ufuncs rather than np.clip: its Python wrapper costs more than the work)
                np.minimum(push, limit, out=push)
                np.maximum(push, 0.0, out=push)
                if track_age:
                    np.subtract(time_s[i], info_time, out=age)
                if can_go_stale:
                    gain[:] = stale_gain(age, safety)  # in place: `gain` is recorded by identity
                    push *= gain
                np.minimum(push, high, out=push)  # slew limit around the last push
                np.maximum(push, low, out=push)
                np.subtract(push, max_step, out=low)
                np.add(push, max_step, out=high)
                np.multiply(push[:, None], normal, out=force)
                np.negative(force, out=force)
                # The device renders the force in its own frame, as it believes it is
                # turned: R(−ψ̂) F.
                np.multiply(cos, force[:, 0], out=arm_ctrl[:, 0])
                np.multiply(sin, force[:, 1], out=tmp)
                arm_ctrl[:, 0] += tmp
                np.multiply(cos, force[:, 1], out=arm_ctrl[:, 1])
                np.multiply(sin, force[:, 0], out=tmp)
                arm_ctrl[:, 1] -= tmp
                arm_ctrl[:, 2] = force[:, 2]
                hand_ctrl[:] = hand_block[:, k]

                for target, source in recorded:
                    target[i] = source
                if record_script:
                    if "reference" in rec:
                        rec["reference"][i] = reference[:, k]
                    if "phase" in rec:
                        rec["phase"][i] = phase[:, k]
                if reducer is not None:
                    reducer.update(i, ee, ee_world, pose_true, depth, push)
                if frames is not None and frames.due(i):
                    frames.record()
                self._step(i + 1, time_s[i] + dt)
                if np.add.reduce(warning_counts, axis=None):  # MuJoCo resets a warned
                    # simulation by itself: catch it at once
                    self._fail(divergence_causes(qpos, qvel, warning), i + 1, time_s[i] + dt)
            self._fail(divergence_causes(qpos, qvel, warning), nticks, nticks * dt)
        wall_time = time.perf_counter() - started
        if bar is not None:
            bar.close()

        for failure in self._failures:  # a failed trial's later data is not used
            for name, array in rec.items():
                # The phase (an index) becomes -1; every other series NaN.
                array[failure.tick :, failure.trial] = -1 if name == "phase" else np.nan
        rec = {name: array.swapaxes(0, 1) for name, array in rec.items()}
        if "ee_true" in rec:
            rec["depth_true"] = np.einsum(
                "ntj,nj->nt", rec["ee_true"] - self.wall_point[:, None], normal
            )
        if "phase" in rec:
            rec["phase"] = rec["phase"].astype(np.int8)
        return Trace(
            scenarios=self.scenarios,
            time_s=time_s,
            odometry_update=odometry_update,
            phase_names=operator.phases,
            wall_point=self.wall_point,
            wall_normal=normal,
            gain=self.gain,
            wall_time_s=wall_time,
            model_path=self.model_path,
            frames=None if frames is None else frames.finish(),
            metrics=None if reducer is None else _without_failed(reducer.finish(), self._failures),
            failures=tuple(self._failures),
            fault_plan=self.fault_plan,
            **rec,
        )

    def run_floor(self) -> float:
        """Wall time [s] of the bare-physics floor: the same batch stepped, tick by tick,
        with the same number of physics steps, and no sensing, estimation or control.

        The controls stay at their initial values: no force, platform servos at rest,
        the operator's servos holding the hand where it starts (a position servo's
        "zero control"). The batch is reset afterwards by the next ``run``.
        """
        self._reset()
        substeps, stage = self.timing.substeps_per_tick, mujoco.mjtStage.mjSTAGE_VEL
        started = time.perf_counter()
        with _mujoco_warnings_captured():
            for _ in range(self.nticks):
                self.batch.step(nstep=substeps, stage=stage)
        return time.perf_counter() - started

    def _frame_recorder(self, display_rate_hz: float) -> _FrameRecorder:
        ticks = display_ticks(self.nticks, self.timing.haptic_period_s, display_rate_hz)
        return _FrameRecorder(self.batch, ticks, self.timing.haptic_period_s)

    def _step(self, tick: int, t: float) -> None:
        """One haptic tick of physics for the trials still running; sensors are current at
        the new state afterwards. ``tick`` and ``t`` are those of the new state."""
        try:
            self.batch.step(
                ids=self._active_ids,
                nstep=self.timing.substeps_per_tick,
                stage=mujoco.mjtStage.mjSTAGE_VEL,
            )
        except mujoco.batch.SimulationError as error:
            # Those trials kept their previous state; the others completed the step.
            message = " ".join(str(error).split())
            self._fail({int(k): f"MuJoCo error: {message}" for k in error.ids}, tick, t)

    def _fail(self, causes: dict[int, str], tick: int, t: float) -> None:
        """Mark newly failed trials, park them (reset, zero controls, no more steps)."""
        new = [k for k in sorted(causes) if self._active[k]]
        if not new:
            return
        for k in new:
            self._failures.append(Failure(k, tick, float(t), causes[k]))
        self._active[new] = False
        self.batch.reset(ids=np.array(new))  # a finite, quiet state that is never stepped
        self.ctrl[new] = 0.0
        if not self._active.any():
            first = self._failures[0]
            raise SimulationError(first.message(self.scenarios[first.trial].name))
        self._active_ids = np.flatnonzero(self._active)


class _FrameRecorder:
    """Copies body poses (and what determines them) at the display ticks."""

    def __init__(self, batch: mujoco.batch.Batch, ticks: np.ndarray, haptic_period_s: float):
        self.ticks = ticks
        self._due = np.zeros(ticks[-1] + 1, dtype=bool)
        self._due[ticks] = True
        self._sources = {
            name: batch.bind(name) for name in ("xpos", "xquat", "qpos", "mocap_pos", "mocap_quat")
        }
        self._frames = {
            name: np.zeros((batch.nsim, len(ticks), *src.shape[1:]))
            for name, src in self._sources.items()
        }
        self._count = 0
        self._period = haptic_period_s

    def due(self, tick: int) -> bool:
        return tick < len(self._due) and bool(self._due[tick])

    def record(self) -> None:
        for name, source in self._sources.items():
            self._frames[name][:, self._count] = source
        self._count += 1

    def finish(self) -> Frames:
        return Frames(tick=self.ticks, time_s=self.ticks * self._period, **self._frames)


@contextlib.contextmanager
def _mujoco_warnings_captured():
    """Keep MuJoCo's warnings off stderr: the warning counters report them instead."""
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda message: None)
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)


def _without_failed(metrics: list[dict], failures: Sequence[Failure]) -> list[dict]:
    """Metrics with those of failed trials blanked (None): their data is not used."""
    failed = {f.trial for f in failures}
    return [{k: None for k in m} if i in failed else m for i, m in enumerate(metrics)]


# Ticks of the operator's open-loop script computed at once.
_OPERATOR_BLOCK_TICKS = 250


def _span(indices: np.ndarray) -> slice:
    """The slice covering consecutive indices (actuators of one group are declared
    together in the MJCF), so that writes go through views, not fancy indexing."""
    start = int(indices[0])
    if not np.array_equal(indices, np.arange(start, start + len(indices))):
        raise ModelError(f"actuators {list(indices)} must be consecutive in the model")
    return slice(start, start + len(indices))


def _progress(total: int, label: str):
    from tqdm import tqdm

    return tqdm(total=total, desc=label, unit="tick", unit_scale=True, leave=False)
