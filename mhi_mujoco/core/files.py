"""The project's files: read once, ``--set`` applied, their kind known.

Every file a command takes goes through :func:`read_file`: a scenario, or a study's
file (a sweep, an experiment protocol, a study built on them, a plug-in's). Its kind is
known from its ``kind`` key or its marks (``core.kinds``, derived from the studies
registry); a file of another kind than the command takes is refused in one line that
names the command that takes it.
"""

from __future__ import annotations

import copy
import tomllib
import typing
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import tomli_w

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.kinds import STUDIES, FileKind, file_kind, file_kinds, kind_info
from mhi_mujoco.core.resources import find

# The kinds of file come from the studies registry (``core.kinds``); named here too, for
# the callers of the one config path.
__all__ = [
    "STUDIES",
    "FileKind",
    "apply_override",
    "build_from_file",
    "dump_toml",
    "file_kind",
    "file_kinds",
    "file_label",
    "kind_info",
    "kind_of_file",
    "parse_override",
    "read_file",
    "read_toml",
    "set_key",
]

T = TypeVar("T")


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
