"""Studies as components: the registry knows every study, the kinds of file follow from
it, and the command line runs whichever study a file's kind names, bundled or not."""

import dataclasses
import json

import pytest

from mhi_mujoco.cli import main
from mhi_mujoco.core.errors import MhiError, ScenarioError
from mhi_mujoco.core.files import STUDIES, FileKind, file_kind, file_kinds, kind_info
from mhi_mujoco.studies.study import (
    StudyRequest,
    StudyResult,
    execute_study,
    plan_study,
)

# The kinds of file as they were declared before the studies joined the registry: what
# every bundled study's own declaration must still give.
DECLARED = {
    "experiment": FileKind(
        "an experiment protocol", "scenario", "experiment", ("protocol",), "experiment"
    ),
    "prior": FileKind("a prior study", "sweep", "sweep", ("prior",), "prior study"),
    "coverage": FileKind("a coverage study", "sweep", "sweep", ("coverage",), "coverage study"),
    "replication": FileKind("a replication study", "sweep", "sweep", (), "replication study"),
    "sensitivity": FileKind(
        "a sensitivity study", "sweep", "sweep", ("experiment",), "sensitivity study"
    ),
    "sweep": FileKind("a sweep", "sweep", "sweep", ("base", "grid", "zip", "sample")),
    "scenario": FileKind("a scenario", "scenario", "run"),
}


def test_every_bundled_study_is_registered_with_its_kind_of_file():
    assert file_kinds() == DECLARED  # in the order their marks are tried
    assert STUDIES.builtin() == tuple(DECLARED)[:-1]


def test_a_file_is_recognised_by_the_first_study_whose_mark_it_has():
    # an experiment's protocol table wins over a sensitivity study's experiment key
    assert file_kind({"protocol": {}, "experiment": "x"}) == "experiment"
    assert file_kind({"coverage": {}, "base": "wall_tap"}) == "coverage"
    assert file_kind({"duration_s": 1.0}) == "scenario"


@dataclasses.dataclass(frozen=True)
class _EchoCfg:
    name: str
    words: tuple[str, ...]


class _Echo:
    """A study of a script's: writes its file's words into echo.json."""

    what = "an echo"
    files = ("echo.json",)

    def load(self, data, source_dir):
        words = data.pop("words", [])
        if data:
            raise ScenarioError(f"unknown key {sorted(data)[0]!r}; valid: words")
        return _EchoCfg(name="echo", words=tuple(str(w) for w in words))

    def describe(self, cfg):
        return f"echo {len(cfg.words)} word(s)"

    def run(self, cfg, context):
        def write(path):
            path.write_text(json.dumps(list(cfg.words)))

        return StudyResult(f"echoed {' '.join(cfg.words)}", {"echo.json": write})


@pytest.fixture
def echo(tmp_path):
    STUDIES.register("echo", _Echo())
    path = tmp_path / "echo.toml"
    path.write_text('kind = "echo"\nwords = ["a", "b"]\n')
    yield path
    STUDIES.unregister("echo")


def test_a_registered_study_declares_its_kind_of_file_from_its_what(echo):
    assert kind_info("echo") == FileKind("an echo", "sweep", "sweep", (), "echo")


def test_a_study_without_its_plan_runs_through_its_load_describe_and_run(echo, tmp_path):
    said = []
    request = StudyRequest(file=str(echo), say=said.append)
    plan = plan_study("echo", request)
    assert said == ["echo: echo 2 word(s)"] and plan.files == ("echo.json",)
    out = tmp_path / "out"
    outcome = execute_study("echo", plan, dataclasses.replace(request, out=out))
    assert outcome.report.splitlines()[0] == "echoed a b"
    assert json.loads((out / "echo.json").read_text()) == ["a", "b"]
    # the wording of the plug-in runner before (a {kind} study), kept
    with pytest.raises(ScenarioError, match=r"--resume: .* is a echo study, which runs whole"):
        plan_study("echo", dataclasses.replace(request, resume=True))


def test_the_sweep_command_runs_the_study_its_files_kind_names(echo, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["sweep", str(echo), "--out", str(out), "--dry-run"]) == 0
    assert "dry run: echo: echo 2 word(s) into" in capsys.readouterr().out
    assert not out.exists()
    assert main(["sweep", str(echo), "--out", str(out)]) == 0
    assert "echoed a b" in capsys.readouterr().out
    assert json.loads((out / "echo.json").read_text()) == ["a", "b"]


def test_a_study_that_says_nothing_of_itself_is_refused():
    class Mute:
        files = ("x.json",)

    with pytest.raises(MhiError, match="study 'mute': has no 'what'"):
        STUDIES.register("mute", Mute())


@pytest.mark.parametrize(
    ("members", "lacks", "contract"),
    [
        (("what", "files", "load", "describe"), "run", "Study"),
        (("what", "plan"), "execute", "PlannedStudy"),
    ],
)
def test_a_study_lacking_a_step_of_its_contract_is_refused_naming_it(members, lacks, contract):
    study = type("Partial", (), dict.fromkeys(members, "x"))()
    with pytest.raises(MhiError, match=rf"has no '{lacks}'; .*plugins\.{contract}\)"):
        STUDIES.register("partial", study)
    assert "partial" not in STUDIES


def test_a_file_of_a_command_the_sweep_does_not_run_names_the_command(tmp_path, capsys):
    path = tmp_path / "scene.toml"
    path.write_text("duration_s = 1.0\n")
    assert main(["sweep", str(path)]) == 1
    assert "is a scenario, not a sweep; run it with: mhi-mujoco run" in capsys.readouterr().err
