"""The ``mhi-mujoco`` command line: ``run``, ``experiment``, ``sweep``, ``bench``,
``convergence``, ``check``, ``gain``, ``list``.

``main()`` parses and reports; each command lives in its own module of this package and
is imported only when it runs, so that ``--help``, ``list`` and ``gain`` start quickly.
A user's mistake is one line on stderr and a non-zero exit, never a traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path

from mhi_mujoco.cli.parser import build_parser
from mhi_mujoco.core.errors import MhiError, PhysicsWarning

# Each command's function, imported when the command runs.
COMMANDS = {
    "run": "mhi_mujoco.cli.run:run_command",
    "experiment": "mhi_mujoco.cli.experiment:experiment_command",
    "sweep": "mhi_mujoco.cli.sweep:sweep_command",
    "bench": "mhi_mujoco.cli.measure:bench_command",
    "convergence": "mhi_mujoco.cli.measure:convergence_command",
    "gain": "mhi_mujoco.cli.info:gain_command",
    "list": "mhi_mujoco.cli.info:list_command",
    "check": "mhi_mujoco.cli.check:check_command",
}


def _interrupted_message(args: argparse.Namespace) -> str:
    """What an interruption left: nothing, or an experiment's or a sweep's finished
    chunks."""
    from mhi_mujoco.outputs.checkpoint import PARTIAL, finished_chunks

    out = _checkpointed_out(args)
    partial = None if out is None else out / PARTIAL
    if out is not None and partial is not None and partial.is_dir() and any(partial.iterdir()):
        return (
            f"mhi-mujoco: interrupted; no results were written, but {finished_chunks(out)} "
            f"finished chunk(s) are kept in {partial}; continue with the same command and "
            "--resume (or start over with --force)"
        )
    return "mhi-mujoco: interrupted; nothing was written"


def _checkpointed_out(args: argparse.Namespace) -> Path | None:
    """The output folder of a command that keeps finished chunks (None for the others, and
    before the command has resolved it: then nothing was written)."""
    if args.command in ("experiment", "sweep"):
        return args.out
    return None


@contextlib.contextmanager
def _warnings_in_one_line():
    """Print the project's warnings (a biased physics step) once each, in one line."""
    seen: set[str] = set()

    def show(message, category, filename, lineno, file=None, line=None):
        if not issubclass(category, PhysicsWarning):
            return previous(message, category, filename, lineno, file, line)
        text = str(message)
        if text not in seen:
            seen.add(text)
            print(f"mhi-mujoco: warning: {text}", file=sys.stderr)

    with warnings.catch_warnings():
        warnings.simplefilter("always", PhysicsWarning)
        previous, warnings.showwarning = warnings.showwarning, show
        try:
            yield
        finally:
            warnings.showwarning = previous


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    module, _, function = COMMANDS[args.command].partition(":")
    try:
        with _warnings_in_one_line():
            command = getattr(importlib.import_module(module), function)
            return command(args)
    except MhiError as error:
        print(f"mhi-mujoco: error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(_interrupted_message(args), file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader of stdout went away (``mhi-mujoco list | head -1``): everything was
        # written that it wanted. Point stdout at nothing so that the interpreter's final
        # flush does not fail again.
        import os

        with contextlib.suppress(OSError, ValueError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except Exception as error:
        # A plug-in's own bug, raised while it runs: one line naming it. Any other
        # exception is mhi-mujoco's own bug, and keeps its traceback.
        from mhi_mujoco.core.registry import one_line, plugin_raising

        plugin = plugin_raising(error)
        if plugin is None:
            raise
        print(
            f"mhi-mujoco: error: {plugin} raised {type(error).__name__}: {one_line(error)}",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
