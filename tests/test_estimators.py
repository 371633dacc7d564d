"""The estimator bank, the registry and the ``[estimator]`` section."""

import contextlib
import dataclasses
import json
import re
from typing import Annotated

import numpy as np
import pytest

from mhi_mujoco.core.errors import EstimatorError, ScenarioError
from mhi_mujoco.core.validation import Range
from mhi_mujoco.estimators import (
    EstimatorCfg,
    register_estimator,
    registered_estimators,
)
from mhi_mujoco.estimators.bank import EstimatorBank, EstimatorSources, check_estimators
from mhi_mujoco.estimators.registry import ESTIMATORS
from mhi_mujoco.loop.engine import simulate
from mhi_mujoco.loop.metrics import summarize
from mhi_mujoco.loop.scenario import Scenario, load_scenario, scenario_from_dict


def _sources(n: int) -> EstimatorSources:
    return EstimatorSources(
        odometry=np.zeros((n, 3)),
        odometry_new=np.ones(n, dtype=bool),
        odometry_time_s=np.zeros(n),
        command=np.zeros((n, 3)),
        wheel_velocity=np.zeros((n, 3)),
        wheel_velocity_new=np.zeros(n, dtype=bool),
        arm=np.zeros((n, 3)),
        true_pose=np.zeros((n, 3)),
    )


def _scenario(name: str, gain: float = 0.0) -> Scenario:
    return Scenario(estimator=EstimatorCfg(name=name, gain=gain))


def test_raw_passes_the_held_odometry_through():
    sources = _sources(1)
    bank = EstimatorBank([_scenario("raw")], sources)
    bank.reset()
    sources.odometry[:] = [[0.001, 0.002, 0.003]]
    np.testing.assert_array_equal(bank.update(0.001), sources.odometry)


def test_mixed_bank_equals_each_estimator_alone():
    # Interleaved groups (smoother, raw, smoother with another K) see gathered inputs;
    # each trial must get exactly what it gets in a batch of its own.
    scenarios = [_scenario("smoother", 0.45), _scenario("raw"), _scenario("smoother", 0.2)]
    mixed_sources = _sources(3)
    mixed = EstimatorBank(scenarios, mixed_sources)
    alone = [(EstimatorBank([s], src), src) for s, src in ((s, _sources(1)) for s in scenarios)]
    mixed.reset()
    for bank, _ in alone:
        bank.reset()
    rng = np.random.default_rng(0)
    for tick in range(20):
        odometry = rng.normal(size=(3, 3))
        mixed_sources.odometry[:] = odometry
        out = mixed.update(tick * 0.001).copy()
        for i, (bank, src) in enumerate(alone):
            src.odometry[:] = odometry[[i]]
            np.testing.assert_array_equal(out[i], bank.update(tick * 0.001)[0])
    np.testing.assert_array_equal(mixed.gain, [0.45, np.nan, 0.2])


def test_inputs_are_read_only():
    seen = {}

    class Writer:
        def __init__(self, context):
            pass

        def reset(self, inputs):
            seen["inputs"] = inputs

        def update(self, inputs):
            inputs.odometry[0, 0] = 1.0  # not allowed: the engine's own array
            return inputs.odometry

    register_estimator("test_writer", Writer, replace=True)
    try:
        bank = EstimatorBank([_scenario("test_writer")], _sources(1))
        bank.reset()
        bank.update(0.0)  # the engine's own array is read-only: its trial fails, naming it
        (cause,) = bank.take_failures().values()
        assert re.search(r"'test_writer': update\(\) raised ValueError", cause), cause
    finally:
        ESTIMATORS.unregister("test_writer")


def test_unknown_estimator_lists_every_registered_one():
    with pytest.raises(
        ScenarioError, match="not a registered estimator; registered: raw, smoother"
    ):
        EstimatorCfg(name="kalmn")


@pytest.mark.parametrize(
    ("table", "message"),
    [
        (
            {"name": "smoother", "smoother": {"gian": 0.3}},
            r"unknown key 'estimator\.smoother\.gian'",
        ),
        ({"name": "smoother", "smoother": {"gain": 1.5}}, r"estimator\.smoother\.gain = 1\.5"),
        ({"name": "smoother", "params": {"gain": 0.3}}, r"in a table named after it"),
        ({"name": "smoother", "kalmn": {"x": 1}}, r"estimator\.kalmn = 'kalmn'|estimator\.kalmn"),
        ({"name": "raw", "raw": {"x": 1}}, r"estimator\.raw: takes no parameters"),
        ({"name": "raw", "speed": 1}, r"unknown key 'estimator\.speed'"),
    ],
)
def test_bad_estimator_tables_are_one_line_errors(table, message):
    with pytest.raises(ScenarioError, match=message) as caught:
        scenario_from_dict({"estimator": table})
    assert "\n" not in str(caught.value)


def test_an_estimators_own_table_sets_its_gain_and_the_old_key_still_works():
    own = scenario_from_dict({"estimator": {"name": "smoother", "smoother": {"gain": 0.3}}})
    old = scenario_from_dict({"estimator": {"name": "smoother", "gain": 0.3}})
    np.testing.assert_array_equal(check_estimators([own]), [0.3])
    np.testing.assert_array_equal(check_estimators([old]), [0.3])
    # Equation 3 with Table 1 by default (K = 0.4507, tests/test_smoother.py).
    assert check_estimators([_scenario("smoother")])[0] == pytest.approx(0.4507197, abs=1e-6)


def test_estimator_tables_survive_the_toml_round_trip(tmp_path):
    scenario = load_scenario("wall_slide", ["estimator.smoother.gain=0.3", "estimator.name=raw"])
    path = tmp_path / "again.toml"
    path.write_text(scenario.to_toml())
    again = load_scenario(str(path))
    assert again.estimator == scenario.estimator
    assert again.with_estimator("smoother").estimator.params_for() == {"gain": 0.3}


class _Shaped:
    """A plug-in that breaks the contract in a chosen way."""

    mode = "ok"

    def __init__(self, context):
        self.n = context.nsim

    def reset(self, inputs):
        pass

    def update(self, inputs):
        if self.mode == "shape":
            return np.zeros((self.n, 2))
        if self.mode == "nan" and inputs.time_s >= 0.05:
            return np.full((self.n, 3), np.nan)
        if self.mode == "list":
            return [[0.0, 0.0, 0.0]] * self.n
        return np.array(inputs.odometry)


@pytest.mark.parametrize(
    ("mode", "message"),
    [
        (
            "shape",
            r"estimator 'test_broken': update\(\) returned shape \(1, 2\).*expected \(1, 3\)",
        ),
        ("nan", r"estimator 'test_broken': update\(\) returned a non-finite pose at t = 0\.0500 s"),
        ("list", r"estimator 'test_broken': update\(\) returned list"),
    ],
)
def test_a_plugin_breaking_the_contract_stops_the_run_naming_it(mode, message):
    broken = type("Broken", (_Shaped,), {"mode": mode})
    register_estimator("test_broken", broken, replace=True)
    try:
        base = load_scenario("wall_press", ["duration_s=0.2", "estimator.name=test_broken"])
        with pytest.raises(EstimatorError, match=message):
            simulate([base])
    finally:
        ESTIMATORS.unregister("test_broken")


def test_a_class_without_update_is_refused_at_registration():
    class NoUpdate:
        def __init__(self, context):
            pass

        def reset(self, inputs):
            pass

    with pytest.raises(EstimatorError, match=r"has no update\(inputs\) method"):
        register_estimator("test_no_update", NoUpdate)
    assert "test_no_update" not in registered_estimators()


@pytest.mark.parametrize("name", ["Raw", "1st", "name", "all", "a-b", ""])
def test_bad_estimator_names_are_refused(name):
    with pytest.raises(EstimatorError, match="estimator name"):
        register_estimator(name, _Shaped)


def test_a_name_cannot_be_taken_twice_by_accident():
    with pytest.raises(EstimatorError, match="already registered"):
        register_estimator("raw", _Shaped)


def test_a_script_registered_estimator_runs_like_a_builtin():
    register_estimator("test_copy", _Shaped, replace=True)
    try:
        assert "test_copy" in registered_estimators()
        base = load_scenario("wall_slide", ["duration_s=1.0"])
        trace = simulate([base.with_estimator("raw"), base.with_estimator("test_copy")])
        raw, copy = summarize(trace)
        assert raw == copy  # a copy of the odometry is raw, to the bit
    finally:
        ESTIMATORS.unregister("test_copy")


def test_every_builtin_handles_a_heading_near_pi():
    # Start facing π − 0.001 with heading noise, so that the reported (wrapped) heading
    # flips between about +π and −π. An estimator that smoothed or extrapolated the
    # wrapped angle the long way round would swing x̂E around the 0.33 m lever; every
    # one must stay within the paper's bound VM·TM plus its quantization terms.
    base = load_scenario(
        "wall_slide",
        [
            "duration_s=1.5",
            f"platform.start_pose=[0.0, 0.0, {np.pi - 0.001}]",
            "sensing.odometry_yaw_noise_rad=0.002",
        ],
    )
    names = [n for n in registered_estimators() if not n.startswith("test_")]
    trace = simulate([base.with_estimator(n) for n in names])
    crossed = np.ptp(trace.odometry[0, :, 2]) > np.pi  # the wrap did happen
    assert crossed
    for name, metrics in zip(names, summarize(trace), strict=True):
        bound = metrics["estimate_error_bound_m"] + metrics["estimate_error_quantization_m"]
        assert metrics["estimate_error_max_m"] < bound, name
        assert abs(np.cos(trace.estimate[names.index(name), :, 2]) + 1).max() < 1e-3, name


def test_oracle_is_marked_and_sees_the_truth_others_do_not():
    base = load_scenario("wall_press", ["duration_s=0.3"])
    trace = simulate([base.with_estimator("oracle"), base.with_estimator("raw")])
    np.testing.assert_array_equal(trace.ground_truth, [True, False])
    np.testing.assert_array_equal(trace.estimate[0], trace.platform_true[0])


def test_estimator_cfg_is_frozen():
    cfg = EstimatorCfg(name="smoother")
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.name = "raw"  # type: ignore[misc]


def test_the_builtins_are_registered_in_their_documented_order():
    from mhi_mujoco.estimators import builtin_estimators

    assert builtin_estimators() == (
        "raw",
        "smoother",
        "interpolate",
        "predict",
        "smoother_predict",
        "alpha_beta",
        "kalman",
        "fusion",
        "oracle",
    )


class _Raising:
    """A plug-in with a bug of its own, in the method ``where``."""

    where = "update"

    def __init__(self, context):
        if self.where == "init":
            context.params["missing"]  # a KeyError, as a careless plug-in would raise

    def reset(self, inputs):
        pass

    def update(self, inputs):
        if self.where == "update" and inputs.time_s >= 0.01:
            raise ZeroDivisionError("division by zero")
        return inputs.odometry


@pytest.mark.parametrize(
    ("where", "message"),
    [
        ("init", r"estimator 'test_raising': construction raised KeyError: 'missing'"),
        ("update", r"'test_raising': update\(\) raised ZeroDivisionError at t = 0\.0100 s"),
    ],
)
def test_a_plugin_raising_is_one_line_naming_it_and_writes_nothing(
    tmp_path, capsys, where, message
):
    from mhi_mujoco.cli import main

    register_estimator("test_raising", type("R", (_Raising,), {"where": where}), replace=True)
    try:
        out = tmp_path / "out"
        args = ["run", "wall_press", "--set", "duration_s=0.2", "--estimator", "test_raising"]
        assert main([*args, "--out", str(out)]) == 1
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and re.search(message, err), err
        assert not out.exists()
    finally:
        ESTIMATORS.unregister("test_raising")


def test_a_plugin_returning_nan_stops_the_cli_run_in_one_line(tmp_path, capsys):
    from mhi_mujoco.cli import main

    register_estimator("test_broken", type("N", (_Shaped,), {"mode": "nan"}), replace=True)
    try:
        out = tmp_path / "out"
        args = ["run", "wall_press", "--set", "duration_s=0.2", "--estimator", "test_broken"]
        assert main([*args, "--out", str(out)]) == 1
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "returned a non-finite pose" in err
        assert not out.exists()
    finally:
        ESTIMATORS.unregister("test_broken")


@contextlib.contextmanager
def _registered(name: str, cls: type):
    """``cls`` registered as ``name`` for the block, and gone after it."""
    register_estimator(name, cls, replace=True)
    try:
        yield
    finally:
        ESTIMATORS.unregister(name)


def test_an_estimator_raising_fails_its_trials_and_the_others_finish(tmp_path, capsys):
    """A plug-in's exception is a failed trial with its cause, as a diverging simulation
    is: the batch's other trials finish, the run writes its results and exits 3."""
    from mhi_mujoco.cli import main

    out = tmp_path / "out"
    args = ["run", "wall_press", "--set", "duration_s=0.2", "--estimator", "raw,test_raising"]
    with _registered("test_raising", type("R", (_Raising,), {"where": "update"})):
        assert main([*args, "--out", str(out)]) == 3
    err = capsys.readouterr().err
    assert "1 of 2 trials failed" in err and "raised ZeroDivisionError" in err
    summary = json.loads((out / "summary.json").read_text())
    raw, broken = summary["trials"]
    assert raw["metrics"]["force_max_n"] is not None
    assert all(v is None for v in broken["metrics"].values())
    (failed,) = summary["failed_trials"]
    assert failed["trial"] == 1 and failed["source"] == "estimator"
    assert "'test_raising': update() raised ZeroDivisionError at t = 0.0100 s" in failed["cause"]


def test_an_estimator_raising_in_a_sweep_is_a_failed_row(tmp_path, capsys):
    import csv

    from mhi_mujoco.cli import main

    sweep = tmp_path / "sweep.toml"
    sweep.write_text(
        'base = "wall_press"\nseeds = [0]\n[set]\nduration_s = 0.2\n'
        '[grid]\n"estimator.name" = ["raw", "test_raising"]\n'
    )
    out = tmp_path / "out"
    with _registered("test_raising", type("R", (_Raising,), {"where": "update"})):
        assert main(["sweep", str(sweep), "--out", str(out)]) == 3
    assert "1 of 2 trials failed" in capsys.readouterr().err
    with (out / "results.csv").open(newline="") as handle:
        rows = {r["estimator.name"]: r for r in csv.DictReader(handle)}
    assert rows["raw"]["failed"] == "false"
    assert rows["test_raising"]["failed"] == "true"
    assert "raised ZeroDivisionError" in rows["test_raising"]["failure_cause"]
    assert not (out / ".partial").exists()


@dataclasses.dataclass(frozen=True, kw_only=True)
class _GainNamedParams:
    """A plug-in's own filter gain, declared with a range the framework checks, that merely
    shares its name with the smoother's K."""

    gain: Annotated[float, Range(1.0, 50.0)] = 10.0


class _GainNamed(_Shaped):
    Params = _GainNamedParams


def test_a_parameter_named_gain_is_not_the_smoothers_k():
    from mhi_mujoco.studies.sweep.file import gain_keys

    with _registered("test_gain_named", _GainNamed):
        keys = gain_keys()
        assert "estimator.test_gain_named.gain" not in keys
        assert {"estimator.smoother.gain", "estimator.fusion.gain"} <= set(keys)
        # the older `estimator.gain` (the smoother's K) does not reach its table
        cfg = EstimatorCfg(name="test_gain_named", gain=0.3)
        assert cfg.params_for() == {}
        # its declared range is checked under its full key without the plug-in asking
        with pytest.raises(ScenarioError, match=r"estimator\.test_gain_named\.gain = 0\.5"):
            scenario_from_dict(
                {"estimator": {"name": "test_gain_named", "test_gain_named": {"gain": 0.5}}}
            )


def test_the_smoothers_k_is_checked_as_equation_3s():
    with pytest.raises(ScenarioError, match=r"estimator\.smoother\.gain = 1\.5: K must be in"):
        scenario_from_dict({"estimator": {"name": "smoother", "smoother": {"gain": 1.5}}})
