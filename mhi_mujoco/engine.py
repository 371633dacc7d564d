"""The multirate closed loop, run for N trials at once on ``mujoco.batch.Batch``.

One haptic tick (every TH) is: read the encoders, advance the estimator with the
held odometry, compose x̂E, render the wall, command the arm, advance the operator's
script, record, and one ``batch.step(nstep=TH/dt)``. Every TM the odometry is
sampled and the platform controller runs. All of it is numpy over the trial axis.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence

import mujoco
import mujoco.batch
import numpy as np

from mhi_mujoco.errors import ScenarioError, SimulationError
from mhi_mujoco.estimators import EstimatorBank
from mhi_mujoco.model import MhiLayout, load_model, resolve_model_path
from mhi_mujoco.operator import ScriptedOperator
from mhi_mujoco.platform import platform_command
from mhi_mujoco.pose import compose, rotate_z
from mhi_mujoco.scenario import Scenario
from mhi_mujoco.sensors import Odometry, encoder_reading
from mhi_mujoco.smoother import smoother_gain
from mhi_mujoco.trace import Trace
from mhi_mujoco.wall import penetration, wall_force

# Fields every trial of one batch must share: they fix the model, the clock and the
# sizes of the arrays.
_SHARED = ("model", "duration_s", "timing", "sensing", "source_dir")

# MuJoCo's warning names by index (mjWARN_BADQACC -> BADQACC), for messages.
_WARNINGS = tuple(
    name.removeprefix("mjWARN_")
    for name, value in sorted(mujoco.mjtWarning.__members__.items(), key=lambda kv: int(kv[1]))
    if name != "mjNWARNING"
)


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


def _column(scenarios: Sequence[Scenario], get) -> np.ndarray:
    return np.array([get(s) for s in scenarios], dtype=float)


def simulate(scenarios: Sequence[Scenario], *, nthread: int = 0, progress: bool = False) -> Trace:
    """Run every scenario as one trial of a single batch and record the trace.

    Args:
      scenarios: one per trial; they must share model, duration, timing and sensing
        (vary the rest with ``dataclasses.replace``).
      nthread: batch threads (0: all cores).
      progress: show a progress bar on stderr.

    Raises:
      ScenarioError: trials that cannot share a batch, or an invalid smoother gain.
      ModelError: a missing or incomplete model.
      SimulationError: a trial diverged (NaN/Inf state or a MuJoCo warning).
    """
    scenarios = tuple(scenarios)
    _check_shared(scenarios)
    first = scenarios[0]
    nsim, timing, sensing = len(scenarios), first.timing, first.sensing
    model = load_model(resolve_model_path(first.model, first.source_dir))
    layout = MhiLayout.of(model)
    model.opt.timestep = timing.physics_timestep_s
    max_speed = _column(scenarios, lambda s: s.platform.max_speed_m_per_s)
    for k in layout.platform_actuators[:2]:
        model.actuator_ctrlrange[k] = (-max_speed.max(), max_speed.max())

    gain = np.array([trial_gain(s) for s in scenarios])
    bank = EstimatorBank([s.estimator.name for s in scenarios], gain)

    batch = mujoco.batch.Batch(model, nsim, nthread=nthread, persistent=True)
    arm_k = _column(scenarios, lambda s: s.operator.arm_stiffness_n_per_m)
    arm_b = _column(scenarios, lambda s: s.operator.arm_damping_n_s_per_m)
    gainprm, biasprm = batch.expand("actuator_gainprm"), batch.expand("actuator_biasprm")
    for k in layout.hand_actuators:
        gainprm[:, k, 0] = arm_k
        biasprm[:, k, 1] = -arm_k
        biasprm[:, k, 2] = -arm_b
    batch.expand("body_mass")[:, layout.hand_body] = _column(
        scenarios, lambda s: s.operator.hand_mass_kg
    )
    batch.set_const()

    qpos, ctrl = batch.bind("qpos"), batch.bind("ctrl")
    sensordata, warning = batch.bind("sensordata"), batch.warning
    platform_q = slice(layout.platform_qpos[0], layout.platform_qpos[0] + 3)
    start_pose = np.array([s.platform.start_pose for s in scenarios], dtype=float)
    qpos[:, platform_q] = start_pose
    normal = np.array([s.wall.normal for s in scenarios])
    batch.forward()
    ee0 = sensordata[:, layout.ee_world].copy()
    wall_point = ee0 + _column(scenarios, lambda s: s.wall.distance_m)[:, None] * normal
    mocap_pos, mocap_quat = batch.bind("mocap_pos"), batch.bind("mocap_quat")
    mocap_pos[:, layout.wall_mocap] = wall_point
    mocap_quat[:, layout.wall_mocap] = _wall_quat(normal)
    ctrl[:, layout.hand_actuators] = ee0
    batch.forward()

    seeds = np.array([s.seed for s in scenarios])
    nticks = timing.ticks(first.duration_s)
    m = timing.ticks_per_platform_tick
    odometry = Odometry(sensing, seeds, start_pose, nsamples=-(-nticks // m))
    bank.reset(odometry.held)
    operator = ScriptedOperator([s.operator for s in scenarios], normal, ee0, seeds)

    stiffness = _column(scenarios, lambda s: s.wall.stiffness_n_per_m)
    damping = _column(scenarios, lambda s: s.wall.damping_n_s_per_m)
    force_limit = _column(scenarios, lambda s: s.wall.force_limit_n)
    tracking_gain = _column(scenarios, lambda s: s.platform.tracking_gain_per_s)
    yaw_gain = _column(scenarios, lambda s: s.platform.yaw_gain_per_s)
    max_yaw_rate = _column(scenarios, lambda s: s.platform.max_yaw_rate_rad_per_s)
    feedforward = (arm_b / arm_k)[:, None]  # B_h / K_h [s]: the hand follows r + (B/K) ṙ
    arm_offset = layout.arm_base_in_platform
    dt_haptic = timing.haptic_period_s

    rec = {
        name: np.zeros((nsim, nticks, 3))
        for name in (
            "platform_true",
            "odometry",
            "estimate",
            "arm_measured",
            "ee_estimate",
            "ee_true",
            "force",
            "reference",
        )
    }
    depth_est, depth_true = np.zeros((nsim, nticks)), np.zeros((nsim, nticks))
    phase = np.zeros((nsim, nticks), dtype=np.int8)
    time_s = np.arange(nticks) * dt_haptic
    odometry_update = np.arange(nticks) % m == 0

    bar = _progress(nticks, first.name) if progress else None
    depth_prev = penetration(
        compose(
            odometry.held,
            layout.platform_height_m,
            arm_offset + sensordata[:, layout.ee_in_arm_base],
        ),
        wall_point,
        normal,
    )
    force_felt = np.zeros(nsim)
    started = time.perf_counter()
    for i in range(nticks):
        t = time_s[i]
        pose_true = qpos[:, platform_q].copy()
        arm = encoder_reading(sensordata[:, layout.ee_in_arm_base], sensing.encoder_quantum_m)
        if odometry_update[i]:
            held = odometry.sample(pose_true, t)
            ctrl[:, layout.platform_actuators] = platform_command(
                arm,
                layout.workspace_centre,
                held[:, 2],
                start_pose[:, 2],
                tracking_gain,
                yaw_gain,
                max_speed,
                max_yaw_rate,
            )
            _check_divergence(qpos, warning, t, scenarios)
            if bar is not None and i % (100 * m) == 0:
                bar.update(min(100 * m, nticks - i))
        estimate = bank.update(odometry.held)
        ee_estimate = compose(estimate, layout.platform_height_m, arm_offset + arm)
        depth = penetration(ee_estimate, wall_point, normal)
        force = wall_force(
            depth, (depth - depth_prev) / dt_haptic, normal, stiffness, damping, force_limit
        )
        depth_prev = depth
        # The device renders the force in its own frame, as it believes it is oriented.
        ctrl[:, layout.arm_actuators] = rotate_z(force, -estimate[:, 2])
        np.sqrt(np.einsum("ij,ij->i", force, force), out=force_felt)
        reference, reference_velocity = operator.update(t, force_felt)
        ctrl[:, layout.hand_actuators] = reference + feedforward * reference_velocity

        rec["platform_true"][:, i] = pose_true
        rec["odometry"][:, i] = odometry.held
        rec["estimate"][:, i] = estimate
        rec["arm_measured"][:, i] = arm
        rec["ee_estimate"][:, i] = ee_estimate
        rec["ee_true"][:, i] = sensordata[:, layout.ee_world]
        rec["force"][:, i] = force
        rec["reference"][:, i] = reference
        depth_est[:, i] = depth
        phase[:, i] = operator.phase

        try:
            batch.step(nstep=timing.substeps_per_tick, stage=mujoco.mjtStage.mjSTAGE_VEL)
        except mujoco.batch.SimulationError as error:
            trial = int(error.ids[0]) if len(getattr(error, "ids", ())) else 0
            raise SimulationError(
                f"trial {trial} ({scenarios[trial].name}) failed at t = {t:.3f} s: "
                f"{' '.join(str(error).split())}"
            ) from None
    _check_divergence(qpos, warning, time_s[-1] + dt_haptic, scenarios)
    wall_time = time.perf_counter() - started
    if bar is not None:
        bar.close()

    depth_true[:] = np.einsum("ntj,nj->nt", rec["ee_true"] - wall_point[:, None], normal)
    return Trace(
        scenarios=scenarios,
        time_s=time_s,
        odometry_update=odometry_update,
        depth_estimate=depth_est,
        depth_true=depth_true,
        phase=phase,
        phase_names=operator.phases,
        wall_point=wall_point,
        wall_normal=normal,
        gain=gain,
        wall_time_s=wall_time,
        **rec,
    )


def _check_divergence(
    qpos: np.ndarray, warning: np.ndarray, t: float, scenarios: Sequence[Scenario]
) -> None:
    """Raise SimulationError naming the first trial with a non-finite state or a warning."""
    bad_state = ~np.isfinite(qpos).all(axis=1)
    warned = warning[:, :, 0].any(axis=1)
    if not (bad_state.any() or warned.any()):
        return
    trial = int(np.flatnonzero(bad_state | warned)[0])
    if bad_state[trial]:
        cause = "NaN or Inf in the state"
    else:
        cause = "MuJoCo warning " + ", ".join(
            _WARNINGS[k] for k in np.flatnonzero(warning[trial, :, 0])
        )
    raise SimulationError(
        f"trial {trial} ({scenarios[trial].name}) diverged by t = {t:.3f} s: {cause}; "
        "try a smaller timing.physics_timestep_s or a softer wall"
    )


def _progress(total: int, label: str):
    from tqdm import tqdm

    return tqdm(total=total, desc=label, unit="tick", unit_scale=True, leave=False)


def replace_all(scenarios: Sequence[Scenario], **changes) -> list[Scenario]:
    """``dataclasses.replace`` on every scenario (a small helper for building batches)."""
    return [dataclasses.replace(s, **changes) for s in scenarios]
