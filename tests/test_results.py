"""Typed results: :class:`TrialMetrics` and :class:`RunSummary` against the dicts of
``summarize`` and the ``summary.json`` that ``mhi-mujoco run`` writes."""

import dataclasses
import json
import pickle

import pytest

import mhi_mujoco as mhi
from mhi_mujoco.analysis.leaderboard import HEADLINE_KEYS
from mhi_mujoco.analysis.results import ResultsError, RunSummary, TrialMetrics, TrialSummary
from mhi_mujoco.cli import main
from mhi_mujoco.loop.metrics import FLAG_METRICS, METRIC_NAMES, TEXT_METRICS
from mhi_mujoco.physics.failures import Failure


@pytest.fixture(scope="module")
def pair():
    base = mhi.load_scenario("wall_slide", ["duration_s=0.5"])
    return mhi.simulate([base.with_estimator("raw"), base.with_estimator("smoother")])


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """A short comparison written by ``mhi-mujoco run``: its folder."""
    out = tmp_path_factory.mktemp("run") / "out"
    args = ["run", "wall_slide", "--estimator", "raw,smoother", "--set", "duration_s=0.5"]
    assert main([*args, "--out", str(out)]) == 0
    return out


def _metrics(**values) -> TrialMetrics:
    """A trial's metrics with a value of every kind."""
    return dataclasses.replace(
        TrialMetrics(verdict="stable", verdict_reason="it settles", non_passive=False),
        **values,
    )


# ---------------------------------------------------------------------- TrialMetrics


def test_the_fields_are_the_metrics_in_order_then_the_headline_then_the_measures():
    names = [f.name for f in dataclasses.fields(TrialMetrics)]
    assert names == [*METRIC_NAMES, *HEADLINE_KEYS, "measures"]
    kinds = {f.name: f.metadata.get("kind") for f in dataclasses.fields(TrialMetrics)}
    assert {k for k, v in kinds.items() if v == "flag"} == FLAG_METRICS
    assert {k for k, v in kinds.items() if v == "text"} == TEXT_METRICS


def test_to_dict_is_what_summarize_returns(pair):
    typed, plain = mhi.trial_metrics(pair), mhi.summarize(pair)
    assert len(typed) == len(plain) == 2
    for metrics, row in zip(typed, plain, strict=True):
        assert isinstance(metrics, TrialMetrics)
        assert list(metrics.to_dict().items()) == list(row.items())  # keys in order too
        assert list(row) == [*METRIC_NAMES, *HEADLINE_KEYS]
    raw, smoother = typed
    # The smoother's price, read through the typed fields: its estimate lags more.
    assert smoother.lag_s > raw.lag_s > 0.0


def test_from_dict_inverts_to_dict(pair):
    for row in mhi.summarize(pair):
        metrics = TrialMetrics.from_dict(row)
        assert metrics.to_dict() == row
        assert TrialMetrics.from_dict(metrics.to_dict()) == metrics
    with_measure = _metrics(vibration_rms_n=0.1, measures={"force_step": 0.25})
    back = TrialMetrics.from_dict(with_measure.to_dict(), measures=["force_step"])
    assert back == with_measure and back.measures == {"force_step": 0.25}
    assert list(back.to_dict())[-1] == "force_step"  # the measures after the metrics


def test_it_reads_as_the_mapping_of_its_dict():
    metrics = _metrics(vibration_rms_n=0.1, measures={"force_step": 0.25})
    assert metrics["vibration_rms_n"] == 0.1 and metrics["force_step"] == 0.25
    assert list(metrics) == list(metrics.to_dict()) and len(metrics) == len(METRIC_NAMES) + 3
    assert dict(metrics) == metrics.to_dict() == metrics  # equal to a dict of its items
    assert "lag_s" in metrics and "measures" not in metrics
    with pytest.raises(KeyError):
        metrics["vibration_rms"]


def test_an_unknown_key_is_refused_naming_it():
    row = {**_metrics().to_dict(), "vibration_rms": 0.1}
    with pytest.raises(ResultsError, match=r"unknown key 'vibration_rms'.*'vibration_rms_n'"):
        TrialMetrics.from_dict(row)
    with pytest.raises(ResultsError, match=r"unknown key 'vibration_rms': .* \('force_step',\)"):
        TrialMetrics.from_dict(row, measures=["force_step"])
    with pytest.raises(ResultsError, match=r"nor a measure \(none was asked for\)"):
        TrialMetrics.from_dict(row, measures=())


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"lag_s": "late"}, r"lag_s = 'late': not a number"),
        ({"unstable": 0.0}, r"unstable = 0.0: not a flag"),
        ({"vibration_rms_n": True}, r"vibration_rms_n = True: not a number"),
        ({"verdict": 1.0}, r"verdict = 1.0: not a text"),
    ],
)
def test_a_value_of_the_wrong_kind_is_refused(change, match):
    with pytest.raises(ResultsError, match=match):
        TrialMetrics.from_dict({**_metrics().to_dict(), **change})


def test_a_value_of_the_wrong_kind_is_refused_when_built_too():
    with pytest.raises(ResultsError, match=r"non_passive = 'no': not a flag nor null"):
        TrialMetrics(non_passive="no")  # type: ignore[arg-type]
    with pytest.raises(ResultsError, match=r"force_step = 'big': not a number"):
        TrialMetrics(measures={"force_step": "big"})  # type: ignore[dict-item]


def test_a_missing_metric_or_measure_is_refused():
    row = _metrics().to_dict()
    del row["cycle_rms_n"]
    with pytest.raises(ResultsError, match=r"missing cycle_rms_n$"):
        TrialMetrics.from_dict(row)
    with pytest.raises(ResultsError, match=r"missing force_step$"):
        TrialMetrics.from_dict(_metrics().to_dict(), measures=["force_step"])


def test_a_registered_measure_is_read_without_being_named(pair):
    (row, _) = mhi.summarize(pair, measures=["force_step"])  # a built-in measure
    metrics = TrialMetrics.from_dict(row)
    assert list(metrics.measures) == ["force_step"]
    assert isinstance(metrics["force_step"], float)  # computed (None only where it failed)
    assert metrics.to_dict() == row


def test_a_measure_named_as_a_metric_is_refused():
    with pytest.raises(ResultsError, match=r"measure 'lag_s' is named as a metric"):
        TrialMetrics(measures={"lag_s": 0.1})


def test_it_is_frozen_and_pickles():
    metrics = _metrics(vibration_rms_n=0.1, measures={"force_step": 0.25})
    with pytest.raises(dataclasses.FrozenInstanceError):
        metrics.vibration_rms_n = 0.2  # type: ignore[misc]
    assert pickle.loads(pickle.dumps(metrics)) == metrics


# ---------------------------------------------------------------------- RunSummary


def test_load_reads_back_the_summary_json_that_run_writes(written):
    text = (written / "summary.json").read_text(encoding="utf-8")
    summary = RunSummary.load(written / "summary.json")
    # Written as the command writes it, the same bytes.
    assert json.dumps(summary.to_dict(), indent=2, allow_nan=False) + "\n" == text
    assert RunSummary.from_dict(summary.to_dict()) == summary
    assert [t.estimator for t in summary.trials] == ["raw", "smoother"]
    assert summary.trials[0].gain_K is None and 0.0 < summary.trials[1].gain_K < 1.0
    assert summary.duration_s == pytest.approx(0.5)


def test_the_leaderboard_rows_are_leaderboard_json(written):
    board = json.loads((written / "leaderboard.json").read_text(encoding="utf-8"))
    assert RunSummary.load(written / "summary.json").leaderboard_rows() == board["estimators"]


def test_a_summary_with_failures_and_tours_round_trips():
    tour = {"distance_walked_m": 1.0, "estimate_error_by_distance": {"bin_m": 0.5}}
    trials = (
        TrialSummary(
            estimator="raw", renderer="proxy", gain_K=None, oracle=False,
            metrics=_metrics(lag_s=0.004), tour=tour,
        ),
        TrialSummary(
            estimator="smoother", renderer="proxy", gain_K=0.45, oracle=False,
            metrics=TrialMetrics(), toured=True,
        ),
    )  # fmt: skip
    summary = RunSummary(
        scenario="room_tour", seed=3, duration_s=2.0, wall_time_s=1.0, realtime_factor=2.0,
        trials=trials, failures=(Failure(1, 1500, 1.5, "a test"),),
        versions={"mhi_mujoco": "0"}, resolved_scenario={"name": "room_tour"},
    )  # fmt: skip
    data = summary.to_dict()
    assert data["tour"] == tour and data["trials"][1]["tour"] is None
    assert data["failed_trials"] == [
        {"trial": 1, "tick": 1500, "time_s": 1.5, "cause": "a test", "source": "physics",
         "estimator": "smoother"}
    ]  # fmt: skip
    assert RunSummary.from_dict(json.loads(json.dumps(data))) == summary


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda d: d.update(leaderboard=[]), r"^summary: unknown key 'leaderboard'$"),
        (lambda d: d.pop("versions"), r"^summary: missing versions$"),
        (
            lambda d: d["trials"][1]["metrics"].update(vibration_rms=0.1),
            r"^trials\[1\]: metrics: TrialMetrics: unknown key 'vibration_rms'",
        ),
        (lambda d: d["trials"][0].update(colour="red"), r"^trials\[0\]: trial: unknown key"),
        (lambda d: d.update(estimator="smoother"), r"not those of trials\[0\]"),
        (lambda d: d.update(seed="0"), r"^seed = '0': not an integer$"),
    ],
)
def test_a_summary_that_is_not_one_is_refused_naming_the_key(written, edit, match):
    data = json.loads((written / "summary.json").read_text(encoding="utf-8"))
    edit(data)
    with pytest.raises(ResultsError, match=match):
        RunSummary.from_dict(data)


def test_load_names_the_file_it_cannot_read(tmp_path):
    with pytest.raises(ResultsError, match=r"nothing\.json: no such file"):
        RunSummary.load(tmp_path / "nothing.json")
    (tmp_path / "bad.json").write_text("{", encoding="utf-8")
    with pytest.raises(ResultsError, match=r"bad\.json: not readable as JSON"):
        RunSummary.load(tmp_path / "bad.json")
    (tmp_path / "list.json").write_text("[]", encoding="utf-8")
    with pytest.raises(ResultsError, match=r"list\.json: not a summary"):
        RunSummary.load(tmp_path / "list.json")


def test_the_package_exports_the_typed_results():
    assert {"trial_metrics", "TrialMetrics", "RunSummary"} <= set(mhi.__all__)
    assert mhi.TrialMetrics is TrialMetrics and mhi.RunSummary is RunSummary
