"""The odometry's quantization limit cycle: the describing function of
``mhi_mujoco.studies.quantization.analysis`` against a simulation of the same sampled
loop with a relay."""

import numpy as np
import pytest

from mhi_mujoco.loop.scenario import load_scenario
from mhi_mujoco.studies.quantization.analysis import QuantizationLoop, loop_for, predict_limit_cycle


def _loop(stiffness: float, period: float) -> QuantizationLoop:
    """wall_tap's loop (a 0.6 kg hand, 10 N·s/m and 300 N/m, the 150 kg platform)."""
    return QuantizationLoop(
        stiffness_n_per_m=stiffness, quantum_m=1e-3, platform_period_s=period,
        hand_mass_kg=0.6, hand_damping_n_s_per_m=10.06, hand_stiffness_n_per_m=300.0,
        platform_mass_kg=150.2, servo_gain_n_s_per_m=3000.0, platform_damping_n_s_per_m=5.0,
        tracking_gain_per_s=5.0,
    )  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("stiffness", [250.0, 500.0, 1000.0, 2000.0])
@pytest.mark.parametrize("period", [0.005, 0.01, 0.02])
def test_the_describing_function_predicts_the_relay_loops_cycle(stiffness, period):
    # The loop's own matrices, its odometry a relay of ±δM/2 about a threshold (what the
    # quantizer is to a platform at rest there), run for 40 s: the cycle's half
    # peak-to-peak and its spectral peak against the describing function's amplitude
    # 2δM·G/π and frequency. 10 % and 12 % (measured: at most 8 % and 11 %; the
    # describing function keeps only the fundamental of the relay's square wave).
    loop = _loop(stiffness, period)
    phi, gamma, _ = loop.matrices()
    x, track = np.array([0.0, 0.0, 1e-5, 0.0]), []
    for _ in range(round(40.0 / period)):
        x = phi @ x + gamma * (0.5 * loop.quantum_m * np.sign(x[2]))
        track.append(x[2])
    steady = np.array(track[len(track) // 2 :])
    spectrum = np.abs(np.fft.rfft(steady - steady.mean()))
    frequency = np.fft.rfftfreq(len(steady), d=period)[1 + np.argmax(spectrum[1:])]
    cycle = predict_limit_cycle(loop)
    assert np.ptp(steady) / 2 == pytest.approx(cycle.platform_amplitude_m, rel=0.10)
    assert frequency == pytest.approx(cycle.frequency_hz, rel=0.12)


@pytest.mark.parametrize("stiffness", [100.0, 500.0, 4000.0])
def test_the_share_without_an_equilibrium_is_that_of_the_static_gain(stiffness):
    # At rest an odometry step of u moves the platform's rest point by −g·u, and a trial
    # has no equilibrium with probability g/(1 + g). By hand, at rest: the hand's spring
    # takes the force, k_h xE = F; the re-centring holds the device off centre by what
    # the servo needs against the device's reaction, kv·k·(xE − xM) = F; and
    # F = −K (u + xE − xM). So g = K (1/k_h − 1/(kv·k)) / (1 + K/(kv·k)): to rounding.
    cycle = predict_limit_cycle(_loop(stiffness, 0.01))
    kh, servo = 300.0, 3000.0 * 5.0  # k_h, kv·k
    g = stiffness * (1 / kh - 1 / servo) / (1 + stiffness / servo)
    assert cycle.share == pytest.approx(g / (1.0 + g), rel=1e-6)


def test_a_scenarios_loop_takes_its_model_and_keys():
    scenario = load_scenario(
        "wall_tap", ["wall.stiffness_n_per_mm=2", "sensing.odometry_quantum_m=3e-4"]
    )
    loop = loop_for(scenario)
    assert (loop.stiffness_n_per_m, loop.quantum_m) == (2000.0, 3e-4)
    assert loop.hand_stiffness_n_per_m == scenario.operator.arm_stiffness_n_per_m
    assert loop.hand_mass_kg == pytest.approx(0.602, abs=0.001)  # the effective mass
    assert loop.platform_mass_kg == pytest.approx(150.0, rel=0.01)  # the Nomad's 150 kg
    assert loop.servo_gain_n_s_per_m == 3000.0  # models/mhi.xml's platform_vx kv
