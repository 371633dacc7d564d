"""Opening a written recording in the Rerun viewer, on demand.

The default stays headless: nothing here runs unless ``--spawn`` or ``--serve`` asks,
and both are checked before the simulation starts, so a missing viewer or display
is a one-line error with nothing written.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

from mhi_mujoco.core.errors import MhiError


class ViewerError(MhiError):
    """The Rerun viewer cannot be opened here."""


def viewer_executable() -> Path:
    """The Rerun viewer that ships with rerun-sdk, or raise ViewerError."""
    spec = importlib.util.find_spec("rerun_cli")
    if spec is None or not spec.submodule_search_locations:
        raise ViewerError("the Rerun viewer is not installed (rerun-sdk without rerun_cli)")
    folder = Path(next(iter(spec.submodule_search_locations)))
    for name in ("rerun", "rerun.exe"):
        if (folder / name).is_file():
            return folder / name
    raise ViewerError(f"the Rerun viewer is not installed (no viewer binary in {folder})")


def check_can_spawn() -> Path:
    """Check that a native viewer can open a window; return its executable.

    Raises:
      ViewerError: no viewer binary, or (on Linux) no X11 or Wayland display.
    """
    executable = viewer_executable()
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise ViewerError(
            "--spawn: no display to open the Rerun viewer on (DISPLAY and WAYLAND_DISPLAY "
            "are unset); run without --spawn and open the file later with `rerun FILE`, "
            "or use --serve to view it in a browser"
        )
    return executable


def spawn(recording: Path) -> None:
    """Open ``recording`` in a native viewer, detached from this process."""
    subprocess.Popen(
        [str(check_can_spawn()), str(recording)],
        start_new_session=True,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def serve(recording: Path) -> int:
    """Serve ``recording`` to a web browser until interrupted; return the exit code."""
    executable = viewer_executable()
    print(f"serving {recording} to the web viewer; Ctrl-C to stop", file=sys.stderr)
    try:
        return subprocess.call([str(executable), "--serve-web", str(recording)])
    except KeyboardInterrupt:
        return 0
