"""The package's version, and the versions a result depends on (for its files)."""

from __future__ import annotations

import platform

__version__ = "0.1.0"


def versions(*distributions: str) -> dict[str, str]:
    """The versions a result depends on, for its file: mhi-mujoco's, MuJoCo's, NumPy's
    and Python's, and those of ``distributions`` (package names, read from their
    metadata so that nothing has to be imported). Keys are the names with ``-`` as ``_``."""
    from importlib.metadata import PackageNotFoundError, version

    found = {"mhi_mujoco": __version__}
    for name in ("mujoco", "numpy", *distributions):
        try:
            found[name.replace("-", "_")] = version(name)
        except PackageNotFoundError:  # pragma: no cover - a dependency
            found[name.replace("-", "_")] = "not installed"
    found["python"] = platform.python_version()
    return found
