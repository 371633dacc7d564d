"""The kinds of file a command takes, derived from the studies registry.

A file is a scenario, or a study's: a sweep, an experiment protocol, a sensitivity,
prior, coverage or replication study, or a plug-in's (entry-point group
``mhi_mujoco.studies``). Every study is a component of :data:`STUDIES`, the bundled ones
named by ``module:attribute`` and imported on first use like a plug-in's, and each
declares its kind of file (:class:`FileKind`: what it is, its folder, its command, its
marks and how ``mhi-mujoco list`` labels it). A file says its kind with a top-level
``kind`` key; one without is recognised by the marks of the bundled studies, in the
registry's order, and is a scenario otherwise.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.registry import Registry


@dataclasses.dataclass(frozen=True)
class FileKind:
    """One kind of file.

    Attributes:
      what: the kind, as a message names it ("an experiment protocol").
      folder: the bundled folder its names are looked up in (``core.resources``).
      command: the command that runs it.
      marks: the top-level keys only its kind has (none: recognised by its ``kind``).
      listed: how ``mhi-mujoco list`` labels it in a folder of several kinds (None: the
        folder's own kind, unlabelled).
    """

    what: str
    folder: str
    command: str
    marks: tuple[str, ...] = ()
    listed: str | None = None


# The kind of a file that is no study's.
SCENARIO = "scenario"
SCENARIO_KIND = FileKind("a scenario", "scenario", "run")


def _check_study(name: str, obj: object, where: str) -> None:
    """A study has what either contract asks (``studies.study``): ``what``, ``files``,
    ``load``, ``describe`` and ``run`` (``Study``), or ``what``, ``plan`` and ``execute``
    (``PlannedStudy``, which names its files in its plan)."""
    planned = hasattr(obj, "plan")
    needed = (
        ("what", "plan", "execute") if planned else ("what", "files", "load", "describe", "run")
    )
    missing = [a for a in needed if not hasattr(obj, a)]
    if missing:
        contract = (
            "what, plan and execute (mhi_mujoco.plugins.PlannedStudy)"
            if planned
            else "what, files, load, describe and run (mhi_mujoco.plugins.Study)"
        )
        raise ScenarioError(
            f"study {name!r}{where}: has no {missing[0]!r}; a study declares {contract}"
        )


# Every study, the bundled ones in the order a file without ``kind`` is recognised by
# their marks (``studies.bundled``: each declares its FileKind).
STUDIES: Registry[Any] = Registry(
    "study",
    "mhi_mujoco.studies",
    check=_check_study,
    builtins={
        name: f"mhi_mujoco.studies.bundled:{name.upper()}"
        for name in ("experiment", "prior", "coverage", "replication", "sensitivity", "sweep")
    },
    reserved=(SCENARIO,),
)


def kind_info(kind: str) -> FileKind:
    """What a kind of file is: a scenario, or the kind a study declares (a plug-in
    declaring only its ``what`` is run by ``sweep`` from the sweep folder)."""
    if kind == SCENARIO:
        return SCENARIO_KIND
    study = STUDIES.get(kind)
    what = str(getattr(study, "what", f"a {kind} study"))
    listed = what.removeprefix("a ").removeprefix("an ")
    return FileKind(
        what=what,
        folder=str(getattr(study, "folder", "sweep")),
        command=str(getattr(study, "command", "sweep")),
        marks=tuple(getattr(study, "marks", ())),
        listed=getattr(study, "listed", listed),
    )


def file_kinds() -> dict[str, FileKind]:
    """The bundled kinds of file, in the order their marks are tried, then a scenario."""
    return {**{k: kind_info(k) for k in STUDIES.builtin()}, SCENARIO: SCENARIO_KIND}


def file_kind(data: dict[str, Any], path: Path | str = "the file") -> str:
    """The kind of a parsed file: its ``kind`` key, else the first bundled study whose
    mark it has, else ``scenario``.

    Raises:
      ScenarioError: a ``kind`` that is neither a scenario nor a registered study.
    """
    if "kind" in data:
        kind = data["kind"]
        if kind != SCENARIO and kind not in STUDIES:
            builtin = STUDIES.builtin()
            others = [n for n in STUDIES.names() if n not in builtin]
            kinds = ", ".join((*builtin, SCENARIO, *others))
            raise ScenarioError(f"{path}: kind = {kind!r}: must be one of {kinds}")
        return kind
    for kind, info in file_kinds().items():
        if any(mark in data for mark in info.marks):
            return kind
    return SCENARIO
