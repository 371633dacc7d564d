"""``mhi-mujoco gain`` and ``list``: equation 3's K, and what is bundled and installed.

Neither imports the simulation: ``list`` reads the bundled files' descriptions as TOML,
and each component kind's registry (:data:`mhi_mujoco.plugins.KINDS`) for its names.
"""

from __future__ import annotations

import argparse
import tomllib

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.files import file_kind, kind_info
from mhi_mujoco.core.resources import bundled_dirs, bundled_names, find
from mhi_mujoco.estimators.gain import smoother_gain
from mhi_mujoco.plugins import KINDS


def gain_command(args: argparse.Namespace) -> int:
    print(f"{smoother_gain(args.th, args.tm, args.vm, args.dh):.4f}")
    return 0


def list_command(args: argparse.Namespace) -> int:
    del args
    found = False
    for folder in bundled_dirs("scenario"):
        for path in sorted(folder.glob("*.toml")):
            line = _describe(path)
            print(f"{path.stem:<18} {line}")
            found = True
    if not found:
        raise ScenarioError("no bundled scenarios found")
    _list_components()
    _list_sweeps()
    return 0


_NOTES = {
    "estimator": " (oracle: the true pose, a bound)",
    # The bundled studies are recognised by their files' tables; a plug-in's names its kind.
    "study": " (a plug-in's file says kind = NAME)",
}


def _list_components() -> None:
    """Each component kind's built-ins, then its installed plug-ins and the entry points
    it ignores (with why), after a blank line."""
    print()
    installed = 0
    for kind in KINDS.values():
        registry = kind.load()
        builtin = registry.builtin()
        plugins = sorted(n for n in registry.names() if n not in builtin)
        note = _NOTES.get(kind.name, "")
        print(f"{kind.plural + ':':<22}{', '.join(builtin)}{note}")
        if plugins:
            print(f"{'  plug-ins:':<22}{', '.join(plugins)}")
        for name, why in registry.ignored().items():
            print(f"{'  ignored:':<22}{name} ({why})")
        installed += len(plugins)
    if not installed:
        print(f"{'plug-ins:':<22}(none installed; a package joins a kind through its group,")
        print(f"{'':<22}e.g. mhi_mujoco.estimators, mhi_mujoco.renderers)")


def _list_sweeps() -> None:
    """The bundled sweeps, after a blank line: ``sweeps:`` and one line each."""
    names = bundled_names("sweep")
    if not names:
        return
    print("\nsweeps (mhi-mujoco sweep NAME):")
    for name in names:
        print(f"{name:<18} {_describe(find('sweep', name))}")


def _describe(path) -> str:
    """A bundled file's description, after its kind where the folder holds several
    (``(experiment)``, ``(prior study)``), without loading, checking or importing what it
    configures."""
    try:
        with open(path, "rb") as handle:
            data = tomllib.load(handle)
    except (OSError, tomllib.TOMLDecodeError):
        return "(invalid: not readable as TOML)"
    listed = kind_info(file_kind(data, path)).listed
    prefix = f"({listed}) " if listed else ""
    return prefix + str(data.get("description", ""))
