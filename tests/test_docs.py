"""Every code block of README.md and docs/**/*.md runs as a test, and the generated
reference lists every scenario key.

The blocks are read from the Markdown source. What each fence's language means:

- ``python``: the block runs in a fresh interpreter, in a temporary folder, and must exit
  0. If the next block is a ``text`` block marked ``output`` (below), the block's stdout
  must be that block, line for line.
- ``sh`` (also ``bash``, ``console``, ``shell``): every command line (``\\`` continues a
  line; ``&&`` chains commands; a leading ``$ `` and ``NAME=value`` assignments are
  dropped; ``#`` starts a comment) whose program is ``mhi-mujoco`` (or
  ``.venv/bin/mhi-mujoco``, or ``python -m mhi_mujoco``) runs with this checkout's
  package, and must exit 0. A comment ``# prints TEXT`` asks that its
  stdout hold TEXT. Other programs are not run: ``pip``, ``python -m venv``, ``python -m
  pip``, ``python -m pytest`` (the suite itself), ``rerun`` (a viewer), ``ray`` (a
  cluster), ``mkdocs``, ``git``, ``.``/``source``; any other program is an error, so that
  nothing goes untested by accident. The blocks of one page share one temporary folder, in
  the page's order, which holds the checkout's ``scenarios``, ``models`` and ``examples``:
  a command runs as it would from the repository's root after the commands above it
  (after the README's set-up commands, ``out/wall_slide`` exists).
- ``toml``: parsed; a package's ``pyproject.toml`` (a ``[project]`` or ``[build-system]``
  table) is only parsed; any other is loaded, as the kind of file it is (``kind``, or
  recognised from its tables), with that kind's loader, as a command would load it: a
  scenario, an experiment, a sweep, a study.
- A pymdownx.snippets block in any block (a line ``--8<--``, paths from the repository's
  root one a line, a line ``--8<--``) is replaced by the files it includes before the
  block is tested.
- ``text`` or no language: not code (an equation, a tree, a command's printed output);
  not run.
- Any other language is an error.

A marker comment on the line before a fence changes that:
``<!-- docs-test: WORD ... -->``, with the words

- ``check``: the block's ``mhi-mujoco`` commands are not run but checked: run with
  ``--dry-run``, the command checks everything it checks before its first trial (its
  file loaded with the ``--set`` overrides, the options, the trials planned, an ``--out``
  that holds results refused without ``--force``) and stops, writing nothing. For the
  long commands: experiments, sweeps, studies, bench, convergence, tours.
- ``slow``: the block runs under ``pytest.mark.slow`` (it takes more than a few seconds);
  so do every shell block whose commands run and every Python block (a fresh interpreter
  each), which leaves the fast path (``-m "not slow"``) the dry runs and the TOML blocks.
- ``plugins``: the example plug-ins of ``examples/plugins`` are installed for the block's
  commands, as ``pip install examples/plugins/...`` would (see
  ``tests/test_example_plugins.py``).
- ``file NAME``: a ``toml`` block is also saved as ``NAME`` in the page's folder, for
  the commands after it (``mhi-mujoco sweep my_sweep.toml``).
- ``output``: a ``text`` block that a ``python`` block's stdout must equal (above).
- ``skip REASON``: the block is not tested; the reason is required.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import re
import runpy
import shlex
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# The study pages' templates are no pages: the pages rendered from them are tested.
TEMPLATES = ROOT / "docs" / "templates"
PAGES = sorted(
    [ROOT / "README.md", *(p for p in (ROOT / "docs").rglob("*.md") if TEMPLATES not in p.parents)]
)
SHELL = {"sh", "bash", "console", "shell"}
PYTHON = {"python", "py"}
NOT_CODE = {"", "text"}
MARKER = re.compile(r"<!--\s*docs-test:\s*(.*?)\s*-->")
WORDS = {"check", "slow", "plugins", "output", "skip", "file"}
# Programs a shell block may name without their being run (see the module docstring).
NOT_RUN = {"pip", "pip3", "rerun", "ray", "mkdocs", "git", ".", "source"}
NOT_RUN_PYTHON_MODULES = {"venv", "pip", "pytest"}
TIMEOUT_S = 900
# The README's two set-up commands: install and run the main job; install and run the tests.
SETUP = (
    "python3 -m venv .venv && .venv/bin/pip install -e . && .venv/bin/mhi-mujoco run "
    "scenarios/wall_slide.toml --out out/wall_slide --force",
    "python3 -m venv .venv && .venv/bin/pip install -e '.[test,ray]' && .venv/bin/python -m pytest",
)


@dataclasses.dataclass(frozen=True)
class Block:
    """One fenced block of a page."""

    page: Path
    line: int  # 1-based line of its opening fence
    lang: str
    code: str
    words: tuple[str, ...] = ()  # the marker's words
    output: str | None = None  # the text of the ``output`` block after it

    @property
    def id(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def read_blocks(text: str, page: Path = ROOT / "README.md") -> list[Block]:
    """The fenced blocks of a Markdown text, each with its marker's words."""
    lines = text.splitlines()
    blocks: list[Block] = []
    i = 0
    while i < len(lines):
        opening = re.match(r"^(\s*)(```+|~~~+)\s*([^\s`]*)(.*)$", lines[i])
        if not opening:
            i += 1
            continue
        indent, fence, lang = opening.group(1), opening.group(2), opening.group(3).lower()
        start, body = i, []
        i += 1
        while i < len(lines) and not re.match(rf"^\s*{re.escape(fence)}\s*$", lines[i]):
            body.append(lines[i][len(indent) :] if lines[i].startswith(indent) else lines[i])
            i += 1
        i += 1
        before = next((lines[k] for k in range(start - 1, -1, -1) if lines[k].strip()), "")
        marker = MARKER.search(before)
        words = tuple(marker.group(1).split()) if marker else ()
        if words and words[0] not in WORDS:
            raise ValueError(f"{page}:{start + 1}: unknown docs-test marker {words[0]!r}")
        if words[:1] == ("file",) and len(words) != 2:
            raise ValueError(f"{page}:{start + 1}: 'file' takes one file name")
        code = include_snippets("\n".join(body) + "\n", f"{page}:{start + 1}")
        blocks.append(Block(page, start + 1, lang, code, words))
    # An ``output`` block belongs to the python block before it.
    out: list[Block] = []
    for block in blocks:
        if "output" in block.words and out and out[-1].lang in PYTHON:
            out[-1] = dataclasses.replace(out[-1], output=block.code)
        elif "output" in block.words:
            raise ValueError(f"{block.id}: an output block must follow a python block")
        else:
            out.append(block)
    return out


def include_snippets(code: str, where: str) -> str:
    """A block with its pymdownx.snippets includes (a line ``--8<--``, the files' paths
    from the repository's root one a line, a line ``--8<--``) replaced by the files, as
    the site shows it. (The block form, because ruff's Markdown formatter leaves it be.)"""
    out, inside = [], False
    for line in code.splitlines(keepends=True):
        if line.strip() == "--8<--":
            inside = not inside
        elif inside and line.strip():
            path = ROOT / line.strip()
            assert path.is_file(), f"{where}: the snippet {line.strip()} does not exist"
            out.append(path.read_text())
        elif not inside:
            out.append(line)
    assert not inside, f"{where}: a snippet block is not closed"
    return "".join(out)


def code_blocks() -> list[Block]:
    return [b for page in PAGES for b in read_blocks(page.read_text(), page)]


# --- the shell ---


def command_lines(code: str) -> list[tuple[list[str], str]]:
    """Each command of a shell block as (argv, its comment), ``&&`` chains split."""
    out = []
    for line in code.replace("\\\n", " ").splitlines():
        line = line.strip().removeprefix("$ ")
        if not line or line.startswith("#"):
            continue
        found = re.search(r"(?:^|\s)#\s?(.*)$", line)
        comment = found.group(1).strip() if found else ""
        words = shlex.split(line, comments=True)
        segment: list[str] = []
        for word in [*words, "&&"]:
            if word == "&&":
                if segment:
                    out.append((segment, comment))
                segment = []
            else:
                segment.append(word)
    return out


def mhi_arguments(argv: list[str]) -> list[str] | None:
    """The ``mhi-mujoco`` arguments of a command, or None for a program that is not run.

    Raises:
      AssertionError: a program the convention does not know.
    """
    while argv and re.fullmatch(r"[A-Z_][A-Z0-9_]*=\S*", argv[0]):
        argv = argv[1:]  # an environment variable for the command
    program = Path(argv[0]).name
    if program == "mhi-mujoco":
        return argv[1:]
    if re.fullmatch(r"python(3(\.\d+)?)?", program) and argv[1:2] == ["-m"]:
        if argv[2] == "mhi_mujoco":
            return argv[3:]
        if argv[2] in NOT_RUN_PYTHON_MODULES:
            return None
    if program in NOT_RUN:
        return None
    raise AssertionError(f"{shlex.join(argv)}: not a command the doc tests run or know")


def environment(plugins: bool, site: Path) -> dict[str, str]:
    """The environment of a command: this checkout's package (and the example plug-ins)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    if plugins:
        from test_example_plugins import install_examples

        if not site.exists():
            install_examples(site)
        env["PYTHONPATH"] = os.pathsep.join([str(site), str(ROOT)])
    return env


def run_shell(block: Block, folder: Path) -> None:
    """Run (or check) every ``mhi-mujoco`` command of a shell block in ``folder``."""
    plugins = "plugins" in block.words
    env = environment(plugins, folder.parent / "site")
    for argv, comment in command_lines(block.code):
        arguments = mhi_arguments(argv)
        if arguments is None:
            continue
        if "check" in block.words and arguments[0] in DRY_RUN:
            arguments = [*arguments, "--dry-run"]
            if not plugins:  # in this process: faster than a fresh interpreter each
                check_command(arguments, folder)
                continue
        argv_run = [sys.executable, "-m", "mhi_mujoco", *arguments]
        done = subprocess.run(
            argv_run, cwd=folder, env=env, capture_output=True, text=True, timeout=TIMEOUT_S
        )
        assert done.returncode == 0, (
            f"{block.id}: `{shlex.join(argv)}` exited {done.returncode}:\n{done.stderr[-3000:]}"
        )
        if comment.startswith("prints "):
            said = comment.removeprefix("prints ").strip()
            assert said in done.stdout, f"{block.id}: `{shlex.join(argv)}` printed {done.stdout!r}"


# The commands with --dry-run: everything checked before the first trial, nothing written.
DRY_RUN = {"run", "experiment", "sweep", "bench", "convergence"}


def check_command(arguments: list[str], cwd: Path) -> None:
    """Run a ``--dry-run`` command in this process, in ``cwd``: the command checks all it
    checks before its first trial (files, ``--set``, options, the output folder) and
    stops; a non-zero exit fails the block with what it printed."""
    import contextlib
    import io

    from mhi_mujoco.cli import main

    previous, err = Path.cwd(), io.StringIO()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(arguments)
    finally:
        os.chdir(previous)
    assert code == 0, f"`mhi-mujoco {shlex.join(arguments)}` exited {code}: {err.getvalue()}"


# --- TOML and Python ---


def load_toml_block(block: Block, folder: Path) -> None:
    """Parse a TOML block and load it with its kind's loader."""
    from mhi_mujoco.core.files import file_kind

    data = tomllib.loads(block.code)
    if "project" in data or "build-system" in data:
        return  # a package's pyproject.toml: parsed only
    name = block.words[1] if block.words[:1] == ("file",) else f"block_{block.line}.toml"
    path = folder / name
    path.write_text(block.code)
    kind = file_kind(data, path)
    if kind == "scenario":
        from mhi_mujoco.loop.scenario import load_scenario

        load_scenario(str(path))
    elif kind == "experiment":
        from mhi_mujoco.studies.experiment.protocol import load_experiment

        load_experiment(str(path))
    elif kind == "sweep":
        from mhi_mujoco.studies.sweep.grid import load_sweep

        load_sweep(str(path))
    elif kind == "sensitivity":
        from mhi_mujoco.studies.sensitivity.study import load_study

        load_study(str(path))
    elif kind == "prior":
        from mhi_mujoco.studies.prior.study import load_prior_study

        load_prior_study(str(path))
    else:
        from mhi_mujoco.studies.coverage import load_coverage_file

        load_coverage_file(str(path), [])


def run_python(block: Block, folder: Path) -> None:
    env = environment("plugins" in block.words, folder.parent / "site")
    # From a file, as a reader would save it: numba caches a compiled law beside its file.
    script = folder / f"block_{block.line}.py"
    script.write_text(block.code, encoding="utf-8")
    done = subprocess.run(
        [sys.executable, str(script)],
        cwd=folder,
        env=env,
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
    )
    assert done.returncode == 0, f"{block.id}: exited {done.returncode}:\n{done.stderr[-3000:]}"
    if block.output is not None:
        printed = [line.rstrip() for line in done.stdout.rstrip("\n").splitlines()]
        said = [line.rstrip() for line in block.output.rstrip("\n").splitlines()]
        assert printed == said, f"{block.id}: printed\n{done.stdout}"


def page_folder(root: Path) -> Path:
    """A folder that looks like the repository's root to a command (its inputs only)."""
    root.mkdir(parents=True, exist_ok=True)
    for name in ("scenarios", "models", "examples"):
        link = root / name
        if not link.exists():
            link.symlink_to(ROOT / name, target_is_directory=True)
    return root


def run_block(block: Block, folder: Path) -> None:
    """Test one block as the module docstring says."""
    if "skip" in block.words:
        assert len(block.words) > 1, f"{block.id}: a skipped block must give its reason"
        return
    if block.lang in SHELL:
        run_shell(block, folder)
    elif block.lang in PYTHON:
        run_python(block, folder)
    elif block.lang == "toml":
        load_toml_block(block, folder)
    else:
        assert block.lang in NOT_CODE, f"{block.id}: no doc test for a {block.lang!r} block"


@pytest.fixture(scope="module")
def folders(tmp_path_factory) -> dict[Path, Path]:
    """One folder per page, shared by its blocks in order."""
    base = tmp_path_factory.mktemp("pages")
    return {page: base / f"page{k}" / "root" for k, page in enumerate(PAGES)}


def _params() -> list:
    out = []
    for block in code_blocks():
        if block.lang in NOT_CODE and "skip" not in block.words:
            continue
        # A shell block whose commands run, and a Python block, start a fresh interpreter
        # (a second or more each): the full suite's; a checked one is a dry run in this
        # process, and a TOML block is loaded here.
        runs = (block.lang in SHELL and "check" not in block.words) or block.lang in PYTHON
        marks = [pytest.mark.slow] if "slow" in block.words or runs else []
        out.append(pytest.param(block, id=block.id, marks=marks))
    return out


@pytest.mark.parametrize("block", _params())
def test_code_block(block: Block, folders: dict[Path, Path]):
    run_block(block, page_folder(folders[block.page]))


# --- the harness itself ---


def test_a_failing_readme_command_fails_the_test(tmp_path):
    """A command that exits non-zero fails its block (the exit status is checked)."""
    text = "Set-up\n\n```sh\nmhi-mujoco gain --th 0.001   # prints 0.4507\n"
    text += "mhi-mujoco gain --th 0\n```\n"
    (block,) = read_blocks(text)
    with pytest.raises(AssertionError, match=r"`mhi-mujoco gain --th 0` exited 1"):
        run_block(block, page_folder(tmp_path / "root"))


def test_a_checked_command_with_a_bad_key_fails(tmp_path):
    text = (
        "<!-- docs-test: check -->\n```sh\n"
        "mhi-mujoco sweep rates --out out/r --set set.wall.stiffnes_n_per_mm=1\n```\n"
    )
    (block,) = read_blocks(text)
    with pytest.raises(AssertionError, match="stiffnes_n_per_mm"):
        run_block(block, page_folder(tmp_path / "root"))


def test_a_checked_command_refuses_an_out_folder_with_results(tmp_path):
    folder = page_folder(tmp_path / "root")
    (folder / "out" / "wall_slide").mkdir(parents=True)
    (folder / "out" / "wall_slide" / "summary.json").write_text("{}")
    (block,) = read_blocks("<!-- docs-test: check -->\n```sh\nmhi-mujoco run wall_slide\n```\n")
    with pytest.raises(AssertionError, match=r"already holds summary\.json"):
        run_block(block, folder)


def test_a_python_block_must_print_its_output_block(tmp_path):
    text = "```python\nprint(1 + 1)\n```\n\n<!-- docs-test: output -->\n```text\n3\n```\n"
    (block,) = read_blocks(text)
    assert block.output == "3\n"
    with pytest.raises(AssertionError, match="printed"):
        run_block(block, page_folder(tmp_path / "root"))


def test_an_unknown_program_in_a_shell_block_is_an_error(tmp_path):
    (block,) = read_blocks("```sh\nmake everything\n```\n")
    with pytest.raises(AssertionError, match="not a command"):
        run_block(block, page_folder(tmp_path / "root"))


def test_shell_lines_split_into_commands():
    code = "python3 -m venv .venv && .venv/bin/pip install -e . && .venv/bin/mhi-mujoco list\n"
    code += "mhi-mujoco gain --th 0.001 \\\n  --tm 0.01   # prints 0.4507\n"
    code += "MHI_UPDATE_REGRESSION=1 python -m pytest tests/test_regression.py\n"
    commands = command_lines(code)
    assert [mhi_arguments(argv) for argv, _ in commands] == [
        None,
        None,
        ["list"],
        ["gain", "--th", "0.001", "--tm", "0.01"],
        None,
    ]
    assert commands[3][1] == "prints 0.4507"


# --- the README ---


def test_the_readme_is_the_door_not_the_house():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 200
    # The two set-up commands CI and users rely on, verbatim.
    assert _setup_commands() == list(SETUP)
    assert SETUP[1] in (ROOT / ".ci" / "run").read_text()
    assert 'python -m pytest -m "not slow"' in text  # where the fast path is


def _setup_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Set-up", 1)[1].split("\n## ", 1)[0]
    return [b.code.strip() for b in read_blocks(section) if b.lang in SHELL]


def test_the_readme_links_resolve():
    text = (ROOT / "README.md").read_text()
    for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text):
        if "://" not in target:
            assert (ROOT / target).exists(), target


# --- the generated reference ---


def _reference():
    return runpy.run_path(str(ROOT / "docs" / "gen_reference.py"), run_name="reference")


def dotted_keys(cls: type, prefix: str = "") -> list[str]:
    """Every dotted key of a configuration dataclass, walked independently of the
    generator: nested sections, arrays of tables (``[]``) and every registered built-in
    component's ``Params`` under its table."""
    import typing

    from mhi_mujoco.core.components import ComponentTable, params_type_of

    hints = typing.get_type_hints(cls)
    keys = []
    for field in dataclasses.fields(cls):
        if not field.init or field.name in ("source_dir", "source"):
            continue
        if field.name == "params" and issubclass(cls, ComponentTable):
            for name in cls.registry.builtin():
                params = params_type_of(cls.registry.get(name))
                if params is not None:
                    keys += dotted_keys(params, f"{prefix}{name}.")
            continue
        hint = hints[field.name]
        args = typing.get_args(hint)
        if dataclasses.is_dataclass(hint):
            keys += dotted_keys(hint, f"{prefix}{field.name}.")
        elif typing.get_origin(hint) is tuple and args and dataclasses.is_dataclass(args[0]):
            keys += dotted_keys(args[0], f"{prefix}{field.name}[].")
        else:
            keys.append(prefix + field.name)
    return keys


def test_the_reference_lists_every_scenario_key():
    from mhi_mujoco.loop.scenario import Scenario

    page = _reference()["scenario_reference"]()
    keys = dotted_keys(Scenario)
    assert len(keys) > 100  # the walk found the sections and the components' Params
    assert {"timing.haptic_period_s", "estimator.kalman.velocity", "tour.leg[].action"} <= set(keys)
    missing = [k for k in keys if f"`{k}`" not in page]
    assert not missing, missing


def test_the_reference_lists_every_experiment_key():
    from mhi_mujoco.studies.experiment.protocol import ExperimentCfg

    page = _reference()["scenario_reference"]()
    keys = [k for k in dotted_keys(ExperimentCfg) if not k.startswith("scenario.")]
    assert "protocol.subjects" in keys
    missing = [k for k in keys if f"`{k}`" not in page]
    assert not missing, missing


def test_the_reference_gives_units_and_ranges_from_the_code():
    reference = _reference()
    keys = {k.key: k for k in reference["scenario_keys"]()}
    assert keys["timing.haptic_period_s"].unit == "s"
    assert keys["wall.stiffness_n_per_mm"].unit == "N/mm"
    assert keys["wall.stiffness_n_per_mm"].default == "0.5"
    assert keys["sensing.tracker.rate_hz"].unit == "Hz"
    assert keys["platform.max_speed_m_per_s"].range == "[1e-06, 5]"
    assert "`rk4`" in keys["timing.physics_integrator"].range
    assert keys["estimator.kalman.velocity"].meaning  # from the Params' docstring


def test_the_cli_reference_lists_every_subcommand_and_option():
    from mhi_mujoco.cli.parser import build_parser

    page = _reference()["cli_reference"]()
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    for name, command in sub.choices.items():
        assert f"## `{name}`" in page
        for action in command._actions:
            for option in action.option_strings:
                if option in ("-h", "--help"):
                    continue
                assert f"`{option}`" in page, (name, option)


def test_the_outputs_reference_names_every_metric_and_column():
    from mhi_mujoco.loop.metrics import METRIC_NAMES
    from mhi_mujoco.studies.sweep.file import RESULT_METRICS

    page = (ROOT / "docs" / "reference" / "outputs.md").read_text()
    for name in (*METRIC_NAMES, *RESULT_METRICS, "failed", "failure_cause", "seed", "trial"):
        assert f"`{name}`" in page, name


def _documented_keys(page: str, heading: str) -> set[str]:
    """The keys in the first column of the first table under ``heading``."""
    section = page.split(heading, 1)[1].split("\n## ", 1)[0]
    keys = set()
    for row in re.findall(r"^\| (.*?) \|", section, re.M):
        keys |= set(re.findall(r"`([A-Za-z_0-9]+)`", row))
    return keys


@pytest.mark.slow
def test_the_outputs_reference_matches_what_the_commands_write(tmp_path):
    import json

    page = (ROOT / "docs" / "reference" / "outputs.md").read_text()
    folder = page_folder(tmp_path / "root")
    env = environment(False, tmp_path / "site")
    for argv in (
        ["run", "wall_press", "--estimator", "raw", "--set", "duration_s=0.3", "--out", "r"],
        [
            *("experiment", "paper_table2", "--out", "e", "--set", "protocol.subjects=2"),
            *("--set", "protocol.stiffness_count=2", "--set", "protocol.trial_s=0.3"),
        ],
    ):
        done = subprocess.run(
            [sys.executable, "-m", "mhi_mujoco", *argv], cwd=folder, env=env, capture_output=True
        )
        assert done.returncode == 0, done.stderr
    summary = json.loads((folder / "r" / "summary.json").read_text())
    assert set(summary) <= _documented_keys(page, "## `summary.json`")
    results = json.loads((folder / "e" / "results.json").read_text())
    assert set(results) <= _documented_keys(page, "## `results.json`")


def test_the_docs_pictures_exist():
    for page in PAGES:
        for target in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", page.read_text()):
            assert (page.parent / target).resolve().exists(), (page, target)


def test_site_tools_are_in_the_docs_extra():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    docs = " ".join(project["optional-dependencies"]["docs"])
    for tool in ("mkdocs", "mkdocs-material", "mkdocstrings", "mkdocs-gen-files"):
        assert tool in docs


RATES_SENTENCE = (
    "(16.8 mN at 0.5 mm to 83 mN at 4 mm, at TM = 5 ms; means over the 3 seeds; at TM = 40 ms\n"
    "it is 10.6 mN at 0.5 mm"
)


@pytest.mark.slow
def test_the_rates_sentence_is_what_the_sweep_measures(tmp_path):
    """The sweeps page's numbers for raw odometry, from the corners of the bundled
    ``rates`` sweep (the same scenario, seeds and grid values)."""
    import csv

    assert RATES_SENTENCE in (ROOT / "docs" / "guides" / "sweeps.md").read_text()
    folder = page_folder(tmp_path / "root")
    (folder / "corners.toml").write_text(
        'kind = "sweep"\nbase = "wall_slide"\nseeds = 3\n[grid]\n'
        '"timing.platform_period_s" = [0.005, 0.04]\n'
        '"sensing.odometry_quantum_m" = [0.0005, 0.004]\n'
        '"estimator.name" = ["raw"]\n'
    )
    done = subprocess.run(
        [sys.executable, "-m", "mhi_mujoco", "sweep", "corners.toml", "--out", "c"],
        cwd=folder,
        env=environment(False, tmp_path / "site"),
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    felt: dict[tuple[float, float], list[float]] = {}
    with open(folder / "c" / "results.csv") as f:
        for row in csv.DictReader(f):
            point = (
                float(row["timing.platform_period_s"]),
                float(row["sensing.odometry_quantum_m"]),
            )
            felt.setdefault(point, []).append(float(row["felt_vibration_n"]) * 1e3)
    mean = {point: sum(v) / len(v) for point, v in felt.items()}
    # To the digits the page gives.
    assert round(mean[(0.005, 0.0005)], 1) == 16.8
    assert round(mean[(0.005, 0.004)]) == 83
    assert round(mean[(0.04, 0.0005)], 1) == 10.6


@pytest.mark.slow
def test_the_main_job_writes_what_the_readme_says_and_force_replaces_it(tmp_path):
    """The set-up's first command writes out/wall_slide/summary.json and run.rrd; it runs
    again over its own results with --force, and without it is refused."""
    folder = page_folder(tmp_path / "root")
    ((argv, _),) = [c for c in command_lines(SETUP[0]) if mhi_arguments(c[0]) is not None]
    arguments = mhi_arguments(argv)
    from test_example_plugins import cli

    env = environment(False, tmp_path / "site")
    for _ in range(2):  # the second time over its own results
        assert cli(env, folder, *arguments).returncode == 0
    for name in ("summary.json", "run.rrd"):
        assert (folder / "out" / "wall_slide" / name).is_file()
    refused = cli(env, folder, *[a for a in arguments if a != "--force"])
    assert refused.returncode == 1
    assert "--force" in refused.stderr


def test_the_components_reference_lists_every_kind_group_and_built_in():
    from mhi_mujoco import plugins

    page = _reference()["components_reference"]()
    for kind in plugins.KINDS.values():
        registry = kind.load()
        assert f"| {kind.name} | `{registry.group}`" in page, kind.name
        for name in registry.builtin():
            assert f"`{name}`" in page, (kind.name, name)


def test_the_components_reference_names_do_not_wrap_mid_word():
    # the theme breaks inline code anywhere; in the table's narrow columns that split names
    page = _reference()["components_reference"]()
    lines = [line for line in page.splitlines() if line.startswith(("| ", "- ")) and "`" in line]
    nowrap = re.compile(r'`[^`]+`\{: style="white-space: nowrap" \}')
    bare = [line for line in lines if "`" in nowrap.sub("", line)]
    assert lines and not bare, bare
