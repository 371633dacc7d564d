"""The odometry's quantization limit cycle, predicted by a describing function.

With raw odometry a wall's force follows the platform's position through its quantum
δM: x̂E = Q(xM) + x̂H. While the hand presses and holds, the platform re-centres the
device and comes to rest; if it rests near one of the quantizer's thresholds, each
odometry step kicks the force by K·δM, the kick moves the hand and the arm, the
re-centring moves the platform back across the threshold, and the odometry toggles
between two values: a limit cycle whose size is set by δM, not by TM (Diolaiti,
Niemeyer, Barbagli & Salisbury, IEEE Trans. Robotics 22(2), 2006, Sec. IV, analyse
position quantization in a haptic loop with its describing function; Gelb & Vander
Velde 1968 for the method).

The loop, linearised along the wall's normal (the platform's x axis, as in
``wall_tap``), sampled every TM:

- the hand and end-effector, m ẍE = −b ẋE − k_h (xE − r) + F, with
  F = −K (u + xE − xM − w): u the held odometry, xE − xM the arm's reading (its
  encoders are fine: δH ≪ δM);
- the platform, M ẍM = kv (v_cmd − ẋM) − b_M ẋM − F (the device's reaction), with its
  velocity servo's gain kv, and v_cmd = k (xE − xM − c) from the arm's reading every TM,
  held;
- the odometry u = Q(xM(iTM)), held over TM.

Both held inputs make the loop exact in discrete time at TM (the force, updated every
TH ≪ the loop's periods, is taken as continuous). G(z), from u to xM, is linear; the
quantizer around a threshold is a relay of output ±δM/2, whose describing function is
N(A) = 2δM/(πA). A limit cycle needs 1 = N(A)·G(e^(jθ)): G real and positive at the
cycle's frequency θ/(2π TM), and its amplitude at the platform is A = 2δM·G/π. The
force and the penetration oscillate with the fundamental |T(e^(jθ))|·2δM/π of their
transfer functions T from u.

Which trials cycle is a static question. At rest the odometry's value u moves the
platform's rest point by −g·u, g = −G(1) = K (1/k_h − 1/(kv·k)) / (1 + K/(kv·k)): about
K/k_h (the hand's spring takes the wall's change of force and the re-centring follows
the hand), less the device's offset the servo needs against the device's reaction. The
rest point x0 − g·Q(x) of a quantized loop is then an equilibrium only if it falls in
its own quantum: the line x ↦ x meets the staircase x0 − g·Q(x), whose steps are g·δM
high and δM wide, in one cell in (1 + g) at most, so with rest points spread evenly a
trial has no equilibrium, and cycles, with probability g/(1 + g).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from mhi_mujoco.analysis.sampled_data import zero_order_hold
from mhi_mujoco.core.validation import require_non_negative, require_positive


@dataclasses.dataclass(frozen=True, kw_only=True)
class QuantizationLoop:
    """The linearised platform–arm–hand–wall loop of the module docstring.

    Attributes:
      stiffness_n_per_m: K, the wall [N/m].
      quantum_m: δM, the odometry's quantum [m].
      platform_period_s: TM [s].
      hand_mass_kg: m, the end-effector with the hand along the normal [kg].
      hand_damping_n_s_per_m: b, the hand's and the device's damping [N·s/m].
      hand_stiffness_n_per_m: k_h, the operator's arm [N/m].
      platform_mass_kg: M [kg].
      servo_gain_n_s_per_m: kv, the wheel servo's velocity gain [N·s/m].
      platform_damping_n_s_per_m: b_M, the platform's own damping [N·s/m].
      tracking_gain_per_s: k, the re-centring gain [1/s].
    """

    stiffness_n_per_m: float
    quantum_m: float
    platform_period_s: float
    hand_mass_kg: float
    hand_damping_n_s_per_m: float
    hand_stiffness_n_per_m: float
    platform_mass_kg: float
    servo_gain_n_s_per_m: float
    platform_damping_n_s_per_m: float
    tracking_gain_per_s: float

    def __post_init__(self) -> None:
        for name in ("stiffness_n_per_m", "quantum_m", "platform_period_s", "hand_mass_kg",
                     "platform_mass_kg"):  # fmt: skip
            require_positive(name, getattr(self, name))
        for name in ("hand_damping_n_s_per_m", "hand_stiffness_n_per_m",
                     "servo_gain_n_s_per_m", "platform_damping_n_s_per_m",
                     "tracking_gain_per_s"):  # fmt: skip
            require_non_negative(name, getattr(self, name))

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The loop at TM: x(i+1) = Φ x(i) + Γ u(i), x = (xE, ẋE, xM, ẋM) less its rest,
        closed through the re-centring; and C_arm, the arm's reading xE − xM."""
        m, b, kh = self.hand_mass_kg, self.hand_damping_n_s_per_m, self.hand_stiffness_n_per_m
        k = self.stiffness_n_per_m
        mp, kv, bp = (
            self.platform_mass_kg,
            self.servo_gain_n_s_per_m,
            self.platform_damping_n_s_per_m,
        )
        # ẋ = A x + B_u u + B_v v_cmd, with F = −K (u + xE − xM)
        a = np.array(
            [
                [0.0, 1.0, 0.0, 0.0],
                [-(kh + k) / m, -b / m, k / m, 0.0],
                [0.0, 0.0, 0.0, 1.0],
                [k / mp, 0.0, -k / mp, -(kv + bp) / mp],
            ]
        )
        b_u = np.array([0.0, -k / m, 0.0, k / mp])
        b_v = np.array([0.0, 0.0, 0.0, kv / mp])
        # Both inputs held over TM.
        phi, gamma = zero_order_hold(a, np.column_stack([b_u, b_v]), self.platform_period_s)
        gamma_u, gamma_v = gamma[:, 0], gamma[:, 1]
        c_arm = np.array([1.0, 0.0, -1.0, 0.0])
        phi_cl = phi + self.tracking_gain_per_s * np.outer(gamma_v, c_arm)
        return phi_cl, gamma_u, c_arm

    def frequency_response(self, theta: np.ndarray) -> dict[str, np.ndarray]:
        """From the odometry u to the platform xM, the force F and the penetration xE,
        at z = e^(jθ), θ (k,) [rad per TM]: complex (k,) each."""
        phi, gamma, c_arm = self.matrices()
        out: dict[str, list[Any]] = {"platform": [], "force": [], "depth": []}
        for z in np.exp(1j * np.asarray(theta, dtype=float)):
            x = np.linalg.solve(z * np.eye(4) - phi, gamma)  # the state per unit u
            out["platform"].append(x[2])
            out["force"].append(-self.stiffness_n_per_m * (1.0 + c_arm @ x))
            out["depth"].append(x[0])
        return {key: np.array(values) for key, values in out.items()}


@dataclasses.dataclass(frozen=True)
class LimitCycle:
    """The describing function's prediction (None fields: no limit cycle).

    Attributes:
      frequency_hz: the cycle's frequency [Hz].
      loop_gain: G(e^(jθ)) at it, real and positive [1].
      platform_amplitude_m: A, the platform's oscillation about the threshold [m].
      force_amplitude_n: the force's fundamental [N].
      depth_amplitude_m: the penetration's fundamental [m].
      share: the share of trials without an equilibrium, g/(1 + g), g = −G(1).
    """

    frequency_hz: float | None
    loop_gain: float | None
    platform_amplitude_m: float | None
    force_amplitude_n: float | None
    depth_amplitude_m: float | None
    share: float


def predict_limit_cycle(loop: QuantizationLoop, samples: int = 4000) -> LimitCycle:
    """The quantization limit cycle of ``loop`` by its describing function (see the
    module docstring): the lowest frequency at which G is real and positive."""
    theta = np.linspace(1e-4, np.pi, samples)
    response = loop.frequency_response(theta)
    g = response["platform"]
    static = max(-float(loop.frequency_response(np.zeros(1))["platform"][0].real), 0.0)
    share = static / (1.0 + static)
    sign_changes = np.flatnonzero(np.sign(g.imag[:-1]) != np.sign(g.imag[1:]))
    crossing = [i for i in sign_changes if (g.real[i] + g.real[i + 1]) > 0.0]
    if not crossing:
        return LimitCycle(None, None, None, None, None, share)
    i = crossing[0]
    w = g.imag[i] / (g.imag[i] - g.imag[i + 1])  # linear interpolation of the crossing
    at = theta[i] + w * (theta[i + 1] - theta[i])
    point = loop.frequency_response(np.array([at]))
    gain = float(point["platform"][0].real)
    fundamental = 2.0 * loop.quantum_m / np.pi  # the relay's output, per unit |T|
    return LimitCycle(
        frequency_hz=float(at / (2 * np.pi * loop.platform_period_s)),
        loop_gain=gain,
        platform_amplitude_m=fundamental * gain,
        force_amplitude_n=float(fundamental * abs(point["force"][0])),
        depth_amplitude_m=float(fundamental * abs(point["depth"][0])),
        share=share,
    )


def loop_for(scenario) -> QuantizationLoop:
    """The linearised loop of a scenario (its wall along the platform's x axis): the
    effective mass at the end-effector along the wall's normal, the hand's and the
    device's damping, the operator's arm, the platform's body, wheel servo and damping
    from its model, the re-centring gain, K, δM and TM."""
    from mhi_mujoco.physics.model import MhiLayout, scenario_model
    from mhi_mujoco.studies.zwidth.sweep import theory_for

    model = scenario_model(scenario)
    layout = MhiLayout.of(model)
    theory = theory_for(scenario)
    servo = layout.platform_actuators[0]
    slide = model.jnt_dofadr[model.actuator_trnid[servo, 0]]
    platform = model.body("platform").id
    # The platform's own mass: its body and what rides on it rigidly (the mount's
    # pedestal), not the arm's links and the hand, which move with the end-effector.
    moving = {model.body(name).id for name in ("arm_turret", "arm_upper", "arm_fore",
                                               "end_effector", "hand")}  # fmt: skip
    carried = [b for b in range(model.nbody) if _under(model, b, platform) and b not in moving]
    assert theory.mass_kg is not None  # theory_for gives the effective mass
    return QuantizationLoop(
        stiffness_n_per_m=scenario.wall.stiffness_n_per_m,
        quantum_m=scenario.sensing.odometry_quantum_m,
        platform_period_s=scenario.timing.platform_period_s,
        hand_mass_kg=float(theory.mass_kg),
        hand_damping_n_s_per_m=theory.coupled_damping_n_s_per_m,
        hand_stiffness_n_per_m=scenario.operator.arm_stiffness_n_per_m,
        platform_mass_kg=float(model.body_mass[carried].sum()),
        servo_gain_n_s_per_m=float(model.actuator_gainprm[servo, 0]),
        platform_damping_n_s_per_m=float(model.dof_damping[slide]),
        tracking_gain_per_s=scenario.platform.tracking_gain_per_s,
    )


def _under(model, body: int, ancestor: int) -> bool:
    while body > 0:
        if body == ancestor:
            return True
        body = int(model.body_parentid[body])
    return False
