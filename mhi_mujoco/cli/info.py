"""``mhi-mujoco gain`` and ``list``: equation 3's K, and what is bundled and installed.

Neither imports the simulation: ``list`` reads the bundled files' descriptions as TOML.
"""

from __future__ import annotations

import argparse
import tomllib

from mhi_mujoco.core.errors import ScenarioError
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
            data = _toml(path)
            if data is None:
                line = "(invalid: not readable as TOML)"
            elif "protocol" in data:
                line = "(experiment) " + str(data.get("description", ""))
            else:
                line = str(data.get("description", ""))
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


# The study a sweep file holds, by the table that makes it one (see ``sweep``).
_STUDY_KINDS = (("prior", "prior study"), ("coverage", "coverage study"))


def _list_sweeps() -> None:
    """The bundled sweeps, after a blank line: ``sweeps:`` and one line each."""
    names = bundled_names("sweep")
    if not names:
        return
    print("\nsweeps (mhi-mujoco sweep NAME):")
    for name in names:
        data = _toml(find("sweep", name))
        if data is None:
            line = "(invalid: not readable as TOML)"
        else:
            kind = next((k for key, k in _STUDY_KINDS if key in data), None)
            if kind is None and "experiment" in data:
                kind = "sensitivity study"
            line = f"({kind}) " if kind else ""
            line += str(data.get("description", ""))
        print(f"{name:<18} {line}")


def _toml(path) -> dict | None:
    """A bundled file as plain data (None if it is not TOML): its description and kind,
    without loading, checking or importing what it configures."""
    try:
        with open(path, "rb") as handle:
            return tomllib.load(handle)
    except (OSError, tomllib.TOMLDecodeError):
        return None
