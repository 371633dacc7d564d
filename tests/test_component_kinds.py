"""One declaration per component kind (``core.components.ComponentKind``): the registry,
the table class and the build path of every kind follow from it, and ``plugins.KINDS``
names each declared kind."""

import dataclasses
import re
import runpy
import subprocess
import sys
import types
from pathlib import Path
from typing import Annotated

import numpy as np
import pytest

from mhi_mujoco import plugins
from mhi_mujoco.control.base import CONTROLLER, ControllerCfg
from mhi_mujoco.core.components import ComponentKind, ComponentTable
from mhi_mujoco.core.errors import EstimatorError, MhiError, ScenarioError
from mhi_mujoco.core.validation import Range
from mhi_mujoco.estimators.config import EstimatorCfg
from mhi_mujoco.estimators.registry import ESTIMATOR
from mhi_mujoco.loop.engine import simulate
from mhi_mujoco.loop.scenario import load_scenario
from mhi_mujoco.operators.base import OPERATOR
from mhi_mujoco.operators.hand import OperatorCfg
from mhi_mujoco.perception.annoyance import AnnoyanceCfg
from mhi_mujoco.perception.base import MEASURE, MeasureInput
from mhi_mujoco.rendering.base import RENDERER, RendererCfg
from mhi_mujoco.sensing.base import SENSOR, SensorsCfg

ROOT = Path(__file__).parent.parent
PACKAGE = ROOT / "mhi_mujoco"

# Each declared kind with its table class and where that table sits in what holds it.
TABLES = [
    (RENDERER, RendererCfg),
    (OPERATOR, OperatorCfg),
    (SENSOR, SensorsCfg),
    (CONTROLLER, ControllerCfg),
    (ESTIMATOR, EstimatorCfg),
    (MEASURE, AnnoyanceCfg),
]
# The kinds the loop makes from a context of its trials, through ``ComponentKind.build``.
BUILT = [RENDERER, OPERATOR, SENSOR, CONTROLLER]


def _ids(cases):
    return [(case[0] if isinstance(case, tuple) else case).name for case in cases]


@dataclasses.dataclass(frozen=True, kw_only=True)
class _Params:
    scale: Annotated[float, Range(0.0, 2.0)] = 1.0


class _Made:
    """A component of any kind: it has every kind's members and keeps its context."""

    Params = _Params
    renders_truth = False
    phases = ("done",)

    def __init__(self, context):
        self.context = context
        n = len(getattr(context, "scenarios", ()))
        self.force, self.depth = np.zeros((n, 3)), np.zeros(n)
        self.reading, self.new = np.zeros((n, 1)), np.zeros(n, dtype=bool)

    def reset(self, *args):
        pass

    def update(self, inputs):
        return inputs.odometry

    def render(self, ee_estimate):
        return self.force

    def series(self):
        return {}

    def references(self, times_s):
        raise NotImplementedError

    def headings(self, times_s):
        return None

    def command(self, inputs):
        raise NotImplementedError

    def sense(self, tick, time_s, pose):
        return False


class _Lacking:
    """Made from a context, and nothing more."""

    def __init__(self, context):
        self.context = context


class _Raising:
    def __init__(self, context):
        raise ValueError("no context for me")


@pytest.fixture
def registered():
    """``test_made``, ``test_lacking`` and ``test_raising`` in every built kind, and
    ``test_made`` in every declared one (a function for a measure)."""
    for kind, _ in TABLES:
        made = _measure if kind is MEASURE else _Made
        kind.registry.register("test_made", made, replace=True)
    for kind in BUILT:
        kind.registry.register("test_lacking", _Lacking, replace=True)
        kind.registry.register("test_raising", _Raising, replace=True)
    yield
    for kind, _ in TABLES:
        for name in ("test_made", "test_lacking", "test_raising"):
            kind.registry.unregister(name)


def _measure(inputs):
    return inputs.force_n.max(axis=1) * inputs.params.scale


_measure.Params = _Params  # type: ignore[attr-defined]


def _context(kind: ComponentKind, name: str, scenarios) -> object:
    """A context of ``kind`` for ``scenarios``: its own fields left None (a test
    component reads only its name, scenarios and params)."""
    own = {"name", "scenarios", "params"}
    fields = {f.name: None for f in dataclasses.fields(kind.context) if f.name not in own}
    return kind.context_of(name, scenarios, **fields)


@pytest.mark.parametrize(("kind", "table"), TABLES, ids=_ids(TABLES))
def test_each_kind_s_registry_and_table_are_its_declaration_s(kind, table):
    assert issubclass(table, ComponentTable)
    assert table.kind is kind
    assert table.registry is kind.registry
    assert table.prefix == kind.prefix and kind.prefix.endswith(".")
    assert kind.registry.kind == kind.noun
    assert kind.registry.group == kind.group
    assert kind.registry.builtin() == tuple(kind.builtins)
    assert kind.registry.error is kind.error and issubclass(kind.error, MhiError)
    # The selector is one of the table's own fields.
    assert kind.selector in {f.name for f in dataclasses.fields(table)}


@pytest.mark.parametrize(("kind", "table"), TABLES, ids=_ids(TABLES))
def test_the_table_sits_at_the_path_of_its_prefix(kind, table):
    if kind is MEASURE:  # an experiment's table, not a scenario's
        holder = types.SimpleNamespace(annoyance=AnnoyanceCfg(measure="felt"))
    else:
        holder = load_scenario("wall_press")
    found = kind.table_of(holder)
    assert isinstance(found, table)
    path = kind.prefix.rstrip(".").split(".")
    expected = holder
    for part in path:
        expected = getattr(expected, part)
    assert found is expected


@pytest.mark.parametrize(("kind", "table"), TABLES, ids=_ids(TABLES))
def test_a_registered_component_s_params_are_checked_under_the_kind_s_prefix(
    registered, kind, table
):
    key = re.escape(f"{kind.prefix}test_made.scale")
    with pytest.raises(ScenarioError, match=rf"^{key} = 3\.0: must be in"):
        table(params={"test_made": {"scale": 3.0}})
    with pytest.raises(ScenarioError, match=re.escape(f"{kind.prefix}test_made")):
        table(params={"test_made": {"sclae": 0.5}})
    cfg = table(params={"test_made": {"scale": 0.5}})
    assert cfg.parsed_params("test_made") == _Params(scale=0.5)
    # A table naming no registered component is refused, naming the kind.
    with pytest.raises(ScenarioError, match=rf"not a registered {kind.noun}"):
        table(params={"test_nobody": {}})


@pytest.mark.parametrize("kind", BUILT, ids=_ids(BUILT))
def test_a_registered_component_is_made_through_the_one_build_path(registered, kind):
    scenario = load_scenario("wall_press", [f"{kind.prefix}test_made.scale=0.5"])
    context = _context(kind, "test_made", [scenario])
    assert isinstance(context, kind.context)
    made = kind.build("test_made", context)
    assert isinstance(made, _Made) and made.context is context
    assert context.name == "test_made" and context.scenarios == [scenario]
    assert context.params == (_Params(scale=0.5),)  # parsed from the scenario's table


@pytest.mark.parametrize("kind", BUILT, ids=_ids(BUILT))
def test_a_component_off_its_contract_is_refused_naming_the_kind_and_the_name(registered, kind):
    context = _context(kind, "test_lacking", [load_scenario("wall_press")])
    with pytest.raises(ScenarioError) as error:
        kind.build("test_lacking", context)
    message = str(error.value)
    assert "\n" not in message
    assert message.startswith(f"{kind.noun} 'test_lacking': test_component_kinds._Lacking has no ")
    assert f"no {', '.join(kind.members)} (a {kind.noun} has" in message
    assert message.endswith(f"{kind.base} gives the defaults)")
    # ``make`` is the same path without the contract's check (the loop's own sensors).
    assert isinstance(kind.make("test_lacking", context), _Lacking)


@pytest.mark.parametrize("kind", BUILT, ids=_ids(BUILT))
def test_a_component_raising_while_made_is_the_kind_s_one_line_error(registered, kind):
    context = _context(kind, "test_raising", [load_scenario("wall_press")])
    with pytest.raises(kind.error, match=rf"^{kind.noun} 'test_raising' .* raised ValueError"):
        kind.build("test_raising", context)


@pytest.mark.parametrize("kind", BUILT, ids=_ids(BUILT))
def test_build_refuses_a_context_of_another_kind(registered, kind):
    other = RENDERER if kind is not RENDERER else OPERATOR
    context = _context(other, "test_made", [load_scenario("wall_press")])
    with pytest.raises(TypeError, match=rf"not a {kind.context.__name__}"):
        kind.build("test_made", context)


def test_a_measure_is_built_from_its_input_and_an_estimator_refused_when_registered(
    registered,
):
    force = np.array([[0.0, 2.0, 1.0]])
    inputs = MeasureInput(force[:], force[..., None], 1e-3, AnnoyanceCfg(), _Params(scale=0.5))
    assert MEASURE.build("test_made", inputs).tolist() == [1.0]
    with pytest.raises(MhiError, match=r"measure 'test_number': is int, not a class or function"):
        MEASURE.registry.register("test_number", 3)
    with pytest.raises(EstimatorError, match=r"has no reset\(inputs\) and no update\(inputs\)"):
        ESTIMATOR.registry.register("test_lacking", _Lacking)
    assert "test_lacking" not in ESTIMATOR.registry


def test_an_empty_name_is_the_default_choice_only_where_the_default_is_empty(registered):
    assert RendererCfg(name="").name == ""  # the environment's choice
    assert ControllerCfg().name == ""  # platform.control's
    with pytest.raises(ScenarioError, match=r"^estimator\.name = '': not a registered"):
        EstimatorCfg(name="")
    with pytest.raises(ScenarioError, match=r"^annoyance\.measure = '': not a registered"):
        AnnoyanceCfg(measure="")
    with pytest.raises(ScenarioError, match=r"^sensors\.extra\[1\] = 'nope': not a registered"):
        SensorsCfg(extra=("test_made", "nope"))
    assert SensorsCfg(extra=("test_made",)).extra == ("test_made",)


def test_the_loop_makes_every_kind_it_runs_through_its_declaration(registered, monkeypatch):
    made: list[tuple[str, str]] = []
    build, make = ComponentKind.build, ComponentKind.make

    def recording(method):
        def record(self, name, context):
            made.append((self.name, name))
            return method(self, name, context)

        return record

    monkeypatch.setattr(ComponentKind, "build", recording(build))
    monkeypatch.setattr(ComponentKind, "make", recording(make))
    simulate([load_scenario("wall_press", ["duration_s=0.05"])])
    kinds = {kind for kind, _ in made}
    assert kinds == {"renderer", "operator", "sensor", "controller"}, made
    assert ("sensor", "odometry") in made and ("renderer", "wall") in made


def test_every_declaration_is_a_kind_of_plugins_and_every_component_kind_is_declared():
    declared = {}
    pattern = re.compile(r"^([A-Z_]+)\b[^=\n]*= ComponentKind\(", re.MULTILINE)
    for path in PACKAGE.rglob("*.py"):
        module = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        for name in pattern.findall(path.read_text(encoding="utf-8")):
            declared[f"{module}:{name}"] = name
    assert len(declared) == len(TABLES), declared  # the test's own list is complete
    by_location = {kind.registry: kind for kind in plugins.KINDS.values()}
    for location in declared:
        assert location in by_location, f"{location} is not in plugins.KINDS"
        kind = by_location[location]
        declaration = kind.declaration()
        assert isinstance(declaration, ComponentKind)
        assert declaration.name == kind.name
        assert kind.load() is declaration.registry
        assert plugins.registry(kind.name) is declaration.registry
    # The other kinds are registries of their own, not a scenario's components.
    for kind in plugins.KINDS.values():
        if kind.registry not in declared:
            assert kind.declaration() is None, kind.name


def test_every_component_table_names_its_kind():
    tables = re.compile(r"^class (\w+)\(ComponentTable\b([^)]*)\)", re.MULTILINE)
    found = []
    for path in PACKAGE.rglob("*.py"):
        for name, rest in tables.findall(path.read_text(encoding="utf-8")):
            found.append(name)
            assert "kind=" in rest, f"{path.name}: {name} names no kind"
    assert sorted(found) == sorted(table.__name__ for _, table in TABLES)


def test_importing_plugins_imports_no_kind_of_component():
    probe = (
        "import sys\n"
        "from mhi_mujoco import plugins\n"
        "assert plugins.KINDS['renderer'].plural == 'renderers'\n"
        "heavy = ('numpy', 'numba', 'mhi_mujoco.core.components')\n"
        "print(sorted(m for m in sys.modules if m in heavy or m.endswith('.base')))\n"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_the_components_reference_names_each_kind_s_key_and_table():
    reference = runpy.run_path(str(ROOT / "docs" / "gen_reference.py"), run_name="reference")
    rows = reference["components_reference"]().splitlines()
    for kind, _ in TABLES:
        (row,) = [line for line in rows if line.startswith(f"| {kind.name} |")]
        assert f"`{kind.prefix}{kind.selector}`" in row, row
        assert f"`[{kind.prefix}<name>]`" in row, row
    (study,) = [line for line in rows if line.startswith("| study |")]
    assert "| - |" in study  # not a scenario's component: no key, no table
