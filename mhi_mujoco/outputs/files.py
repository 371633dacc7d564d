"""Writing results without ever leaving a half-written file behind.

Every file is first written to a temporary file in its destination folder and then
renamed over the destination, which is atomic on POSIX file systems: a reader sees
the old file or the new one, never a part.

A results folder keeps a manifest of the files the last command wrote there
(:data:`MANIFEST`), so that a run replacing it (``--force``) also removes what the
earlier run wrote and this one does not (a tour's ``tour.png`` beside a plain run's
``summary.json``), and nothing else.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mhi_mujoco.core.errors import OutputError
from mhi_mujoco.core.versions import __version__

# The files the last command wrote into a results folder (names relative to it).
MANIFEST = ".mhi-mujoco-files.json"


def check_folder(folder: Path, names: tuple[str, ...], force: bool) -> None:
    """Refuse a ``folder`` that cannot take ``names`` (touching nothing).

    Raises:
      OutputError: the folder is a file, or would lose an existing result and ``force``
        is not set.
    """
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"--out {folder}: exists and is not a folder")
    existing = [n for n in names if (folder / n).exists()]
    if existing and not force:
        raise OutputError(
            f"--out {folder}: already holds {', '.join(existing)}; "
            "choose another folder or pass --force to replace them"
        )


def prepare_folder(folder: Path, names: tuple[str, ...], force: bool) -> bool:
    """Make sure ``folder`` can take ``names``; return whether it was created.

    Raises:
      OutputError: when the folder cannot be created or written, or would lose an
        existing result and ``force`` is not set.
    """
    check_folder(folder, names, force)
    created = not folder.exists()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputError(f"--out {folder}: cannot create the folder ({error.strerror})") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"--out {folder}: the folder is not writable")
    return created


def json_writer(data: Any) -> Callable[[Path], None]:
    """A writer for :func:`write_all` putting ``data`` as indented JSON (NaN refused)."""
    text = json.dumps(data, indent=2, allow_nan=False) + "\n"

    def write(path: Path) -> None:
        path.write_text(text, encoding="utf-8")

    return write


def _file_mode() -> int:
    """The mode a new file gets from the user's umask (temporary files get 0600)."""
    umask = os.umask(0o022)
    os.umask(umask)
    return 0o666 & ~umask


def write_all(writers: dict[Path, Callable[[Path], None]], folder: Path | None = None) -> None:
    """Write several files, each atomically; on a failure, none of the new ones stays.

    Args:
      writers: destination → function writing a complete file at the path it is given.
      folder: the results folder the files make up, if they make one: once they are in
        place, the files its manifest lists from an earlier command and these do not
        replace are removed, and the manifest lists these.
    """
    staged: list[tuple[Path, Path]] = []
    try:
        for path, write in writers.items():
            fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
            os.close(fd)
            staged.append((Path(tmp_name), path))
            write(Path(tmp_name))
    except BaseException:
        for tmp, _ in staged:
            tmp.unlink(missing_ok=True)
        raise
    mode = _file_mode()
    for tmp, path in staged:
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    if folder is not None:
        _replace_manifest(folder, list(writers))


def written_files(folder: Path) -> tuple[str, ...]:
    """The files (relative names) the last command wrote into ``folder``, from its
    manifest; () for a folder without one."""
    try:
        data = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
        files = data["files"]
    except (OSError, ValueError, KeyError, TypeError):
        return ()
    return tuple(f for f in files if isinstance(f, str))


def _replace_manifest(folder: Path, paths: list[Path]) -> None:
    """Remove what the earlier manifest lists and ``paths`` do not; list ``paths``."""
    root = folder.resolve()
    new = sorted(os.path.relpath(path.resolve(), root) for path in paths)
    for name in set(written_files(folder)) - set(new):
        stale = (root / name).resolve()
        # Only a file this project wrote inside the folder, never anything outside it.
        if stale.is_relative_to(root) and stale != root and stale.is_file():
            stale.unlink()
    manifest = {"written_by": f"mhi-mujoco {__version__}", "files": new}
    write_all({folder / MANIFEST: json_writer(manifest)})
