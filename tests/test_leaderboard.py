import csv
import dataclasses
import io
import json

import numpy as np
import pytest

from mhi_mujoco.analysis.leaderboard import (
    estimate_lag,
    format_leaderboard,
    leaderboard_csv,
    leaderboard_rows,
    pareto_front,
)
from mhi_mujoco.core.errors import MhiError
from mhi_mujoco.loop.engine import simulate
from mhi_mujoco.loop.metrics import summarize
from mhi_mujoco.loop.scenario import load_scenario
from mhi_mujoco.perception.annoyance import AnnoyanceCfg, felt_vibration
from mhi_mujoco.physics.failures import Failure
from mhi_mujoco.signals.contact import force_magnitude

TH = 0.001  # haptic period [s]
TM = 0.010  # odometry period [s]
NTICKS = 2000


def _poses(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """One trial's poses (x, y, yaw = 0), (1, T, 3)."""
    return np.stack([x, y, np.zeros_like(x)], axis=-1)[None]


def _ramp() -> np.ndarray:
    """A platform moving in a straight line at 0.11 m/s, off the origin, (1, T, 3)."""
    t = np.arange(NTICKS) * TH
    return _poses(0.2 + 0.1 * t, -0.1 - 0.05 * t)


# ---------------------------------------------------------------------- estimate_lag


def test_lag_of_a_ramp_delayed_by_whole_ticks_is_exact():
    truth = _ramp()
    late = np.roll(truth, 7, axis=1)  # late[t] = truth[t − 7]; the wrapped head is cut off
    lag = estimate_lag(late[:, 7:], truth[:, 7:], TH)
    # A pure delay of a ramp makes the cost exactly the parabola 2v²(L − 7)²: only
    # rounding of the positions remains.
    assert lag[0] == pytest.approx(7 * TH, abs=1e-9)


def test_lag_of_a_half_tick_delay_is_found_between_ticks():
    truth = _ramp()
    t = np.arange(NTICKS) * TH
    late = _poses(*(np.interp(t - 4.5 * TH, t, truth[0, :, j]) for j in (0, 1)))
    # Linear interpolation of a ramp is the ramp 4.5 ticks later, save the first 5
    # ticks that np.interp holds at the start value.
    assert estimate_lag(late, truth, TH)[0] == pytest.approx(4.5 * TH, abs=0.05 * TH)


def test_lag_of_a_zero_order_hold_is_half_a_hold_less_a_tick():
    truth = _ramp()
    hold = round(TM / TH)
    held = truth[:, (np.arange(NTICKS) // hold) * hold]
    # Within each hold the estimate is 0, 1, …, 9 ticks late, so the cost is
    # 2v²[(L − 4.5)² + var{0..9}], least at the mean delay 4.5 ticks = (TM − TH)/2.
    # Each lag's overlap drops |L| ≤ 5 ticks of delays 0–4 from 2000, moving that
    # mean by at most 5 × 2.5 / 2000 ≈ 0.006 tick.
    assert estimate_lag(held, truth, TH)[0] == pytest.approx((TM - TH) / 2, abs=0.01 * TH)


def test_an_estimate_ahead_of_the_truth_has_a_negative_lag():
    t = np.arange(NTICKS) * TH
    curve = _poses(0.03 * np.sin(2 * np.pi * 1.3 * t), 0.02 * np.cos(2 * np.pi * 0.7 * t))
    early = curve[:, 3:]  # early[t] = truth[t + 3]
    lag = estimate_lag(early, curve[:, :-3], TH)
    # A curve, not a ramp: the cost is a parabola only to second order, its vertex off
    # by the curvature's share, well below a hundredth of a tick at these speeds.
    assert lag[0] == pytest.approx(-3 * TH, abs=0.01 * TH)


def test_lag_is_per_trial_and_a_failed_trial_gives_nan():
    truth = np.repeat(_ramp(), 3, axis=0)  # (3, T, 3)
    estimate = truth.copy()
    estimate[1, 2:] = truth[1, :-2]  # 2 ticks late
    estimate[1, :2] = truth[1, 0]
    estimate[2, 1500:] = np.nan  # diverged
    lag = estimate_lag(estimate, truth, TH)
    assert lag[0] == pytest.approx(0.0, abs=1e-9)  # identical signals: rounding only
    # The held first two ticks bias the 2-tick delay by a fraction of 2/2000 ticks.
    assert lag[1] == pytest.approx(2 * TH, abs=0.01 * TH)
    assert np.isnan(lag[2])


def test_lag_ignores_the_heading():
    truth = _ramp()
    estimate = truth.copy()
    estimate[..., 2] = np.roll(np.linspace(0.0, 3.0, NTICKS), 20)  # a far-off heading
    assert estimate_lag(estimate, truth, TH)[0] == pytest.approx(0.0, abs=1e-9)


def test_lag_of_a_platform_at_rest_is_undefined():
    still = np.full((1, NTICKS, 3), 0.3)
    assert np.isnan(estimate_lag(still, still, TH)[0])


def test_lag_beyond_the_search_reads_as_its_bound():
    truth = _ramp()
    late = truth[:, :-80]  # 80 ticks late, against a search of ±50
    assert estimate_lag(late, truth[:, 80:], TH, max_lag_s=0.05)[0] == pytest.approx(0.05)


@pytest.mark.parametrize(
    ("estimate", "truth", "max_lag_s", "match"),
    [
        (
            np.zeros((1, 100, 3)),
            np.zeros((1, 90, 3)),
            0.05,
            r"\(1, 100, 3\) and truth \(1, 90, 3\)",
        ),
        (np.zeros((100, 3)), np.zeros((100, 3)), 0.05, "give both as"),
        (np.zeros((1, 100, 3)), np.zeros((1, 100, 3)), 0.0005, "max_lag_s = 0.0005"),
    ],
)
def test_lag_refuses_bad_input(estimate, truth, max_lag_s, match):
    with pytest.raises(MhiError, match=match):
        estimate_lag(estimate, truth, TH, max_lag_s=max_lag_s)


# ------------------------------------------------------------------------- real trace


@pytest.fixture(scope="module")
def wall_slide_trio():
    base = load_scenario("wall_slide", ["duration_s=2.0"])
    trace = simulate([base.with_estimator(n) for n in ("raw", "smoother", "oracle")])
    metrics = summarize(trace)
    return trace, metrics, leaderboard_rows(trace, metrics, AnnoyanceCfg())


def test_rows_carry_the_metrics_in_order(wall_slide_trio):
    trace, metrics, rows = wall_slide_trio
    assert [row["estimator"] for row in rows] == ["raw", "smoother", "oracle"]
    for row, trial_metrics in zip(rows, metrics, strict=True):
        expected = ["estimator", "renderer", "oracle", "gain_K", *trial_metrics]
        expected += ["felt_vibration_n", "lag_s"]
        assert list(row) == expected
        assert {k: row[k] for k in trial_metrics} == trial_metrics
    assert [row["oracle"] for row in rows] == [False, False, True]
    assert rows[0]["gain_K"] is None and rows[2]["gain_K"] is None
    assert rows[1]["gain_K"] == trace.gain[1]
    felt = felt_vibration(force_magnitude(trace.force), TH, AnnoyanceCfg())
    # The same function on the same data: equal to rounding.
    np.testing.assert_allclose([row["felt_vibration_n"] for row in rows], felt, rtol=1e-12)
    json.dumps(rows, allow_nan=False)  # JSON-ready: no NaN, no numpy scalars


def test_an_offset_along_the_motion_is_no_lag():
    """Built to fool the search: odometry 4 ticks late whose error along the motion
    wanders by ±15 mm about a 3 mm bias (slip that comes and goes, as over a corridor
    tour). The bias tilts the cost towards a negative lag (an estimate 21 ms "ahead" of
    the truth, which no hold can be); the cost has no valley, so the lag is undefined
    rather than that. The same delay without the offset is found."""
    truth = _ramp()
    late = np.roll(truth, 4, axis=1)
    late[0, :4] = truth[0, 0]
    assert estimate_lag(late, truth, TH)[0] == pytest.approx(4 * TH, abs=0.1 * TH)
    t = np.arange(NTICKS) * TH
    along = np.array([0.1, -0.05]) / np.hypot(0.1, 0.05)
    slipping = late.copy()
    slipping[0, :, :2] += (3e-3 + 15e-3 * np.sin(2 * np.pi * t))[:, None] * along
    assert np.isnan(estimate_lag(slipping, truth, TH)[0])


def test_lags_on_the_wall_slide(wall_slide_trio):
    trace, _, rows = wall_slide_trio
    raw, smoother, oracle = (row["lag_s"] for row in rows)
    # The oracle is the true pose itself.
    assert oracle == pytest.approx(0.0, abs=0.5e-3)
    # raw holds each odometry sample for TM: late by (TM − TH)/2 on average. The
    # 1 mm odometry quantum (more than the platform moves in one TM) adds about 0.1 ms
    # here; the same hold without quantization gives 4.50 ms.
    assert raw == pytest.approx((TM - TH) / 2, abs=1e-3)
    assert smoother > raw
    # A first-order smoother y(k) = y(k−1) + K (x(k) − y(k−1)) delays slow motion by
    # (1 − K)/K ticks (1.22 ms at K = 0.45); measured 1.21 ms, tolerance 0.15 ms,
    # well below the tick a one-step-late update would add.
    gain = trace.gain[1]
    assert smoother - raw == pytest.approx((1 - gain) / gain * TH, abs=0.15e-3)


def test_a_failed_trial_has_no_felt_vibration_and_no_lag(wall_slide_trio):
    trace, metrics, _ = wall_slide_trio
    broken = trace.estimate.copy()
    broken[1, 1200:] = np.nan
    force = trace.force.copy()
    force[1, 1200:] = np.nan
    failed = dataclasses.replace(
        trace,
        estimate=broken,
        force=force,
        failures=(Failure(trial=1, tick=1200, time_s=1.2, cause="test"),),
    )
    rows = leaderboard_rows(failed, metrics, AnnoyanceCfg())
    assert rows[1]["felt_vibration_n"] is None and rows[1]["lag_s"] is None
    assert rows[0]["lag_s"] is not None and rows[0]["felt_vibration_n"] is not None


def test_table_has_one_line_per_estimator(wall_slide_trio):
    _, _, rows = wall_slide_trio
    lines = format_leaderboard(rows).splitlines()
    assert len(lines) == 2 + len(rows)  # header and rule first
    assert lines[2].startswith("raw ") and lines[4].startswith("oracle (bound)")
    assert len({len(line) for line in lines}) == 1  # fixed width
    # raw's lag in ms, as shown: the row's value × 1000 to two decimals.
    assert lines[2].split()[-1] == f"{rows[0]['lag_s'] * 1e3:.2f}"


def test_csv_round_trips(wall_slide_trio):
    _, _, rows = wall_slide_trio
    read = list(csv.DictReader(io.StringIO(leaderboard_csv(rows))))
    assert len(read) == len(rows)
    for original, back in zip(rows, read, strict=True):
        assert list(back) == list(original)
        assert back["oracle"] == ("true" if original["oracle"] else "false")
        for key, value in original.items():
            if value is None:
                assert back[key] == ""
            elif isinstance(value, float):
                assert float(back[key]) == value  # repr keeps every bit
    assert read[0]["gain_K"] == ""


# ----------------------------------------------------------------------- pareto_front


def _row(name, vibration, error, oracle=False):
    return {
        "estimator": name,
        "oracle": oracle,
        "felt_vibration_n": vibration,
        "estimate_error_rms_m": error,
    }


def test_pareto_front_keeps_the_non_dominated_rows():
    rows = [
        _row("a", 3.0, 1.0),  # front: least error
        _row("b", 2.0, 2.0),  # front
        _row("c", 2.5, 2.5),  # beaten by b on both
        _row("d", 1.0, 3.0),  # front: least vibration
        _row("e", 1.0, 3.5),  # beaten by d on error, tied on vibration
        _row("oracle", 0.1, 0.1, oracle=True),  # a bound: never ranked
        _row("failed", None, 0.5),  # no value: left out
    ]
    assert pareto_front(rows) == [0, 1, 3]


def test_pareto_front_keeps_exact_ties():
    rows = [_row("a", 1.0, 1.0), _row("b", 1.0, 1.0), _row("c", 2.0, 2.0)]
    assert pareto_front(rows) == [0, 1]


def test_pareto_front_of_oracle_only_is_empty():
    assert pareto_front([_row("oracle", 0.1, 0.1, oracle=True)]) == []


def test_pareto_figure_writes_a_png(wall_slide_trio, tmp_path):
    from mhi_mujoco.outputs.pareto import pareto_figure

    _, _, rows = wall_slide_trio
    path = tmp_path / "pareto.png"
    pareto_figure(rows, path, "wall_slide, 2 s")
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data) > 10_000  # a drawn figure, not an empty canvas


def test_a_lag_at_the_edge_of_the_search_is_shown_as_a_bound():
    from mhi_mujoco.analysis.leaderboard import MAX_LAG_S, format_leaderboard

    rows = [
        {"estimator": "slipping", "oracle": False, "gain_K": None, "lag_s": MAX_LAG_S},
        {"estimator": "leading", "oracle": False, "gain_K": None, "lag_s": -MAX_LAG_S},
        {"estimator": "fine", "oracle": False, "gain_K": None, "lag_s": 0.0045},
    ]
    lines = format_leaderboard(rows).splitlines()[2:]
    assert lines[0].endswith("≥50.00") and lines[1].endswith("≤-50.00")
    assert lines[2].endswith(" 4.50")


def _annotations(rows):
    import matplotlib.pyplot as plt

    from mhi_mujoco.outputs.pareto import draw_pareto

    fig = draw_pareto([{**row, "gain_K": None} for row in rows], "coinciding")
    try:
        (ax,) = fig.axes
        legend = [t.get_text() for t in ax.get_legend().get_texts()]
        return [t.get_text() for t in ax.texts], legend
    finally:
        plt.close(fig)


def test_pareto_figure_names_coinciding_points_together():
    rows = [
        _row("raw", 0.004, 0.002),
        _row("smoother", 0.001, 0.0005),
        _row("fusion", 0.001, 0.0005),
        _row("kalman", 0.0010001, 0.0005),  # within the tolerance: on the same spot
        _row("oracle", 1e-5, 1e-6, oracle=True),
    ]
    texts, legend = _annotations(rows)
    assert texts == ["smoother = fusion = kalman"]
    assert {"raw", "smoother", "fusion", "kalman", "oracle (bound)"} <= set(legend)


def test_pareto_figure_names_no_point_that_stands_alone():
    rows = [_row("raw", 0.004, 0.002), _row("smoother", 0.001, 0.0005)]
    assert _annotations(rows)[0] == []
