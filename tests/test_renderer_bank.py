"""Several renderers in one batch: ``run --renderer wall,proxy`` beside ``--estimator``,
each trial rendered as a lone renderer would render it."""

import json

import numpy as np
import pytest

from mhi_mujoco.cli import main
from mhi_mujoco.rendering.bank import RendererBank, renderer_groups


class _Scaled:
    """A renderer of f = gain · x, its force updated in place; it remembers the force it
    found before each render (what the loop's safety left)."""

    renders_truth = False

    def __init__(self, n: int, gain: float):
        self.gain, self.force, self.depth = gain, np.zeros((n, 3)), np.zeros(n)
        self.seen = []

    def reset(self, x):
        self.force[:] = 0.0

    def render(self, x):
        self.seen.append(self.force.copy())
        self.force[:] = self.gain * x
        self.depth[:] = self.gain
        return self.force

    def series(self):
        return {"tag": self.depth}


def test_the_bank_gathers_each_groups_force_and_hands_back_the_safetys():
    assert {k: v.tolist() for k, v in renderer_groups(["a", "b", "a"]).items()} == {
        "a": [0, 2], "b": [1]
    }  # fmt: skip
    a, b = _Scaled(2, 1.0), _Scaled(1, 10.0)
    bank = RendererBank([(np.array([0, 2]), a), (np.array([1]), b)], 3)
    x = np.arange(9.0).reshape(3, 3)
    bank.reset(x)
    force = bank.render(x)
    np.testing.assert_array_equal(force, [[0, 1, 2], [30, 40, 50], [6, 7, 8]])
    np.testing.assert_array_equal(bank.depth, [1.0, 10.0, 1.0])
    np.testing.assert_array_equal(bank.series()["tag"], [1.0, 10.0, 1.0])
    force *= 0.5  # the loop's safety, in place
    bank.render(x)
    np.testing.assert_array_equal(b.seen[-1], [[15, 20, 25]])  # as the safety left it
    np.testing.assert_array_equal(a.seen[-1], [[0, 0.5, 1], [3, 3.5, 4]])


@pytest.mark.slow
def test_run_renders_every_renderer_with_every_estimator_as_a_lone_run_would(tmp_path):
    common = ["--estimator", "raw,smoother", "--set", "duration_s=2"]
    assert (
        main(
            [
                "run",
                "wall_slide",
                "--renderer",
                "wall,proxy",
                *common,
                "--out",
                str(tmp_path / "both"),
            ]
        )
        == 0
    )
    trials = json.loads((tmp_path / "both" / "summary.json").read_text())["trials"]
    assert [(t["renderer"], t["estimator"]) for t in trials] == [
        ("wall", "raw"), ("wall", "smoother"), ("proxy", "raw"), ("proxy", "smoother")
    ]  # fmt: skip
    alone = []
    for renderer in ("wall", "proxy"):
        out = tmp_path / renderer
        assert main(["run", "wall_slide", "--renderer", renderer, *common, "--out", str(out)]) == 0
        alone += json.loads((out / "summary.json").read_text())["trials"]
    for mixed, single in zip(trials, alone, strict=True):
        assert mixed["metrics"] == single["metrics"]  # bit for bit
    header = (tmp_path / "both" / "leaderboard.csv").read_text().splitlines()[0].split(",")
    assert header[:2] == ["estimator", "renderer"]


def test_an_unknown_renderer_is_a_one_line_error_before_any_output(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", "wall_slide", "--renderer", "wall,wal", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--renderer = 'wal': not a registered renderer" in err
    assert not out.exists()
