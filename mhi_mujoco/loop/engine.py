"""The multirate closed loop, run for N trials at once on ``mujoco.batch.Batch``.

``build_loop`` composes a ``ClosedLoop`` of registered components (each made from the
scenarios' configuration through its registry, as a plug-in's would be), each doing one
job over the trial axis. One haptic tick (every TH, ``ClosedLoop._tick``) reads as the
list of their calls:

    sense     every sensor (sensing.base.SENSORS): the encoders (x̂H), every TM the
              odometry (x̂M) and each trial's platform controller's command, the wheel
              velocity, the tracker, then the scenario's extra sensors ([sensors])
    estimate  the estimator bank: the platform pose each trial's estimator reports
    compose   x̂E = pose ∘ (arm offset + x̂H)                     (pose.compose)
    render    the force from x̂E: the scenario's renderer (rendering.base.RENDERERS:
              the wall's law, the proxy on an environment, or a plug-in)
    protect   stale-odometry fade and slew limit                 (faults.Safety)
    command   the force in the device frame, R(−ψ̂) F; the operator's hand servos
              (the operator: operators.base.OPERATORS)
    record    the series asked for, the streaming metrics, the display frames
    step      one ``batch.step(nstep=TH/dt)``
"""

from __future__ import annotations

import copy
import dataclasses
import time
from collections.abc import Callable, Collection, Sequence
from pathlib import Path
from typing import Any

import mujoco
import mujoco.batch
import numpy as np

from mhi_mujoco.control.base import CONTROLLER, ControllerBank
from mhi_mujoco.control.platform import controller_name
from mhi_mujoco.core.components import TrialColumns
from mhi_mujoco.core.errors import EstimatorError, ModelError, ScenarioError, SimulationError
from mhi_mujoco.core.pose import compose
from mhi_mujoco.core.resources import find
from mhi_mujoco.estimators.bank import EstimatorBank, EstimatorSources
from mhi_mujoco.kernels import compose_rows, rotate_back_rows
from mhi_mujoco.loop.batch import check_shared, set_trial_parameters
from mhi_mujoco.loop.compiled import compiled_tick, compiled_ticker, tick_mode
from mhi_mujoco.loop.recorder import (
    FrameRecorder,
    Recorder,
    ScriptBlocks,
    blanked_series,
    check_chunking,
    without_failed,
)
from mhi_mujoco.loop.scenario import Scenario
from mhi_mujoco.loop.trace import TRACE_FIELDS, Trace, check_display_rate, display_ticks
from mhi_mujoco.operators.base import OPERATOR, Operator
from mhi_mujoco.physics.failures import (
    WARNING_COUNT,
    Failure,
    divergence_causes,
    mujoco_warnings_captured,
)
from mhi_mujoco.physics.integrators import INTEGRATOR_ENUM
from mhi_mujoco.physics.model import MhiLayout, scenario_model
from mhi_mujoco.rendering.bank import RendererBank, group_context, renderer_groups
from mhi_mujoco.rendering.base import RENDERER, Renderer
from mhi_mujoco.rendering.environment import Environment, load_environment
from mhi_mujoco.sensing.base import SENSOR, Sensor, SensorContext
from mhi_mujoco.sensing.faults import (
    FaultInjector,
    FaultyOdometry,
    Safety,
    SpikedEncoders,
    plan_faults,
)
from mhi_mujoco.sensing.sensors import Encoders, Odometry, WheelVelocity
from mhi_mujoco.sensing.tracker import Tracker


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
    tick: str | None = None,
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
      tick: the haptic tick: "auto" (the compiled one where every component offers a
        law, :mod:`mhi_mujoco.loop.compiled`), "python" or "compiled" (an error where it
        cannot be); None: the environment's ``MHI_MUJOCO_TICK``, else "auto".

    Raises:
      ScenarioError: trials that cannot share a batch, or an invalid smoother gain.
      ModelError: a missing or incomplete model.
      SimulationError: a trial diverged (NaN/Inf state or a MuJoCo warning).
    """
    loop = build_loop(scenarios, nthread=nthread, tick=tick)
    return loop.run(progress=progress, display_rate_hz=display_rate_hz, keep=keep, metrics=metrics)


def build_loop(
    scenarios: Sequence[Scenario],
    *,
    nthread: int = 0,
    model: mujoco.MjModel | None = None,
    tick: str | None = None,
) -> ClosedLoop:
    """The closed loop of ``scenarios`` (one trial each, one batch), ready to ``run``.

    Every component is made from the scenarios' configuration through its registry,
    the way a plug-in's would be: the estimators (``estimator.name``), the platform
    controllers (``platform.controller.name``) now, the renderer (``renderer.name``) and
    the operator (``operator.name``) at the start of every run.

    Args:
      scenarios: one per trial, sharing model, duration, timing and sensing.
      nthread: batch threads (0: all cores).
      model: the compiled model of ``scenarios[0].model``, when the caller has it.
      tick: "auto", "python" or "compiled" (see :func:`simulate`).
    """
    return ClosedLoop(scenarios, nthread=nthread, model=model, tick=tick)


class ClosedLoop(TrialColumns):
    """The batch of trials with its sensors, estimators, controllers and operator.

    Args:
      scenarios: one per trial, sharing model, duration, timing and sensing.
      nthread: batch threads (0: all cores).
      model: the compiled model of ``scenarios[0].model``, when the caller has it (None:
        load it from its file).
      tick: "auto", "python" or "compiled" (see :func:`simulate`), kept as ``tick_mode``
        (which the next run reads); after a run, ``tick_used`` says which ran, and why
        not the compiled one.

    Raises:
      ScenarioError: trials that cannot share a batch, an unknown estimator, bad
        estimator parameters or an impossible smoother gain.
      EstimatorError: an estimator that does not follow the contract.
      ModelError: a missing or incomplete model.
    """

    def __init__(
        self,
        scenarios: Sequence[Scenario],
        nthread: int = 0,
        model: mujoco.MjModel | None = None,
        tick: str | None = None,
    ):
        tick = tick_mode(tick)
        self.tick_mode, self.tick_used = tick, ""
        self.scenarios: tuple[Scenario, ...] = tuple(scenarios)
        scenarios = self.scenarios
        check_shared(scenarios)
        first = scenarios[0]
        self.timing, self.sensing = first.timing, first.sensing
        model = self._model(model)
        self.batch = mujoco.batch.Batch(model, len(scenarios), nthread=nthread, persistent=True)
        self._set_hand()
        self.controllers = ControllerBank(
            [controller_name(s.platform) for s in scenarios],
            lambda name, trials: CONTROLLER.context_of(
                name,
                [scenarios[k] for k in trials],
                trials=trials,
                period_s=self.timing.platform_period_s,
                layout=self.layout,
                batch=self.batch,
                model=model,
            ),
        )
        self.batch.set_const()
        self._bind()
        self._build_sensors()
        cfg = first.environment
        self.environment: Environment | None = (
            load_environment(cfg.file, first.source_dir) if cfg.file else None
        )
        self._build_estimators()

    def _model(self, model: mujoco.MjModel | None) -> mujoco.MjModel:
        """The batch's model: the scenarios' (or the one handed over, copied), with the
        timestep, the integrator and the platform's speed limits set."""
        first, timing = self.scenarios[0], self.timing
        if model is None:
            self.model_path = find("model", first.model, first.source_dir, field="model")
            model = scenario_model(first)
        else:
            # A compiled model handed over (a Ray task gets it from the object store,
            # perhaps on a node without the file) is copied: the batch's timestep and
            # limits are set on it. Its path is then only the scenario's name for it.
            self.model_path = Path(first.model)
            model = copy.copy(model)
        self.layout = layout = MhiLayout.of(model)
        if (layout.mount_joints is not None) != first.device.compliant_mount:
            raise ScenarioError(
                "the model handed over "
                + ("has" if layout.mount_joints is not None else "lacks")
                + " the compliant mount's slides, which device.mount_stiffness_n_per_m = "
                f"{first.device.mount_stiffness_n_per_m:g} "
                + ("does not ask for" if layout.mount_joints is not None else "asks for")
            )
        model.opt.timestep = timing.physics_timestep_s
        model.opt.integrator = INTEGRATOR_ENUM[timing.physics_integrator]
        self.max_speed = self.column(lambda s: s.platform.max_speed_m_per_s)
        for k in layout.platform_actuators[:2]:
            model.actuator_ctrlrange[k] = (-self.max_speed.max(), self.max_speed.max())
        return model

    def _set_hand(self) -> None:
        """The operator's hand and the device's imperfections, per trial
        (:func:`set_trial_parameters`)."""
        set_trial_parameters(self.batch.expand, self.batch.model, self.layout, self.scenarios)
        arm_k = self.column(lambda s: s.operator.arm_stiffness_n_per_m)
        arm_b = self.column(lambda s: s.operator.arm_damping_n_s_per_m)
        # The hand follows r + (B_h / K_h) ṙ, so that K_h (r − x) + B_h (ṙ − ẋ) is rendered.
        self.feedforward_s = (arm_b / arm_k)[:, None]

    def _bind(self) -> None:
        """Views of the batch's state, and the trials' fixed columns."""
        batch, layout, scenarios = self.batch, self.layout, self.scenarios
        self.qpos, self.qvel, self.ctrl = batch.bind("qpos"), batch.bind("qvel"), batch.bind("ctrl")
        self.sensordata = batch.bind("sensordata")
        q0 = layout.platform_qpos[0]
        self.pose_true = self.qpos[:, q0 : q0 + 3]  # a view: the simulator's platform pose
        self.platform_ctrl = self.ctrl[:, _span(layout.platform_actuators)]
        self.arm_ctrl = self.ctrl[:, _span(layout.arm_actuators)]
        self.hand_ctrl = self.ctrl[:, _span(layout.hand_actuators)]
        self.start_pose = np.array([s.platform.start_pose for s in scenarios], dtype=float)
        self.normal = np.array([s.wall.normal for s in scenarios])
        self.stiffness = self.column(lambda s: s.wall.stiffness_n_per_m)
        self.distance = self.column(lambda s: s.wall.distance_m)
        self.seeds = np.array([s.seed for s in scenarios])
        self.nticks = self.timing.ticks(scenarios[0].duration_s)

    def _build_sensors(self) -> None:
        """The sensors, each made through its registry as a plug-in's is: the loop's own
        (their held values are the arrays every estimator's inputs view) and the extra
        ones of ``[sensors] extra`` (``inputs.sensors``)."""
        scenarios = self.scenarios

        def context(name: str) -> SensorContext:
            return SENSOR.context_of(
                name,
                scenarios,
                seeds=self.seeds,
                start_pose=self.start_pose,
                nticks=self.nticks,
                arm_position=self.sensordata[:, self.layout.ee_in_arm_base],
            )

        self.encoders: Encoders = SENSOR.make("encoders", context("encoders"))
        self.odometry: Odometry = SENSOR.make("odometry", context("odometry"))
        self.wheel: WheelVelocity = SENSOR.make("wheel_velocity", context("wheel_velocity"))
        self.tracker: Tracker = SENSOR.make("tracker", context("tracker"))
        self.extra_sensors = {
            name: SENSOR.build(name, context(name)) for name in scenarios[0].sensors.extra
        }

    def _build_estimators(self) -> None:
        """The estimator bank on the sensors' arrays, and the composed x̂E's buffers."""
        nsim = len(self.scenarios)
        self.estimators = EstimatorBank(
            self.scenarios,
            EstimatorSources(
                odometry=self.odometry.held,
                odometry_new=self.odometry.new,
                odometry_time_s=self.odometry.time_s,
                command=self.platform_ctrl,
                wheel_velocity=self.wheel.value,
                wheel_velocity_new=self.wheel.new,
                arm=self.encoders.reading,
                true_pose=self.pose_true,
                tracker=self.tracker.held,
                tracker_new=self.tracker.new,
                tracker_time_s=self.tracker.time_s,
                sensors={n: (x.reading, x.new) for n, x in self.extra_sensors.items()},
            ),
        )
        self.ground_truth = np.array([self.estimators.uses_ground_truth(k) for k in range(nsim)])
        self._local = np.empty((nsim, 3))  # arm offset + x̂H, the point x̂E composes
        self.ee = np.empty((nsim, 3))  # x̂E, (nsim, 3), the same array every tick

    def _reset(self) -> None:
        """Initial state: platform at its start pose, arm at its workspace centre, wall
        placed, sensors, estimators and controllers at their start."""
        layout, batch, timing = self.layout, self.batch, self.timing
        batch.reset()
        self.pose_true[:] = self.start_pose
        batch.forward()
        self.ee_start = self.sensordata[:, layout.ee_world].copy()
        self.wall_point = self.ee_start + self.distance[:, None] * self.normal
        batch.bind("mocap_pos")[:, layout.wall_mocap] = self.wall_point
        if self.environment is not None:  # the flat wall is not part of it: out of sight
            batch.bind("mocap_pos")[:, layout.wall_mocap] = _PARKED_WALL
        batch.bind("mocap_quat")[:, layout.wall_mocap] = _wall_quat(self.normal)
        self.ctrl[:] = 0.0
        self.hand_ctrl[:] = self.ee_start
        batch.forward()
        m = timing.ticks_per_platform_tick
        # The sensors start again in place: the estimators' inputs are views of them.
        self.odometry.reset(self.start_pose)
        self.wheel.reset(self.start_pose)
        self.controllers.reset(self.odometry.held)
        faults = self.scenarios[0].faults
        self.fault_plan = (
            plan_faults(faults, self.seeds, self.nticks, m, timing.haptic_period_s)
            if faults.odometry_faulty or faults.encoder_faulty
            else None
        )
        self.operator = self._operator()
        self.renderer = self._renderer()
        # The proxy also renders the true end-effector: the force a perfect localization
        # would give (the tour's force error), the true penetration and the true proxy.
        self.true_renderer = self._renderer() if self.renderer.renders_truth else None
        self.tracker.reset()
        for sensor in self.extra_sensors.values():
            sensor.reset(self.start_pose)
        safety = self.scenarios[0].safety
        # Healthy odometry is at most TM − TH old: it can only go stale with faults.
        self.can_go_stale = (
            faults.odometry_faulty or timing.platform_period_s > safety.stale_odometry_s
        )
        self.safety = Safety(safety, len(self.scenarios), timing.haptic_period_s, self.can_go_stale)
        # The true xE's force gets the same slew limit (its odometry never goes stale).
        self.true_safety = Safety(safety, len(self.scenarios), timing.haptic_period_s, False)
        # Before the first tick: the encoders read, the estimators start on the first
        # odometry sample (the known start pose), the renderer on the x̂E they give.
        self.encoders.read()
        self.estimators.reset(0.0)
        self.renderer.reset(self._compose(self.odometry.held))
        if self.true_renderer is not None:
            self.true_renderer.reset(self.sensordata[:, layout.ee_world])

    def _renderer(self) -> Renderer:
        """The renderer each trial's scenario names (``Scenario.renderer_name``), through
        its registry, as a plug-in's would be made: one for the batch, or a bank of one
        per renderer when the trials name several (:mod:`mhi_mujoco.rendering.bank`)."""
        scenarios = self.scenarios
        names = [s.renderer_name() for s in scenarios]
        context = RENDERER.context_of(
            names[0],
            scenarios,
            period_s=self.timing.haptic_period_s,
            wall_point=self.wall_point,
            normal=self.normal,
            environment=self.environment,
            params=RENDERER.params_of(scenarios, names),
        )
        groups = renderer_groups(names)
        if len(groups) == 1:
            return RENDERER.build(context.name, context)
        return RendererBank(
            [
                (rows, RENDERER.build(name, group_context(context, name, rows)))
                for name, rows in groups.items()
            ],
            len(scenarios),
        )

    def _operator(self) -> Operator:
        """The operator the scenarios name (``Scenario.operator_name``), through its
        registry."""
        scenarios = self.scenarios
        name = scenarios[0].operator_name()
        context = OPERATOR.context_of(
            name,
            scenarios,
            start=self.ee_start,
            start_pose=self.start_pose,
            normal=self.normal,
            wall_distance_m=self.distance,
            stiffness_n_per_m=self.stiffness,
            environment=self.environment,
            seeds=self.seeds,
        )
        return OPERATOR.build(name, context)

    def _compose(self, pose: np.ndarray, cos_sin=None) -> np.ndarray:
        """x̂E = pose ∘ (arm offset + x̂H), into ``self.ee``."""
        np.add(self.encoders.reading, self.layout.arm_base_in_platform, out=self._local)
        return compose(pose, self.layout.platform_height_m, self._local, self.ee, cos_sin)

    def run(
        self,
        progress: bool = False,
        display_rate_hz: float | None = None,
        keep: Collection[str] | None = None,
        metrics: bool = False,
        chunk_ticks: int | None = None,
        on_chunk: Callable[[int, Trace], None] | None = None,
    ) -> Trace:
        """Simulate from the initial state to the end; return the recorded trace.

        Args:
          progress: show a progress bar on stderr.
          display_rate_hz: also record body poses at this rate (None: don't).
          keep: the per-tick series to record (see TRACE_FIELDS; None: all). The others
            are None in the trace, which keeps large batches small.
          metrics: reduce the metrics while running (``Trace.metrics``), so that they
            need no recorded series.
          chunk_ticks: with ``on_chunk``, record ``chunk_ticks`` ticks at a time: the
            memory of the series and frames is then that of one chunk, whatever the
            run's length.
          on_chunk: called as ``on_chunk(start, chunk)`` after every chunk (the last one
            may be shorter): ``chunk`` is the trace of ticks ``start`` on (its series,
            ``time_s`` and frames those of the chunk, frame ticks counted from ``start``,
            failed trials blanked as in the whole trace; views of buffers the next chunk
            reuses: copy what is kept). The trace returned then has no series and no
            frames, and its wall time leaves out the time spent in ``on_chunk``.

        Raises:
          EstimatorError: every trial failed, the first by its estimator breaking its
            contract (raising, a wrong shape, NaN); an estimator that breaks in some of
            the trials fails them alone (``Trace.failures``, source ``estimator``).
          SimulationError: every trial failed, the first by diverging.
        """
        _check_run_options(keep, display_rate_hz)
        check_chunking(chunk_ticks, on_chunk)
        self._reset()
        run = self._start_run(keep, display_rate_hz, metrics, progress, chunk_ticks)
        nticks, dt = self.nticks, self.timing.haptic_period_s
        started, handed = time.perf_counter(), 0.0
        with mujoco_warnings_captured():
            tick = self._ticker(run)
            if on_chunk is None:
                for i in range(nticks):
                    tick(i)
            else:
                assert chunk_ticks is not None  # checked above
                handed = self._run_chunks(tick, run, chunk_ticks, on_chunk)
            self._check(nticks, nticks * dt)
        wall_time = time.perf_counter() - started - handed
        if run.bar is not None:
            run.bar.close()
        if on_chunk is not None:  # the series and frames went to on_chunk
            run.recorder.rec, run.recorder.frames = {}, None
        return self._trace(run.recorder, run.time_s, run.odometry_update, wall_time)

    def _run_chunks(self, tick, run: _Run, size: int, on_chunk) -> float:
        """Run every tick, handing each chunk of ``size`` ticks to ``on_chunk``; the
        time spent there [s]."""
        handed, recorder = 0.0, run.recorder
        for start in range(0, self.nticks, size):
            stop = min(start + size, self.nticks)
            for i in range(start, stop):
                tick(i)
            frames = None if recorder.frames is None else recorder.frames.take(start)
            rec = {name: array[: stop - start] for name, array in recorder.rec.items()}
            chunk = self._trace_of(
                blanked_series(rec, self._failures, start, self.wall_point, self.normal),
                run.time_s[start:stop],
                run.odometry_update[start:stop],
                frames=frames,
            )
            began = time.perf_counter()
            on_chunk(start, chunk)
            handed += time.perf_counter() - began
            recorder.start = stop
        return handed

    def _start_run(
        self, keep, display_rate_hz, metrics: bool, progress: bool, chunk_ticks: int | None = None
    ) -> _Run:
        """What a run carries from tick to tick (after ``_reset``)."""
        nsim, nticks = len(self.scenarios), self.nticks
        self._failures: list[Failure] = []
        self._active = np.ones(nsim, dtype=bool)
        self._active_ids: np.ndarray | None = None  # None: step every trial
        m, dt = self.timing.ticks_per_platform_tick, self.timing.haptic_period_s
        time_s = np.arange(nticks) * dt
        injector = (
            None
            if self.fault_plan is None
            else FaultInjector(self.fault_plan, self.pose_true, time_s, m)
        )
        recorder = Recorder(self, keep, display_rate_hz, metrics, chunk_ticks)
        self.yaw_reference = self.start_pose[:, 2].copy()
        return _Run(
            time_s=time_s,
            odometry_update=np.arange(nticks) % m == 0,
            encoders=self.encoders if injector is None else SpikedEncoders(self.encoders, injector),
            odometry=self.odometry if injector is None else FaultyOdometry(self.odometry, injector),
            tracked=self.tracker.cfg.enabled,
            recorder=recorder,
            script=ScriptBlocks(self.operator, time_s, self.feedforward_s),
            bar=_progress(nticks, self.scenarios[0].name) if progress else None,
            cos=np.empty(nsim),
            sin=np.empty(nsim),
            height=float(self.layout.platform_height_m),
            arm_base=np.asarray(self.layout.arm_base_in_platform, dtype=float),
            track_age=self.can_go_stale or "odometry_age" in recorder.rec,
            ee_true=self.sensordata[:, self.layout.ee_world],
            warning_counts=self.batch.warning[:, :, WARNING_COUNT],
        )

    def _ticker(self, run: _Run):
        """This run's haptic tick: one component's protocol call a step, sense, estimate,
        compose, render, protect, command, record, step (what it calls is bound once: it
        runs every TH). Where every component offers a compiled law (and ``tick`` allows
        it), the compiled tick instead (:mod:`mhi_mujoco.loop.compiled`), which calls the
        same laws in the same order."""
        fused, why = (None, "tick = 'python'")
        if self.tick_mode != "python":
            fused, why = compiled_tick(self, run)
        if fused is None and self.tick_mode == "compiled":
            raise ScenarioError(f"tick = 'compiled': this run cannot take it ({why})")
        self.tick_used = "compiled" if fused is not None else f"python ({why})"
        if fused is not None:
            return compiled_ticker(self, run, fused)
        return self._python_ticker(run)

    def _python_ticker(self, run: _Run):
        """The Python tick: the components' protocol calls, in order (the reference)."""
        pose, dt, time_s = self.pose_true, self.timing.haptic_period_s, run.time_s
        sense_encoders, sense_odometry = run.encoders.sense, run.odometry.sense
        sense_wheel = self.wheel.sense
        sense_tracker = self.tracker.sense if run.tracked else None
        sense_extras = [sensor.sense for sensor in self.extra_sensors.values()]
        estimate_pose, render = self.estimators.update, self.renderer.render
        estimator_failed, take_failures = self.estimators.failed, self.estimators.take_failures
        true_render = None if self.true_renderer is None else self.true_renderer.render
        protect, protect_true = self.safety.protect, self.true_safety.protect
        reading, ee, ee_true = self.encoders.reading, self.ee, run.ee_true
        age, odometry_time, track_age = run.recorder.age, self.odometry.time_s, run.track_age
        arm_ctrl, hand_ctrl, cos, sin = self.arm_ctrl, self.hand_ctrl, run.cos, run.sin
        script, record = run.script, run.recorder.record
        height, arm_base = run.height, run.arm_base
        warnings, reduce = run.warning_counts, np.add.reduce

        def tick(i: int) -> None:
            t = time_s[i]
            # sense (and on an odometry sample, the platform's command)
            sense_encoders(i, t, pose)
            if sense_odometry(i, t, pose):
                self._command_platform(i, t, run)
            sense_wheel(i, t, pose)
            if sense_tracker is not None:
                sense_tracker(i, t, pose)
            for sense_extra in sense_extras:  # [sensors] extra, in order
                sense_extra(i, t, pose)
            estimate = estimate_pose(t)  # estimate
            if estimator_failed:  # an estimator broke: its trials fail, the others go on
                self._fail(take_failures(), i, t, source="estimator")
            # compose: x̂E = pose ∘ (arm offset + x̂H), and the heading's cos, sin
            compose_rows(estimate, height, reading, arm_base, cos, sin, ee, False)
            force = render(ee)  # render
            # protect (the true end-effector's force, where rendered, gets the same slew)
            if true_render is not None:
                protect_true(true_render(ee_true), age)
            if track_age:
                np.subtract(t, odometry_time, out=age)
            protect(force, age)
            # command: the device renders the force in its own frame, as it believes it is
            # turned, R(−ψ̂) F; the hand follows the operator's script
            rotate_back_rows(force, cos, sin, arm_ctrl)
            hand_ctrl[:] = script.hand_target(i)
            heading = script.heading_target()
            if heading is not None:
                self.yaw_reference = heading
            record(i, script)  # record
            self._step(i + 1, t + dt)  # step
            if reduce(warnings, axis=None):  # MuJoCo resets a warned simulation by itself
                self._check(i + 1, t + dt)

        return tick

    def _command_platform(self, i: int, t: float, run: _Run) -> None:
        """Every TM, on the odometry's sample: each trial's platform controller commands
        the platform (its loop closes on the arm and the odometry)."""
        self.controllers.command(
            self.encoders.reading, self.odometry.held, self.yaw_reference, self.platform_ctrl
        )
        self._check(i, t)
        every = self.odometry.every
        if run.bar is not None and i % (100 * every) == 0:
            run.bar.update(min(100 * every, self.nticks - run.bar.n))

    def _check(self, tick: int, t: float) -> None:
        """Mark the trials whose state diverged (or that MuJoCo warned about)."""
        self._fail(divergence_causes(self.qpos, self.qvel, self.batch.warning), tick, t)

    def _trace(self, recorder: Recorder, time_s, odometry_update, wall_time: float) -> Trace:
        """The trace of a finished run (failed trials' later data blanked)."""
        rec = blanked_series(recorder.rec, self._failures, 0, self.wall_point, self.normal)
        frames, reducer = recorder.frames, recorder.reducer
        return self._trace_of(
            rec,
            time_s,
            odometry_update,
            wall_time=wall_time,
            frames=None if frames is None else frames.finish(),
            metrics=None if reducer is None else without_failed(reducer.finish(), self._failures),
        )

    def _trace_of(
        self, rec: dict, time_s, odometry_update, wall_time=0.0, frames=None, metrics=None
    ) -> Trace:
        """A trace of this run's trials with the series ``rec`` over ``time_s``."""
        return Trace(
            scenarios=self.scenarios,
            time_s=time_s,
            odometry_update=odometry_update,
            phase_names=self.operator.phases,
            wall_point=self.wall_point,
            wall_normal=self.normal,
            gain=self.estimators.gain.copy(),
            ground_truth=self.ground_truth.copy(),
            wall_time_s=wall_time,
            model_path=self.model_path,
            frames=frames,
            metrics=metrics,
            failures=tuple(self._failures),
            fault_plan=self.fault_plan,
            environment=self.environment,
            **rec,
        )

    def run_floor(self, controls: np.ndarray | None = None) -> float:
        """Wall time [s] of the bare-physics floor: the same batch stepped, tick by tick,
        with the same number of physics steps, and no sensing, estimation or control.

        Without ``controls`` they stay at their initial values: no force, platform servos
        at rest, the operator's servos holding the hand where it starts (a position
        servo's "zero control"): the batch at rest, whose solver has less to do than in
        motion. With ``controls`` (T, nsim, nu), those of a run (:meth:`run_controls`),
        each tick's are copied in before its step: the physics of the closed loop's own
        motion, with nothing else computed. The batch is reset afterwards by the next
        ``run``.

        Raises:
          ValueError: ``controls`` are not one row of controls per tick and trial.
        """
        return self.floor_steps(controls)(0, self.nticks)

    def floor_steps(self, controls: np.ndarray | None = None) -> Callable[[int, int], float]:
        """The floor of :meth:`run_floor` in parts: from a reset, ``steps(start, stop)``
        steps ticks ``start`` to ``stop`` (in order, each once) and returns their wall
        time [s], so that it can be timed between the chunks of another run."""
        expected = (self.nticks, *self.ctrl.shape)
        if controls is not None and controls.shape != expected:
            raise ValueError(f"controls of shape {controls.shape}: expected {expected}")
        self._reset()
        substeps, stage = self.timing.substeps_per_tick, mujoco.mjtStage.mjSTAGE_VEL
        step, ctrl = self.batch.step, self.ctrl

        def steps(start: int, stop: int) -> float:
            started = time.perf_counter()
            with mujoco_warnings_captured():
                if controls is None:
                    for _ in range(start, stop):
                        step(nstep=substeps, stage=stage)
                else:
                    for row in controls[start:stop]:
                        ctrl[:] = row
                        step(nstep=substeps, stage=stage)
            return time.perf_counter() - started

        return steps

    def run_controls(self, metrics: bool = False) -> np.ndarray:
        """The controls of every tick of a run (no series; the metrics reduced only with
        ``metrics``), (T, nsim, nu): what each physics step applied, for
        :meth:`run_floor`. A run whose trials all complete is the same with any tick (the
        compiled tick is bit-identical to the Python one), so these are the controls of
        any run of this batch."""
        tape = _ControlTape(self.batch, self.ctrl, self.nticks)
        batch, self.batch = self.batch, tape
        try:
            self.run(keep=(), metrics=metrics)
        finally:
            self.batch = batch
        return tape.controls

    def frame_recorder(self, display_rate_hz: float) -> FrameRecorder:
        ticks = display_ticks(self.nticks, self.timing.haptic_period_s, display_rate_hz)
        return FrameRecorder(self.batch, ticks, self.timing.haptic_period_s)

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
            self._step_failed(error, tick, t)

    def _step_failed(self, error: mujoco.batch.SimulationError, tick: int, t: float) -> None:
        """Those trials kept their previous state; the others completed the step."""
        message = " ".join(str(error).split())
        self._fail({int(k): f"MuJoCo error: {message}" for k in error.ids}, tick, t)

    def _fail(self, causes: dict[int, str], tick: int, t: float, source: str = "physics") -> None:
        """Mark newly failed trials, park them (reset, zero controls, no more steps)."""
        new = [k for k in sorted(causes) if self._active[k]]
        if not new:
            return
        for k in new:
            self._failures.append(Failure(k, tick, float(t), causes[k], source))
        self._active[new] = False
        self.batch.reset(ids=np.array(new))  # a finite, quiet state that is never stepped
        self.ctrl[new] = 0.0
        if not self._active.any():
            first = self._failures[0]
            if first.source == "estimator":  # the estimator's own one-line message
                raise EstimatorError(first.cause)
            raise SimulationError(first.message(self.scenarios[first.trial].name))
        self._active_ids = np.flatnonzero(self._active)


class _ControlTape:
    """A batch that keeps the controls of each step it takes (``ClosedLoop.run_controls``);
    everything else is the batch's own."""

    def __init__(self, batch: mujoco.batch.Batch, ctrl: np.ndarray, nticks: int):
        self._batch, self._ctrl, self._steps = batch, ctrl, 0
        self.controls = np.zeros((nticks, *ctrl.shape))

    def step(self, **options) -> None:
        self.controls[self._steps] = self._ctrl
        self._steps += 1
        self._batch.step(**options)

    def __getattr__(self, name: str):
        return getattr(self._batch, name)


def _check_run_options(keep, display_rate_hz: float | None) -> None:
    if keep is not None:
        unknown = set(keep) - set(TRACE_FIELDS)
        if unknown:
            raise ValueError(f"keep: unknown series {sorted(unknown)}; valid: {TRACE_FIELDS}")
    if display_rate_hz is not None:
        check_display_rate(display_rate_hz)


@dataclasses.dataclass
class _Run:
    """What one run carries from tick to tick."""

    time_s: np.ndarray  # every tick's instant, (T,)
    odometry_update: np.ndarray  # whether the odometry samples at each tick, (T,)
    encoders: Sensor  # the encoders (with the fault plan's spikes)
    odometry: Sensor  # the odometry (through the fault plan)
    tracked: bool  # whether the tracker is on
    recorder: Recorder
    script: ScriptBlocks
    bar: Any  # the progress bar, or None
    cos: np.ndarray  # the estimated heading's cos and sin, (nsim,)
    sin: np.ndarray
    height: float
    arm_base: np.ndarray
    track_age: bool  # whether the odometry's age is needed (fade, or recorded)
    ee_true: np.ndarray  # the true end-effector, a view
    warning_counts: np.ndarray  # MuJoCo's warning counters, a view


# Where the flat wall's body goes when an environment replaces it [m].
_PARKED_WALL = np.array([0.0, 0.0, -50.0])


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
