"""What the commands share: executor options, the failed-trials exit status, the size guard."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from mhi_mujoco.core.errors import ScenarioError

# Exit status of a run or an experiment that completed, wrote its outputs, and lost some
# trials to physics faults (listed in the outputs under failed_trials).
EXIT_FAILED_TRIALS = 3


def report_failures(failures: list[dict], total: int) -> int:
    """Print the failed trials to stderr; return the exit status they call for."""
    if not failures:
        return 0
    print(
        f"mhi-mujoco: warning: {len(failures)} of {total} trials failed and are listed "
        "under failed_trials: "
        + "; ".join(
            f"trial {f['trial']} at t = {f['time_s']:.3f} s: {f['cause']}" for f in failures[:3]
        )
        + (" ..." if len(failures) > 3 else ""),
        file=sys.stderr,
    )
    return EXIT_FAILED_TRIALS


def dry_run(
    args: argparse.Namespace,
    what: str,
    out: Path | None,
    names: Sequence[str],
    checkpointed: bool = False,
) -> int:
    """``--dry-run``, once the command has checked everything it checks before its first
    trial: check the output folder as the command would (touching nothing), say what would
    run and where, and return 0.

    Args:
      what: what would run (``"wall_slide: 2 trials, one batch"``).
      out: the output folder (None: the command writes none).
      names: the files the command writes there.
      checkpointed: whether the command keeps finished chunks there (an experiment, a
        sweep), so that an interrupted run is refused without --resume or --force.
    """
    from mhi_mujoco.outputs.checkpoint import check_checkpoint
    from mhi_mujoco.outputs.files import check_folder

    force, resume = getattr(args, "force", False), getattr(args, "resume", False)
    if out is not None:
        check_folder(out, tuple(names), force or resume)
        if checkpointed:
            check_checkpoint(out, force=force, resume=resume)
    where = "" if out is None else f" into {out} ({', '.join(names)})"
    print(f"dry run: {what}{where}; nothing was run or written")
    return 0


def compile_notice(environment: bool = False) -> bool:
    """Say so when the loop's compiled kernels (with an ``environment``'s) are not in
    numba's cache yet (the first run after an install or an update compiles them); return
    whether. On stdout, with the command's report: stderr stays the one line of an error
    the run may still end with."""
    from mhi_mujoco import kernels

    names = kernels.LOOP_KERNELS + (kernels.ENVIRONMENT_KERNELS if environment else ())
    missing = kernels.uncompiled(names)
    if missing:
        print(
            "mhi-mujoco: note: compiling the loop's kernels once (the first run after an "
            "install or an update; up to a minute); later runs load them from numba's cache",
            flush=True,
        )
    return bool(missing)


def executor_factory(args: argparse.Namespace):
    """What makes the executor the options ask for, once the outputs are checked."""

    def start():
        from mhi_mujoco.studies.executors import make_executor

        return make_executor(
            args.executor,
            nthread=args.nthread,
            address=args.address,
            cpus_per_task=args.cpus_per_task,
        )

    return start


def check_executor_options(args: argparse.Namespace) -> None:
    """Refuse an option the chosen executor would ignore."""
    if args.executor == "local" and args.address is not None:
        raise ScenarioError("--address is for --executor ray; the local executor has none")
    if args.executor == "local" and args.cpus_per_task != 1:
        raise ScenarioError(
            f"--cpus-per-task {args.cpus_per_task} is for --executor ray; "
            "the local executor's batches take --nthread"
        )
    if args.executor == "ray" and args.nthread != 0:
        raise ScenarioError(
            f"--nthread {args.nthread} is for the local executor; a Ray task's batch runs "
            "with its --cpus-per-task threads"
        )


def check_max_trials(args: argparse.Namespace, trials: int, what: str) -> None:
    """Refuse a sweep or study of more than ``--max-trials`` trials without ``--yes``."""
    if trials > args.max_trials and not args.yes:
        raise ScenarioError(
            f"the {what} has {trials} trials, more than --max-trials {args.max_trials}; "
            "pass --yes to run it (or raise --max-trials)"
        )
