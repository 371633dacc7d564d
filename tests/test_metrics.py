import numpy as np
import pytest

from mhi_mujoco.signals.contact import force_jump_max, steady_contact
from mhi_mujoco.signals.vibration import vibration_rms, vibration_rms_bands

PERIOD = 0.001  # 1 kHz haptic loop


def test_force_jump_is_the_largest_step_between_ticks():
    force = np.zeros((1, 5, 3))
    force[0, :, 1] = [0.0, 0.1, 0.6, 0.5, 0.5]
    assert force_jump_max(force) == pytest.approx([0.5])


def test_steady_contact_drops_the_edges():
    contact = np.array([[0, 1, 1, 1, 1, 1, 1, 0]], dtype=bool)
    np.testing.assert_array_equal(steady_contact(contact, 2)[0], [0, 0, 0, 1, 1, 0, 0, 0])


def test_steady_contact_is_the_erosion_of_contact_by_its_edge():
    # By definition: a tick is steady when all 2w + 1 ticks centred on it are in contact,
    # outside the trace counting as without (the trace's ends are edges).
    rng = np.random.default_rng(3)
    for _ in range(200):
        n, length = int(rng.integers(1, 5)), int(rng.integers(1, 120))
        contact = rng.random((n, length)) < rng.random()
        if rng.random() < 0.5:  # long stretches as well as flicker
            contact = np.repeat(contact[:, ::9], 9, axis=1)[:, :length]
        for w in (1, 2, 7, 40):
            padded = np.pad(contact, ((0, 0), (w, w)))
            windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * w + 1, axis=1)
            np.testing.assert_array_equal(steady_contact(contact, w), windows.all(axis=2))


def test_vibration_keeps_in_band_and_removes_out_of_band():
    # A 2 Hz swell of the force is the operator's, not vibration; a 100 Hz ripple is.
    t = np.arange(2000) * PERIOD
    slow = 4.0 + np.sin(2 * np.pi * 2 * t)
    fast = 4.0 + 0.1 * np.sin(2 * np.pi * 100 * t)
    both = slow + 0.1 * np.sin(2 * np.pi * 100 * t)
    flat, high = vibration_rms_bands(
        np.stack([slow, fast, both]), PERIOD, ((20.0, 500.0), (150.0, 500.0))
    )
    np.testing.assert_allclose(flat, [0.0, 0.1 / np.sqrt(2), 0.1 / np.sqrt(2)], atol=2e-3)
    np.testing.assert_allclose(high, 0.0, atol=2e-3)


def test_vibration_of_a_sine_is_its_rms():
    # 4 N ± 0.2 N at 100 Hz during contact: ripple RMS 0.2/√2.
    t = np.arange(3000) * PERIOD
    force = 4.0 + 0.2 * np.sin(2 * np.pi * 100 * t)
    assert vibration_rms(force[None], PERIOD)[0] == pytest.approx(0.2 / np.sqrt(2), rel=1e-3)


def test_constant_contact_force_has_no_vibration():
    assert vibration_rms(np.full((1, 1000), 3.0), PERIOD)[0] == pytest.approx(0.0, abs=1e-12)


def test_no_contact_means_no_vibration_value():
    assert np.isnan(vibration_rms(np.zeros((1, 1000)), PERIOD)[0])


@pytest.mark.slow
def test_streaming_metrics_equal_the_metrics_of_the_full_trace():
    from mhi_mujoco.loop.engine import simulate
    from mhi_mujoco.loop.metrics import METRIC_NAMES, summarize
    from mhi_mujoco.loop.scenario import load_scenario

    base = load_scenario("wall_slide", ["duration_s=4.5"])
    scenarios = [
        base.with_estimator("raw"),
        base.with_estimator("smoother"),
        # a trial that never touches the wall (no vibration value)
        load_scenario("wall_slide", ["duration_s=4.5", "wall.distance_m=2.0"]),
        # a wall too stiff for raw odometry: the hand bounces, the wall gives out energy
        load_scenario("wall_slide", ["duration_s=4.5", "wall.stiffness_n_per_mm=2.0"]),
        # the imperfections and the position servo; a tap whose hold rings on
        load_scenario(
            "wall_slide",
            [
                "duration_s=4.5",
                "device.friction_n=0.04",
                "device.damping_n_s_per_m=0.5",
                "platform.control=position_on_odometry",
            ],
        ),
    ]
    scenarios[3] = scenarios[3].with_estimator("raw")
    trace = simulate(scenarios, metrics=True)
    full = summarize(trace)
    assert len(trace.metrics) == 5
    assert full[3]["contact_breaks"] > 0 and full[3]["non_passive"] is True
    assert full[0]["non_passive"] is False and full[0]["unstable"] is False
    for streamed, reference in zip(trace.metrics, full, strict=True):
        assert list(streamed) == list(reference) == list(METRIC_NAMES)
        for key, value in reference.items():
            if value is None or isinstance(value, bool):
                assert streamed[key] is value, key
            elif isinstance(value, str):  # the verdict's name and its reason
                assert streamed[key] == value, key
            else:
                assert streamed[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key


@pytest.mark.slow
@pytest.mark.parametrize("overrides", [[], ["device.mount_stiffness_n_per_m=2e5"]])
def test_streaming_metrics_of_taps_equal_those_of_the_full_trace(overrides):
    from mhi_mujoco.loop.engine import simulate
    from mhi_mujoco.loop.metrics import summarize
    from mhi_mujoco.loop.scenario import load_scenario

    scenarios = [
        load_scenario("wall_tap", [*overrides, f"wall.stiffness_n_per_mm={k}"]) for k in (0.35, 8)
    ]
    trace = simulate(scenarios, metrics=True)
    full = summarize(trace)
    assert [m["unstable"] for m in full] == [False, True]
    for streamed, reference in zip(trace.metrics, full, strict=True):
        for key, value in reference.items():
            if value is None or isinstance(value, bool):
                assert streamed[key] is value, key
            elif isinstance(value, str):  # the verdict's name and its reason
                assert streamed[key] == value, key
            else:
                assert streamed[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key


def test_a_trace_without_the_heading_has_no_observer_metrics():
    from mhi_mujoco.loop.engine import simulate
    from mhi_mujoco.loop.metrics import summarize
    from mhi_mujoco.loop.scenario import load_scenario

    keep = ("ee_estimate", "ee_true", "platform_true", "depth_estimate", "force")
    (row,) = summarize(simulate([load_scenario("wall_tap")], keep=keep))
    assert row["wall_energy_max_j"] is None and row["non_passive"] is None
    assert row["unstable"] is False and row["force_max_n"] > 1.0


@pytest.mark.slow
def test_the_replayed_reductions_equal_numpy_on_the_whole_trace():
    # summarize replays the trace through the streaming reducer; the same quantities
    # computed on the whole recorded series with numpy (the series the recording and the
    # events draw) are an independent reference.
    from mhi_mujoco.loop.engine import simulate
    from mhi_mujoco.loop.metrics import (
        estimate_error,
        quantization_error_bound,
        summarize,
        trace_wall_energy,
    )
    from mhi_mujoco.loop.scenario import load_scenario
    from mhi_mujoco.signals.contact import force_jump_max, force_magnitude

    for name, overrides in [("wall_slide", ["duration_s=3"]), ("room_tour", ["duration_s=8"])]:
        trace = simulate([load_scenario(name, overrides).with_estimator("raw")])
        (row,) = summarize(trace)
        error = estimate_error(trace)[0]
        reference = {
            "estimate_error_max_m": error.max(),
            "estimate_error_rms_m": np.sqrt((error**2).mean()),
            "estimate_error_quantization_m": quantization_error_bound(trace)[0],
            "penetration_max_m": trace.depth_true[0].max(),
            "rendered_penetration_max_m": trace.depth_estimate[0].max(),
            "force_max_n": force_magnitude(trace.force)[0].max(),
            "force_jump_max_n": force_jump_max(trace.force)[0],
            "wall_energy_max_j": trace_wall_energy(trace)[0].max(),
        }
        for key, value in reference.items():
            assert row[key] == pytest.approx(value, rel=1e-9, abs=1e-15), (name, key)
        assert row["force_max_n"] > 1.0
