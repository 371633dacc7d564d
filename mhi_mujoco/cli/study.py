"""A study from the command line: the one handler of every study's file.

``mhi-mujoco sweep FILE`` and ``mhi-mujoco experiment FILE`` take the study of the file's
kind from the studies registry (``core.kinds.STUDIES``) and run it the same way: its plan
(said on stderr, its checks made before the first trial), ``--out`` (``out/<name>``
without it), ``--dry-run``, the run (written all or none), its report and the exit
status (``EXIT_FAILED_TRIALS`` when trials failed).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import Any

from mhi_mujoco.cli.common import (
    EXIT_FAILED_TRIALS,
    check_executor_options,
    check_max_trials,
    compile_notice,
    dry_run,
    executor_factory,
    report_failures,
)


def study_command(kind: str, args: argparse.Namespace, file: str, **options: Any) -> int:
    """Run the study of ``kind`` on ``file`` as the command line asks; its exit status."""
    from mhi_mujoco.studies.study import CHUNK_TRIALS, StudyRequest, execute_study, plan_study

    request = StudyRequest(
        file=file,
        overrides=tuple(args.overrides),
        force=args.force,
        resume=args.resume,
        nthread=args.nthread,
        executor=args.executor,
        chunk_trials=getattr(args, "chunk_trials", CHUNK_TRIALS),
        start_executor=executor_factory(args),
        guard=lambda trials, what: _guard(args, trials, what),
        check_executor=lambda: check_executor_options(args),
        options=options,
    )
    plan = plan_study(kind, request)
    # Recorded in args: an interruption's message names what this folder kept.
    out = args.out = args.out if args.out is not None else Path("out") / plan.name
    if args.dry_run:
        return dry_run(args, plan.what, out, plan.files, checkpointed=plan.checkpointed)
    if plan.compiles:
        compile_notice()
    outcome = execute_study(kind, plan, dataclasses.replace(request, out=out))
    print(outcome.report)
    for line in outcome.warnings:
        print(f"mhi-mujoco: warning: {line}", file=sys.stderr)
    failed = report_failures(list(outcome.failures), outcome.trials)
    return EXIT_FAILED_TRIALS if outcome.failed else failed


def _guard(args: argparse.Namespace, trials: int, what: str) -> None:
    """``--max-trials`` (a command without it has no limit)."""
    if hasattr(args, "max_trials"):
        check_max_trials(args, trials, what)
