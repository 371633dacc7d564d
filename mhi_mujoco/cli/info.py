"""``mhi-mujoco gain`` and ``list``: equation 3's K, and what is bundled and installed.

Neither imports the simulation: ``list`` reads the bundled files' descriptions as TOML.
"""

from __future__ import annotations

import argparse
import tomllib

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.files import FILE_KINDS, file_kind
from mhi_mujoco.core.resources import bundled_dirs, bundled_names, find
from mhi_mujoco.estimators.gain import smoother_gain
from mhi_mujoco.estimators.registry import ESTIMATORS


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
    builtin = ESTIMATORS.builtin()
    plugins = [n for n in ESTIMATORS.names() if n not in builtin]
    print(f"\nestimators: {', '.join(builtin)} (oracle: the true pose, a bound)")
    print(f"plug-ins:   {', '.join(plugins) if plugins else '(none installed)'}")
    for name, why in ESTIMATORS.ignored().items():
        print(f"ignored:    {name} ({why})")
    _list_sweeps()
    return 0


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
    listed = FILE_KINDS[file_kind(data, path)].listed
    prefix = f"({listed}) " if listed else ""
    return prefix + str(data.get("description", ""))
