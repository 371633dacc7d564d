"""The whole closed loop, linearised from the MuJoCo model: its exact boundary.

The 1-DoF model of :mod:`mhi_mujoco.analysis.sampled_data` reduces the device, the hand
and the platform to one mass and one damper along the wall's normal. This module keeps
all of them: the closed loop of one haptic tick of the physics (the MJCF model as a
trial runs it, its integrator and step), the encoders' sample at the tick, the
estimated pose, the wall's force law and its zero-order hold, linearised at the
contact's operating point.

One tick. With the state x = (q, q̇) in MuJoCo's tangent space (2 nv), the physics of
one tick with the device's command u held over it is, to first order,

    x(i+1) = A x(i) + B u(i)          (A, B: centred finite differences, :func:`transition`)

and the wall (:mod:`mhi_mujoco.rendering.wall`) renders from the sample x(i):

    Δ(i) = nᵀ(x̂E(i) − p_wall),   F(i) = −(K Δ(i) + B_ve (Δ(i) − Δ(i−1))/T) n,
    u(i) = R(−ψ̂(i)) F(i)          (the device renders in its own frame),

its law read from the scenario's registered renderer itself, by finite differences of
its ``render`` (:func:`wall_law`: one implementation of the law),

with x̂E = pose ∘ (arm offset + x̂H) and ψ̂ the estimated heading. The estimator here is
the exact pose (the oracle's law; the others' linear laws sit on the odometry's slow,
quantized samples, which the contact's modes barely move: the platform weighs 150 kg).
The closed loop is z(i+1) = M(K) z(i), z = (x, Δ(i−1)); its spectral radius ρ(K)
against 1 is the loop's stability, ln ρ/T its growth rate [1/s] (the envelope's, as
the stability measure reads it: :func:`mhi_mujoco.loop.metrics.stretch_stability_rows`)
and arg λ/(2πT) its frequency.

The operating point is the contact's during the script's hold, from a run of the
scenario itself (the oracle, a stiffness of half the coupled bound so that it settles):
the platform's pose, the arm's configuration (which the platform's controller keeps
near the workspace centre whatever the stiffness), the hand's reference and the force.
The platform is free: its servos' damping is in A, its controller's command (every TM,
closed on the arm) is held, so that the platform's position is neutral (the arm
carries it without moving the end-effector: no force acts on it). Those modes keep
eigenvalues at 1 for every K; :func:`contact_eigenvalues` leaves them out.

The 1-DoF reduction beside it (:func:`reduced_1dof`): the effective mass along n,
1/(nᵀ J M⁻¹ Jᵀ n), and the device's damping along n, nᵀ J⁻ᵀ D J⁻¹ n (D the arm joints'
damping, J the end-effector's translational Jacobian over the arm's joints), plus the
hand's damping and stiffness.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import mujoco
import numpy as np
import scipy.optimize

from mhi_mujoco.analysis.sampled_data import exact_kmax
from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.pose import compose
from mhi_mujoco.loop.batch import set_trial_parameters
from mhi_mujoco.loop.engine import simulate
from mhi_mujoco.loop.scenario import Scenario
from mhi_mujoco.physics.integrators import INTEGRATOR_ENUM
from mhi_mujoco.physics.model import MhiLayout, scenario_model
from mhi_mujoco.rendering.base import RENDERER

# Finite-difference step of mjd_transitionFD (centred): the state's and the command's.
FD_EPS = 1e-6
# An eigenvalue this close to 1 is a neutral mode of the free platform (see the module
# docstring), not the contact's: growth rates below 1e-3 /s are not read as the loop's.
NEUTRAL_TOL = 1e-6
# The scan of the boundary: from _SCAN_FROM to _SCAN_TO times the 1-DoF stiffness scale
# 2(b + |B_ve|)/T, in steps of _SCAN_STEP, then a root of ρ(K) − 1 between the first
# pair that brackets it.
_SCAN_FROM, _SCAN_TO, _SCAN_STEP = 0.05, 8.0, 1.02
# The reference the zwidth tables name in their ``exact_reference`` column.
FULL_MODEL = "full model, linearised (platform free, exact pose)"
ONE_DOF = "1-DoF (effective mass and damping along the normal)"


@dataclasses.dataclass(frozen=True)
class OperatingPoint:
    """The contact's state during the script's hold.

    Attributes:
      pose: the platform's (x, y, ψ) [m, m, rad].
      arm_q: the arm's joint angles, (3,) [rad].
      reference: the hand's reference (its servo's set point), (3,) [m].
      force_n: the force's magnitude along −n [N].
    """

    pose: np.ndarray
    arm_q: np.ndarray
    reference: np.ndarray
    force_n: float


@dataclasses.dataclass(frozen=True)
class LinearLoop:
    """The closed loop of one haptic tick, as a function of the wall's stiffness.

    z(i+1) = M(K) z(i), z = (x, Δ(i−1)), x the model's state in its tangent space.

    Attributes:
      a: one tick of the physics with the command held, (nx, nx).
      b: the device's command (the arm actuators') into it, (nx, 3).
      estimate: x̂E's rows, dx̂E = estimate · dx, (3, nx).
      normal: the wall's inward normal n, (3,).
      heading: the estimated heading, dψ̂ = heading · dx, (nx,).
      rotation: R(ψ) at the operating point: u = R(ψ̂)ᵀ F, (3, 3).
      turn: ∂u/∂ψ̂ at the operating point: the held force turned, (3,) [N/rad].
      wall: the renderer's law at stiffness K, linearised (:func:`wall_law`): ∂F/∂x̂E
        (3, 3) and ∂F/∂Δ(i−1) (3,).
      period_s: T, the haptic tick [s].
    """

    a: np.ndarray
    b: np.ndarray
    estimate: np.ndarray
    normal: np.ndarray
    heading: np.ndarray
    rotation: np.ndarray
    turn: np.ndarray
    wall: Callable[[float], tuple[np.ndarray, np.ndarray]]
    period_s: float

    def matrix(self, stiffness_n_per_m: float) -> np.ndarray:
        """M(K), (nx + 1, nx + 1): the renderer's law closed on A, B."""
        nx = len(self.a)
        by_estimate, by_last = self.wall(stiffness_n_per_m)
        out = np.zeros((nx + 1, nx + 1))
        # u = R(ψ)ᵀ (∂F/∂x̂E · dx̂E + ∂F/∂Δ(i−1) · dΔ(i−1)) + turn · dψ̂
        gain = self.rotation.T @ by_estimate @ self.estimate + np.outer(self.turn, self.heading)
        out[:nx, :nx] = self.a + self.b @ gain
        out[:nx, nx] = self.b @ (self.rotation.T @ by_last)
        out[nx, :nx] = self.normal @ self.estimate
        return out

    def eigenvalues(self, stiffness_n_per_m: float) -> np.ndarray:
        """The contact's eigenvalues of M(K) (:func:`contact_eigenvalues`)."""
        return contact_eigenvalues(np.linalg.eigvals(self.matrix(stiffness_n_per_m)))

    def spectral_radius(self, stiffness_n_per_m: float) -> float:
        """ρ(K) over the contact's eigenvalues: < 1 stable."""
        return float(np.abs(self.eigenvalues(stiffness_n_per_m)).max())

    def growth_rate_per_s(self, stiffness_n_per_m: float) -> float:
        """ln ρ(K)/T [1/s]: the envelope's growth rate of the least damped mode."""
        return math.log(self.spectral_radius(stiffness_n_per_m)) / self.period_s

    def frequency_hz(self, stiffness_n_per_m: float) -> float:
        """The least damped mode's frequency, |arg λ|/(2πT) [Hz]."""
        values = self.eigenvalues(stiffness_n_per_m)
        dominant = values[np.argmax(np.abs(values))]
        return float(abs(np.angle(dominant)) / (2.0 * math.pi * self.period_s))

    def boundary(self, scale_n_per_m: float) -> float:
        """The smallest stiffness at which ρ(K) reaches 1 [N/m] (inf if none up to
        _SCAN_TO × ``scale_n_per_m``, or up to the largest stiffness a scenario takes).

        Args:
          scale_n_per_m: the stiffness the scan is scaled by (the 1-DoF 2(b + |B|)/T).
        """
        grid = scale_n_per_m * _SCAN_STEP ** np.arange(
            math.log(_SCAN_FROM) / math.log(_SCAN_STEP),
            math.log(_SCAN_TO) / math.log(_SCAN_STEP),
        )
        excess = []
        for k in grid:
            try:
                excess.append(self.spectral_radius(k) - 1.0)
            except ScenarioError:  # beyond the wall's range (wall.stiffness_n_per_mm)
                break
        for i in range(1, len(excess)):
            if excess[i - 1] < 0.0 <= excess[i]:
                return float(
                    scipy.optimize.brentq(
                        lambda k: self.spectral_radius(k) - 1.0, grid[i - 1], grid[i], xtol=1e-9
                    )
                )
        return math.inf


# The finite-difference step of the renderer's law [m].
WALL_EPS = 1e-7


def wall_law(
    scenario: Scenario, stiffness_n_per_m: float, estimate: np.ndarray, force_n: float
) -> tuple[np.ndarray, np.ndarray]:
    """The scenario's renderer, made through its registry as the engine makes it, at
    stiffness K, linearised by centred finite differences of its ``render`` at the
    operating point: ∂F/∂x̂E (3, 3) and ∂F/∂Δ(i−1) (3,), the latter through the
    penetration its ``reset`` remembers (the wall's damper's memory).

    The wall is placed where the renderer gives the held force: |F|/K inside x̂E along n.

    Args:
      scenario: the trial's scenario (its renderer, wall normal and damping, TH).
      stiffness_n_per_m: K [N/m].
      estimate: x̂E at the operating point, (3,) [m].
      force_n: |F| there [N].
    """
    k = float(stiffness_n_per_m)
    trial = dataclasses.replace(
        scenario, wall=dataclasses.replace(scenario.wall, stiffness_n_per_mm=k / 1e3)
    )
    normal = np.asarray(trial.wall.normal, dtype=float)
    name = trial.renderer_name()
    context = RENDERER.context_of(
        name,
        (trial,),
        period_s=trial.timing.haptic_period_s,
        wall_point=(estimate - force_n / k * normal)[None],
        normal=normal[None],
        environment=None,
    )
    renderer = RENDERER.build(name, context)  # the loop's own path, contract checked

    def force(at: np.ndarray, last: np.ndarray) -> np.ndarray:
        renderer.reset(last[None])
        return np.array(renderer.render(at[None])[0], dtype=float)

    step = WALL_EPS * np.eye(3)
    by_estimate = np.column_stack(
        [
            (force(estimate + d, estimate) - force(estimate - d, estimate)) / (2 * WALL_EPS)
            for d in step
        ]
    )
    shift = WALL_EPS * normal  # moves the remembered penetration by WALL_EPS
    by_last = (force(estimate, estimate + shift) - force(estimate, estimate - shift)) / (
        2 * WALL_EPS
    )
    return by_estimate, by_last


def contact_eigenvalues(values: np.ndarray) -> np.ndarray:
    """The eigenvalues of a closed-loop matrix less the free platform's neutral ones
    (within NEUTRAL_TOL of 1) and the shift register's (0)."""
    keep = (np.abs(values - 1.0) > NEUTRAL_TOL) & (np.abs(values) > 1e-12)
    return values[keep]


def trial_model(scenario: Scenario) -> tuple[mujoco.MjModel, MhiLayout]:
    """The compiled model of one trial as the engine runs it: the scenario's MJCF, its
    step and integrator, the hand's and the device's parameters
    (:func:`mhi_mujoco.loop.batch.set_trial_parameters`)."""
    model = scenario_model(scenario)
    layout = MhiLayout.of(model)
    model.opt.timestep = scenario.timing.physics_timestep_s
    model.opt.integrator = INTEGRATOR_ENUM[scenario.timing.physics_integrator]
    set_trial_parameters(lambda name: getattr(model, name)[None], model, layout, [scenario])
    data = mujoco.MjData(model)
    mujoco.mj_setConst(model, data)
    return model, layout


def _operating_scenario(scenario: Scenario) -> Scenario:
    """The scenario whose hold gives the operating point: the oracle, at half the
    coupled bound's stiffness (stable with a margin, so that the press's ring settles)."""
    model, layout = trial_model(scenario)
    device = reduced_1dof(model, layout, scenario.wall.normal, _centre(layout))[1]
    b = device + scenario.operator.arm_damping_n_s_per_m
    stiffness = min(scenario.wall.stiffness_n_per_m, b / scenario.timing.haptic_period_s)
    return dataclasses.replace(
        scenario,
        estimator=dataclasses.replace(scenario.estimator, name="oracle", params={}),
        wall=dataclasses.replace(scenario.wall, stiffness_n_per_mm=stiffness / 1e3),
    )


def _centre(layout: MhiLayout) -> np.ndarray:
    return np.zeros(len(layout.arm_dofs))


def operating_point(scenario: Scenario) -> OperatingPoint:
    """The contact's operating point: the means over the second half of the script's
    holds of a run of :func:`_operating_scenario` (one trial).

    Raises:
      ScenarioError: the script has no hold in contact with the wall.
    """
    run = _operating_scenario(scenario)
    trace = simulate(
        [run], nthread=1, keep=("platform_true", "arm_measured", "reference", "force", "phase")
    )
    assert trace.phase is not None and trace.force is not None
    assert trace.platform_true is not None and trace.arm_measured is not None
    assert trace.reference is not None
    names = trace.phase_names
    holding = trace.phase[0] == names.index("hold") if "hold" in names else None
    force = np.linalg.norm(trace.force[0], axis=1)
    if holding is None or not (holding & (force > 0)).any():
        raise ScenarioError(
            f"scenario {scenario.name!r}: operator.phases = {list(names[:-1])}: the full "
            "model's boundary needs a 'hold' against the wall"
        )
    ticks = np.flatnonzero(holding)
    settled = ticks[len(ticks) // 2 :]
    model, layout = trial_model(run)
    arm = trace.arm_measured[0, settled].mean(axis=0)
    return OperatingPoint(
        pose=trace.platform_true[0, settled].mean(axis=0),
        arm_q=_arm_configuration(model, layout, arm),
        reference=trace.reference[0, settled].mean(axis=0),
        force_n=float(force[settled].mean()),
    )


def _arm_configuration(model: mujoco.MjModel, layout: MhiLayout, ee_in_base: np.ndarray):
    """The arm's joint angles that put the end-effector at ``ee_in_base`` in the device's
    frame (Newton's method on the sensor ``ee_in_arm_base``), (3,) [rad]."""
    data = mujoco.MjData(model)
    dofs, qadr = layout.arm_dofs, model.jnt_qposadr[model.dof_jntid[layout.arm_dofs]]
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "ee")
    jacp = np.zeros((3, model.nv))
    for _ in range(50):
        mujoco.mj_forward(model, data)
        error = ee_in_base - data.sensordata[layout.ee_in_arm_base]
        if np.abs(error).max() < 1e-12:
            break
        mujoco.mj_jacSite(model, data, jacp, None, site)
        # The platform is at rest at the origin here: world and device axes agree.
        data.qpos[qadr] += np.linalg.solve(jacp[:, dofs], error)
    return data.qpos[qadr].copy()


def _state_at(
    model: mujoco.MjModel, layout: MhiLayout, point: OperatingPoint, normal: np.ndarray
) -> mujoco.MjData:
    """The operating point as a state at rest, the hand's servo at its reference and the
    device rendering the held force R(−ψ)(−|F| n)."""
    data = mujoco.MjData(model)
    data.qpos[layout.platform_qpos] = point.pose
    data.qpos[model.jnt_qposadr[model.dof_jntid[layout.arm_dofs]]] = point.arm_q
    data.qvel[:] = 0.0
    data.ctrl[layout.hand_actuators] = point.reference
    psi = float(point.pose[2])
    force = -point.force_n * np.asarray(normal, dtype=float)
    cos, sin = math.cos(psi), math.sin(psi)
    data.ctrl[layout.arm_actuators] = [
        cos * force[0] + sin * force[1],
        -sin * force[0] + cos * force[1],
        force[2],
    ]
    mujoco.mj_forward(model, data)
    return data


def transition(
    model: mujoco.MjModel, data: mujoco.MjData, actuators: np.ndarray, steps: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centred finite differences of ``steps`` physics steps (one haptic tick) at
    ``data``'s state, the command held: (A, B, C) of dx' = A dx + B du, dy = C dx.

    mujoco.mjd_transitionFD's matrices, for every integrator (it refuses RK4, the
    tick's default): x = (q, q̇) in the tangent space (mj_integratePos,
    mj_differentiatePos), u the ``actuators``' controls, y the sensors at the tick's
    start (where the encoders sample). Each column costs two ticks.

    Returns:
      A (2nv, 2nv), B (2nv, len(actuators)), C (nsensordata, 2nv).
    """
    if model.na:
        raise ScenarioError("the linearisation handles models without actuator activations")
    nv = model.nv
    qpos, qvel, ctrl = data.qpos.copy(), data.qvel.copy(), data.ctrl.copy()
    work = mujoco.MjData(model)

    def tick(dx: np.ndarray, du: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        work.qpos[:] = qpos
        mujoco.mj_integratePos(model, work.qpos, dx[:nv], 1.0)
        work.qvel[:] = qvel + dx[nv:]
        work.ctrl[:] = ctrl
        work.ctrl[actuators] += du
        work.time = data.time
        mujoco.mj_forward(model, work)
        sensors = work.sensordata.copy()
        for _ in range(steps):
            mujoco.mj_step(model, work)
        state = np.empty(2 * nv)
        mujoco.mj_differentiatePos(model, state[:nv], 1.0, qpos, work.qpos)
        state[nv:] = work.qvel
        return state, sensors

    none_x, none_u = np.zeros(2 * nv), np.zeros(len(actuators))
    a = np.empty((2 * nv, 2 * nv))
    c = np.empty((model.nsensordata, 2 * nv))
    for j in range(2 * nv):
        dx = none_x.copy()
        dx[j] = FD_EPS
        (up, y_up), (down, y_down) = tick(dx, none_u), tick(-dx, none_u)
        a[:, j], c[:, j] = (up - down) / (2 * FD_EPS), (y_up - y_down) / (2 * FD_EPS)
    b = np.empty((2 * nv, len(actuators)))
    for j in range(len(actuators)):
        du = none_u.copy()
        du[j] = FD_EPS
        b[:, j] = (tick(none_x, du)[0] - tick(none_x, -du)[0]) / (2 * FD_EPS)
    return a, b, c


def linearise(
    scenario: Scenario, point: OperatingPoint | None = None, platform_locked: bool = False
) -> LinearLoop:
    """The scenario's closed loop of one haptic tick at its operating point.

    Args:
      scenario: the trial's scenario (its wall's normal, damping and tick; its
        stiffness is M(K)'s argument).
      point: the operating point (None: :func:`operating_point`).
      platform_locked: hold the platform's pose fixed (its rows and columns left
        out): how much the platform's motion moves the boundary.
    """
    if point is None:
        point = operating_point(scenario)
    model, layout = trial_model(scenario)
    timing = scenario.timing
    if not math.isclose(
        timing.physics_timestep_s * timing.substeps_per_tick, timing.haptic_period_s
    ):
        raise ScenarioError("timing: the physics steps must make up one haptic tick")
    data = _state_at(model, layout, point, scenario.wall.normal)
    nv = model.nv
    a, b, c = transition(model, data, layout.arm_actuators, timing.substeps_per_tick)
    normal = np.asarray(scenario.wall.normal, dtype=float)
    platform_dofs = _platform_dofs(model, layout)
    psi = float(point.pose[2])
    cos, sin = math.cos(psi), math.sin(psi)
    rot = np.array([[cos, -sin, 0.0], [sin, cos, 0.0], [0.0, 0.0, 1.0]])
    turn_rot = np.array([[-sin, -cos, 0.0], [cos, -sin, 0.0], [0.0, 0.0, 0.0]])  # dR/dψ
    # x̂E = p + R(ψ)(offset + x̂H): the pose exact, x̂H the encoders' reading (the sensor).
    local = layout.arm_base_in_platform + data.sensordata[layout.ee_in_arm_base]
    ee_rows = rot @ c[layout.ee_in_arm_base]  # R dx̂H, (3, nx)
    ee_rows[:2, platform_dofs[:2]] += np.eye(2)
    ee_rows[:, platform_dofs[2]] += turn_rot @ local
    heading = np.zeros(2 * nv)
    heading[platform_dofs[2]] = 1.0
    force = -point.force_n * normal  # F at the operating point, world frame
    at = compose(point.pose[None], layout.platform_height_m, local[None])[0]  # x̂E
    loop = LinearLoop(
        a=a,
        b=b,
        estimate=ee_rows,
        normal=normal,
        heading=heading,
        rotation=rot,
        turn=turn_rot.T @ force,
        wall=lambda k: wall_law(scenario, k, at, point.force_n),
        period_s=timing.haptic_period_s,
    )
    return _locked(loop, platform_dofs, nv) if platform_locked else loop


def _platform_dofs(model: mujoco.MjModel, layout: MhiLayout) -> np.ndarray:
    """The tangent-space indices of platform_x, platform_y, platform_yaw, (3,)."""
    joints = [int(np.flatnonzero(model.jnt_qposadr == adr)[0]) for adr in layout.platform_qpos]
    return model.jnt_dofadr[joints]


def _locked(loop: LinearLoop, platform_dofs: np.ndarray, nv: int) -> LinearLoop:
    """The loop with the platform's pose and velocity held at the operating point."""
    keep = np.setdiff1d(np.arange(len(loop.a)), np.concatenate([platform_dofs, platform_dofs + nv]))
    return dataclasses.replace(
        loop,
        a=loop.a[np.ix_(keep, keep)],
        b=loop.b[keep],
        estimate=loop.estimate[:, keep],
        heading=loop.heading[keep],
    )


def reduced_1dof(
    model: mujoco.MjModel, layout: MhiLayout, normal: np.ndarray, arm_q: np.ndarray
) -> tuple[float, float]:
    """The 1-DoF reduction along the wall's normal n at the arm's configuration ``arm_q``
    with the platform held: the effective mass 1/(nᵀ J M⁻¹ Jᵀ n) [kg] (the hand, welded
    to the end-effector, included) and the device's damping nᵀ J⁻ᵀ D J⁻¹ n [N·s/m]."""
    data = mujoco.MjData(model)
    data.qpos[model.jnt_qposadr[model.dof_jntid[layout.arm_dofs]]] = arm_q
    mujoco.mj_forward(model, data)
    mass_matrix = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass_matrix)
    jacobian = np.zeros((3, model.nv))
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "ee")
    mujoco.mj_jacSite(model, data, jacobian, None, site)
    dofs = layout.arm_dofs
    n = np.asarray(normal, dtype=float)
    along = jacobian[:, dofs].T @ n  # Jᵀn, (3,)
    mass = float(1.0 / (along @ np.linalg.solve(mass_matrix[np.ix_(dofs, dofs)], along)))
    joint_rate = np.linalg.solve(jacobian[:, dofs], n)  # J⁻¹n: the joints' rates per m/s
    damping = float(joint_rate @ (model.dof_damping[dofs] * joint_rate))
    return mass, damping


@dataclasses.dataclass(frozen=True)
class ExactBoundary:
    """The exact boundaries of one scenario and rendered damping, side by side [N/m].

    Attributes:
      full: the full model's (:class:`LinearLoop`), platform free.
      locked: the same with the platform held.
      one_dof: the 1-DoF reduction's (:func:`exact_kmax` with ``mass_kg`` and
        ``damping_n_s_per_m``: device along n + hand).
      mass_kg, damping_n_s_per_m: the reduction's m and b.
      frequency_hz: the full model's least damped mode at its boundary [Hz].
    """

    full: float
    locked: float
    one_dof: float
    mass_kg: float
    damping_n_s_per_m: float
    frequency_hz: float


def exact_boundary(scenario: Scenario, point: OperatingPoint | None = None) -> ExactBoundary:
    """The full model's boundary beside the platform-locked one and the 1-DoF
    reduction's, for the scenario's rendered damping (its stiffness is not read)."""
    if point is None:
        point = operating_point(scenario)
    model, layout = trial_model(scenario)
    mass, device = reduced_1dof(model, layout, scenario.wall.normal, point.arm_q)
    b = device + scenario.operator.arm_damping_n_s_per_m
    damping = scenario.wall.damping_n_s_per_m
    period = scenario.timing.haptic_period_s
    one_dof = float(
        exact_kmax(
            mass,
            b,
            period,
            hand_stiffness_n_per_m=scenario.operator.arm_stiffness_n_per_m,
            virtual_damping_n_s_per_m=damping,
        )
    )
    scale = 2.0 * (b + abs(damping)) / period
    loop = linearise(scenario, point)
    full = loop.boundary(scale)
    return ExactBoundary(
        full=full,
        locked=linearise(scenario, point, platform_locked=True).boundary(scale),
        one_dof=one_dof,
        mass_kg=mass,
        damping_n_s_per_m=b,
        frequency_hz=loop.frequency_hz(full) if math.isfinite(full) else math.nan,
    )
