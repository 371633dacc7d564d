"""The bundled files (models, environments, scenarios, sweeps), found in one place.

A wheel carries ``models/`` and ``scenarios/`` inside the package; a source checkout
keeps them at the repository's top level. :func:`find` resolves a name or a path of
any of the four kinds the same way: an absolute path as it is, a relative one against
the file that names it (a scenario's folder) or the working directory, and a bare name
against the bundled folder of its kind.
"""

from __future__ import annotations

import dataclasses
import difflib
from pathlib import Path

from mhi_mujoco.core.errors import ModelError, ScenarioError

_PACKAGE_DIR = Path(__file__).resolve().parents[1]
# A wheel's package folder first, then a source checkout's top level.
_ROOTS = (_PACKAGE_DIR, _PACKAGE_DIR.parent)


@dataclasses.dataclass(frozen=True)
class Kind:
    """One kind of bundled file: its folder under a root and its suffix."""

    folder: str
    suffix: str
    error: type[Exception]


KINDS = {
    "model": Kind("models", ".xml", ModelError),
    "environment": Kind("models/environments", ".xml", ModelError),
    "scenario": Kind("scenarios", ".toml", ScenarioError),
    "sweep": Kind("scenarios/sweeps", ".toml", ScenarioError),
}


def bundled_dirs(kind: str) -> tuple[Path, ...]:
    """The existing folders of ``kind``'s bundled files (usually one)."""
    folder = KINDS[kind].folder
    return tuple(root / folder for root in _ROOTS if (root / folder).is_dir())


def bundled_dir(kind: str) -> Path:
    """The folder of ``kind``'s bundled files.

    Raises:
      ModelError or ScenarioError: neither a wheel nor a checkout holds one.
    """
    folders = bundled_dirs(kind)
    if not folders:
        looked = ", ".join(str(root / KINDS[kind].folder) for root in _ROOTS)
        raise KINDS[kind].error(f"no bundled {kind} folder found (looked in {looked})")
    return folders[0]


def bundled_names(kind: str) -> list[str]:
    """The bundled files' names of ``kind`` (without suffix), sorted."""
    suffix = KINDS[kind].suffix
    return sorted({p.stem for d in bundled_dirs(kind) for p in d.glob(f"*{suffix}")})


def candidates(kind: str, name: str, relative_to: Path | None = None) -> list[Path]:
    """Where ``name`` may be, in the order :func:`find` tries them."""
    path = Path(name)
    if path.is_absolute():
        return [path]
    found = [relative_to / path] if relative_to is not None else [path]
    suffix = KINDS[kind].suffix
    for folder in bundled_dirs(kind):
        found.append(folder / path)
        if path.suffix == "" and len(path.parts) == 1:
            found.append(folder / f"{name}{suffix}")
    return list(dict.fromkeys(found))


def find(kind: str, name: str, relative_to: Path | None = None, field: str | None = None) -> Path:
    """A file of ``kind`` from a path or a bundled name.

    Args:
      kind: ``model``, ``environment``, ``scenario`` or ``sweep``.
      name: a path, or a bundled file's name (with or without its suffix).
      relative_to: the folder of the file that names it (a scenario's), if any.
      field: the key that gave ``name`` (for the message), e.g. ``environment.file``.

    Raises:
      ModelError (models, environments) or ScenarioError (scenarios, sweeps): no such
        file, naming what was tried and the bundled names (and the closest of them to a
        misspelt name).
    """
    tried = candidates(kind, name, relative_to)
    for candidate in tried:
        if candidate.is_file():
            return candidate
    names = bundled_names(kind)
    what = f"{field} = {name!r}" if field else f"{kind} {name!r}"
    raise KINDS[kind].error(
        f"{what}: no such file or bundled {kind} (tried {', '.join(map(str, tried))}; "
        f"bundled: {', '.join(names) or '(none)'}){did_you_mean(name, names, KINDS[kind].suffix)}"
    )


def did_you_mean(name: str, names: list[str], suffix: str = "") -> str:
    """``; did you mean 'wall_slide'?`` for a misspelt bundled name (the closest one,
    compared without ``suffix``), or nothing for a path or a name close to none."""
    if len(Path(name).parts) != 1:
        return ""
    close = difflib.get_close_matches(name.removesuffix(suffix), names, n=1)
    return f"; did you mean {close[0]!r}?" if close else ""
