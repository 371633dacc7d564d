"""The project's files: read once, ``--set`` applied, their kind known.

Every file a command takes goes through :func:`read_file`: a scenario, an experiment
protocol, a sweep, or a study built on them (sensitivity, prior, coverage). A file says
what it is with a top-level ``kind`` key; one without is recognised by the table only
its kind has (``protocol``, ``[[prior]]``, ``[coverage]``, ``experiment``, then ``base``
or a ``[grid]``, ``[zip]`` or ``[sample]``), in that order, and is a scenario
otherwise. A file of another kind than the command takes is refused in one line that
names the command that takes it.
"""

from __future__ import annotations

import copy
import dataclasses
import tomllib
import typing
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import tomli_w

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.registry import Registry
from mhi_mujoco.core.resources import find

T = TypeVar("T")


@dataclasses.dataclass(frozen=True)
class FileKind:
    """One kind of file.

    Attributes:
      what: the kind, as a message names it ("an experiment protocol").
      folder: the bundled folder its names are looked up in (``core.resources``).
      command: the command that runs it.
      marks: the top-level keys only its kind has (none: recognised by elimination).
      listed: how ``mhi-mujoco list`` labels it in a folder of several kinds (None: the
        folder's own kind, unlabelled).
    """

    what: str
    folder: str
    command: str
    marks: tuple[str, ...] = ()
    listed: str | None = None


# In the order a file without ``kind`` is recognised by its mark.
FILE_KINDS = {
    "experiment": FileKind(
        "an experiment protocol", "scenario", "experiment", ("protocol",), "experiment"
    ),
    "prior": FileKind("a prior study", "sweep", "sweep", ("prior",), "prior study"),
    "coverage": FileKind("a coverage study", "sweep", "sweep", ("coverage",), "coverage study"),
    # No mark of its own: a replication study names its kind.
    "replication": FileKind("a replication study", "sweep", "sweep", (), "replication study"),
    "sensitivity": FileKind(
        "a sensitivity study", "sweep", "sweep", ("experiment",), "sensitivity study"
    ),
    "sweep": FileKind("a sweep", "sweep", "sweep", ("base", "grid", "zip", "sample")),
    "scenario": FileKind("a scenario", "scenario", "run"),
}


# Studies a plug-in adds (entry-point group ``mhi_mujoco.studies``): a file names one by
# its ``kind``, and ``mhi-mujoco sweep`` runs it (``mhi_mujoco.studies.study``).
STUDIES: Registry[Any] = Registry("study", "mhi_mujoco.studies", reserved=tuple(FILE_KINDS))


def kind_info(kind: str) -> FileKind:
    """What a kind of file is: one of FILE_KINDS, or a plug-in study's (its ``what``)."""
    if kind in FILE_KINDS:
        return FILE_KINDS[kind]
    what = str(getattr(STUDIES.get(kind), "what", f"a {kind} study"))
    return FileKind(what, "sweep", "sweep", (), what.removeprefix("a ").removeprefix("an "))


def file_kind(data: dict[str, Any], path: Path | str = "the file") -> str:
    """The kind of a parsed file: its ``kind`` key, else the first kind whose mark it has,
    else ``scenario``.

    Raises:
      ScenarioError: a ``kind`` that is none of FILE_KINDS nor an installed study.
    """
    if "kind" in data:
        kind = data["kind"]
        if kind not in FILE_KINDS and kind not in STUDIES:
            kinds = ", ".join((*FILE_KINDS, *STUDIES.names()))
            raise ScenarioError(f"{path}: kind = {kind!r}: must be one of {kinds}")
        return kind
    marked = (k for k, f in FILE_KINDS.items() if any(mark in data for mark in f.marks))
    return next(marked, "scenario")


def read_file(
    name_or_path: str, kind: str, overrides: typing.Sequence[str] = ()
) -> tuple[Path, dict[str, Any]]:
    """A file of ``kind`` (a path, or a bundled name in its kind's folder) as plain data,
    its ``kind`` key removed and ``overrides`` applied.

    Raises:
      ScenarioError: no such file, not TOML, a bad override, or a file of another kind
        (the message names the command that runs it).
    """
    path = find(kind_info(kind).folder, name_or_path)
    data = read_toml(path)
    found = file_kind(data, path)
    if found != kind:
        other = kind_info(found)
        raise ScenarioError(
            f"{path} is {other.what}, not {kind_info(kind).what}; run it with: "
            f"mhi-mujoco {other.command} {path}"
        )
    data.pop("kind", None)
    for override in overrides:
        apply_override(data, override)
    return path, data


def file_label(name_or_path: str, path: Path) -> str:
    """How a message names a file: the path as the user gave it, or a bundled file's name
    and where it was found (``wall_slide (…/scenarios/wall_slide.toml)``)."""
    return name_or_path if Path(name_or_path) == path else f"{name_or_path} ({path})"


def build_from_file(
    build: Callable[[dict[str, Any]], T],
    data: dict[str, Any],
    overrides: typing.Sequence[str],
    label: str,
) -> T:
    """``build(data)`` (the validation of a file's parsed data) with ``overrides`` applied.

    An error the file's own data causes names the file (``label: operator.x = -1: ...``);
    one that only the overrides cause (the file alone does not fail the same way) reads as
    it is: it names the field and value given on the command line.

    Raises:
      ScenarioError: a bad override, or what ``build`` raises.
    """
    as_read = copy.deepcopy(data) if overrides else None
    for override in overrides:
        apply_override(data, override)
    try:
        return build(data)
    except ScenarioError as error:
        if as_read is not None and not _fails_alike(build, as_read, str(error)):
            raise
        raise ScenarioError(f"{label}: {error}") from None


def _fails_alike(
    build: Callable[[dict[str, Any]], Any], data: dict[str, Any], message: str
) -> bool:
    """Whether ``build(data)`` fails with ``message`` (its warnings unsaid: the run says
    them once)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            build(data)
    except ScenarioError as error:
        return str(error) == message
    return False


def kind_of_file(name_or_path: str, folder: str = "sweep") -> str:
    """The kind of a file (a path, or a bundled name in ``folder``)."""
    path = find(folder, name_or_path)
    return file_kind(read_toml(path), path)


def dump_toml(data: dict[str, Any]) -> str:
    """Write plain data (scalars, lists, nested tables) as a TOML document (``tomli-w``)."""
    return tomli_w.dumps(data)


def read_toml(path: Path, overrides: typing.Sequence[str] = ()) -> dict[str, Any]:
    """Parse a TOML file and apply ``--set`` overrides, with one-line errors."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(f"{path}: not valid TOML: {error}") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ScenarioError(f"{path}: cannot be read: {error}") from None
    for override in overrides:
        apply_override(data, override)
    return data


def parse_override(override: str) -> tuple[list[str], Any]:
    """Split ``a.b=value`` into its key path and its TOML value."""
    key, sep, text = override.partition("=")
    key = key.strip()
    if not sep or not key or any(not part.strip() for part in key.split(".")):
        raise ScenarioError(
            f"--set {override!r}: expected dotted.key=value, e.g. wall.stiffness_n_per_mm=0.8"
        )
    try:
        value = tomllib.loads(f"v = {text.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = text.strip()  # a bare word: a string such as raw or smoother
    return [part.strip() for part in key.split(".")], value


def apply_override(data: dict[str, Any], override: str) -> None:
    """Apply one ``--set`` override to parsed scenario data, in place."""
    keys, value = parse_override(override)
    set_key(data, keys, value, f"--set {override!r}")


def set_key(data: dict[str, Any], keys: typing.Sequence[str], value: Any, where: str) -> None:
    """Set the dotted key ``keys`` of parsed scenario data to ``value``, in place.

    Args:
      data: parsed TOML; missing sections are created.
      keys: the key's parts (``["wall", "stiffness_n_per_mm"]``).
      value: its new value (plain data, as parsed from TOML).
      where: what set it, for the message (``--set 'a.b=1'``, ``[grid]``).

    Raises:
      ScenarioError: a part of the key that is a value, not a section.
    """
    node = data
    for depth, key in enumerate(keys[:-1]):
        child = node.setdefault(key, {})
        if not isinstance(child, dict):
            raise ScenarioError(f"{where}: {'.'.join(keys[: depth + 1])} is a value, not a section")
        node = child
    node[keys[-1]] = value
