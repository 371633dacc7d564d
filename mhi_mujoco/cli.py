"""The ``mhi-mujoco`` command line: ``run``, ``experiment``, ``sweep``, ``bench``, ``gain``,
``list``.

``main()`` parses and reports; the work is in functions that take configurations
(``runs``, ``experiment_report``, ``sweep_report``, ``bench``).
A user's mistake is one line on stderr and a non-zero exit, never a traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path

from mhi_mujoco import __version__
from mhi_mujoco.errors import MhiError, PhysicsWarning, ScenarioError
from mhi_mujoco.estimators import builtin_estimators, registered_estimators
from mhi_mujoco.estimators.bank import check_estimators
from mhi_mujoco.estimators.registry import ignored_entry_points
from mhi_mujoco.outputs import json_writer, prepare_folder, run_and_write, write_all
from mhi_mujoco.recording.scene import SceneCfg
from mhi_mujoco.runs import RECORDING_FILE, format_summary, run_files, run_scenarios
from mhi_mujoco.scenario import Scenario, find_scenario, load_scenario, read_toml, scenario_dirs
from mhi_mujoco.smoother import smoother_gain
from mhi_mujoco.viewer import check_can_spawn, serve, spawn, viewer_executable


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mhi-mujoco",
        description="MuJoCo testbed for mobile haptic interfaces (odometry smoothing).",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run a scenario; write summary.json and run.rrd")
    run.add_argument("scenario", help="scenario file, or a bundled scenario's name")
    run.add_argument(
        "--out", type=Path, default=None, help="output folder (default: out/<scenario name>)"
    )
    _set_argument(run, "override a scenario key, e.g. wall.stiffness_n_per_mm=0.8")
    run.add_argument(
        "--estimator",
        default=None,
        metavar="NAME",
        help="estimator between odometry and impedance controller (any registered one: "
        "the built-ins raw, smoother, interpolate, predict, smoother_predict, alpha_beta, "
        "kalman, oracle, and installed plug-ins), a comma-separated list (raw,smoother), or "
        "'all', to run them side by side as trials of one batch, with the same operator and "
        "seed, and write a leaderboard",
    )
    run.add_argument("--seed", type=int, default=None, help="seed (overrides the scenario's)")
    run.add_argument("--force", action="store_true", help="replace results already in --out")
    run.add_argument(
        "--nthread", type=_thread_count, default=0, help="batch threads (0: all cores)"
    )
    run.add_argument(
        "--display-rate",
        type=float,
        default=SceneCfg().display_rate_hz,
        metavar="HZ",
        help="rate of the 3D scene in the recording [Hz] (series stay at the haptic rate)",
    )
    viewer = run.add_mutually_exclusive_group()
    viewer.add_argument("--spawn", action="store_true", help="open the Rerun viewer when done")
    viewer.add_argument(
        "--serve", action="store_true", help="serve the recording to a web browser when done"
    )

    gain = sub.add_parser("gain", help="print the smoother gain K of equation 3")
    gain.add_argument("--th", type=float, default=0.001, help="haptic period TH [s]")
    gain.add_argument("--tm", type=float, default=0.01, help="platform period TM [s]")
    gain.add_argument("--vm", type=float, default=0.4, help="platform max speed VM [m/s]")
    gain.add_argument("--dh", type=float, default=1e-5, help="encoder quantum δH [m]")

    exp = sub.add_parser(
        "experiment",
        help="run an experiment protocol (e.g. the paper's Table 2); write results.json, "
        "trials.csv, thresholds.png and experiment.rrd",
    )
    exp.add_argument("protocol", help="experiment file, or a bundled one's name")
    exp.add_argument(
        "--out", type=Path, default=None, help="output folder (default: out/<experiment name>)"
    )
    _set_argument(exp, "override a key, e.g. protocol.subjects=5")
    exp.add_argument(
        "--force",
        action="store_true",
        help="replace results (or an interrupted run) already in --out",
    )
    exp.add_argument(
        "--resume",
        action="store_true",
        help="continue an interrupted run in --out from its finished chunks",
    )
    exp.add_argument(
        "--nthread", type=_thread_count, default=0, help="batch threads (0: all cores)"
    )
    _executor_arguments(exp)
    exp.add_argument(
        "--measure-floor",
        action="store_true",
        help="also time the same batches stepped without controllers (the bare-physics floor)",
    )
    exp.add_argument(
        "--sensitivity",
        default=None,
        metavar="STUDY",
        help="also run a sensitivity study around this experiment (a study file or a bundled "
        "one's name, e.g. sensitivity): results.json gains its prediction_interval, and "
        "sensitivity.csv, sensitivity.json and sensitivity.png are written beside it",
    )
    exp.add_argument(
        "--prior",
        default=None,
        metavar="STUDY",
        help="also run a prior study (a study file or a bundled one's name, e.g. prior): "
        "results.json's prediction_interval becomes its predictive interval, and prior.json, "
        "prior.csv, prior.png and prior_pairs.png are written beside it",
    )

    _sweep_parser(sub)

    bench = sub.add_parser(
        "bench", help="measure the closed loop against the bare-physics floor, and memory"
    )
    bench.add_argument("--sizes", default="1,16,256,1200", help="batch sizes (comma-separated)")
    bench.add_argument(
        "--threads", default="1,0", help="batch thread counts, 0 for all cores (comma-separated)"
    )
    bench.add_argument(
        "--duration", default="2.0", help="simulated seconds per case (comma-separated for several)"
    )
    bench.add_argument(
        "--json", type=Path, default=None, metavar="PATH", help="also write the report as JSON"
    )
    bench.add_argument(
        "--repeat",
        type=int,
        default=1,
        metavar="N",
        help="run every case N times, each in a fresh process, and report the medians and "
        "the spread (default 1)",
    )

    conv = sub.add_parser(
        "convergence",
        help="the physics step and integrator against the exact theory: boundaries, metrics "
        "and cost per setting",
    )
    conv.add_argument("--out", type=Path, default=Path("out/convergence"), help="output folder")
    conv.add_argument("--force", action="store_true", help="replace earlier results in --out")
    conv.add_argument(
        "--settings",
        default=None,
        metavar="LIST",
        help="physics to compare as integrator:TH-divisor, comma-separated (default: "
        "implicitfast:2,implicitfast:5,implicitfast:10,implicitfast:20,rk4:2,rk4:1)",
    )
    conv.add_argument(
        "--seeds", type=int, default=3, metavar="N", help="wall_slide seeds per estimator (3)"
    )
    conv.add_argument(
        "--boundary-seeds",
        type=int,
        default=4,
        metavar="N",
        help="seeds per stiffness of the Z-width boundary (4)",
    )

    sub.add_parser("list", help="list the bundled scenarios, experiments, estimators and sweeps")
    return parser


def _thread_count(text: str) -> int:
    """``--nthread``: an integer >= 0 (0: every core)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value}: must be >= 0 (0 uses every core)")
    return value


def _set_argument(parser: argparse.ArgumentParser, help_text: str) -> None:
    """``--set KEY=VALUE``, repeatable, into ``args.overrides``."""
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=help_text,
    )


def _executor_arguments(parser: argparse.ArgumentParser) -> None:
    """``--executor``, ``--address`` and ``--cpus-per-task``, as sweep and experiment take them."""
    parser.add_argument(
        "--executor",
        choices=("local", "ray"),
        default="local",
        help="where the chunks run: here, one after the other, or as Ray tasks",
    )
    parser.add_argument(
        "--address",
        default=None,
        metavar="ADDR",
        help="Ray cluster to join (auto or HOST:PORT; default: start a local Ray instance)",
    )
    parser.add_argument(
        "--cpus-per-task",
        type=int,
        default=1,
        metavar="N",
        help="--executor ray: CPUs of each task, and the threads of its batch (default 1)",
    )


def executor_factory(args: argparse.Namespace):
    """What makes the executor the options ask for, once the outputs are checked."""

    def start():
        from mhi_mujoco.executors import make_executor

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


def _sweep_parser(sub) -> None:
    sweep = sub.add_parser(
        "sweep",
        help="run a scenario over a grid of its keys and seeds; write results.parquet, "
        "results.csv, sweep.json and sweep.png",
    )
    sweep.add_argument("file", metavar="FILE", help="sweep file, or a bundled sweep's name")
    sweep.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="output folder (default: out/<sweep name>)",
    )
    _executor_arguments(sweep)
    sweep.add_argument(
        "--chunk-trials",
        type=int,
        default=DEFAULT_CHUNK_TRIALS,
        metavar="N",
        help=f"trials per chunk, one batch each (default {DEFAULT_CHUNK_TRIALS})",
    )
    sweep.add_argument(
        "--nthread",
        type=_thread_count,
        default=0,
        metavar="N",
        help="--executor local: batch threads (0: all cores)",
    )
    _set_argument(sweep, "override a key of the sweep file, e.g. set.duration_s=1 or seeds=2")
    sweep.add_argument(
        "--max-trials",
        type=int,
        default=DEFAULT_MAX_TRIALS,
        metavar="N",
        help=f"refuse a sweep of more trials without --yes (default {DEFAULT_MAX_TRIALS})",
    )
    sweep.add_argument("--yes", action="store_true", help="run a sweep over --max-trials")
    sweep.add_argument(
        "--resume",
        action="store_true",
        help="continue an interrupted sweep in --out from its finished chunks",
    )
    sweep.add_argument(
        "--force",
        action="store_true",
        help="replace results (or an interrupted sweep) already in --out",
    )


def estimator_names(option: str) -> list[str]:
    """Split ``--estimator raw,smoother`` (or ``all``) into names, rejecting unknown and
    repeated ones."""
    registered = registered_estimators()
    if option.strip() == "all":
        return list(registered)
    names = [name.strip() for name in option.split(",")]
    for name in names:
        if name not in registered:
            raise ScenarioError(
                f"--estimator {option!r}: {name!r} is not an estimator; choose from "
                f"{', '.join(registered)} (comma-separated to compare, or all)"
            )
    if len(set(names)) != len(names):
        raise ScenarioError(f"--estimator {option!r}: each estimator may appear once")
    return names


def resolve_run_scenarios(args: argparse.Namespace) -> list[Scenario]:
    """The trials of ``run``: the scenario with ``--set`` and ``--seed`` applied, once per
    estimator of ``--estimator`` (or with its own estimator)."""
    overrides = list(args.overrides)
    if args.seed is not None:
        overrides.append(f"seed={args.seed}")
    scenario = load_scenario(args.scenario, overrides)
    path = find_scenario(args.scenario)
    if not read_toml(path):
        print(
            f"mhi-mujoco: note: {path} is empty: running the default scenario"
            + (" with the --set/--seed overrides" if overrides else ""),
            file=sys.stderr,
        )
    if args.estimator is None:
        return [scenario]
    return [scenario.with_estimator(name) for name in estimator_names(args.estimator)]


def _run(args: argparse.Namespace) -> int:
    scenarios = resolve_run_scenarios(args)
    check_estimators(scenarios)  # an impossible K fails here, before any output is touched
    scene = SceneCfg(display_rate_hz=args.display_rate)
    if args.spawn:
        check_can_spawn()
    elif args.serve:
        viewer_executable()
    out = args.out if args.out is not None else Path("out") / scenarios[0].name
    started = time.perf_counter()
    summary = run_scenarios(scenarios, out, args.force, args.nthread, scene)
    recording = out / RECORDING_FILE
    print(format_summary(summary))
    written = [
        out / name for name in run_files(len(scenarios), bool(scenarios[0].environment.file))
    ]
    print(
        f"  wrote {', '.join(map(str, written))} in {time.perf_counter() - started:.1f} s;"
        f" view with: rerun {recording}"
    )
    failed = _report_failures(summary["failed_trials"], len(scenarios))
    if args.spawn:
        spawn(recording)
    elif args.serve:
        return serve(recording) or failed
    return failed


def _experiment(args: argparse.Namespace) -> int:
    from mhi_mujoco.experiment import load_experiment
    from mhi_mujoco.experiment_report import (
        EXPERIMENT_FILES,
        format_experiment,
        run_experiment_files,
    )

    cfg = load_experiment(args.protocol, args.overrides)
    study = None
    if args.sensitivity is not None:
        from mhi_mujoco.sensitivity import load_study

        study = load_study(args.sensitivity)
        if args.resume or args.measure_floor:
            raise ScenarioError(
                "--sensitivity: a study runs whole; it takes neither --resume nor --measure-floor"
            )
    prior = None
    if args.prior is not None:
        from mhi_mujoco.prior_study import load_prior_study, plan_prior_study

        prior = load_prior_study(args.prior)
        if args.resume or args.measure_floor:
            raise ScenarioError(
                "--prior: a study runs whole; it takes neither --resume nor --measure-floor"
            )
        plan_prior_study(prior, args.overrides)  # every draw checked before anything runs
    # Recorded in args: an interruption's message names what this folder kept.
    out = args.out = args.out if args.out is not None else Path("out") / cfg.name
    started = time.perf_counter()
    check_executor_options(args)
    summary = run_experiment_files(
        cfg,
        out,
        args.force,
        args.nthread,
        args.measure_floor,
        args.resume,
        start_executor=executor_factory(args),
        study=study,
        overrides=args.overrides,
        prior=prior,
    )
    print(format_experiment(summary))
    names = list(EXPERIMENT_FILES)
    if prior is not None:
        from mhi_mujoco.prior_report import PRIOR_FILES, format_prior

        print(format_prior(summary["prior"]))
        names += PRIOR_FILES
    if study is not None:
        from mhi_mujoco.sensitivity_report import SENSITIVITY_FILES, format_study

        print(format_study(summary["sensitivity"]))
        names += SENSITIVITY_FILES
        lost = sum(r["failed_trials"] for r in summary["sensitivity"]["variants"][1:])
        if lost:
            print(
                f"mhi-mujoco: warning: {lost} trials of the study's variants failed "
                "(failed_trials in sensitivity.csv)",
                file=sys.stderr,
            )
    failed = _report_failures(summary["failed_trials"], summary["trials"])
    wrote = ", ".join(str(out / n) for n in names)
    print(f"  wrote {wrote} in {time.perf_counter() - started:.1f} s")
    return failed


def _numbers(option: str, value: str, kind: type, minimum: float) -> tuple:
    try:
        numbers = tuple(kind(v) for v in value.split(","))
    except ValueError:
        raise ScenarioError(f"--{option} {value!r}: expected comma-separated numbers") from None
    if not numbers or any(not (n >= minimum) for n in numbers):
        raise ScenarioError(f"--{option} {value!r}: every value must be >= {minimum:g}")
    return numbers


def _repeat(value: int) -> int:
    if not 1 <= value <= 100:
        raise ScenarioError(f"--repeat {value}: must be in [1, 100]")
    return value


def _bench(args: argparse.Namespace) -> int:
    from mhi_mujoco.bench import BenchCfg, format_bench, run_bench

    cfg = BenchCfg(
        sizes=_numbers("sizes", args.sizes, int, 1),
        threads=_numbers("threads", args.threads, int, 0),
        durations_s=_numbers("duration", args.duration, float, 1e-3),
        repeat=_repeat(args.repeat),
    )
    if args.json is not None:
        prepare_folder(args.json.parent, (), force=True)  # fail before the run, not after
    report = run_bench(cfg, progress=lambda line: print(line, file=sys.stderr, flush=True))
    print(format_bench(report))
    if args.json is not None:
        write_all({args.json: json_writer(report)})
        print(f"wrote {args.json}")
    return 0


def _convergence(args: argparse.Namespace) -> int:
    from mhi_mujoco.convergence import (
        CONVERGENCE_FILES,
        SETTINGS,
        ConvergenceCfg,
        convergence_csv,
        convergence_figure,
        format_convergence,
        run_convergence,
    )

    settings = SETTINGS if args.settings is None else _settings(args.settings)
    if args.seeds < 1:
        raise ScenarioError(f"--seeds {args.seeds}: must be at least 1")
    cfg = ConvergenceCfg(
        settings=settings, seeds=tuple(range(args.seeds)), boundary_seeds=args.boundary_seeds
    )
    prepare_folder(args.out, CONVERGENCE_FILES, args.force)  # fail before the run, not after
    report = run_convergence(cfg, progress=lambda line: print(line, file=sys.stderr, flush=True))
    print(format_convergence(report))
    paths = [args.out / name for name in CONVERGENCE_FILES]
    write_all(
        {
            paths[0]: json_writer(report),
            paths[1]: lambda path: convergence_csv(report, path),
            paths[2]: lambda path: convergence_figure(report, path),
        }
    )
    print(f"wrote {', '.join(str(p) for p in paths)}")
    return 0


def _settings(text: str) -> tuple[tuple[str, int], ...]:
    """``integrator:divisor,...`` as (integrator, divisor) pairs, one-line errors."""
    out = []
    for item in text.split(","):
        name, sep, divisor = item.strip().partition(":")
        if not sep or not divisor.strip().isdigit():
            raise ScenarioError(
                f"--settings {item.strip()!r}: expected integrator:divisor, e.g. rk4:1"
            )
        out.append((name.strip(), int(divisor)))
    return tuple(out)


# A sweep's trials per chunk, and the size above which it asks for --yes.
DEFAULT_CHUNK_TRIALS = 400
DEFAULT_MAX_TRIALS = 100_000


def _sweep(args: argparse.Namespace) -> int:
    from mhi_mujoco.prior_study import is_prior_study
    from mhi_mujoco.sensitivity import is_study
    from mhi_mujoco.sweep import load_sweep, plan_sweep
    from mhi_mujoco.sweep_report import (
        format_count,
        format_plan,
        format_sweep,
        run_sweep_files,
        sweep_files,
    )

    if is_prior_study(args.file):
        return _prior(args)
    if _is_coverage_study(args.file):
        return _coverage(args)
    if is_study(args.file):
        return _study(args)
    cfg = load_sweep(args.file, args.overrides)
    print(format_count(cfg), file=sys.stderr, flush=True)
    _check_max_trials(args, cfg.ntrials, "sweep")
    check_executor_options(args)
    plan = plan_sweep(cfg, args.chunk_trials)
    print(format_plan(plan, args.executor), file=sys.stderr, flush=True)
    out = args.out = args.out if args.out is not None else Path("out") / cfg.name
    started = time.perf_counter()
    summary = run_sweep_files(
        plan,
        out,
        executor_factory(args),
        force=args.force,
        resume=args.resume,
    )
    print(format_sweep(summary))
    if "zwidth" in summary:
        from mhi_mujoco.sweep_zwidth import format_zwidth

        print(format_zwidth(summary["zwidth"]["rows"]))
    print(
        f"  wrote {', '.join(str(out / n) for n in sweep_files(plan))} "
        f"in {time.perf_counter() - started:.1f} s"
    )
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


def _check_max_trials(args: argparse.Namespace, trials: int, what: str) -> None:
    """Refuse a sweep or study of more than ``--max-trials`` trials without ``--yes``."""
    if trials > args.max_trials and not args.yes:
        raise ScenarioError(
            f"the {what} has {trials} trials, more than --max-trials {args.max_trials}; "
            "pass --yes to run it (or raise --max-trials)"
        )


def _study(args: argparse.Namespace) -> int:
    """``sweep`` on a sensitivity study: its experiments, the tornado and the interval.
    ``--set`` overrides apply to every experiment of the study."""
    from mhi_mujoco.sensitivity import load_study, plan_study, simulated_trials
    from mhi_mujoco.sensitivity_report import SENSITIVITY_FILES, format_study, run_study_files

    study = load_study(args.file)
    if args.resume:
        raise ScenarioError(f"--resume: {args.file} is a sensitivity study, which runs whole")
    check_executor_options(args)
    planned = plan_study(study, args.overrides)
    trials = simulated_trials(planned)
    print(
        f"{study.name}: {len(planned)} experiments around {planned[0].cfg.name}, "
        f"{trials} trials (variants that change only the analysis share a simulation)",
        file=sys.stderr,
        flush=True,
    )
    _check_max_trials(args, trials, "study")
    out = args.out = args.out if args.out is not None else Path("out") / study.name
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


def _is_coverage_study(name_or_path: str) -> bool:
    """Whether a sweep file is a coverage study of the population model (a ``[coverage]``
    table)."""
    from mhi_mujoco.sweep_file import find_sweep

    return "coverage" in read_toml(find_sweep(name_or_path))


COVERAGE_FILES = ("coverage.json", "coverage.png")


def _coverage(args: argparse.Namespace) -> int:
    """``sweep`` on a coverage study: simulated panels fitted by the population model, and
    how often its 95 % intervals hold the truth."""
    from mhi_mujoco.figures import coverage_figure
    from mhi_mujoco.population_coverage import load_coverage, run_coverage
    from mhi_mujoco.sweep_file import find_sweep

    path = find_sweep(args.file)
    data = read_toml(path, args.overrides)
    for key in data:
        if key not in ("description", "coverage"):
            raise ScenarioError(
                f"unknown key {key!r} in the coverage study; valid keys: description, coverage"
            )
    cfg = load_coverage(data["coverage"])
    if args.resume:
        raise ScenarioError(f"--resume: {args.file} is a coverage study, which runs whole")
    out = args.out if args.out is not None else Path("out") / path.stem
    total = cfg.panels * len(cfg.cases)
    print(
        f"{path.stem}: {len(cfg.cases)} cases x {cfg.panels} panels of {cfg.subjects} subjects",
        file=sys.stderr,
        flush=True,
    )
    started = time.perf_counter()

    def progress(done: int, _: int) -> None:
        if done % cfg.panels == 0:
            print(f"  {done} of {total} panels fitted", file=sys.stderr, flush=True)

    def work(_) -> tuple[dict, dict]:
        summary = run_coverage(cfg, progress)
        summary["wall_time_s"] = time.perf_counter() - started
        return summary, {
            out / "coverage.json": json_writer(summary),
            out / "coverage.png": lambda p: coverage_figure(summary, p),
        }

    summary = run_and_write(out, COVERAGE_FILES, args.force, work)
    print(
        f"  {'case':<18}{'ratio covered':>15}{'share':>8}{'Wilson 95 %':>15}"
        f"{'raw mean':>10}{'smoother mean':>15}{'median ratio':>14}{'true':>7}"
    )
    for case in summary["cases"]:
        ratio, means = case.get("ratio"), case["means"]
        if ratio is None:
            continue
        low, high = ratio["share_95"]
        print(
            f"  {case['name']:<18}{ratio['covered']:>9}/{ratio['panels']:<5}"
            f"{ratio['share']:>8.3f}{low:>9.3f}-{high:.3f}"
            f"{means['raw']['share']:>10.3f}{means['smoother']['share']:>15.3f}"
            f"{ratio['median_estimate']:>14.2f}{ratio['true']:>7.2f}"
        )
    print(
        f"  wrote {', '.join(str(out / n) for n in COVERAGE_FILES)} in "
        f"{summary['wall_time_s']:.1f} s"
    )
    return 0


def _prior(args: argparse.Namespace) -> int:
    """``sweep`` on a prior study: its draws, the predictive distribution and the inverse
    question. ``--set`` of a study key (``draws=20``) sets the study; any other key applies
    to every experiment of it."""
    from mhi_mujoco.prior_report import PRIOR_FILES, format_prior, run_prior_files
    from mhi_mujoco.prior_study import (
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
    _check_max_trials(args, trials, "study")
    out = args.out = args.out if args.out is not None else Path("out") / study.name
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


# Exit status of a run or an experiment that completed, wrote its outputs, and lost some
# trials to physics faults (listed in the outputs under failed_trials).
EXIT_FAILED_TRIALS = 3


def _report_failures(failures: list[dict], total: int) -> int:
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


def _gain(args: argparse.Namespace) -> int:
    print(f"{smoother_gain(args.th, args.tm, args.vm, args.dh):.4f}")
    return 0


def _list(args: argparse.Namespace) -> int:
    del args
    found = False
    for folder in scenario_dirs():
        for path in sorted(folder.glob("*.toml")):
            try:
                if "protocol" in read_toml(path):
                    from mhi_mujoco.experiment import load_experiment

                    line = "(experiment) " + load_experiment(str(path)).description
                else:
                    line = load_scenario(str(path)).description
            except MhiError as error:
                line = f"(invalid: {error})"
            print(f"{path.stem:<18} {line}")
            found = True
    if not found:
        raise ScenarioError("no bundled scenarios found")
    builtin = builtin_estimators()
    plugins = [n for n in registered_estimators() if n not in builtin]
    print(f"\nestimators: {', '.join(builtin)} (oracle: the true pose, a bound)")
    print(f"plug-ins:   {', '.join(plugins) if plugins else '(none installed)'}")
    for name, why in ignored_entry_points().items():
        print(f"ignored:    {name} ({why})")
    _list_sweeps()
    return 0


def _list_sweeps() -> None:
    """The bundled sweeps, after a blank line: ``sweeps:`` and one line each."""
    from mhi_mujoco.sweep import bundled_sweeps, load_sweep

    names = bundled_sweeps()
    if not names:
        return
    print("\nsweeps (mhi-mujoco sweep NAME):")
    from mhi_mujoco.prior_study import is_prior_study, load_prior_study
    from mhi_mujoco.sensitivity import is_study, load_study
    from mhi_mujoco.sweep_file import find_sweep

    for name in names:
        try:
            if is_prior_study(name):
                line = "(prior study) " + load_prior_study(name).description
            elif _is_coverage_study(name):
                line = "(coverage study) " + str(read_toml(find_sweep(name)).get("description"))
            elif is_study(name):
                line = "(sensitivity study) " + load_study(name).description
            else:
                line = load_sweep(name).description
        except MhiError as error:
            line = f"(invalid: {error})"
        print(f"{name:<18} {line}")


def _interrupted_message(args: argparse.Namespace) -> str:
    """What an interruption left: nothing, or an experiment's or a sweep's finished
    chunks."""
    from mhi_mujoco.checkpoint import PARTIAL, finished_chunks

    out = _checkpointed_out(args)
    partial = None if out is None else out / PARTIAL
    if partial is not None and partial.is_dir() and any(partial.iterdir()):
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
    args = _parser().parse_args(argv)
    command = {
        "run": _run,
        "experiment": _experiment,
        "sweep": _sweep,
        "bench": _bench,
        "convergence": _convergence,
        "gain": _gain,
        "list": _list,
    }[args.command]
    try:
        with _warnings_in_one_line():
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


if __name__ == "__main__":
    sys.exit(main())
