"""Pinned baselines of headline numbers: ``mhi-mujoco check`` and the pytest plug-in's
fixtures, as a lab's CI would use them."""

import json
import math

import pytest

from mhi_mujoco.cli import main
from mhi_mujoco.studies.baseline import BaselineCfg, Change, _statistics

pytest_plugins = ["pytester"]

PIN = ["--pin", "wall_slide", "--estimator", "raw,smoother", "--set", "duration_s=1.5"]


def test_the_tolerance_is_k_standard_errors_of_a_difference_of_means():
    cfg = BaselineCfg(scenario="wall_slide", seeds=(0, 1, 2, 3), k=3.0, rtol=1e-9)
    stats = _statistics([1.0, 2.0, 3.0, 4.0], cfg)
    sd = math.sqrt(5.0 / 3.0)  # the sample sd of 1..4
    assert stats["mean"] == 2.5 and stats["sd"] == pytest.approx(sd, rel=1e-12)
    assert stats["tolerance"] == pytest.approx(3.0 * sd * math.sqrt(2.0 / 4.0), rel=1e-12)
    # a number that does not move from seed to seed keeps a floor relative to its size
    assert _statistics([2.0] * 4, cfg)["tolerance"] == pytest.approx(2e-9, rel=1e-12)
    # one undefined seed leaves the mean undefined, which a check compares as such
    assert _statistics([1.0, None, 3.0, 4.0], cfg)["mean"] is None
    assert Change("raw", "lag_s", None, 1.0, 0.1).moved and not Change("a", "b", 1, 1.05, 0.1).moved


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"seeds": (3,)}, r"seeds = \[3\]: a baseline needs at least 2 seeds"),
        ({"seeds": (1, 1)}, r"seeds = \[1, 1\]: each seed once"),
        ({"k": 0.0}, r"k = 0.0: must be a finite number > 0"),
        ({"metrics": ()}, r"metrics: pin at least one headline number"),
    ],
)
def test_a_bad_baseline_config_is_a_one_line_error(changes, message):
    from mhi_mujoco.core.errors import ScenarioError

    with pytest.raises(ScenarioError, match=message):
        BaselineCfg(scenario="wall_slide", **changes)


@pytest.fixture(scope="module")
def pinned(tmp_path_factory):
    path = tmp_path_factory.mktemp("baseline") / "baseline.json"
    assert main(["check", str(path), *PIN, "--seeds", "3"]) == 0
    return path


def test_a_pinned_baseline_checks_clean_and_refuses_to_be_overwritten(pinned, capsys):
    data = json.loads(pinned.read_text())
    assert set(data["trials"]) == {"raw", "smoother"}
    raw = data["trials"]["raw"]["felt_vibration_n"]
    assert len(raw["seeds"]) == 3 and raw["sd"] > 0 and raw["tolerance"] > 0
    # the paper's point, pinned: the smoother's felt vibration below raw's
    assert data["trials"]["smoother"]["felt_vibration_n"]["mean"] < raw["mean"]
    capsys.readouterr()
    assert main(["check", str(pinned)]) == 0
    out = capsys.readouterr().out
    assert "10 headline numbers within their tolerance" in out and "MOVED" not in out
    assert main(["check", str(pinned), *PIN]) == 1
    assert "exists; check against it without --pin" in capsys.readouterr().err


def test_a_number_that_moved_fails_the_check_with_the_table(pinned, tmp_path, capsys):
    data = json.loads(pinned.read_text())
    number = data["trials"]["smoother"]["lag_s"]
    number["mean"] += 10 * number["tolerance"]  # as if the smoother had changed
    moved = tmp_path / "moved.json"
    moved.write_text(json.dumps(data))
    assert main(["check", str(moved)]) == 1
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1
    assert "1 of 10 headline numbers" in captured.err and "smoother lag_s" in captured.err
    (line,) = [row for row in captured.out.splitlines() if row.startswith("smoother  lag_s")]
    assert line.endswith("MOVED")


@pytest.mark.parametrize(
    "text, message",
    [
        (None, "no such file"),
        ("{", "not readable as JSON"),
        ('{"kind": "other"}', "not a baseline"),
        (
            '{"kind": "mhi-mujoco baseline", "format": 1, "config": {"scenaro": "x"}}',
            "unknown config keys scenaro",
        ),
    ],
)
def test_a_file_that_is_not_a_baseline_is_a_one_line_error(tmp_path, capsys, text, message):
    path = tmp_path / "b.json"
    if text is not None:
        path.write_text(text)
    assert main(["check", str(path)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err


LAB_CONFTEST = '''
import os

import numpy as np

from mhi_mujoco import plugins


class Lab(plugins.EstimatorBase):
    """The lab's estimator: raw odometry, or (LAB_MODE=mid) half-way between the last two
    samples: a change a baseline must catch."""

    def __init__(self, context):
        self.previous = np.zeros((context.nsim, 3))
        self.pose = np.zeros((context.nsim, 3))

    def reset(self, inputs):
        self.previous[:] = inputs.odometry
        self.pose[:] = inputs.odometry

    def update(self, inputs):
        if os.environ.get("LAB_MODE") != "mid":
            return inputs.odometry
        new = inputs.odometry_new
        self.pose[new] = 0.5 * (self.previous[new] + inputs.odometry[new])
        self.previous[new] = inputs.odometry[new]
        return self.pose


plugins.register("estimator", "lab", Lab, replace=True)
'''

LAB_TEST = """
def test_pin(mhi_pin):
    mhi_pin("wall_slide", "baseline.json", ["duration_s=1.5"], estimators=["lab"], seeds=3)


def test_the_lab_estimator_keeps_its_numbers(mhi_baseline, request):
    changes = mhi_baseline("baseline.json")
    if not request.config.getoption("mhi_update_baselines"):
        assert len(changes) == 5 and not any(c.moved for c in changes)


def test_run(mhi_run):
    (row,) = mhi_run("wall_press", ["duration_s=0.5"], estimators=["lab"])
    assert row["force_max_n"] >= 0
"""


@pytest.mark.slow
def test_the_pytest_plugin_catches_a_change_of_a_labs_component(pytester, monkeypatch):
    pytester.makeconftest(LAB_CONFTEST)
    pytester.makepyfile(test_lab=LAB_TEST)
    monkeypatch.delenv("LAB_MODE", raising=False)
    pinned = pytester.runpytest_subprocess("-p", "no:cacheprovider", "-k", "pin")
    pinned.assert_outcomes(passed=1)
    same = pytester.runpytest_subprocess("-p", "no:cacheprovider", "-k", "keeps or run")
    same.assert_outcomes(passed=2)
    monkeypatch.setenv("LAB_MODE", "mid")  # the lab changed its estimator
    changed = pytester.runpytest_subprocess("-p", "no:cacheprovider", "-k", "keeps")
    changed.assert_outcomes(failed=1)
    text = changed.stdout.str()
    assert "headline numbers of baseline.json moved beyond their tolerance" in text
    assert "MOVED" in text and "felt_vibration_n" in text
    # meant it: re-pin, then it holds again
    pytester.runpytest_subprocess(
        "-p", "no:cacheprovider", "-k", "keeps", "--mhi-update-baselines"
    ).assert_outcomes(passed=1)
    pytester.runpytest_subprocess("-p", "no:cacheprovider", "-k", "keeps").assert_outcomes(passed=1)
