"""The built-in estimators, driven tick by tick by hand and compared with hand results."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.pose import wrap_angle
from mhi_mujoco.estimators import (
    EstimatorCfg,
    EstimatorContext,
    EstimatorInput,
    builtin_estimators,
    get_estimator,
)
from mhi_mujoco.estimators.alpha_beta import (
    alpha_beta_gains,
    odometry_noise_std,
    tracking_index,
)
from mhi_mujoco.estimators.base import validate_params
from mhi_mujoco.estimators.kalman import (
    CvState,
    cv_predict,
    cv_update,
    wheel_velocity_variance,
)
from mhi_mujoco.estimators.smoother import resolve_gain
from mhi_mujoco.sensing.sensors import SensingCfg, quantize
from mhi_mujoco.sensing.timing import TimingCfg

TIMING = TimingCfg()
SENSING = SensingCfg()
TH = TIMING.haptic_period_s  # 1 ms
TM = TIMING.platform_period_s  # 10 ms
M = TIMING.ticks_per_platform_tick  # 10
VM = 0.4  # [m/s], Table 1
MAX_YAW_RATE = 1.0  # [rad/s]
BUILTINS = builtin_estimators()

Trajectory = Callable[[float], np.ndarray]  # t [s] -> (n, 3)


def context(name: str, params: dict | None = None, n: int = 2) -> EstimatorContext:
    """A group of ``n`` trials with the default timing and sensing, VM = 0.4 m/s."""
    return EstimatorContext(
        name=name,
        nsim=n,
        timing=TIMING,
        sensing=SENSING,
        max_speed_m_per_s=np.full(n, VM),
        max_yaw_rate_rad_per_s=np.full(n, MAX_YAW_RATE),
        params=params or {},
        seeds=np.arange(n),
        trials=np.arange(n),
    )


def make(name: str, params: dict | None = None, n: int = 2):
    """Estimator ``name`` built from :func:`context`."""
    return get_estimator(name)(context(name, params, n))


def tick(
    k: int,
    odometry,
    *,
    new: bool | np.ndarray,
    odometry_time_s=None,
    command=None,
    wheel=None,
    wheel_new: bool | np.ndarray = False,
    true_pose=None,
) -> EstimatorInput:
    """The input at haptic tick ``k``; ``odometry`` as :func:`rows` reads it, the rest
    broadcast to its trials."""
    odometry = rows(odometry)
    n = len(odometry)
    zeros = np.zeros((n, 3))
    return EstimatorInput(
        odometry=odometry,
        odometry_new=np.broadcast_to(new, (n,)).copy(),
        odometry_time_s=np.broadcast_to(
            k * TH if odometry_time_s is None else odometry_time_s, (n,)
        ).astype(float),
        command=zeros if command is None else np.broadcast_to(command, (n, 3)).astype(float),
        wheel_velocity=zeros if wheel is None else np.broadcast_to(wheel, (n, 3)).astype(float),
        wheel_velocity_new=np.broadcast_to(wheel_new, (n,)).copy(),
        arm=zeros,
        time_s=k * TH,
        dt=TH,
        true_pose=None if true_pose is None else np.broadcast_to(true_pose, (n, 3)).astype(float),
    )


def script(
    truth: Trajectory,
    ticks: int,
    *,
    velocity: Trajectory | None = None,
    delay_ticks: int = 0,
    dropped: tuple[int, ...] = (),
    quantized: bool = False,
) -> list[EstimatorInput]:
    """The inputs of a scripted run: odometry every M ticks, held between.

    Args:
      truth: the true pose; also ``true_pose`` every tick.
      velocity: the true velocity, given as command and wheel velocity, both sampled
        at the odometry ticks and held (default: none).
      delay_ticks: the odometry reports the pose this many ticks before it arrives.
      dropped: odometry ticks whose sample is lost.
      quantized: quantize the odometry with δM and the heading quantum.
    """
    quantum = np.array([SENSING.odometry_quantum_m] * 2 + [SENSING.odometry_yaw_quantum_rad])
    n = len(truth(0.0))
    odometry, sample_time, held_velocity = truth(0.0), 0.0, np.zeros((n, 3))
    inputs = []
    for k in range(ticks):
        sample = k % M == 0
        new = sample and k not in dropped
        if new:
            sample_time = max(k - delay_ticks, 0) * TH
            odometry = truth(sample_time)
            if quantized:
                odometry = quantize(odometry, quantum)
        if sample and velocity is not None:
            held_velocity = velocity(k * TH)
        inputs.append(
            tick(
                k,
                odometry,
                new=new,
                odometry_time_s=sample_time,
                command=held_velocity,
                wheel=held_velocity,
                wheel_new=sample,
                true_pose=truth(k * TH),
            )
        )
    return inputs


def drive(estimator, inputs: list[EstimatorInput]) -> np.ndarray:
    """Reset on the first input, update on each; the outputs, (ticks, n, 3)."""
    estimator.reset(inputs[0])
    out = np.stack([np.array(estimator.update(i), copy=True) for i in inputs])
    assert out.shape == (len(inputs), *inputs[0].odometry.shape)  # one pose per trial
    return out


def rows(value) -> np.ndarray:
    """(n, 3) as given; a (3,) row, or a scalar x (y = yaw = 0), for each of two trials."""
    value = np.asarray(value, dtype=float)
    if value.ndim == 0:
        value = np.array([value, 0.0, 0.0])
    return value if value.ndim == 2 else np.tile(value, (2, 1))


def ramp(start, velocity) -> Trajectory:
    """Constant velocity from ``start`` (each (n, 3), or (3,) for two trials), heading wrapped."""
    start, velocity = rows(start), rows(velocity)

    def pose(t: float) -> np.ndarray:
        out = start + velocity * t
        out[:, 2] = wrap_angle(out[:, 2])
        return out

    return pose


def constant(value) -> Trajectory:
    """``value`` at all times ((n, 3), or (3,) for two trials)."""
    value = rows(value)
    return lambda t: value.copy()


# --- the registry ---------------------------------------------------------------------


def test_builtins_are_registered_in_their_documented_order():
    assert builtin_estimators() == BUILTINS


def test_interpolate_takes_no_parameters():
    assert get_estimator("interpolate").Params is None


@pytest.mark.parametrize("name", BUILTINS)
def test_a_group_of_trials_equals_each_trial_alone(name):
    # Three trials with different starts and velocities, quantized odometry, a delay
    # and a drop: the vectorised group must reproduce each trial run on its own.
    start = np.array([[0.1, -0.2, 3.1], [0.0, 0.0, 0.0], [-1.0, 2.0, -3.0]])
    velocity = np.array([[0.2, 0.1, 0.5], [-0.3, 0.05, -0.8], [0.0, 0.4, 0.1]])
    options = dict(delay_ticks=3, dropped=(30,), quantized=True)
    group = drive(
        make(name, n=3),
        script(ramp(start, velocity), 60, velocity=constant(velocity), **options),
    )
    for i in range(3):
        alone = drive(
            make(name, n=1),
            script(
                ramp(start[[i]], velocity[[i]]), 60, velocity=constant(velocity[[i]]), **options
            ),
        )
        # Elementwise IEEE arithmetic is the same whatever the batch: equal to rounding.
        np.testing.assert_allclose(group[:, [i]], alone, rtol=0, atol=1e-15)


# --- the heading near ±π ----------------------------------------------------------------


@pytest.mark.parametrize("name", BUILTINS)
def test_a_heading_flickering_across_pi_does_not_swing(name):
    # The odometry heading alternates between π − 0.0005 and −π + 0.0005 at each sample
    # (1 mrad apart the short way round, 2π − 1 mrad the long way).
    def truth(t: float) -> np.ndarray:
        sign = 1.0 if math.floor(t / TM + 1e-9) % 2 == 0 else -1.0
        return np.array([[0.3, -0.1, sign * (math.pi - 0.0005)]] * 2)

    out = drive(make(name), script(truth, 80))
    distance_from_pi = np.abs(wrap_angle(out[:, :, 2] - math.pi))
    # Within 2 mrad of ±π at every tick (a swing towards 0 would reach ~π).
    assert distance_from_pi.max() <= 0.002
    # x and y are untouched by the heading: the start pose, to rounding (1e-12 m).
    np.testing.assert_allclose(
        out[:, :, :2], np.broadcast_to([0.3, -0.1], out[:, :, :2].shape), atol=1e-12
    )


# --- interpolate ----------------------------------------------------------------------


def test_interpolate_runs_one_platform_period_late_without_steps():
    # x = 0.2 t: samples every TM of 2 mm. At tick 10 the segment from p0 = 0 to
    # p1 = 2 mm starts; at tick 15 it is halfway (1 mm, the midpoint), at tick 20 it is
    # p1, and so on: the estimate is the true x one TM (10 ms) late.
    out = drive(make("interpolate"), script(ramp([0, 0, 0], [0.2, 0, 0]), 50))
    assert out[15, 0, 0] == pytest.approx(0.001, abs=1e-12)  # the midpoint (1e-12 m)
    assert out[20, 0, 0] == pytest.approx(0.002, abs=1e-12)  # p1 exactly (1e-12 m)
    t = np.arange(10, 50) * TH
    np.testing.assert_allclose(out[10:, 0, 0], 0.2 * (t - TM), atol=1e-12)  # [m]
    np.testing.assert_allclose(out[:11, 0, 0], 0.0, atol=1e-15)  # the start (1e-15 m)


def test_interpolate_holds_a_dropped_sample_then_spans_the_gap():
    # x = 0.2 t, sample at tick 30 lost: the segment to p2 = 4 mm ends at tick 30 and
    # holds; the sample at tick 40 (p4 = 8 mm, 20 ms after p2) starts a 20 ms segment,
    # so at tick 50 the estimate is halfway, 6 mm; the tick-50 sample (10 mm, 10 ms
    # later) then runs from 6 mm to 10 mm over 10 ms: 8 mm at tick 55.
    out = drive(make("interpolate"), script(ramp([0, 0, 0], [0.2, 0, 0]), 60, dropped=(30,)))
    np.testing.assert_allclose(out[30:41, 0, 0], 0.004, atol=1e-12)  # held (1e-12 m)
    assert out[50, 0, 0] == pytest.approx(0.006, abs=1e-12)  # (1e-12 m)
    assert out[55, 0, 0] == pytest.approx(0.008, abs=1e-12)  # (1e-12 m)


# --- predict --------------------------------------------------------------------------


@pytest.mark.parametrize("source", ["wheel", "command"])
def test_predict_integrates_the_velocity_between_samples(source):
    # From p = (0.5, −0.2, 0.3) at v = (0.1, −0.05, 0.2): after 3 ticks
    # p + 0.003·v = (0.5003, −0.20015, 0.3006). The other source reads 0 here.
    p, v = np.array([0.5, -0.2, 0.3]), np.array([0.1, -0.05, 0.2])
    velocity = {"command": v} if source == "command" else {"wheel": v}
    estimator = make("predict", {"velocity": source})
    estimator.reset(tick(0, p, new=True, **velocity))
    for k in range(4):
        out = estimator.update(tick(k, p, new=k == 0, **velocity))
    np.testing.assert_allclose(out[0], [0.5003, -0.20015, 0.3006], atol=1e-12)  # [m, m, rad]


def test_predict_ignores_the_other_velocity_source():
    # velocity = "wheel" with only a command: the estimate stays at p (exactly).
    estimator = make("predict", {"velocity": "wheel"})
    estimator.reset(tick(0, [0.5, 0, 0], new=True, command=[0.1, 0, 0]))
    for k in range(4):
        out = estimator.update(tick(k, [0.5, 0, 0], new=k == 0, command=[0.1, 0, 0]))
    np.testing.assert_array_equal(out[0], [0.5, 0.0, 0.0])


def test_predict_uses_a_new_velocity_from_the_next_tick():
    # v = 0.1 m/s read up to tick 2, 0.2 m/s from tick 3: ticks 1–3 integrate 0.1
    # (0.3 mm at tick 3), tick 4 integrates 0.2: 0.3 + 0.2 = 0.5 mm; tick 5: 0.7 mm.
    estimator = make("predict")
    estimator.reset(tick(0, 0.0, new=True, wheel=[0.1, 0, 0]))
    xs = []
    for k in range(6):
        wheel = [0.1 if k < 3 else 0.2, 0, 0]
        xs.append(estimator.update(tick(k, 0.0, new=k == 0, wheel=wheel))[0, 0])
    np.testing.assert_allclose(xs, [0, 0.0001, 0.0002, 0.0003, 0.0005, 0.0007], atol=1e-12)  # m


def test_predict_carries_a_delayed_sample_forward():
    # x = 0.1 t, odometry 3 ms old on arrival: the sample at tick 10 reports 0.7 mm
    # (true at 7 ms) and the estimate is 0.7 + 0.1·3 = 1.0 mm, the true x now; with an
    # exact velocity the estimate is the truth at every tick.
    truth = ramp([0, 0, 0], [0.1, 0.0, 0.0])
    inputs = script(truth, 40, velocity=constant([0.1, 0, 0]), delay_ticks=3)
    out = drive(make("predict"), inputs)
    assert inputs[10].odometry[0, 0] == pytest.approx(0.0007, abs=1e-15)  # the script
    assert out[10, 0, 0] == pytest.approx(0.001, abs=1e-12)  # (1e-12 m)
    expected = np.stack([truth(k * TH) for k in range(40)])
    np.testing.assert_allclose(out, expected, atol=1e-12)  # [m, m, rad]


# --- smoother_predict -----------------------------------------------------------------


def test_smoother_predict_tracks_a_constant_velocity_with_no_lag():
    # Exact odometry and velocity: the dead-reckoned pose is the truth, so the smoother
    # sees no innovation and its output is the truth at every tick (to 1e-12). The
    # paper's smoother on the same odometry lags by about v·TM/2 (0.5 mm on x).
    truth = ramp([0.1, 0.2, 0.3], [0.1, -0.05, 0.2])
    inputs = script(truth, 60, velocity=constant([0.1, -0.05, 0.2]))
    expected = np.stack([truth(k * TH) for k in range(60)])
    out = drive(make("smoother_predict"), inputs)
    np.testing.assert_allclose(out, expected, atol=1e-12)  # [m, m, rad]
    lagging = drive(make("smoother"), inputs)
    assert np.abs(lagging - expected)[:, :, 0].max() > 1e-4  # the contrast: > 0.1 mm


def test_smoother_predict_spreads_an_odometry_step_by_equation_2():
    # At rest, the odometry steps by d = 4 mm at tick 10: the dead reckoning jumps to d
    # and y follows by equation 2 with K = 0.5: d/2, 3d/4, 7d/8 at ticks 10, 11, 12.
    estimator = make("smoother_predict", {"gain": 0.5})
    estimator.reset(tick(0, 0.0, new=True))
    xs = []
    for k in range(13):
        odometry = 0.004 if k >= 10 else 0.0
        xs.append(estimator.update(tick(k, odometry, new=k % M == 0))[0, 0])
    np.testing.assert_allclose(xs[:10], 0.0, atol=1e-15)  # at rest (1e-15 m)
    np.testing.assert_allclose(xs[10:], [0.002, 0.003, 0.0035], atol=1e-12)  # [m]


def test_smoother_predict_gain_is_equation_3_unless_given():
    # Equation 3 with Table 1 (TH = 1 ms, TM = 10 ms, VM = 0.4 m/s, δH = 0.01 mm):
    # K = 1 − (1e-5 / 4e-3)^(1/10) = 0.4507197.
    np.testing.assert_allclose(make("smoother_predict").gain_K, 0.4507197, atol=1e-6)
    np.testing.assert_array_equal(make("smoother_predict", {"gain": 0.3}).gain_K, [0.3, 0.3])
    # The same function as the smoother's: the same numbers, exactly.
    np.testing.assert_array_equal(
        make("smoother_predict").gain_K, resolve_gain(0.0, context("smoother"))
    )


def test_smoother_predict_takes_the_scenarios_legacy_gain():
    # `estimator.gain` applies to every estimator with a field named `gain`.
    cfg = EstimatorCfg(name="smoother_predict", gain=0.3)
    assert cfg.params_for() == {"gain": 0.3}


# --- alpha_beta -----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("index", "alpha", "beta"),
    [
        # Λ = 1: √(1 + 8) = 3, α = −(9 − 5·3)/8 = 0.75, β = (5 − 3)/4 = 0.5.
        (1.0, 0.75, 0.5),
        # Λ = 0.5: √4.25 = 2.0615528, α = (4.5·2.0615528 − 4.25)/8 = 0.6283735,
        # β = (2.25 − 0.5·2.0615528)/4 = 0.3048059.
        (0.5, 0.6283735, 0.3048059),
    ],
)
def test_alpha_beta_gains_match_kalatas_relations_by_hand(index, alpha, beta):
    a, b = alpha_beta_gains(index)
    assert a == pytest.approx(alpha, abs=1e-7)  # hand values to 7 decimals
    assert b == pytest.approx(beta, abs=1e-7)


def test_alpha_beta_gains_satisfy_kalatas_identity():
    # Λ² = β² / (1 − α) (Kalata 1984), over five decades of Λ; α in (0, 1), β in (0, 2).
    index = np.logspace(-3, 2, 26)
    alpha, beta = alpha_beta_gains(index)
    np.testing.assert_allclose(beta**2 / (1 - alpha), index**2, rtol=1e-8)  # rounding
    assert np.all((alpha > 0) & (alpha < 1) & (beta > 0) & (beta < 2))


def test_alpha_beta_gains_are_the_steady_state_kalman_gains():
    # Kalata's α, β are the steady-state gains of the constant-velocity Kalman filter
    # sampled at T with white acceleration σa and noise σn: iterate this module's KF
    # steps at T until they settle; α = K0, β = T·K1.
    period, sigma_a, sigma_n = TM, 1.0, 1e-3 / math.sqrt(12)
    one = np.ones(1)
    state = CvState(0 * one, 0 * one, one.copy(), 0 * one, one.copy())
    for _ in range(400):
        state = cv_predict(state, period, sigma_a**2)
        k0 = state.p00 / (state.p00 + sigma_n**2)
        k1 = state.p01 / (state.p00 + sigma_n**2)
        state = cv_update(state, 0 * one, (1.0, 0.0), sigma_n**2)
    alpha, beta = alpha_beta_gains(tracking_index(sigma_a, period, sigma_n))
    assert k0[0] == pytest.approx(alpha, rel=1e-9)  # converged to rounding
    assert (period * k1)[0] == pytest.approx(beta, rel=1e-9)


def test_alpha_beta_default_gains_come_from_the_odometry_quantum():
    # σn = δM/√12 = 0.288675 mm, Λ = 1 m/s² · (0.01 s)² / σn = 0.3464102 on x and y;
    # the heading: σn = (π/1800)/√12 = 5.038332e-4 rad, Λ = 1e-4 / σn = 0.1984784.
    np.testing.assert_allclose(
        odometry_noise_std(SENSING), [2.886751e-4, 2.886751e-4, 5.038332e-4], rtol=1e-6
    )  # hand values to 7 digits
    tracker = make("alpha_beta")
    alpha, beta = alpha_beta_gains(np.array([0.3464102, 0.3464102, 0.1984784]))
    np.testing.assert_allclose(tracker.alpha, alpha, rtol=1e-6)  # Λ to 7 digits
    np.testing.assert_allclose(tracker.beta, beta, rtol=1e-6)
    assert tracker.alpha[0] == pytest.approx(0.5624, abs=1e-4)  # Λ = 0.3464 by hand
    assert tracker.beta[0] == pytest.approx(0.2291, abs=1e-4)


def test_alpha_beta_after_one_sample_by_hand():
    # At rest at 0 until the sample z = 10 mm at tick 10; α = 0.5, β = 0.2, T = 10 ms:
    # r = 10 mm, x = 0 + 0.5·10 = 5 mm, v = 0 + (0.2 / 0.01)·0.01 = 0.2 m/s; then
    # x = 5.2 mm at tick 11 and 5.4 mm at tick 12.
    tracker = make("alpha_beta", {"alpha": 0.5, "beta": 0.2})
    tracker.reset(tick(0, 0.0, new=True))
    xs = []
    for k in range(13):
        xs.append(tracker.update(tick(k, 0.01 if k >= 10 else 0.0, new=k % M == 0))[0, 0])
    np.testing.assert_allclose(xs[:10], 0.0, atol=1e-15)  # at rest (1e-15 m)
    np.testing.assert_allclose(xs[10:], [0.005, 0.0052, 0.0054], atol=1e-12)  # [m]


# --- kalman ---------------------------------------------------------------------------


def numpy_predict(x, p, dt, q):
    """The reference prediction with 2×2 matrices."""
    f = np.array([[1.0, dt], [0.0, 1.0]])
    big_q = q * np.array([[dt**4 / 4, dt**3 / 2], [dt**3 / 2, dt**2]])
    return f @ x, f @ p @ f.T + big_q


def numpy_update(x, p, z, h, r, heading=False):
    """The reference update with 2×2 matrices (inverse through numpy.linalg)."""
    h = np.atleast_2d(h)
    s = h @ p @ h.T + r
    gain = p @ h.T @ np.linalg.inv(s)
    innovation = np.atleast_1d(z - h @ x)
    if heading:
        innovation = wrap_angle(innovation)
    return x + gain @ innovation, (np.eye(2) - gain @ h) @ p


def random_state(rng, n=2) -> CvState:
    a, b, c = rng.uniform(0.1, 1.0, (3, n, 3))
    return CvState(rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), a + c**2, a * b * 0.5, b)


@pytest.mark.parametrize(
    ("h", "label"),
    [((1.0, 0.0), "position"), ((1.0, -0.003), "position 3 ms old"), ((0.0, 1.0), "velocity")],
)
def test_kalman_steps_match_the_matrix_computation(h, label):
    # One predict (dt = 1 ms, q = 2) and one update (R = 0.3) of every element of a
    # random (2, 3) state against F P Fᵀ + Q, K = P Hᵀ S⁻¹, P = (I − K H) P.
    rng = np.random.default_rng(7)
    state, z, q, r = random_state(rng), rng.normal(size=(2, 3)), 2.0, 0.3
    predicted = cv_predict(state, TH, q)
    innovation = z - (h[0] * predicted.position + h[1] * predicted.velocity)
    updated = cv_update(predicted, innovation, h, r)
    for i in range(2):
        for j in range(3):
            x = np.array([state.position[i, j], state.velocity[i, j]])
            p = np.array([[state.p00[i, j], state.p01[i, j]], [state.p01[i, j], state.p11[i, j]]])
            x, p = numpy_predict(x, p, TH, q)
            x, p = numpy_update(x, p, z[i, j], h, r)
            got = updated
            # Equal to rounding (1e-12 relative), whatever the measurement row.
            np.testing.assert_allclose(
                [got.position[i, j], got.velocity[i, j]], x, rtol=1e-12, err_msg=label
            )
            np.testing.assert_allclose(
                [got.p00[i, j], got.p01[i, j], got.p11[i, j]],
                [p[0, 0], p[0, 1], p[1, 1]],
                rtol=1e-12,
                err_msg=label,
            )


def test_kalman_update_leaves_elements_without_a_measurement_alone():
    rng = np.random.default_rng(3)
    state = random_state(rng)
    weight = np.array([[True], [False]])
    updated = cv_update(state, np.ones((2, 3)), (1.0, 0.0), 0.1, weight)
    for before, after in zip(state, updated, strict=True):
        np.testing.assert_array_equal(after[1], before[1])  # exactly unchanged
        assert not np.array_equal(after[0], before[0])


def reference_kalman(inputs, velocity: str) -> np.ndarray:
    """The kalman estimator of the module doc with numpy 2×2 matrices, per trial and axis."""
    r_odometry = odometry_noise_std(SENSING) ** 2
    if velocity == "wheel":
        r_velocity = wheel_velocity_variance(SENSING, TIMING)
    else:
        r_velocity = np.array([0.05, 0.05, 0.05]) ** 2
    q = np.array([1.0, 1.0, 1.0])  # σa² with the defaults
    limits = np.array([VM, VM, MAX_YAW_RATE])
    n = len(inputs[0].odometry)
    out = np.zeros((len(inputs), n, 3))
    for i in range(n):
        for j in range(3):
            x = np.array([inputs[0].odometry[i, j], 0.0])
            p = np.diag([r_odometry[j], limits[j] ** 2])
            for k, step in enumerate(inputs):
                if k > 0:
                    x, p = numpy_predict(x, p, step.time_s - inputs[k - 1].time_s, q[j])
                    if step.odometry_new[i]:  # the t = 0 sample is fused by reset
                        x, p = numpy_update(
                            x, p, step.odometry[i, j], [1.0, 0.0], r_odometry[j], heading=j == 2
                        )
                if velocity == "wheel" and step.wheel_velocity_new[i]:
                    x, p = numpy_update(x, p, step.wheel_velocity[i, j], [0, 1.0], r_velocity[j])
                if velocity == "command":
                    x, p = numpy_update(x, p, step.command[i, j], [0, 1.0], r_velocity[j])
                out[k, i, j] = wrap_angle(x[0]) if j == 2 else x[0]
    return out


@pytest.mark.parametrize("velocity", ["none", "wheel", "command"])
def test_kalman_matches_the_matrix_filter_tick_by_tick(velocity):
    # Quantized odometry of a ramp with a drop, the true velocity +10 % as wheel
    # velocity and command: the vectorised filter against the per-element matrix one.
    truth = ramp([[0.1, 0.2, 0.3], [-0.5, 0.0, -1.0]], [[0.1, -0.05, 0.2], [0.3, 0.2, -0.5]])
    measured = constant(1.1 * np.array([[0.1, -0.05, 0.2], [0.3, 0.2, -0.5]]))
    inputs = script(truth, 45, velocity=measured, dropped=(20,), quantized=True)
    out = drive(make("kalman", {"velocity": velocity}), inputs)
    np.testing.assert_allclose(out, reference_kalman(inputs, velocity), rtol=0, atol=1e-12)  # m


def test_kalman_fuses_the_start_sample_once():
    # reset sets P = diag(R, VM²); the update at t = 0 sees the same sample and must
    # not halve R again (velocity "none", so nothing else moves P at t = 0).
    estimator = make("kalman", {"velocity": "none"})
    start = tick(0, [0.1, 0.2, 0.3], new=True)
    estimator.reset(start)
    estimator.update(start)
    r = odometry_noise_std(SENSING) ** 2  # δ²/12: 8.33e-8 m², 2.54e-7 rad²
    np.testing.assert_allclose(estimator.state.p00, np.broadcast_to(r, (2, 3)), rtol=1e-15)
    np.testing.assert_allclose(
        estimator.state.p11, [[VM**2, VM**2, MAX_YAW_RATE**2]] * 2, rtol=1e-15
    )


def test_kalman_wheel_velocity_variance_by_hand():
    # (1e-5 m / 0.01 s)² / 12 = 8.333e-8 (m/s)²; (3e-5 rad / 0.01 s)² / 12 = 7.5e-7.
    np.testing.assert_allclose(
        wheel_velocity_variance(SENSING, TIMING), [1e-6 / 12, 1e-6 / 12, 9e-6 / 12], rtol=1e-12
    )  # to rounding


@pytest.mark.parametrize("name", ["kalman", "alpha_beta"])
def test_a_constant_odometry_delay_is_compensated(name):
    # Exact odometry of a ramp arriving 3 ms late (and, for kalman, the exact wheel
    # velocity): each sample is compared with the prediction carried back 3 ms, so once
    # converged the estimate sits on the truth, not v·3 ms = 0.3 mm behind it.
    truth = ramp([0.0, 0.0, 0.0], [0.1, 0.0, 0.0])
    inputs = script(truth, 500, velocity=constant([0.1, 0, 0]), delay_ticks=3)
    out = drive(make(name), inputs)
    expected = np.stack([truth(k * TH) for k in range(400, 500)])
    # Within 1 µm over the last 100 ticks (uncompensated: 0.3 mm).
    np.testing.assert_allclose(out[400:], expected, rtol=0, atol=1e-6)


# --- parameters -----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "table", "message"),
    [
        ("predict", {"speed": 1.0}, r"unknown key 'estimator\.predict\.speed'"),
        ("predict", {"velocity": "gps"}, r"estimator\.predict\.velocity = 'gps'"),
        ("smoother_predict", {"gain": 1.5}, r"estimator\.smoother_predict\.gain = 1\.5"),
        ("smoother_predict", {"velocity": "none"}, r"estimator\.smoother_predict\.velocity"),
        ("smoother_predict", {"gain": "high"}, r"estimator\.smoother_predict\.gain.*number"),
        ("alpha_beta", {"alpha": 1.2}, r"estimator\.alpha_beta\.alpha = 1\.2"),
        ("alpha_beta", {"beta": -0.1}, r"estimator\.alpha_beta\.beta = -0\.1"),
        ("alpha_beta", {"alpha": 1.0, "beta": 2.0}, r"estimator\.alpha_beta\.beta.*unstable"),
        (
            "alpha_beta",
            {"acceleration_std_m_per_s2": 0.0},
            r"estimator\.alpha_beta\.acceleration_std_m_per_s2 = 0\.0",
        ),
        ("alpha_beta", {"gamma": 0.1}, r"unknown key 'estimator\.alpha_beta\.gamma'"),
        ("kalman", {"velocity": "gps"}, r"estimator\.kalman\.velocity = 'gps'"),
        (
            "kalman",
            {"yaw_acceleration_std_rad_per_s2": -1.0},
            r"estimator\.kalman\.yaw_acceleration_std_rad_per_s2 = -1\.0",
        ),
        (
            "kalman",
            {"command_velocity_std_m_per_s": 0.0},
            r"estimator\.kalman\.command_velocity_std_m_per_s = 0\.0",
        ),
        ("kalman", {"gain": 0.5}, r"unknown key 'estimator\.kalman\.gain'"),
    ],
)
def test_bad_parameters_are_one_line_errors_naming_the_key(name, table, message):
    with pytest.raises(ScenarioError, match=message) as error:
        validate_params(get_estimator(name).Params, name, table)
    assert "\n" not in str(error.value)


@pytest.mark.parametrize(
    ("name", "table"),
    [
        ("predict", {"velocity": "command"}),
        ("smoother_predict", {"gain": 0.3, "velocity": "command"}),
        ("alpha_beta", {"alpha": 0.5, "beta": 0.2}),
        ("kalman", {"velocity": "none", "acceleration_std_m_per_s2": 2}),
    ],
)
def test_good_parameters_are_accepted(name, table):
    params = validate_params(get_estimator(name).Params, name, table)
    for key, value in table.items():
        assert getattr(params, key) == value
