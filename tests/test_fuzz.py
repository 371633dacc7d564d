"""Property tests of the scenario and experiment loaders: any input either loads into a
valid configuration or raises the project's own one-line error, never anything else."""

import dataclasses
import datetime
import string
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mhi_mujoco.core.errors import MhiError
from mhi_mujoco.loop.scenario import Scenario, load_scenario, scenario_from_dict
from mhi_mujoco.studies.experiment.protocol import ExperimentCfg, load_experiment

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _field_names(cls) -> list[str]:
    names = []
    for field in dataclasses.fields(cls):
        names.append(field.name)
        if dataclasses.is_dataclass(
            field.default_factory if field.default_factory is not dataclasses.MISSING else None
        ):
            names.extend(f.name for f in dataclasses.fields(field.default_factory))
    return names


KEYS = sorted(
    {
        *_field_names(Scenario),
        "timing",
        "sensing",
        "estimator",
        "platform",
        "wall",
        "operator",
        "physics_timestep_s",
        "haptic_period_s",
        "stiffness_n_per_mm",
        "name",
        "gain",
        "phases",
        "start_pose",
        "protocol",
        "bogus",
        # estimator tables and their parameters
        "smoother",
        "kalman",
        "alpha_beta",
        "predict",
        "params",
        "velocity",
        "alpha",
        "wheel_encoder_quantum_m",
        "odometry_yaw_wrap",
    }
)

scalars = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.text(max_size=20),
    st.sampled_from(
        [
            "raw",
            "smoother",
            "approach",
            "slide",
            "mhi.xml",
            "kalmn",
            "oracle",
            "wheel",
            "command",
            "",
        ]
    ),
    st.datetimes(min_value=datetime.datetime(1970, 1, 1)),
)
values = st.recursive(
    scalars,
    lambda children: st.one_of(
        st.lists(children, max_size=4),
        st.dictionaries(st.sampled_from(KEYS), children, max_size=4),
    ),
    max_leaves=12,
)
documents = st.dictionaries(st.sampled_from(KEYS), values, max_size=6)


def _one_line_project_error(call) -> None:
    try:
        call()
    except MhiError as error:
        message = str(error)
        assert message and "\n" not in message, message


@pytest.mark.slow
@FUZZ
@given(documents)
def test_any_structured_document_loads_or_fails_with_one_line(data):
    _one_line_project_error(lambda: scenario_from_dict(data))


@FUZZ
@given(st.text(alphabet=string.printable + "äδ\x00", max_size=200))
def test_any_text_file_loads_or_fails_with_one_line(text):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "fuzz.toml"
        path.write_text(text, encoding="utf-8")
        _one_line_project_error(lambda: load_scenario(str(path)))
        _one_line_project_error(lambda: load_experiment(str(path)))


overrides = st.one_of(
    st.text(max_size=40),
    st.builds(
        lambda k, v: f"{k}={v}",
        st.lists(st.sampled_from(KEYS), min_size=1, max_size=3).map(".".join),
        st.one_of(
            st.text(max_size=15),
            st.integers().map(str),
            st.floats().map(repr),
            st.just("[1, 2"),
            st.just("{a = 1}"),
        ),
    ),
)


@pytest.mark.slow
@FUZZ
@given(st.lists(overrides, max_size=4))
def test_any_set_overrides_load_or_fail_with_one_line(sets):
    _one_line_project_error(lambda: load_scenario("wall_slide", sets))
    _one_line_project_error(lambda: load_experiment("paper_table2", sets))


def test_a_loaded_scenario_is_valid_through_and_through():
    # What loads is what the dataclasses accept: re-validating a loaded scenario passes.
    scenario = load_scenario("wall_slide", ["wall.stiffness_n_per_mm=1.2"])
    assert dataclasses.replace(scenario) == scenario
    assert isinstance(load_experiment("paper_table2"), ExperimentCfg)


def test_scenario_values_are_data_never_code(tmp_path, monkeypatch):
    # A model "path" that reads like code is a file name that does not exist, nothing more.
    from mhi_mujoco.core.errors import ModelError
    from mhi_mujoco.loop.engine import simulate

    monkeypatch.chdir(tmp_path)
    payload = "__import__('pathlib').Path('pwned').touch()"
    scenario = scenario_from_dict({"name": "x", "model": payload, "duration_s": 0.01})
    with pytest.raises(ModelError, match="no such file"):
        simulate([scenario])
    assert not (tmp_path / "pwned").exists()
