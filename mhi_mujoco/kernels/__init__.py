"""The compiled laws (numba): the bottom layer, importing nothing of the package.

``laws`` holds what the closed loop applies each haptic tick (the composition, the wall,
the slew limit, the quantizer, equation 2, the metrics' folding); ``proxy`` the proxy
renderer's geometry. Every name is re-exported here.

The cache (``cache=True``) is keyed over every file of this folder: numba checks a
cached kernel against its own file only, so a kernel calling a law of another file could
keep a stale copy of it after that file changed. The kernels are therefore compiled into
a folder named after a hash of all of them (``kernels-<hash>``), under ``NUMBA_CACHE_DIR``
when it is set, else beside these files, else (a read-only install) a per-user folder: a
change to any kernel file starts a fresh cache.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numba

_HERE = Path(__file__).parent


def cache_dir() -> Path:
    """Where the kernels of these exact files are cached (see the module's docstring)."""
    digest = hashlib.sha256()
    for path in sorted(_HERE.glob("*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    name = f"kernels-{digest.hexdigest()[:16]}"
    user = os.environ.get("NUMBA_CACHE_DIR")
    candidates = [Path(user)] if user else [_HERE / "__pycache__"]
    candidates.append(Path.home() / ".cache" / "mhi_mujoco")
    candidates.append(Path(tempfile.gettempdir()) / f"mhi_mujoco-{os.getuid()}")
    for base in candidates:
        with contextlib.suppress(OSError):
            (base / name).mkdir(parents=True, exist_ok=True)
            if os.access(base / name, os.W_OK):
                return base / name
    return candidates[-1] / name  # pragma: no cover - nowhere writable: numba will say


@contextlib.contextmanager
def _caching_in(folder: Path) -> Iterator[None]:
    """numba's cache folder set to ``folder`` while the kernels are defined (numba fixes a
    function's cache location when it is decorated), then restored for everyone else."""
    config: Any = numba.config  # its settings are set at import time: mypy cannot see them
    before = config.CACHE_DIR
    config.CACHE_DIR = str(folder)
    try:
        yield
    finally:
        config.CACHE_DIR = before


with _caching_in(cache_dir()):
    from mhi_mujoco.kernels import laws, proxy
    from mhi_mujoco.kernels.laws import *  # noqa: F403
    from mhi_mujoco.kernels.proxy import *  # noqa: F403


# The kernels a flat wall's closed loop calls each tick and every TM (those they call
# compile with them), and those an environment's proxy adds.
LOOP_KERNELS = (
    "compose_rows",
    "rotate_back_rows",
    "render_rows",
    "slew_rows",
    "quantize_rows",
    "equation_2_rows",
    "jump_rows",
    "magnitude_rows",
    "fold_tick",
    "platform_command_rows",
)
ENVIRONMENT_KERNELS = ("proxy_rows", "proxy_force_rows", "environment_distance_rows")


def uncompiled(names: tuple[str, ...] = LOOP_KERNELS) -> tuple[str, ...]:
    """The kernels of ``names`` with no compiled copy in numba's cache yet: the first
    run that calls them compiles them (seconds to a minute), later runs load them."""
    missing = []
    for name in names:
        kernel = getattr(laws, name, None) or getattr(proxy, name)
        try:  # numba's cache file (a stable attribute since numba 0.4x)
            index = Path(kernel._cache._cache_file._index_path)
        except AttributeError:  # pragma: no cover - another numba: say nothing
            continue
        if not index.exists():
            missing.append(name)
    return tuple(missing)
