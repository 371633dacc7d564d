import numpy as np
import pytest
from rrd import read_series, read_static_text

from mhi_mujoco.loop.engine import simulate
from mhi_mujoco.loop.metrics import estimate_error, trace_wall_energy
from mhi_mujoco.loop.scenario import load_scenario
from mhi_mujoco.loop.trace import DISPLAY_RATE_HZ, display_ticks
from mhi_mujoco.outputs.recording import write_recording


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    trace = simulate([load_scenario("wall_slide", ["duration_s=1.5"])])
    path = tmp_path_factory.mktemp("rec") / "run.rrd"
    write_recording(trace, path)
    return trace, read_series(path), read_static_text(path)


def drawn(time: np.ndarray, values: np.ndarray, at: np.ndarray, held: bool) -> np.ndarray:
    """What a plot of the logged samples shows at the instants ``at``: the line joining
    them, or each held until the next."""
    if held:
        return values[np.searchsorted(time, at + 1e-12, side="right") - 1]
    return np.interp(at, time, values)


def contact_ticks(trace) -> np.ndarray:
    """Ticks of trial 0 where the hand touches: there every series is at the haptic rate."""
    return np.flatnonzero(np.linalg.norm(trace.force[0], axis=1) > 0)


@pytest.mark.parametrize(
    ("entity", "field", "column", "held", "where"),
    [
        ("platform/odometry/x", "odometry", 0, True, "everywhere"),  # held between updates
        ("wall/force/y", "force", 1, False, "everywhere"),
        ("platform/estimate/y", "estimate", 1, False, "contact"),
        ("end_effector/estimate/x", "ee_estimate", 0, False, "display"),
        ("along_normal/end_effector/estimate", "depth_estimate", None, False, "contact"),
        ("platform/true/yaw", "platform_true", 2, False, "display"),
        ("end_effector/true/z", "ee_true", 2, False, "display"),
    ],
)
def test_logged_series_draw_the_trace(recorded, entity, field, column, held, where):
    trace, series, _ = recorded
    time, values = series[f"/smoother/{entity}"]
    expected = getattr(trace, field)[0] if column is None else getattr(trace, field)[0, :, column]
    ticks = np.round(time / 1e-3).astype(int)  # TH = 1 ms
    np.testing.assert_allclose(time, trace.time_s[ticks], atol=1e-9)
    np.testing.assert_array_equal(values, expected[ticks])  # every sample is the trace's
    assert ticks[0] == 0 and ticks[-1] == len(trace.time_s) - 1
    if where == "display":  # the 3D scene's frames (60 Hz), and the last tick
        frames = set(display_ticks(len(trace.time_s), 1e-3, DISPLAY_RATE_HZ))
        assert set(ticks[:-1]) <= frames and len(ticks) <= len(frames) + 1
        return
    at = np.arange(len(trace.time_s)) if where == "everywhere" else contact_ticks(trace)
    assert len(at) > 500
    # What the plot shows there is the trace, tick by tick (to a millionth of the
    # plot's height: a ramp's float rounding where samples on a line were dropped).
    np.testing.assert_allclose(
        drawn(time, values, trace.time_s[at], held),
        expected[at],
        rtol=0,
        atol=1e-6 * np.ptp(expected),
    )


def test_no_series_leaves_a_gap_longer_than_a_display_frame(recorded):
    # Rerun averages the samples a pixel covers; a lone sample after a long gap would be
    # averaged with its other neighbours and draw the gap as a slope.
    _, series, _ = recorded
    for entity, (time, _) in series.items():
        if entity.startswith("/smoother/") and "odometry_updates" not in entity:
            assert np.diff(time).max() <= 1 / DISPLAY_RATE_HZ + 1e-3, entity


def test_penetration_and_error_are_logged(recorded):
    trace, series, _ = recorded
    contact = np.linalg.norm(trace.force[0], axis=1) > 0
    at = np.flatnonzero(contact)
    for entity, expected in (
        ("wall/penetration/rendered", np.where(contact, trace.depth_estimate[0], 0.0)),
        ("along_normal/end_effector/estimate", trace.depth_estimate[0]),
        ("estimate_error", estimate_error(trace)[0]),
    ):
        time, values = series[f"/smoother/{entity}"]
        np.testing.assert_allclose(
            drawn(time, values, trace.time_s[at], False),
            expected[at],
            rtol=0,
            atol=1e-6 * np.ptp(expected),  # as above
        )


def test_the_passivity_observer_is_logged(recorded):
    from mhi_mujoco.loop.metrics import summarize

    trace, series, _ = recorded
    time, energy = series["/smoother/wall/energy"]
    full = trace_wall_energy(trace)[0]  # logged at the haptic rate: the line is E's
    drawn_energy = drawn(time, energy, trace.time_s, False)
    np.testing.assert_allclose(drawn_energy, full, rtol=0, atol=1e-6 * np.ptp(full))
    assert energy[0] == 0.0
    (metrics,) = summarize(trace)
    assert max(energy.max(), 0.0) == pytest.approx(metrics["wall_energy_max_j"], rel=1e-12)
    assert energy.min() < -1e-3  # pressing stores energy in the wall: E falls first


def test_recording_holds_the_resolved_scenario(recorded):
    trace, _, texts = recorded
    assert trace.scenarios[0].to_toml() in texts["/scenario"]


@pytest.mark.parametrize("nticks", [3, 40, 2000])  # shorter and longer than the margin
def test_contact_ticks_are_the_touching_ones_widened_by_the_margin(nticks):
    from mhi_mujoco.outputs.recording.rates import CONTACT_MARGIN_S, Ticks

    trace = simulate([load_scenario("wall_press", [f"duration_s={nticks * 1e-3}"])])
    touching = np.linalg.norm(trace.force[0], axis=1) > 0
    if trace.force_true is not None:
        touching |= np.linalg.norm(trace.force_true[0], axis=1) > 0
    if nticks == 2000:  # the press starts within the 2 s: both kinds of tick
        assert touching.any() and not touching.all()
    margin = round(CONTACT_MARGIN_S / 1e-3)
    # Reference: every tick at most ``margin`` from a touching one, by brute force.
    near = np.array([touching[max(0, i - margin) : i + margin + 1].any() for i in range(nticks)])
    ticks = Ticks(trace, 0, DISPLAY_RATE_HZ)
    assert len(ticks.masks["contact"]) == len(trace.time_s) == nticks
    np.testing.assert_array_equal(
        ticks.masks["contact"] & ~ticks.masks["display"], near & ~ticks.masks["display"]
    )
