"""``mhi-mujoco experiment``: a perceptual experiment (the paper's Table 2), with its
companion studies."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from mhi_mujoco.cli.common import (
    check_executor_options,
    compile_notice,
    dry_run,
    executor_factory,
    report_failures,
)
from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.outputs.progress import SessionTimes
from mhi_mujoco.studies.experiment.protocol import load_experiment
from mhi_mujoco.studies.experiment.report import (
    EXPERIMENT_FILES,
    Companion,
    format_experiment,
    run_experiment_files,
)


def experiment_command(args: argparse.Namespace) -> int:

    cfg = load_experiment(args.protocol, args.overrides)
    companions: list[Companion] = []
    if args.sensitivity is not None:
        from mhi_mujoco.studies.sensitivity.report import SensitivityCompanion
        from mhi_mujoco.studies.sensitivity.study import load_study

        if args.resume or args.measure_floor:
            raise ScenarioError(
                "--sensitivity: a study runs whole; it takes neither --resume nor --measure-floor"
            )
        companions.append(SensitivityCompanion(load_study(args.sensitivity), args.overrides))
    prior = None
    if args.prior is not None:
        from mhi_mujoco.studies.prior.report import PriorCompanion
        from mhi_mujoco.studies.prior.study import load_prior_study, plan_prior_study

        prior = load_prior_study(args.prior)
        if args.resume or args.measure_floor:
            raise ScenarioError(
                "--prior: a study runs whole; it takes neither --resume nor --measure-floor"
            )
        plan_prior_study(prior, args.overrides)  # every draw checked before anything runs
        companions.append(PriorCompanion(prior, args.overrides))
    # Recorded in args: an interruption's message names what this folder kept.
    out = args.out = args.out if args.out is not None else Path("out") / cfg.name
    check_executor_options(args)
    if args.dry_run:
        from mhi_mujoco.studies.experiment.protocol import plan_trials

        subjects, trials = plan_trials(cfg)
        files = [*EXPERIMENT_FILES, *(n for c in companions for n in c.files)]
        what = f"{cfg.name}: {len(trials)} trials of {len(subjects)} subjects"
        return dry_run(args, what, out, files, checkpointed=True)
    compile_notice()
    started = time.perf_counter()
    times = SessionTimes()
    summary = run_experiment_files(
        cfg,
        out,
        args.force,
        args.nthread,
        args.measure_floor,
        args.resume,
        start_executor=executor_factory(args),
        companions=companions,
        times=times,
    )
    print(format_experiment(summary))
    names = list(EXPERIMENT_FILES)
    if prior is not None:
        from mhi_mujoco.studies.prior.report import PRIOR_FILES, format_prior

        print(format_prior(summary["prior"]))
        names += PRIOR_FILES
    if args.sensitivity is not None:
        from mhi_mujoco.studies.sensitivity.report import SENSITIVITY_FILES, format_study

        print(format_study(summary["sensitivity"]))
        names += SENSITIVITY_FILES
        lost = sum(r["failed_trials"] for r in summary["sensitivity"]["variants"][1:])
        if lost:
            print(
                f"mhi-mujoco: warning: {lost} trials of the study's variants failed "
                "(failed_trials in sensitivity.csv)",
                file=sys.stderr,
            )
    failed = report_failures(summary["failed_trials"], summary["trials"])
    wrote = ", ".join(str(out / n) for n in names)
    print(f"  wrote {wrote}")
    print(f"  {times.line(time.perf_counter() - started)}")
    return failed
