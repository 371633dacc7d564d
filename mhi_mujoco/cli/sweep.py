"""``mhi-mujoco sweep``: a sweep file, or a study file (sensitivity, prior, coverage,
replication)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from mhi_mujoco.cli.common import (
    EXIT_FAILED_TRIALS,
    check_executor_options,
    check_max_trials,
    compile_notice,
    dry_run,
    executor_factory,
)
from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.outputs.progress import SessionTimes, overall


def sweep_command(args: argparse.Namespace) -> int:
    from mhi_mujoco.core.files import kind_of_file
    from mhi_mujoco.studies.sweep.addons import enabled_addons
    from mhi_mujoco.studies.sweep.grid import load_sweep, plan_sweep
    from mhi_mujoco.studies.sweep.report import (
        format_count,
        format_plan,
        format_sweep,
        run_sweep_files,
        sweep_files,
    )

    study = {
        "prior": _prior,
        "coverage": _coverage,
        "sensitivity": _study,
        "replication": _replication,
    }
    kind = kind_of_file(args.file)
    if kind in study:
        return study[kind](args)
    if kind not in ("sweep", "scenario", "experiment"):  # a plug-in's study
        return _plugin_study(args, kind)
    cfg = load_sweep(args.file, args.overrides)
    print(format_count(cfg), file=sys.stderr, flush=True)
    check_max_trials(args, cfg.max_trials, "sweep")
    check_executor_options(args)
    plan = plan_sweep(cfg, args.chunk_trials)
    print(format_plan(plan, args.executor), file=sys.stderr, flush=True)
    out = args.out = args.out if args.out is not None else Path("out") / cfg.name
    if args.dry_run:
        most = "at most " if cfg.max_trials != cfg.ntrials else ""
        what = f"{cfg.name}: {most}{cfg.max_trials} trials"
        return dry_run(args, what, out, sweep_files(plan), checkpointed=True)
    compile_notice()
    started = time.perf_counter()
    times = SessionTimes()
    summary = run_sweep_files(
        plan,
        out,
        executor_factory(args),
        force=args.force,
        resume=args.resume,
        times=times,
    )
    print(format_sweep(summary))
    for name, addon in enabled_addons(plan):
        table = addon.format(summary[name])
        if table is not None:
            print(table)
    print(f"  wrote {', '.join(str(out / n) for n in sweep_files(plan))}")
    print(f"  {times.line(time.perf_counter() - started)}")
    failed = summary["failed_trials"]
    if not failed:
        return 0
    first = summary["first_failures"][0]
    print(
        f"mhi-mujoco: warning: {failed} of {summary['trials']} trials failed (failed and "
        f"failure_cause in results.csv); the first, trial {first['trial']}: {first['cause']}",
        file=sys.stderr,
    )
    return EXIT_FAILED_TRIALS


def _study(args: argparse.Namespace) -> int:
    """``sweep`` on a sensitivity study: its experiments, the tornado and the interval.
    ``--set`` overrides apply to every experiment of the study."""
    from mhi_mujoco.studies.sensitivity.report import (
        SENSITIVITY_FILES,
        format_study,
        run_study_files,
    )
    from mhi_mujoco.studies.sensitivity.study import load_study, plan_study, simulated_trials

    study = load_study(args.file)
    if args.resume:
        raise ScenarioError(f"--resume: {args.file} is a sensitivity study, which runs whole")
    check_executor_options(args)
    planned = plan_study(study, args.overrides)
    trials = simulated_trials(planned)
    line = (
        f"{study.name}: {len(planned)} experiments around {planned[0].cfg.name}, "
        f"{trials} trials (variants that change only the analysis share a simulation)"
    )
    out = _study_out(args, study.name, line, trials)
    if args.dry_run:
        return dry_run(args, f"{study.name}: {trials} trials", out, SENSITIVITY_FILES)
    started = time.perf_counter()
    summary = run_study_files(
        study,
        out,
        args.overrides,
        force=args.force,
        nthread=args.nthread,
        start_executor=executor_factory(args),
    )
    print(format_study(summary))
    print(
        f"  wrote {', '.join(str(out / n) for n in SENSITIVITY_FILES)} "
        f"in {time.perf_counter() - started:.1f} s"
    )
    failed = sum(r["failed_trials"] for r in summary["variants"])
    if failed:
        print(
            f"mhi-mujoco: warning: {failed} trials of the study failed (failed_trials in "
            "sensitivity.csv); their subjects have no threshold in that condition",
            file=sys.stderr,
        )
        return EXIT_FAILED_TRIALS
    return 0


def _coverage(args: argparse.Namespace) -> int:
    """``sweep`` on a coverage study: simulated panels fitted by the population model, and
    how often its 95 % intervals hold the truth."""
    from mhi_mujoco.studies.coverage import (
        COVERAGE_FILES,
        format_coverage,
        load_coverage_file,
        run_coverage_files,
    )

    name, cfg = load_coverage_file(args.file, args.overrides)
    if args.resume:
        raise ScenarioError(f"--resume: {args.file} is a coverage study, which runs whole")
    out = args.out if args.out is not None else Path("out") / name
    total = cfg.panels * len(cfg.cases)
    print(
        f"{name}: {len(cfg.cases)} cases x {cfg.panels} panels of {cfg.subjects} subjects",
        file=sys.stderr,
        flush=True,
    )

    if args.dry_run:
        return dry_run(args, f"{name}: {total} panels", out, COVERAGE_FILES)

    with overall(total, name, unit="panel", verb="fitted") as bar:
        summary = run_coverage_files(cfg, out, args.force, bar.counter())
    print(format_coverage(summary))
    print(
        f"  wrote {', '.join(str(out / n) for n in COVERAGE_FILES)} in "
        f"{summary['wall_time_s']:.1f} s"
    )
    return 0


def _prior(args: argparse.Namespace) -> int:
    """``sweep`` on a prior study: its draws, the predictive distribution and the inverse
    question. ``--set`` of a study key (``draws=20``) sets the study; any other key applies
    to every experiment of it."""
    from mhi_mujoco.studies.prior.report import PRIOR_FILES, format_prior, run_prior_files
    from mhi_mujoco.studies.prior.study import (
        load_prior_study,
        plan_prior_study,
        simulated_trials,
        split_overrides,
    )

    own, rest = split_overrides(args.overrides)
    study = load_prior_study(args.file, own)
    if args.resume:
        raise ScenarioError(f"--resume: {args.file} is a prior study, which runs whole")
    check_executor_options(args)
    sims, draws = plan_prior_study(study, rest)  # every draw checked before anything runs
    trials = simulated_trials(sims)
    print(
        f"{study.name}: {len(draws)} draws of {len(study.priors)} unknowns sharing "
        f"{len(sims)} simulations, {trials} trials",
        file=sys.stderr,
        flush=True,
    )
    check_max_trials(args, trials, "study")
    out = args.out = args.out if args.out is not None else Path("out") / study.name
    if args.dry_run:
        return dry_run(args, f"{study.name}: {trials} trials", out, PRIOR_FILES)
    started = time.perf_counter()
    summary = run_prior_files(
        study,
        out,
        rest,
        force=args.force,
        nthread=args.nthread,
        start_executor=executor_factory(args),
    )
    print(format_prior(summary))
    print(
        f"  wrote {', '.join(str(out / n) for n in PRIOR_FILES)} "
        f"in {time.perf_counter() - started:.1f} s"
    )
    if summary["failed_trials"]:
        print(
            f"mhi-mujoco: warning: {summary['failed_trials']} trials of the study's draws "
            "failed (failed_trials in prior.csv)",
            file=sys.stderr,
        )
        return EXIT_FAILED_TRIALS
    return 0


def _replication(args: argparse.Namespace) -> int:
    """``sweep`` on a replication study: the base experiment once, then each design's
    simulated experiments; power.csv, power.png and replication.json. ``--set`` sets the
    study's own keys (``experiments=200``; the base experiment's through
    ``experiment_set``)."""
    from mhi_mujoco.studies.replication.report import (
        REPLICATION_FILES,
        format_replication,
        run_replication_files,
    )
    from mhi_mujoco.studies.replication.study import (
        base_experiment,
        base_trials,
        load_replication,
    )

    cfg = load_replication(args.file, args.overrides)
    if args.resume:
        raise ScenarioError(f"--resume: {args.file} is a replication study, which runs whole")
    if args.executor != "local":
        raise ScenarioError(
            f"--executor {args.executor}: a replication study runs its base experiment "
            "here; use --executor local"
        )
    check_executor_options(args)
    base = base_experiment(cfg)  # checked before anything runs
    trials = base_trials(base, cfg)
    line = (
        f"{cfg.name}: base experiment {base.name} ({trials} trials), then "
        f"{len(cfg.designs)} designs x {len(cfg.trials_per_subject)} budgets x "
        f"{cfg.experiments} experiments of {max(cfg.subjects)} subjects"
    )
    out = _study_out(args, cfg.name, line, trials)
    if args.dry_run:
        return dry_run(args, f"{cfg.name}: {trials} trials", out, REPLICATION_FILES)
    compile_notice()
    summary = run_replication_files(
        cfg,
        out,
        force=args.force,
        nthread=args.nthread,
        progress=lambda line: print(line, file=sys.stderr, flush=True),
    )
    print(format_replication(summary))
    print(
        f"  wrote {', '.join(str(out / n) for n in REPLICATION_FILES)} "
        f"in {summary['wall_time_s']:.1f} s"
    )
    return 0


def _plugin_study(args: argparse.Namespace, kind: str) -> int:
    """``sweep`` on a plug-in's study (``kind = "<name>"``, group ``mhi_mujoco.studies``):
    its plan line, then its run and its files, all or none."""
    from mhi_mujoco.studies.study import StudyContext, load_study, run_study

    if args.resume:
        raise ScenarioError(f"--resume: {args.file} is a {kind} study, which runs whole")
    study, cfg = load_study(kind, args.file, args.overrides)
    name = getattr(cfg, "name", None) or Path(args.file).stem
    out = _study_out(args, name, f"{kind}: {study.describe(cfg)}", 0)
    if args.dry_run:
        return dry_run(args, f"{kind}: {study.describe(cfg)}", out, tuple(study.files))
    context = StudyContext(out=out, nthread=args.nthread, overrides=tuple(args.overrides))
    result, wall_s = run_study(study, cfg, out, force=args.force, context=context)
    print(result.report)
    print(f"  wrote {', '.join(str(out / n) for n in study.files)} in {wall_s:.1f} s")
    return 0


def _study_out(args: argparse.Namespace, name: str, line: str, trials: int) -> Path:
    """A study's plan said before it runs: ``line`` on stderr, its trial count checked
    against ``--max-trials``; its output folder (``--out``, else ``out/<name>``)."""
    print(line, file=sys.stderr, flush=True)
    check_max_trials(args, trials, "study")
    args.out = args.out if args.out is not None else Path("out") / name
    return args.out
