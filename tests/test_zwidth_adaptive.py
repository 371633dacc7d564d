"""The adaptive Z-width design: its stages from the results so far, its trial count, a
resumed run's bytes, and a held-out study against the full model's exact boundary."""

from __future__ import annotations

import dataclasses
import json
import math
import textwrap

import numpy as np
import pytest

from mhi_mujoco.analysis.linearized import exact_boundary
from mhi_mujoco.cli.app import main
from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.studies.sweep.grid import load_sweep, plan_sweep
from mhi_mujoco.studies.sweep.report import _joined
from mhi_mujoco.studies.zwidth.adaptive import AdaptiveDesign
from mhi_mujoco.studies.zwidth.analysis import zwidth_boundary

GRID = [0.5, 0.71, 1.0, 1.41, 2.0, 2.83, 4.0, 5.66, 8.0, 11.3, 16.0, 22.6, 32.0, 45.3]


def _sweep_file(tmp_path, grid, seeds, dampings=(4.0,), extra="", design="adaptive"):
    text = textwrap.dedent(
        f"""\
        kind = "sweep"
        name = "held_out"
        base = "wall_press"
        seeds = {list(seeds)}

        [set]
        "estimator.name" = "oracle"
        "sensing.odometry_quantum_m" = 1e-6
        "operator.hold_s" = 3.0
        "duration_s" = 6.0

        [grid]
        "wall.stiffness_n_per_mm" = {list(grid)}
        "wall.damping_n_s_per_mm" = [0.0]
        "operator.arm_damping_n_s_per_m" = {list(dampings)}

        [zwidth]
        stiffness = "wall.stiffness_n_per_mm"
        damping = "wall.damping_n_s_per_mm"
        design = "{design}"
        {extra}
        """
    )
    path = tmp_path / "held_out.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _synthetic(stage_plan, roots: dict[float, float], rng) -> dict[str, list]:
    """A stage's results as a linear loop would give them: growth 0.41 /s per N/mm
    through each damping's root, ±0.02 /s seed to seed."""
    n = stage_plan.ntrials
    nseeds = len(stage_plan.cfg.seeds)
    table: dict[str, list] = {k: [] for k in stage_plan.keys}
    table |= {name: [] for name in ("seed", "trial", "growth_rate_per_s", "airtime_share")}
    table |= {name: [] for name in ("growth_rate_low_per_s", "growth_rate_high_per_s")}
    table |= {"unstable": [], "verdict": [], "failed": []}
    for t in range(n):
        pairs = dict(stage_plan.point(t // nseeds))
        for key in stage_plan.keys:
            table[key].append(pairs[key])
        k = pairs["wall.stiffness_n_per_mm"]
        g = 0.41 * (k - roots[pairs["operator.arm_damping_n_s_per_m"]]) + 0.02 * rng.normal()
        table["seed"].append(stage_plan.seed(t))
        table["trial"].append(t)
        table["growth_rate_per_s"].append(g)
        table["growth_rate_low_per_s"].append(g - 0.04)
        table["growth_rate_high_per_s"].append(g + 0.04)
        table["airtime_share"].append(0.0)
        table["unstable"].append(g > 0.04 or None if g > -0.04 else False)
        table["verdict"].append("unstable" if g > 0.04 else "stable" if g < -0.04 else "undecided")
        table["failed"].append(False)
    return table


def test_the_stages_bisect_refine_and_place_the_root(tmp_path):
    cfg = load_sweep(str(_sweep_file(tmp_path, GRID, range(8), dampings=(1.0, 4.0))))
    plan = plan_sweep(cfg)
    roots = {1.0: 2.218, 4.0: 8.245}
    design, rng = AdaptiveDesign(), np.random.default_rng(0)
    stage_plan, table, stages = design.first(plan), None, []
    while stage_plan is not None:
        stages.append(stage_plan)
        table = _joined(table, _synthetic(stage_plan, roots, rng), len(stages) - 1)
        stage_plan = design.next(plan, table)
    assert table is not None
    # 14 values: ⌈log₂ 15⌉ = 4 grid stages, 2 refining, 1 root; 2 seeds, then 8.
    assert len(stages) == 7
    assert [len(s.cfg.seeds) for s in stages] == [2] * 6 + [8]
    assert len(table["trial"]) == cfg.max_trials == 2 * (6 * 2 + 2 * 8)
    assert cfg.ntrials / cfg.max_trials == pytest.approx(4.0)
    # The first stage is the grid's middle value, every search stiffness a grid value.
    first = {dict(stages[0].point(i))["wall.stiffness_n_per_mm"] for i in range(2)}
    assert first == {GRID[6]}
    for stage in stages[:4]:
        for i in range(stage.cfg.npoints):
            assert dict(stage.point(i))["wall.stiffness_n_per_mm"] in GRID
    # The root stage: 8 % below the refined bracket's centre, and at it.
    for i in range(stages[-1].cfg.npoints // 2):
        low, centre = (dict(stages[-1].point(2 * i + j))["wall.stiffness_n_per_mm"] for j in (0, 1))
        assert low == pytest.approx(0.92 * centre, rel=1e-3)
    rows = zwidth_boundary(
        table,
        "wall.stiffness_n_per_mm",
        "wall.damping_n_s_per_mm",
        ("operator.arm_damping_n_s_per_m",),
    )
    for row in rows:
        root = roots[row["operator.arm_damping_n_s_per_m"]]
        assert row["fit"] == "growth_root"
        assert row["boundary"] == pytest.approx(root, rel=0.01)
        assert row["boundary_low"] < root < row["boundary_high"]


def test_a_boundary_beyond_the_grid_ends_the_search(tmp_path):
    cfg = load_sweep(str(_sweep_file(tmp_path, GRID[:5], range(4))))
    plan = plan_sweep(cfg)
    design, rng = AdaptiveDesign(), np.random.default_rng(1)
    stage_plan, table, count = design.first(plan), None, 0
    while stage_plan is not None:
        count += 1
        table = _joined(table, _synthetic(stage_plan, {4.0: 8.245}, rng), count - 1)
        stage_plan = design.next(plan, table)
    # Every value of the grid is stable: ⌈log₂ 6⌉ = 3 stages and no more.
    assert count == 3
    (row,) = zwidth_boundary(table, "wall.stiffness_n_per_mm", "wall.damping_n_s_per_mm")
    assert row["fit"] == "above_grid" and row["boundary_low"] == GRID[4]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ('design = "random"', "zwidth.design = 'random': must be one of grid, adaptive"),
        ("search_seeds = 9", "zwidth.search_seeds = 9: must be in [1, 8]"),
        ("refine_steps = -1", "zwidth.refine_steps = -1: must be in [0, 10]"),
        ("root_offsets = [0.1, -0.1]", "zwidth.root_offsets = [0.1, -0.1]: give two offsets"),
        ("root_offsets = 0.1", "zwidth.root_offsets = 0.1: give two numbers"),
    ],
)
def test_bad_adaptive_keys_are_one_line_errors(tmp_path, extra, message):
    text = _sweep_file(tmp_path, GRID, range(8)).read_text()
    if extra.startswith("design"):
        text = text.replace('design = "adaptive"', extra)
    else:
        text += extra + "\n"
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError, match=message.replace("[", r"\[").replace("]", r"\]")):
        load_sweep(str(path))


def test_the_bundled_zwidth_studies_are_adaptive_and_take_4x_fewer_trials():
    for name, grid in (("zwidth_exact", 14 * 3 * 8), ("zwidth", 15 * 3 * 4 * 6 * 8)):
        cfg = load_sweep(name)
        assert cfg.zwidth.design == "adaptive"
        assert cfg.ntrials == grid
        # 4 grid stages and 2 refining on 2 seeds, 2 × 8 at the root, per boundary.
        assert cfg.max_trials == grid // (len(dict(cfg.grid)["wall.stiffness_n_per_mm"]) * 8) * 28
        assert cfg.ntrials / cfg.max_trials >= 3.0


def _run(*args: str) -> int:
    return main(["sweep", *args])


@pytest.mark.slow
def test_an_adaptive_sweep_resumes_to_the_same_bytes(tmp_path, monkeypatch, capsys):
    import mhi_mujoco.studies.sweep.report as report

    path = _sweep_file(tmp_path, [2.0, 8.0, 11.3], range(2), extra="refine_steps = 0")
    whole = tmp_path / "whole"
    assert _run(str(path), "--out", str(whole)) == 0
    summary = json.loads((whole / "sweep.json").read_text())
    assert summary["design"]["kind"] == "adaptive"
    # ⌈log₂ 4⌉ = 2 grid stages on 2 seeds, no refining, the root's 2 × 2.
    stages = summary["design"]["stages"]
    assert [s["trials"] for s in stages] == [2, 2, 4]
    assert summary["trials"] == 8 == load_sweep(str(path)).max_trials
    original, calls = report.keep_chunk, []

    def interrupt_in_the_third_stage(*args):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        original(*args)

    out = tmp_path / "interrupted"
    monkeypatch.setattr(report, "keep_chunk", interrupt_in_the_third_stage)
    assert _run(str(path), "--out", str(out)) == 130
    monkeypatch.undo()
    capsys.readouterr()
    assert _run(str(path), "--out", str(out), "--resume") == 0
    assert (out / "results.csv").read_bytes() == (whole / "results.csv").read_bytes()
    assert (out / "zwidth.csv").read_bytes() == (whole / "zwidth.csv").read_bytes()
    assert json.loads((out / "sweep.json").read_text())["chunks_resumed"] == 2


@pytest.mark.slow
def test_a_held_out_study_finds_the_full_model_s_boundary(tmp_path, capsys):
    """Hand dampings no bundled file uses, a stiffness grid whose values are none of them
    within 4 % of a boundary: ``boundary`` within 2.5 % and ``exact`` within 1 % of the
    full model's boundary, computed here on its own (its own operating point, from a run
    at the row's first stiffness)."""
    grid = [round(0.6 * 1.5**i, 3) for i in range(9)]  # 0.6 to 15.4 N/mm
    path = _sweep_file(tmp_path, grid, range(8), dampings=(2.5, 6.0))
    out = tmp_path / "out"
    assert _run(str(path), "--out", str(out)) == 0
    summary = json.loads((out / "sweep.json").read_text())
    cfg = load_sweep(str(path))
    assert summary["trials"] <= cfg.max_trials == 2 * (6 * 2 + 2 * 8)
    for row in summary["zwidth"]["rows"]:
        b = row["operator.arm_damping_n_s_per_m"]
        scenario = plan_sweep(cfg).point_scenario(0)
        scenario = dataclasses.replace(
            scenario,
            operator=dataclasses.replace(scenario.operator, arm_damping_n_s_per_m=b),
        )
        full = exact_boundary(scenario).full / 1e3
        assert all(abs(k / full - 1) > 0.04 for k in grid)  # the grid is off the boundary
        assert row["exact"] == pytest.approx(full, rel=0.01)
        assert row["fit"] == "growth_root"
        assert row["boundary"] == pytest.approx(full, rel=0.025)
        assert math.isfinite(row["boundary_low"]) and math.isfinite(row["boundary_high"])
