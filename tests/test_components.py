"""The loop's components: one registry for every kind, the contracts a component must
follow, the loop composed through them, the file kinds and the checks beside fields."""

import dataclasses
from typing import Annotated

import numpy as np
import pytest

from mhi_mujoco.core.errors import MhiError, ScenarioError
from mhi_mujoco.core.files import file_kind, read_file
from mhi_mujoco.core.registry import Registry
from mhi_mujoco.core.validation import Range, check_fields
from mhi_mujoco.loop.engine import build_loop, simulate
from mhi_mujoco.loop.metrics import summarize
from mhi_mujoco.loop.scenario import load_scenario
from mhi_mujoco.rendering.base import RENDERERS, RendererBase
from mhi_mujoco.sensing.base import sample_due


def test_a_registry_lists_builtins_first_and_loads_them_only_when_used():
    registry = Registry("thing", "mhi_mujoco.test_things", builtins={"dumps": "json:dumps"})
    registry.register("mine", len)
    assert registry.names() == ("dumps", "mine")
    assert registry.get("dumps").__name__ == "dumps"
    with pytest.raises(MhiError, match="already registered"):
        registry.register("mine", max)
    with pytest.raises(ScenarioError, match=r"thing.name = 'nope': not a registered thing; "):
        registry.get("nope")
    registry.unregister("mine")
    assert registry.names() == ("dumps",)


def test_a_builtin_that_cannot_be_imported_is_one_line_naming_it():
    registry = Registry("thing", "mhi_mujoco.test_things", builtins={"gone": "no_such_mod:X"})
    with pytest.raises(MhiError, match=r"thing 'gone': its entry point 'no_such_mod:X'"):
        registry.get("gone")


class Ghost(RendererBase):
    """A renderer of nothing: no force, ever."""

    def __init__(self, context):
        n = len(context.scenarios)
        self.force, self.depth = np.zeros((n, 3)), np.zeros(n)

    def reset(self, ee_estimate):
        pass

    def render(self, ee_estimate):
        self.force[:] = 0.0
        return self.force


class Incomplete:
    def __init__(self, context):
        pass

    def render(self, ee_estimate):
        return None


class Faulty(Ghost):
    """A renderer with a bug of its own: it raises when made, or after 0.05 s."""

    where = "render"

    def __init__(self, context):
        if self.where == "init":
            raise ValueError("no wall given")
        super().__init__(context)
        self.ticks = 0

    def render(self, ee_estimate):
        self.ticks += 1
        if self.ticks > 50:
            raise ZeroDivisionError("division by zero")
        return super().render(ee_estimate)


@pytest.fixture
def registered():
    RENDERERS.register("ghost", Ghost)
    RENDERERS.register("incomplete", Incomplete)
    RENDERERS.register("faulty_render", type("F", (Faulty,), {"where": "render"}))
    RENDERERS.register("faulty_init", type("F", (Faulty,), {"where": "init"}))
    yield
    for name in ("ghost", "incomplete", "faulty_render", "faulty_init"):
        RENDERERS.unregister(name)


def test_a_script_registered_renderer_renders_the_loop(registered):
    scenario = load_scenario("wall_press", ["duration_s=1.5", "renderer.name=ghost"])
    (metrics,) = summarize(simulate([scenario]))
    assert metrics["force_max_n"] == 0.0
    (wall,) = summarize(simulate([load_scenario("wall_press", ["duration_s=1.5"])]))
    assert wall["force_max_n"] > 1.0


def test_a_renderer_off_its_contract_is_one_line_naming_what_it_lacks(registered):
    scenario = load_scenario("wall_press", ["duration_s=0.1", "renderer.name=incomplete"])
    with pytest.raises(ScenarioError) as error:
        simulate([scenario])
    message = str(error.value)
    assert "\n" not in message
    assert message.startswith("renderer 'incomplete': ")
    assert "no reset, force, depth, series, renders_truth" in message


@pytest.mark.parametrize(
    ("name", "message"),
    [
        (
            "faulty_init",
            "mhi-mujoco: error: renderer 'faulty_init' (test_components.F) raised ValueError: "
            "no wall given",
        ),
        (
            "faulty_render",
            "mhi-mujoco: error: renderer 'faulty_render' raised ZeroDivisionError: "
            "division by zero",
        ),
    ],
)
def test_a_plugin_raising_anything_is_one_line_naming_it(
    registered, tmp_path, capsys, name, message
):
    """Whatever a plug-in raises, when made or while the loop runs, the command says so in
    one line naming the plug-in, exits 1 and writes nothing."""
    from mhi_mujoco.cli import main

    out = tmp_path / "out"
    args = ["run", "wall_press", "--set", "duration_s=0.2", "--set", f"renderer.name={name}"]
    assert main([*args, "--out", str(out)]) == 1
    assert capsys.readouterr().err == message + "\n"
    assert not out.exists()


def test_trials_of_two_controllers_share_a_batch_as_if_run_apart():
    # The bank gives each controller its own trials: a mixed batch is each trial's own run.
    velocity = load_scenario("wall_tap", ["duration_s=1.0", "estimator.name=raw"])
    position = dataclasses.replace(
        velocity, platform=dataclasses.replace(velocity.platform, control="position_on_odometry")
    )
    mixed = simulate([velocity, position], keep=("platform_true", "force"))
    for k, scenario in enumerate((velocity, position)):
        alone = simulate([scenario], keep=("platform_true", "force"))
        np.testing.assert_array_equal(mixed.platform_true[k], alone.platform_true[0])
        np.testing.assert_array_equal(mixed.force[k], alone.force[0])
    assert not np.array_equal(mixed.platform_true[0], mixed.platform_true[1])


@pytest.mark.slow
def test_build_loop_makes_every_component_through_its_registry():
    loop = build_loop([load_scenario("corridor_tour", ["duration_s=0.5"])])
    loop.run(keep=())
    assert type(loop.renderer).__name__ == "ProxyRenderer"
    assert type(loop.operator).__name__ == "TourOperator"
    assert [type(c).__name__ for c, _ in loop.controllers.groups] == ["VelocityController"]


def test_a_sensor_clears_its_own_new_flag_on_the_tick_after_a_sample():
    new = np.zeros(2, dtype=bool)
    assert sample_due(0, 10, new)
    new[:] = True
    assert not sample_due(1, 10, new) and not new.any()
    new[:] = True
    assert not sample_due(5, 10, new) and new.all()  # only the tick after a sample clears
    assert sample_due(10, 10, new)


def test_a_file_says_its_kind_or_its_tables_do(tmp_path):
    assert file_kind({"protocol": {}}) == "experiment"
    assert file_kind({"base": "wall_tap", "experiment": "x"}) == "sensitivity"
    assert file_kind({"grid": {}}) == "sweep"
    assert file_kind({"kind": "prior", "experiment": "x"}) == "prior"
    assert file_kind({"wall": {}}) == "scenario"
    with pytest.raises(ScenarioError, match=r"kind = 'swep': must be one of scenario|experiment"):
        file_kind({"kind": "swep"})
    path = tmp_path / "exp.toml"
    path.write_text('kind = "experiment"\n')
    with pytest.raises(
        ScenarioError, match=r"is an experiment protocol, not a scenario; run it with: mhi-mujoco "
    ):
        read_file(str(path), "scenario")
    path.write_text('kind = "scenario"\nduration_s = 1.0\n')
    assert read_file(str(path), "scenario", ["seed=3"])[1] == {"duration_s": 1.0, "seed": 3}


def test_ranges_declared_beside_the_fields_name_the_dotted_key():
    @dataclasses.dataclass(frozen=True)
    class Gains:
        k: Annotated[float, Range(0.0, 10.0)] = 1.0

        def __post_init__(self):
            check_fields(self, "platform.gains.")

    assert Gains(k=10.0).k == 10.0
    with pytest.raises(ScenarioError, match=r"^platform.gains.k = 11.0: must be in \[0, 10\]$"):
        Gains(k=11.0)
    with pytest.raises(ScenarioError, match=r"platform.max_speed_m_per_s = -1.0: must be in"):
        load_scenario("wall_tap", ["platform.max_speed_m_per_s=-1"])
