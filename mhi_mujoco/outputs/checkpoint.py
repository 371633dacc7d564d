"""A study's outputs, all or none, and the checkpoints of a long run: its finished
chunks, kept on disk.

:func:`all_or_none` is the one writer every study runs in (a sweep, an experiment, a
plug-in's): the output folder is checked before any work; while the run goes,
``OUT/.partial`` holds ``<kind>.json`` (the resolved configuration the chunks belong to)
and every chunk as it finishes (:func:`keep_chunk`, with its trial ids), each file written
atomically; the results are written together (``outputs.files.write_all``), and then the
checkpoint goes. A run that fails leaves what the folder held: its finished chunks (an
empty ``.partial`` is removed, and a folder it created and left empty). An interrupted
run continues with ``--resume`` from those chunks to the same numbers; a folder holding
an interrupted run is refused without ``--resume`` or ``--force``, ``--resume`` refuses
chunks made with another configuration, and a chunk of other trials than the plan's.
"""

from __future__ import annotations

import contextlib
import json
import shutil
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mhi_mujoco.core.errors import OutputError
from mhi_mujoco.outputs.files import json_writer, prepare_folder, write_all

PARTIAL = ".partial"  # finished chunks of a run still going or interrupted


@contextlib.contextmanager
def all_or_none(
    out: Path,
    names: Sequence[str],
    *,
    force: bool = False,
    resume: bool = False,
    identity: dict[str, Any] | None = None,
    kind: str = "",
) -> Iterator[Path | None]:
    """Run the body, which writes the files ``names`` into ``out`` all at once, with
    chunks kept in a checkpoint; yields the checkpoint folder (None without
    ``identity``: a run that keeps no chunks).

    Args:
      out: the output folder; created if missing (and removed again if nothing stays).
      names: the files the run writes there.
      force: replace results, or an interrupted run, already in ``out``.
      resume: continue an interrupted run in ``out``.
      identity: what the chunks belong to (:func:`checkpoint_folder`), or None.
      kind: what runs (``experiment``, ``sweep``), for the checkpoint's file and messages.

    Raises:
      OutputError: ``out`` holds results (or an interrupted run) and neither flag is
        given, it cannot be written, or ``resume`` finds another run's chunks.
    """
    created = prepare_folder(out, tuple(names), force or resume)
    checkpoint: Path | None = None
    try:
        if identity is not None:
            checkpoint = checkpoint_folder(out, identity, kind=kind, force=force, resume=resume)
        yield checkpoint
        if checkpoint is not None:
            shutil.rmtree(checkpoint)
    except BaseException:
        if checkpoint is not None and checkpoint.is_dir() and not any(checkpoint.glob("chunk_*")):
            shutil.rmtree(checkpoint)  # nothing finished: nothing to resume
        if created and out.is_dir() and not any(out.iterdir()):
            out.rmdir()
        raise


def checkpoint_folder(
    out: Path, identity: dict[str, Any], *, kind: str, force: bool, resume: bool
) -> Path:
    """The checkpoint folder of a run in ``out``, created or checked against ``identity``.

    Args:
      out: the run's output folder.
      identity: plain data (JSON-ready) that fixes the chunks' contents: the resolved
        configuration, and whatever decides how the trials are cut into chunks.
      kind: what runs (``experiment``, ``sweep``), for the file name and the messages.
      force: start over, discarding an interrupted run's chunks.
      resume: continue an interrupted run.

    Raises:
      OutputError: ``out`` holds an interrupted run and neither flag is given; ``resume``
        without an interrupted run, or with one made with another configuration.
    """
    partial = out / PARTIAL
    identity = json.loads(json.dumps(identity))  # as it reads back (tuples become lists)
    check_checkpoint(out, force=force, resume=resume)
    if partial.exists():
        if resume:
            try:
                saved = json.loads((partial / f"{kind}.json").read_text(encoding="utf-8"))
            except (OSError, ValueError):
                raise OutputError(
                    f"--resume: {partial} is not a readable checkpoint; pass --force to start over"
                ) from None
            if saved != identity:
                raise OutputError(
                    f"--resume: the run in {out} was made with another "
                    f"{kind} configuration; pass --force to start over"
                )
            return partial
        shutil.rmtree(partial)  # force: start over
    partial.mkdir(parents=True)
    write_all({partial / f"{kind}.json": json_writer(identity)})
    return partial


def check_checkpoint(out: Path, *, force: bool, resume: bool) -> None:
    """Refuse what :func:`checkpoint_folder` would refuse whatever the configuration
    (touching nothing): an interrupted run without ``resume`` or ``force``, ``resume``
    without one.

    Raises:
      OutputError: as :func:`checkpoint_folder`.
    """
    partial = out / PARTIAL
    if partial.exists() and not (resume or force):
        raise OutputError(
            f"--out {out}: holds an interrupted run; pass --resume to "
            "continue it or --force to start over"
        )
    if resume and not partial.exists():
        raise OutputError(f"--resume: {out} holds no interrupted run to continue")


def chunk_path(folder: Path, index: int) -> Path:
    """Where chunk ``index`` of a checkpoint is kept."""
    return folder / f"chunk_{index:05d}.npz"


def write_chunk(
    folder: Path, index: int, data: Any, arrays: dict[str, np.ndarray] | None = None
) -> None:
    """Keep one finished chunk, atomically: plain JSON-ready ``data`` (floats read back
    bit for bit) and named ``arrays`` (as they are), in one ``.npz`` file."""

    # Typed loosely: numpy's stub would read a name in ``arrays`` as its allow_pickle flag.
    named: dict[str, Any] = dict(arrays or {})

    def write(path: Path) -> None:
        with path.open("wb") as handle:
            np.savez(handle, data=np.array(json.dumps(data)), **named)

    write_all({chunk_path(folder, index): write})


def keep_chunk(
    folder: Path,
    index: int,
    trials: Sequence[int],
    data: dict[str, Any],
    arrays: dict[str, np.ndarray] | None = None,
) -> None:
    """Keep finished chunk ``index`` of the trials ``trials`` (:func:`write_chunk`), its
    trial ids beside its ``data``, so that :func:`kept_chunk` can check them."""
    write_chunk(folder, index, {**data, "trials": [int(t) for t in trials]}, arrays)


def kept_chunk(
    folder: Path, index: int, trials: Sequence[int]
) -> tuple[dict[str, Any], dict[str, np.ndarray]] | None:
    """The chunk :func:`keep_chunk` kept at ``index`` (its data and its arrays), or None
    when it has not finished.

    Raises:
      OutputError: the chunk cannot be read back, or it holds other trials than
        ``trials`` (a checkpoint cut another way). A chunk without trial ids (an
        experiment's kept by an earlier version) is taken on the checkpoint's identity.
    """
    stored = read_chunk(folder, index)
    if stored is None:
        return None
    data, arrays = stored
    # A chunk kept before the trial ids were (an experiment's, by an older version) has
    # only the checkpoint's identity to go by, which already fixes how trials are cut.
    older = isinstance(data, dict) and "trials" not in data
    if not older and (not isinstance(data, dict) or data["trials"] != [int(t) for t in trials]):
        raise OutputError(
            f"--resume: {folder} holds a chunk {index} of other trials; pass --force to start over"
        )
    return data, arrays


def read_chunk(folder: Path, index: int) -> tuple[Any, dict[str, np.ndarray]] | None:
    """A chunk kept by :func:`write_chunk` (its data and its arrays), or None when it has
    not finished.

    Raises:
      OutputError: a chunk file that cannot be read back.
    """
    path = chunk_path(folder, index)
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as kept:
            data = json.loads(str(kept["data"]))
            arrays = {name: kept[name] for name in kept.files if name != "data"}
    except (OSError, ValueError, KeyError):
        raise OutputError(f"{path}: not a readable chunk; pass --force to start over") from None
    return data, arrays


def finished_chunks(out: Path) -> int:
    """How many finished chunks an interrupted run left in ``out`` (0 if none)."""
    partial = out / PARTIAL
    return len(list(partial.glob("chunk_*"))) if partial.is_dir() else 0
