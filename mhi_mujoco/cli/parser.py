"""The ``mhi-mujoco`` command line's options.

Building the parser imports no simulation, numba, scipy or Rerun: the names it offers
(estimators, executors) come from the registries, which list their built-ins and
installed plug-ins without importing them.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mhi_mujoco.core.versions import __version__
from mhi_mujoco.estimators.registry import ESTIMATORS
from mhi_mujoco.loop.trace import DISPLAY_RATE_HZ
from mhi_mujoco.studies.executors import EXECUTORS
from mhi_mujoco.studies.study import CHUNK_TRIALS

# A sweep's trials per chunk, and the size above which it asks for --yes.
DEFAULT_CHUNK_TRIALS = CHUNK_TRIALS
DEFAULT_MAX_TRIALS = 100_000


def build_parser() -> argparse.ArgumentParser:
    """Every command and its options."""
    parser = argparse.ArgumentParser(
        prog="mhi-mujoco",
        description="MuJoCo testbed for mobile haptic interfaces (odometry smoothing).",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    _run_parser(sub)
    gain = sub.add_parser("gain", help="print the smoother gain K of equation 3")
    gain.add_argument("--th", type=float, default=0.001, help="haptic period TH [s]")
    gain.add_argument("--tm", type=float, default=0.01, help="platform period TM [s]")
    gain.add_argument("--vm", type=float, default=0.4, help="platform max speed VM [m/s]")
    gain.add_argument("--dh", type=float, default=1e-5, help="encoder quantum δH [m]")
    _experiment_parser(sub)
    _sweep_parser(sub)
    _bench_parser(sub)
    _convergence_parser(sub)
    _check_parser(sub)
    sub.add_parser(
        "list", help="list the bundled scenarios and sweeps, and every kind's components"
    )
    return parser


def _check_parser(sub) -> None:
    check = sub.add_parser(
        "check",
        help="compare a fresh run with a pinned baseline of its headline numbers (a lab's CI); "
        "--pin writes one",
    )
    check.add_argument("baseline", type=Path, help="the baseline file (JSON)")
    check.add_argument(
        "--pin",
        metavar="SCENARIO",
        default=None,
        help="write the baseline instead: run this scenario (a file or a bundled name) on "
        "every seed and pin its headline numbers with their seed-to-seed spread",
    )
    check.add_argument(
        "--update",
        action="store_true",
        help="re-pin the baseline from its own configuration (after a change you meant)",
    )
    _set_argument(check, "--pin: override a scenario key, e.g. duration_s=2")
    check.add_argument(
        "--estimator", default=None, metavar="NAMES",
        help="--pin: estimators side by side (comma-separated); default the scenario's",
    )  # fmt: skip
    check.add_argument(
        "--measure", action="append", default=[], metavar="NAME",
        help="--pin: a registered measure to pin too (comma-separated, or repeat)",
    )  # fmt: skip
    check.add_argument(
        "--metric", action="append", default=[], metavar="NAME",
        help="--pin: a headline number to pin (repeat; default felt_vibration_n, "
        "vibration_rms_n, force_jump_max_n, estimate_error_rms_m, lag_s and the measures)",
    )  # fmt: skip
    check.add_argument(
        "--seeds", type=int, default=5, metavar="N",
        help="--pin: seeds 0 to N-1 (5; at least 2: the tolerance is their spread)",
    )  # fmt: skip
    check.add_argument("--force", action="store_true", help="--pin: replace an existing file")
    check.add_argument(
        "--nthread", type=thread_count, default=0, help="batch threads (0: all cores)"
    )


def _run_parser(sub) -> None:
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
        f"the built-ins {', '.join(ESTIMATORS.builtin())}, and installed plug-ins), a "
        "comma-separated list (raw,smoother), or 'all', to run them side by side as trials "
        "of one batch, with the same operator and seed, and write a leaderboard",
    )
    run.add_argument(
        "--renderer",
        default=None,
        metavar="NAMES",
        help="renderer of the wall (any registered one), or a comma-separated list "
        "(wall,proxy) to render the trials side by side in one batch; with --estimator, "
        "every renderer with every estimator",
    )
    run.add_argument(
        "--measure",
        action="append",
        default=[],
        metavar="NAME",
        help="also report this registered measure (built-in or plug-in; a comma-separated "
        "list, or repeat the option) for every trial: summary.json's metrics and the "
        "leaderboard gain it under its name",
    )
    run.add_argument("--seed", type=int, default=None, help="seed (overrides the scenario's)")
    run.add_argument("--force", action="store_true", help="replace results already in --out")
    run.add_argument("--nthread", type=thread_count, default=0, help="batch threads (0: all cores)")
    run.add_argument(
        "--display-rate",
        type=float,
        default=DISPLAY_RATE_HZ,
        metavar="HZ",
        help="rate of the 3D scene in the recording, and of the series that need no more [Hz]",
    )
    _dry_run_argument(run)
    viewer = run.add_mutually_exclusive_group()
    viewer.add_argument("--spawn", action="store_true", help="open the Rerun viewer when done")
    viewer.add_argument(
        "--serve", action="store_true", help="serve the recording to a web browser when done"
    )


def _experiment_parser(sub) -> None:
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
    exp.add_argument("--nthread", type=thread_count, default=0, help="batch threads (0: all cores)")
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
    _dry_run_argument(exp)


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
        type=thread_count,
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
    _dry_run_argument(sweep)


def _bench_parser(sub) -> None:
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
    _dry_run_argument(bench)
    bench.add_argument(
        "--repeat",
        type=int,
        default=1,
        metavar="N",
        help="run every case N times, each in a fresh process, and report the medians and "
        "the spread (default 1)",
    )


def _convergence_parser(sub) -> None:
    conv = sub.add_parser(
        "convergence",
        help="the physics step and integrator against the exact theory: boundaries, metrics "
        "and cost per setting",
    )
    conv.add_argument("--out", type=Path, default=Path("out/convergence"), help="output folder")
    conv.add_argument("--force", action="store_true", help="replace earlier results in --out")
    _dry_run_argument(conv)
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


def _dry_run_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--dry-run",
        action="store_true",
        help="check everything the command checks before its first trial (the files, every "
        "--set, the options, the output folder), say what it would run, and stop: nothing "
        "is run or written",
    )


def thread_count(text: str) -> int:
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
        choices=EXECUTORS.names(),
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
