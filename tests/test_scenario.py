import dataclasses
from pathlib import Path

import pytest

from mhi_mujoco.core.errors import MhiError, ScenarioError
from mhi_mujoco.core.resources import find
from mhi_mujoco.loop.scenario import Scenario, load_scenario, scenario_from_dict

BUNDLED = ["wall_press", "wall_slide", "free_walk", "faults"]


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_scenarios_load(name):
    scenario = load_scenario(name)
    assert scenario.name == name
    assert scenario.description


def test_wall_slide_keeps_the_wall_off_the_platform_axes():
    # Odometry steps reach the force only through their component along the normal.
    angle = load_scenario("wall_slide").wall.normal_angle_deg % 90.0
    assert 10.0 <= angle <= 80.0


def test_scenario_round_trips_through_its_resolved_toml(tmp_path):
    scenario = load_scenario("wall_slide", ["wall.stiffness_n_per_mm=0.8"])
    path = tmp_path / "resolved.toml"
    path.write_text(scenario.to_toml())
    again = load_scenario(str(path))
    assert again == scenario


def test_overrides_are_typed_and_validated():
    scenario = load_scenario(
        "wall_slide",
        [
            "wall.stiffness_n_per_mm=0.8",
            "estimator.name=raw",
            "seed=7",
            'operator.phases=["approach", "press"]',
            "platform.start_pose=[1, 2, 0.5]",
        ],
    )
    assert scenario.wall.stiffness_n_per_mm == 0.8
    assert scenario.estimator.name == "raw"
    assert scenario.seed == 7
    assert scenario.operator.phases == ("approach", "press")
    assert scenario.platform.start_pose == (1.0, 2.0, 0.5)


def write(tmp_path: Path, text: str) -> str:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (
            "duratoin_s = 3",
            r"unknown key 'duratoin_s' in the top level; valid keys: name, .*duration_s",
        ),
        (
            "[wall]\nstifness_n_per_mm = 1",
            r"unknown key 'wall\.stifness_n_per_mm' in \[wall\]; "
            r"valid keys: stiffness_n_per_mm",
        ),
        ("[walls]\nx = 1", r"unknown key 'walls'"),
        (
            '[wall]\nstiffness_n_per_mm = "stiff"',
            r"wall\.stiffness_n_per_mm = 'stiff': must be a number",
        ),
        ("seed = 1.5", r"seed = 1\.5: must be an integer"),
        ("seed = true", r"seed = True: must be an integer"),
        ("[timing]\nhaptic_period_s = -0.001", r"timing\.haptic_period_s = -0\.001: must be > 0"),
        ("[timing]\nplatform_period_s = 0", r"timing\.platform_period_s = 0\.0: must be > 0"),
        (
            "[timing]\nphysics_timestep_s = 0.0003",
            r"not an integer multiple of timing\.physics_timestep_s",
        ),
        (
            '[estimator]\nname = "kalmn"',
            r"estimator\.name = 'kalmn': not a registered estimator; registered: raw, smoother",
        ),
        ("[estimator]\ngain = 1.5", r"estimator\.gain = 1\.5: K must be in \(0, 1\]"),
        ('[operator]\nphases = ["approach", "jump"]', r"operator\.phases\[1\] = 'jump'"),
        ("[operator]\nphases = []", r"operator\.phases = \[\]"),
        (
            "[platform]\nstart_pose = [0, 0]",
            r"platform\.start_pose = \[0, 0\]: must be a list of 3",
        ),
        ("wall = 3", r"wall = 3: must be a table"),
        ("duration_s = -1", r"duration_s = -1\.0: must be in"),
        ("duration_s = nan", r"duration_s = nan: must be a finite number"),
        ("this is not toml", r"not valid TOML"),
    ],
)
def test_bad_scenarios_give_one_line_errors(tmp_path, text, match):
    with pytest.raises(ScenarioError, match=match) as error:
        load_scenario(write(tmp_path, text))
    assert "\n" not in str(error.value)


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ("wall.stiffness_n_per_mm", r"expected dotted\.key=value"),
        ("=3", r"expected dotted\.key=value"),
        ("wall..x=3", r"expected dotted\.key=value"),
        ("wall.stiffness_n_per_mm=soft", r"must be a number"),
        ("duration_s.x=3", r"duration_s is a value, not a section"),
        ("wall.colour=red", r"unknown key 'wall\.colour'"),
    ],
)
def test_bad_overrides_are_errors(override, match):
    with pytest.raises(ScenarioError, match=match):
        load_scenario("wall_slide", [override])


def test_unknown_scenario_lists_the_bundled_ones():
    with pytest.raises(ScenarioError, match=r"no such file or bundled scenario .*wall_slide"):
        find("scenario", "wall_slid")


def test_source_dir_is_not_a_scenario_key():
    with pytest.raises(ScenarioError, match="unknown key 'source_dir'"):
        scenario_from_dict({"source_dir": "/"})


def test_scenarios_vary_by_replace():
    base = Scenario()
    other = dataclasses.replace(base, seed=3)
    assert other.seed == 3 and base.seed == 0
    with pytest.raises(dataclasses.FrozenInstanceError):
        base.seed = 1  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kind", "name", "suggested"),
    [("scenario", "wall_slid.toml", "wall_slide"), ("environment", "rooom", "room")],
)
def test_a_misspelt_bundled_name_suggests_the_closest(kind, name, suggested):
    with pytest.raises(MhiError, match=f"did you mean '{suggested}'\\?"):
        find(kind, name)


def test_a_name_close_to_no_bundled_one_suggests_nothing():
    with pytest.raises(ScenarioError) as error:
        find("scenario", "xyzzy")
    assert "did you mean" not in str(error.value)


def test_an_error_in_a_file_fixed_by_an_override_is_gone_and_one_left_names_the_file(tmp_path):
    path = tmp_path / "x.toml"
    path.write_text("duration_s = -1\n[operator]\nhand_mass_kg = -1\n")
    fixed = load_scenario(str(path), ["duration_s=1", "operator.hand_mass_kg=0.5"])
    assert fixed.duration_s == 1.0
    with pytest.raises(ScenarioError, match=r"x\.toml: operator\.hand_mass_kg = -1\.0"):
        load_scenario(str(path), ["duration_s=1"])
