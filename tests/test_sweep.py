import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest

from mhi_mujoco.cli import main
from mhi_mujoco.core.errors import ScenarioError, SimulationError
from mhi_mujoco.core.tables import csv_cell
from mhi_mujoco.estimators.gain import smoother_gain
from mhi_mujoco.loop.batch import batch_key
from mhi_mujoco.loop.engine import simulate
from mhi_mujoco.loop.metrics import FLAG_METRICS, METRIC_NAMES, TEXT_METRICS
from mhi_mujoco.loop.scenario import load_scenario
from mhi_mujoco.perception.annoyance import AnnoyanceCfg, felt_vibration
from mhi_mujoco.signals.contact import force_magnitude
from mhi_mujoco.studies.sweep import grid as sweep_module
from mhi_mujoco.studies.sweep.grid import (
    RESULT_METRICS,
    latin_hypercube,
    load_sweep,
    plan_sweep,
    run_chunk,
    sweep_from_dict,
)

# Short trials that reach the wall at once: contact from about 0.07 s.
TINY_SET = """
[set]
duration_s = 0.3
"wall.distance_m" = 0.002
"operator.press_speed_m_per_s" = 0.05
"""
TINY = f"""
base = "wall_slide"
seeds = [3, 4]
{TINY_SET}
[grid]
"wall.stiffness_n_per_mm" = [0.4, 0.8]
"estimator.name" = ["raw", "smoother"]
"""


def _file(tmp_path: Path, text: str, name: str = "tiny.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _sweep(path: Path, out: Path, *extra: str) -> int:
    return main(["sweep", str(path), "--out", str(out), *extra])


def _rows(out: Path) -> list[dict[str, str]]:
    with (out / "results.csv").open(newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


# --- parsing ---


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "trials", "groups"),
    # TM × δM batches apart; K shares one; a compliant mount has a model of its own
    [
        ("rates", 4 * 4 * 3 * 3, 16),
        ("gain", 16 * 8, 1),
        ("zwidth", 15 * 3 * 4 * 6 * 8, 2),
        ("zwidth_exact", 14 * 3 * 8, 1),
        ("quantization", 6 * 4 * 3 * 8, 12),
    ],
)
def test_bundled_sweeps_plan_their_trials_and_batches(name, trials, groups):
    cfg = load_sweep(name)
    plan = plan_sweep(cfg)
    assert (plan.ntrials, len(plan.groups)) == (trials, groups)
    assert sorted(int(t) for c in plan.chunks for t in c) == list(range(trials))


def test_gain_sweep_spans_005_to_1_with_equation_3():
    values = dict(load_sweep("gain").grid)["estimator.smoother.gain"]
    assert (min(v for v in values if v), max(values)) == (0.05, 1.0)
    assert 0.0 in values  # 0: equation 3's K


def test_seeds_as_an_integer_and_overrides_reach_the_sweep(tmp_path):
    path = _file(tmp_path, TINY)
    cfg = load_sweep(
        str(path),
        ["seeds=3", "set.duration_s=0.2", "grid.wall.stiffness_n_per_mm=[0.5, 0.6, 0.7]"],
    )
    assert cfg.seeds == (0, 1, 2)
    assert dict(cfg.fixed)["duration_s"] == 0.2
    assert dict(cfg.grid)["wall.stiffness_n_per_mm"] == (0.5, 0.6, 0.7)
    assert cfg.ntrials == 3 * 2 * 3


def test_dotted_keys_written_as_tables_are_the_same_keys(tmp_path):
    quoted = load_sweep(str(_file(tmp_path, TINY)))
    nested = TINY.replace('"wall.stiffness_n_per_mm" = ', "wall.stiffness_n_per_mm = ")
    assert load_sweep(str(_file(tmp_path, nested, "nested.toml"))).keys == quoted.keys


BASE = 'base = "wall_slide"\n'


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (BASE + "bse = 1\n[grid]\nduration_s = [0.2]", r"unknown key 'bse' in the sweep file"),
        ("[grid]\nduration_s = [0.2]", r"base: missing"),
        (BASE + '[grid]\n"wall.stifness" = [0.5]', r"\[grid\] unknown key 'wall.stifness'"),
        (BASE + '[grid]\n"wall.stiffness_n_per_mm" = []', r"the grid is empty"),
        (BASE + "[grid]", r"the sweep varies nothing"),
        (BASE + "[grid]\nduration_s = 0.2", r"grid.duration_s = 0.2: must be a list"),
        (
            BASE + '[grid]\n"wall.stiffness_n_per_mm" = [0.5, 900.0]',
            r"\[grid\] wall.stiffness_n_per_mm = 900.0: must be in \[1e-06, 100\]",
        ),
        (BASE + '[grid]\n"wall.stiffness_n_per_mm" = [0.5, 0.5]', r"0.5 appears twice"),
        (BASE + '[grid]\n"estimator.name" = ["rwa"]', r"\[grid\] .*'rwa'"),
        (
            BASE + '[grid]\n"timing.platform_period_s" = [0.0105]',
            r"\[grid\] timing.platform_period_s = 0.0105 is not an integer multiple",
        ),
        (  # each value is fine alone, the combination is not
            BASE + '[grid]\n"timing.haptic_period_s" = [0.001, 0.002]\n'
            '"timing.platform_period_s" = [0.005]',
            r"\[grid\] the point timing.haptic_period_s=0.002, timing.platform_period_s=0.005: "
            r"timing.platform_period_s = 0.005 is not an integer multiple",
        ),
        (  # δH above VM·TM: equation 3 has no K, found before anything runs
            BASE + '[grid]\n"sensing.encoder_quantum_m" = [0.00001, 0.005]',
            r"equation 3 gives K <= 0",
        ),
        (
            BASE + '[zip]\n"wall.stiffness_n_per_mm" = [0.4, 0.8]\n"duration_s" = [0.2]',
            r"zip: lists of different lengths \(wall.stiffness_n_per_mm has 2, duration_s has 1\)",
        ),
        (BASE + "[grid]\nseed = [1, 2]", r"grid.seed: not a key to sweep \(give seeds at the top"),
        (
            BASE + "[set]\nduration_s = 0.2\n[grid]\nduration_s = [0.3]",
            r"grid.duration_s: already given in \[set\]",
        ),
        (BASE + "seeds = 0\n[grid]\nduration_s = [0.2]", r"seeds = 0: .*N must be in \[1, "),
        (BASE + "seeds = [1, 1]\n[grid]\nduration_s = [0.2]", r"seeds: a seed appears twice"),
        (BASE + '[sample]\nn = 4\n"wall.damping_n_s_per_mm" = [1.0, 0.5]', r"low < high"),
        (BASE + '[sample]\n"wall.damping_n_s_per_mm" = [0.0, 0.5]', r"sample.n = 0: give"),
        (
            BASE + '[sample]\nn = 2\n"wall.damping_n_s_per_mm" = [0.0, 900.0]',
            r"\[sample\] wall.damping_n_s_per_mm = [0-9.]+: must be in \[0, 10\] "
            r"\(drawn from the range \[0.0, 900.0\]\)",
        ),
        (BASE + '[grid]\nduration_s = [0.2]\n[plot]\nx = "wall"', r"plot.x = 'wall': not a swept"),
        (
            BASE + '[grid]\n"wall.stiffness_n_per_mm" = [0.5, 1.0]\n[zwidth]\nstifness = "a"',
            r"zwidth.stifness: unknown key \(valid: stiffness, damping, unstable_fraction, design, "
            r"search_seeds, refine_steps, root_offsets\)",
        ),
        (
            BASE + '[grid]\n"wall.stiffness_n_per_mm" = [0.5, 1.0]\n[zwidth]\n'
            'stiffness = "wall.stiffness_n_per_mm"\ndamping = "wall.damping_n_s_per_mm"',
            r"zwidth.damping = 'wall.damping_n_s_per_mm': must name a \[grid\] key",
        ),
        (
            BASE + '[grid]\n"wall.stiffness_n_per_mm" = [0.5]\n"wall.damping_n_s_per_mm" = [0.0]'
            '\n[zwidth]\nstiffness = "wall.stiffness_n_per_mm"'
            '\ndamping = "wall.damping_n_s_per_mm"',
            r"needs at least 2 stiffness values to bracket a boundary",
        ),
        (
            BASE
            + '[grid]\n"wall.stiffness_n_per_mm" = [0.5, 1.0]\n"wall.damping_n_s_per_mm" = [0.0]'
            '\n[zwidth]\nstiffness = "wall.stiffness_n_per_mm"\ndamping = "wall.damping_n_s_per_mm"'
            "\nunstable_fraction = 0",
            r"zwidth.unstable_fraction = 0.0: must be in \(0, 1\]",
        ),
        (
            BASE + '[grid]\n"wall.stiffness_n_per_mm" = [0.5, 1.0]\n"label.x" = ["a", "b"]'
            '\n[zwidth]\nstiffness = "wall.stiffness_n_per_mm"\ndamping = "label.x"',
            r"zwidth.damping = 'label.x': must be a damping key, its unit in its name",
        ),
        (
            BASE
            + '[grid]\n"wall.stiffness_n_per_mm" = [0.5, 1.0]\n"wall.damping_n_s_per_mm" = [0.0]'
            '\n[zwidth]\nstiffness = "wall.damping_n_s_per_mm"'
            '\ndamping = "wall.stiffness_n_per_mm"',
            r"zwidth.stiffness = 'wall.damping_n_s_per_mm': must be a stiffness key",
        ),
        (BASE + '[grid]\n"label." = ["a"]', r"label.: a label needs a name"),
        (
            BASE + '[set]\n"label.x" = 1\n[grid]\nduration_s = [0.2]',
            r"label.x: a label names the points of \[grid\] or \[zip\]; it cannot be set",
        ),
        (
            BASE + '[grid]\n"platform.control" = ["velocity", "positon"]',
            r"platform.control = 'positon': not a registered platform controller; registered: "
            r"velocity, position_on_odometry",
        ),
        (
            BASE + '[grid]\n"device.friction_n" = [0.0, -1.0]',
            r"device.friction_n = -1.0: must be in \[0, 5\]",
        ),
        (
            BASE + '[grid]\nduration_s = [0.2]\n[plot]\ny = "vibration"',
            r"plot.y = 'vibration': neither a metric nor a swept key",
        ),
        (  # the verdict's name is text: plot unstable instead
            BASE + '[grid]\nduration_s = [0.2]\n[plot]\ny = "verdict"',
            r"plot.y = 'verdict': a text metric .*not a number",
        ),
    ],
)
def test_bad_sweeps_are_one_line_errors_before_anything_runs(tmp_path, capsys, text, match):
    path = _file(tmp_path, text)
    out = tmp_path / "out"
    assert _sweep(path, out) == 1
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert error.startswith("mhi-mujoco: error: ")
    assert re.search(match, error), error
    assert not out.exists()  # nothing written


def test_a_sweep_over_max_trials_asks_for_yes(tmp_path, capsys):
    path = _file(tmp_path, TINY)  # 8 trials
    out = tmp_path / "out"
    assert _sweep(path, out, "--max-trials", "7") == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0] == "tiny: 8 trials (4 points × 2 seeds)"  # the count comes first
    assert "more than --max-trials 7; pass --yes" in err[-1]
    assert not out.exists()


def test_a_scenario_is_not_taken_for_a_sweep():
    with pytest.raises(ScenarioError, match="is a scenario, not a sweep"):
        load_sweep(str(Path(__file__).parents[1] / "scenarios" / "wall_slide.toml"))


def test_latin_hypercube_puts_one_point_in_every_stratum_of_every_axis():
    unit = latin_hypercube(50, 3, seed=7)
    assert unit.shape == (50, 3) and ((unit >= 0) & (unit < 1)).all()
    for axis in unit.T:  # exactly one point per 1/50 stratum
        assert sorted(np.floor(axis * 50).astype(int)) == list(range(50))
    np.testing.assert_array_equal(unit, latin_hypercube(50, 3, seed=7))  # seeded
    assert not np.array_equal(unit, latin_hypercube(50, 3, seed=8))


def test_sampled_points_lie_in_their_ranges(tmp_path):
    text = BASE + '[sample]\nn = 6\nseed = 1\n"wall.damping_n_s_per_mm" = [0.0, 0.5]\n'
    plan = plan_sweep(load_sweep(str(_file(tmp_path, text))))
    values = [dict(plan.point(p))["wall.damping_n_s_per_mm"] for p in range(6)]
    assert all(0.0 <= v < 0.5 for v in values) and len(set(values)) == 6


# --- grouping and chunks ---


@pytest.mark.parametrize(
    ("grid", "groups"),
    [
        ({"wall.stiffness_n_per_mm": [0.4, 0.8], "estimator.name": ["raw", "smoother"]}, 1),
        ({"timing.platform_period_s": [0.01, 0.02], "estimator.name": ["raw", "smoother"]}, 2),
        ({"duration_s": [0.2, 0.3], "sensing.odometry_quantum_m": [0.001, 0.002]}, 4),
        ({"operator.phases": [["approach", "press"], ["approach", "hold"]]}, 2),
    ],
)
def test_trials_that_cannot_share_a_batch_fall_into_separate_groups(grid, groups):
    cfg = sweep_from_dict({"base": "wall_slide", "seeds": 2, "grid": grid})
    plan = plan_sweep(cfg, chunk_trials=3)
    assert len(plan.groups) == groups
    for index in range(len(plan.chunks)):
        chunk = plan.chunk(index)
        assert len(chunk.trials) <= 3
        assert len({batch_key(s) for s in chunk.scenarios}) == 1  # one batch each
        names = [s.estimator.name for s in chunk.scenarios]
        assert names == sorted(names, key=names.index)  # one estimator's trials adjacent
        assert [s.seed for s in chunk.scenarios] == [cfg.seeds[t % 2] for t in chunk.trials]


def test_a_value_invalid_alone_is_accepted_where_every_point_takes_it():
    # TH = 4 ms does not divide the base TM = 10 ms, but divides both swept TM.
    grid = {"timing.haptic_period_s": [0.004], "timing.platform_period_s": [0.008, 0.012]}
    plan = plan_sweep(sweep_from_dict({"base": "wall_slide", "grid": grid}))
    assert len(plan.groups) == 2


def test_chunks_are_near_equal_and_depend_on_chunk_trials_only():
    cfg = sweep_from_dict(
        {"base": "wall_slide", "seeds": 7, "grid": {"wall.stiffness_n_per_mm": [0.4]}}
    )
    assert [len(c) for c in plan_sweep(cfg, chunk_trials=3).chunks] == [3, 2, 2]
    assert [len(c) for c in plan_sweep(cfg, chunk_trials=7).chunks] == [7]


# --- running ---


@pytest.mark.slow
def test_rows_equal_the_summary_of_the_same_run(tmp_path):
    path = _file(tmp_path, TINY)
    assert _sweep(path, tmp_path / "sweep") == 0
    rows = _rows(tmp_path / "sweep")
    point = ("0.8", "raw", "4")
    (row,) = [
        r for r in rows if (r["wall.stiffness_n_per_mm"], r["estimator.name"], r["seed"]) == point
    ]
    assert (row["failed"], row["failure_cause"]) == ("false", "")
    overrides = ["duration_s=0.3", "wall.distance_m=0.002", "operator.press_speed_m_per_s=0.05"]
    overrides += ["wall.stiffness_n_per_mm=0.8", "estimator.name=raw"]
    args = [a for o in overrides for a in ("--set", o)]
    assert main(["run", "wall_slide", "--out", str(tmp_path / "run"), "--seed", "4", *args]) == 0
    metrics = json.loads((tmp_path / "run" / "summary.json").read_text())["metrics"]
    assert metrics["force_max_n"] > 1.0  # the trial touched the wall
    for name in METRIC_NAMES:
        if metrics[name] is None:  # undefined (no hold to assess): an empty cell
            assert row[name] == "", name
            continue
        if name in FLAG_METRICS:  # a flag: true or false in the CSV, as in the JSON
            assert row[name] == json.dumps(metrics[name]), name
            continue
        if name in TEXT_METRICS:  # a verdict's name or reason: the same text
            assert row[name] == metrics[name], name
            continue
        # A batch of several trials differs from a one-trial run in the FFT's last bits.
        assert float(row[name]) == pytest.approx(metrics[name], rel=1e-9, abs=1e-15), name
    scenario = load_scenario("wall_slide", [*overrides, "seed=4"])
    trace = simulate([scenario], keep=("force",))
    felt = felt_vibration(force_magnitude(trace.force), 0.001, AnnoyanceCfg())[0]
    assert float(row["felt_vibration_n"]) == pytest.approx(felt, rel=1e-9)  # same detector


def test_results_have_the_documented_columns_in_trial_order(tmp_path):
    pyarrow = pytest.importorskip("pyarrow.parquet")
    out = tmp_path / "out"
    assert _sweep(_file(tmp_path, TINY), out) == 0
    rows = _rows(out)
    assert list(rows[0]) == [
        "wall.stiffness_n_per_mm",
        "estimator.name",
        "seed",
        "trial",
        *METRIC_NAMES,
        "felt_vibration_n",
        "gain_K",
        "failed",
        "failure_cause",
    ]
    assert [r["trial"] for r in rows] == [str(t) for t in range(8)]
    assert [r["seed"] for r in rows[:4]] == ["3", "4", "3", "4"]  # points, then seeds
    # The smoother ran with equation 3's K; raw has none.
    k = smoother_gain(0.001, 0.01, 0.4, 1e-5)
    assert {r["gain_K"] for r in rows if r["estimator.name"] == "raw"} == {""}
    for r in rows:
        if r["estimator.name"] == "smoother":
            assert float(r["gain_K"]) == pytest.approx(k, rel=1e-12)
    table = pyarrow.read_table(out / "results.parquet").to_pydict()
    assert list(table) == list(rows[0])
    for name in RESULT_METRICS:  # the same numbers, bit for bit
        assert [csv_cell(v) for v in table[name]] == [r[name] for r in rows]
    summary = json.loads((out / "sweep.json").read_text())
    assert (summary["trials"], summary["points"], summary["chunks"]) == (8, 4, 1)
    assert summary["simulated_trial_s"] == pytest.approx(8 * 0.3)
    assert summary["executor"]["executor"] == "local" and summary["versions"]["mujoco"]
    assert (out / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_the_batch_threads_do_not_change_a_single_bit(tmp_path):
    path = _file(tmp_path, TINY)
    assert _sweep(path, tmp_path / "one", "--nthread", "1") == 0
    assert _sweep(path, tmp_path / "two", "--nthread", "2") == 0
    assert (tmp_path / "one" / "results.csv").read_bytes() == (
        tmp_path / "two" / "results.csv"
    ).read_bytes()


@pytest.mark.slow
@pytest.mark.parametrize(
    "extra",
    [
        '[plot]\nx = "wall.stiffness_n_per_mm"\ny = "vibration_rms_n"\nhue = "estimator.name"',
        '[plot]\nx = "wall.stiffness_n_per_mm"\ny = "estimator.name"\nz = "force_max_n"',
        '[sample]\nn = 2\n"wall.damping_n_s_per_mm" = [0.0, 0.2]',
    ],
    ids=["line", "heatmap", "sampled"],
)
def test_every_kind_of_figure_is_written(tmp_path, extra):
    text = TINY.replace("seeds = [3, 4]", "seeds = [3]").replace(
        '"estimator.name" = ["raw", "smoother"]', '"estimator.name" = ["raw"]'
    )
    out = tmp_path / "out"
    assert _sweep(_file(tmp_path, text + extra), out) == 0
    assert (out / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    if "sample" in extra:
        assert "wall.damping_n_s_per_mm" in _rows(out)[0]  # a column for a sampled key


@pytest.mark.slow
def test_resume_continues_an_interrupted_sweep_to_the_same_bytes(tmp_path, monkeypatch, capsys):
    import mhi_mujoco.studies.sweep.report as report

    path = _file(tmp_path, TINY.replace("seeds = [3, 4]", "seeds = [3]"))
    whole = tmp_path / "whole"
    assert _sweep(path, whole, "--chunk-trials", "2") == 0
    assert not (whole / ".partial").exists()

    original, calls = report.keep_chunk, []

    def interrupt_after_the_first_chunk(*args):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        original(*args)

    out = tmp_path / "interrupted"
    monkeypatch.setattr(report, "keep_chunk", interrupt_after_the_first_chunk)
    assert _sweep(path, out, "--chunk-trials", "2") == 130
    assert "1 finished chunk(s) are kept" in capsys.readouterr().err
    assert sorted(p.name for p in (out / ".partial").iterdir()) == [
        "chunk_00000.npz",
        "sweep.json",
    ]
    assert not (out / "results.csv").exists()
    monkeypatch.undo()
    # Without --resume (or --force) an interrupted sweep is refused; another sweep too.
    assert _sweep(path, out, "--chunk-trials", "2") == 1
    assert "holds an interrupted run; pass --resume" in capsys.readouterr().err
    assert _sweep(path, out, "--chunk-trials", "2", "--resume", "--set", "seeds=[5]") == 1
    assert "made with another sweep configuration" in capsys.readouterr().err
    assert _sweep(path, out, "--chunk-trials", "2", "--resume") == 0
    assert (out / "results.csv").read_bytes() == (whole / "results.csv").read_bytes()
    assert not (out / ".partial").exists()
    assert json.loads((out / "sweep.json").read_text())["chunks_resumed"] == 1
    # Finished results are not overwritten without --force.
    assert _sweep(path, out) == 1
    assert "already holds" in capsys.readouterr().err
    assert _sweep(path, tmp_path / "none", "--resume") == 1
    assert "holds no interrupted run" in capsys.readouterr().err


def test_a_chunk_that_diverges_whole_is_a_chunk_of_failed_trials(tmp_path, monkeypatch, capsys):
    class Diverging:
        def run(self, **kwargs):
            raise SimulationError("trial 0 (wall_slide) diverged by t = 0.010 s: NaN")

    monkeypatch.setattr(sweep_module, "build_loop", lambda *args, **kwargs: Diverging())
    plan = plan_sweep(load_sweep(str(_file(tmp_path, TINY))), chunk_trials=8)
    done = run_chunk(plan.chunk(0), 1)
    assert done["failed"] == [True] * 8
    assert set(done["failure_cause"]) == {"trial 0 (wall_slide) diverged by t = 0.010 s: NaN"}
    assert all(v is None for name in RESULT_METRICS for v in done["columns"][name])
    out = tmp_path / "out"
    assert _sweep(_file(tmp_path, TINY), out) == 3  # written, with failed trials
    assert {r["failed"] for r in _rows(out)} == {"true"}
    assert "8 of 8 trials failed" in capsys.readouterr().err


@pytest.mark.slow
def test_a_zwidth_sweep_writes_the_boundary_table_and_figure(tmp_path, capsys):
    # Taps on walls of 0.5 and 16 N/mm held by a light grip: the soft wall is stable,
    # the stiff one chatters; the rows say which boundaries the grid brackets.
    text = """
base = "wall_tap"
seeds = 1
[set]
"operator.arm_damping_n_s_per_m" = 1.0
[grid]
"wall.stiffness_n_per_mm" = [0.25, 16.0]
"wall.damping_n_s_per_mm" = [0.0, 0.001]
[zip]
"label.device" = ["ideal", "friction"]
"device.friction_n" = [0.0, 0.04]
[zwidth]
stiffness = "wall.stiffness_n_per_mm"
damping = "wall.damping_n_s_per_mm"
"""
    out = tmp_path / "zw"
    assert _sweep(_file(tmp_path, text), out) == 0
    printed = capsys.readouterr().out
    assert "boundary [N/mm]" in printed
    for name in ("results.csv", "sweep.json", "zwidth.csv", "zwidth.png"):
        assert (out / name).stat().st_size > 0, name
    with (out / "zwidth.csv").open(newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 4  # 2 devices × 2 damping values
    assert {r["label.device"] for r in rows} == {"ideal", "friction"}
    summary = json.loads((out / "sweep.json").read_text())["zwidth"]
    assert summary["bracketed"] + summary["below_grid"] + summary["above_grid"] == 4
    results = _rows(out)
    for row in rows:  # each boundary agrees with the trials' flags
        trials = [
            r
            for r in results
            if r["label.device"] == row["label.device"]
            and r["wall.damping_n_s_per_mm"] == row["wall.damping_n_s_per_mm"]
        ]
        # An undecided trial (``unstable`` empty) has no vote: the grid's status is over
        # the stiffness values that have one.
        flags = {
            float(r["wall.stiffness_n_per_mm"]): r["unstable"] == "true"
            for r in trials
            if r["unstable"] != ""
        }
        if row["status"] == "bracketed":
            assert not flags[float(row["stable_max"])] and flags[float(row["unstable_min"])]
        elif row["status"] == "below_grid":
            assert flags[min(flags)] and row["stable_max"] == ""
        else:
            assert not any(flags.values()) and row["unstable_min"] == ""


def test_a_sweeps_measures_are_columns_of_its_results(tmp_path):
    path = _file(tmp_path, 'measures = ["force_step", "felt"]\n' + TINY)
    assert _sweep(path, tmp_path / "out") == 0
    rows = _rows(tmp_path / "out")
    header = list(rows[0])
    assert header[header.index("gain_K") + 1 : header.index("failed")] == ["force_step", "felt"]
    for row in rows:
        # the measures and the metrics they repeat: one law each
        assert float(row["force_step"]) == pytest.approx(float(row["force_jump_max_n"]), rel=1e-12)
        assert float(row["felt"]) == pytest.approx(float(row["felt_vibration_n"]), rel=1e-12)
    import pyarrow.parquet as pq

    table = pq.read_table(tmp_path / "out" / "results.parquet")
    assert str(table.schema.field("force_step").type) == "double"


@pytest.mark.parametrize(
    ("measures", "message"),
    [
        ('["nope"]', r"measures = 'nope': not a registered measure; registered: felt"),
        ('["felt", "felt"]', r"measures = 'felt': given twice"),
        ('"felt"', r"measures = 'felt': must be a list of names"),
    ],
)
def test_a_bad_measure_of_a_sweep_is_a_one_line_error(tmp_path, capsys, measures, message):
    path = _file(tmp_path, f"measures = {measures}\n" + TINY)
    assert _sweep(path, tmp_path / "out") == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and re.search(message, err), err
    assert not (tmp_path / "out").exists()
