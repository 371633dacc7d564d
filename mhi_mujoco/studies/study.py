"""The study contract and its one runner: every kind of file that ``mhi-mujoco sweep``
(or ``experiment``) runs is a study, a component of the studies registry
(``core.kinds.STUDIES``): the bundled ones (``studies.bundled``) and a plug-in's
(entry-point group ``mhi_mujoco.studies``; the file says ``kind = "<name>"``) alike.

A study is an object with

- ``what``: what a file of its kind is, for messages (``"a device identification"``);
  and, where they differ from a plug-in's defaults, the rest of its kind of file
  (``core.kinds.FileKind``): ``folder`` (``"sweep"``), ``command`` (``"sweep"``),
  ``marks`` (none: its files name their ``kind``) and ``listed``;
- ``files``: the files it writes into the output folder;
- ``load(data, source_dir) -> cfg``: its configuration from the file's tables (``kind``
  removed, ``--set`` overrides applied), refusing a bad one with a one-line
  :class:`~mhi_mujoco.core.errors.ScenarioError` naming the key;
- ``describe(cfg) -> str``: one line of what it will do (printed first, and by
  ``--dry-run``);
- ``run(cfg, context) -> StudyResult``: the work, returning what to print and a writer
  for every file of ``files``.

A study that plans chunks, runs them on an executor and keeps them in a checkpoint
(the bundled ones) implements the runner's two steps itself: ``plan(request) ->
StudyPlan`` (load through the one config path, say what it will run, every check made
before the first trial) and ``execute(plan, request) -> StudyOutcome`` (the run, written
all or none through ``outputs.checkpoint.all_or_none``). For any other study,
:func:`plan_study` and :func:`execute_study` make those steps from ``load``, ``describe``
and ``run``, and :func:`run_study` writes its files, all or none. The command line does
the rest the same way for every study: ``--out``, ``--dry-run``, the report and the exit
status.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

from mhi_mujoco.core.errors import MhiError, ScenarioError
from mhi_mujoco.core.files import STUDIES, read_file
from mhi_mujoco.outputs.checkpoint import all_or_none
from mhi_mujoco.outputs.files import write_all

# The most trials a chunk of a checkpointed study has, one batch each (``--chunk-trials``).
CHUNK_TRIALS = 400


class StudyError(MhiError):
    """A study plug-in broke its contract (its files, its result)."""


@dataclasses.dataclass(frozen=True)
class StudyContext:
    """What a study's ``run`` is given.

    Attributes:
      out: the output folder (checked writable; the runner writes the files).
      nthread: batch threads for its simulations (0: every core).
      overrides: the ``--set`` overrides the file was read with.
    """

    out: Path
    nthread: int = 0
    overrides: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True)
class StudyResult:
    """What a study's ``run`` returns.

    Attributes:
      report: what the console shows (lines).
      writers: for each of the study's ``files``, a function writing it at the path given.
    """

    report: str
    writers: Mapping[str, Callable[[Path], None]]


class Study(Protocol):
    """What every study implements (the module's docstring)."""

    what: str
    files: tuple[str, ...]

    def load(self, data: dict[str, Any], source_dir: Path) -> Any: ...

    def describe(self, cfg: Any) -> str: ...

    def run(self, cfg: Any, context: StudyContext) -> StudyResult: ...


def load_study(kind: str, name_or_path: str, overrides: Sequence[str] = ()) -> tuple[Study, Any]:
    """The study of ``kind`` and the file's configuration, checked."""
    study = STUDIES.get(kind)
    path, data = read_file(name_or_path, kind, overrides)
    return study, study.load(data, path.parent)


def run_study(
    study: Study, cfg: Any, out: Path, force: bool = False, context: StudyContext | None = None
) -> tuple[StudyResult, float]:
    """Run ``study`` on ``cfg`` and write its files into ``out``, all or none; the result
    and the wall time [s].

    Raises:
      OutputError: ``out`` holds results and ``force`` is not set (before any work).
      StudyError: the study's writers are not exactly its ``files``.
    """
    files = tuple(study.files)
    with all_or_none(out, files, force=force):
        started = time.perf_counter()
        result = study.run(cfg, context or StudyContext(out=out))
        if set(result.writers) != set(files):
            raise StudyError(
                f"study {type(study).__name__}: wrote {sorted(result.writers)}, its files are "
                f"{sorted(files)}"
            )
        write_all({out / name: result.writers[name] for name in files}, folder=out)
    return result, time.perf_counter() - started


def _say(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _unchecked(trials: int, what: str) -> None:
    del trials, what


def _nothing() -> None:
    return None


@dataclasses.dataclass(frozen=True)
class StudyRequest:
    """What a command asks of a study (its command line, without the parser).

    Attributes:
      file: the study's file (a path, or a bundled name).
      overrides: the ``--set`` overrides.
      out: the output folder (None until the plan names it: ``out/<name>``).
      force: replace results, or an interrupted run, already there.
      resume: continue an interrupted run there.
      nthread: batch threads of the local executor (0: every core).
      executor: the executor's name (``local``, ``ray``).
      chunk_trials: the most trials a chunk may have (``--chunk-trials``).
      start_executor: makes the executor, once the output folder is checked.
      say: prints a line of the plan (on stderr).
      guard: refuses more trials than ``--max-trials`` (``guard(trials, "sweep")``).
      check_executor: refuses an option the chosen executor would ignore.
      options: a command's own options, by name (``experiment``'s companions).
    """

    file: str
    overrides: tuple[str, ...] = ()
    out: Path | None = None
    force: bool = False
    resume: bool = False
    nthread: int = 0
    executor: str = "local"
    chunk_trials: int = CHUNK_TRIALS
    start_executor: Callable[[], Any] | None = None
    say: Callable[[str], None] = _say
    guard: Callable[[int, str], None] = _unchecked
    check_executor: Callable[[], None] = _nothing
    options: Mapping[str, Any] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass(frozen=True)
class StudyPlan:
    """A study planned and checked, before its first trial.

    Attributes:
      name: its name (the output folder is ``out/<name>`` without ``--out``).
      what: what would run, for ``--dry-run`` (``"wall_slide: 4 trials"``).
      files: the files it writes.
      work: what its ``execute`` runs (its configuration, its plan).
      checkpointed: whether it keeps finished chunks in the output folder.
      compiles: whether it runs the loop's compiled kernels (the command says so when
        they are not in numba's cache yet).
    """

    name: str
    what: str
    files: tuple[str, ...]
    work: Any
    checkpointed: bool = False
    compiles: bool = False


@dataclasses.dataclass(frozen=True)
class StudyOutcome:
    """What a study's run leaves for the command to say.

    Attributes:
      report: what the console shows (stdout), its ``wrote`` line included.
      warnings: lines for stderr (each after ``mhi-mujoco: warning: ``).
      failed: whether trials failed (the command exits with its failed-trials status).
      failures: failed trials to list (``{trial, time_s, cause}``), of ``trials``.
      trials: the trials the run had.
      summary: what it wrote, as plain data.
    """

    report: str
    warnings: tuple[str, ...] = ()
    failed: bool = False
    failures: tuple[dict[str, Any], ...] = ()
    trials: int = 0
    summary: Mapping[str, Any] = dataclasses.field(default_factory=dict)


class PlannedStudy(Protocol):
    """A study that runs the runner's two steps itself (the bundled ones): it plans its
    trials and runs them, on an executor where it has one (the sweep and the experiment
    also keep finished chunks for ``--resume``). It declares its kind of file as
    :class:`Study` does; its files are its plan's."""

    what: str

    def plan(self, request: StudyRequest) -> StudyPlan: ...

    def execute(self, plan: StudyPlan, request: StudyRequest) -> StudyOutcome: ...


def runs_whole(request: StudyRequest, what: str) -> None:
    """Refuse ``--resume`` for a study that keeps no chunks."""
    if request.resume:
        raise ScenarioError(f"--resume: {request.file} is {what}, which runs whole")


def plan_study(kind: str, request: StudyRequest) -> StudyPlan:
    """The plan of the study of ``kind`` (its own ``plan``, else one from ``load`` and
    ``describe``, its line said first)."""
    study = STUDIES.get(kind)
    planner = getattr(study, "plan", None)
    if planner is not None:
        return planner(request)
    runs_whole(request, f"a {kind} study")
    found, cfg = load_study(kind, request.file, request.overrides)
    line = f"{kind}: {found.describe(cfg)}"
    request.say(line)
    request.guard(0, "study")
    name = getattr(cfg, "name", None) or Path(request.file).stem
    return StudyPlan(str(name), line, tuple(found.files), cfg)


def wrote_line(out: Path, names: Sequence[str], wall_s: float | None = None) -> str:
    """A study report's last line: the files written into ``out`` (and the wall time [s])."""
    took = "" if wall_s is None else f" in {wall_s:.1f} s"
    return f"  wrote {', '.join(str(out / n) for n in names)}{took}"


def execute_study(kind: str, plan: StudyPlan, request: StudyRequest) -> StudyOutcome:
    """Run the planned study of ``kind`` into ``request.out`` (its own ``execute``, else
    :func:`run_study`)."""
    study = STUDIES.get(kind)
    executor = getattr(study, "execute", None)
    if executor is not None:
        return executor(plan, request)
    assert request.out is not None
    out = request.out
    context = StudyContext(out=out, nthread=request.nthread, overrides=request.overrides)
    result, wall_s = run_study(study, plan.work, out, force=request.force, context=context)
    return StudyOutcome(f"{result.report}\n{wrote_line(out, study.files, wall_s)}")
