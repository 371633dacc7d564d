"""The study contract: a kind of file that ``mhi-mujoco sweep FILE`` runs, added by a
plug-in (entry-point group ``mhi_mujoco.studies``; the file says ``kind = "<name>"``).

A study is an object with

- ``what``: what a file of its kind is, for messages (``"a device identification"``);
- ``files``: the files it writes into the output folder;
- ``load(data, source_dir) -> cfg``: its configuration from the file's tables (``kind``
  removed, ``--set`` overrides applied), refusing a bad one with a one-line
  :class:`~mhi_mujoco.core.errors.ScenarioError` naming the key;
- ``describe(cfg) -> str``: one line of what it will do (printed first, and by
  ``--dry-run``);
- ``run(cfg, context) -> StudyResult``: the work, returning what to print and a writer
  for every file of ``files``.

:func:`run_study` is the one runner: it checks the output folder before any work,
writes every file at once or none (a failure leaves what the folder held), and says what
it wrote. Its config path is the one every file takes (``core.files.read_file``).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

from mhi_mujoco.core.errors import MhiError
from mhi_mujoco.core.files import STUDIES, read_file
from mhi_mujoco.outputs.files import prepare_folder, write_all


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
    created = prepare_folder(out, files, force)
    started = time.perf_counter()
    try:
        result = study.run(cfg, context or StudyContext(out=out))
        if set(result.writers) != set(files):
            raise StudyError(
                f"study {type(study).__name__}: wrote {sorted(result.writers)}, its files are "
                f"{sorted(files)}"
            )
        write_all({out / name: result.writers[name] for name in files}, folder=out)
    except BaseException:
        if created and not any(out.iterdir()):
            out.rmdir()
        raise
    return result, time.perf_counter() - started
