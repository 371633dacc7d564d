"""The ``mhi-mujoco`` command line: ``run``, ``gain`` and ``list``.

``main()`` parses and reports; the work is in functions that take configurations.
A user's mistake is one line on stderr and a non-zero exit, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import mujoco

from mhi_mujoco import __version__
from mhi_mujoco.engine import simulate, trial_gain
from mhi_mujoco.errors import MhiError, ScenarioError
from mhi_mujoco.estimators import ESTIMATORS
from mhi_mujoco.metrics import summarize
from mhi_mujoco.outputs import json_writer, prepare_folder, write_all
from mhi_mujoco.scenario import Scenario, load_scenario, scenario_dirs
from mhi_mujoco.smoother import smoother_gain
from mhi_mujoco.trace import Trace

SUMMARY_FILE, RECORDING_FILE = "summary.json", "run.rrd"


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
    run.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario key, e.g. wall.stiffness_n_per_mm=0.8",
    )
    run.add_argument(
        "--estimator",
        default=None,
        metavar="NAME",
        help=f"estimator between odometry and impedance controller: {' or '.join(ESTIMATORS)}",
    )
    run.add_argument("--seed", type=int, default=None, help="seed (overrides the scenario's)")
    run.add_argument("--force", action="store_true", help="replace results already in --out")
    run.add_argument("--nthread", type=int, default=0, help="batch threads (0: all cores)")

    gain = sub.add_parser("gain", help="print the smoother gain K of equation 3")
    gain.add_argument("--th", type=float, default=0.001, help="haptic period TH [s]")
    gain.add_argument("--tm", type=float, default=0.01, help="platform period TM [s]")
    gain.add_argument("--vm", type=float, default=0.4, help="platform max speed VM [m/s]")
    gain.add_argument("--dh", type=float, default=1e-5, help="encoder quantum δH [m]")

    sub.add_parser("list", help="list the bundled scenarios")
    return parser


def resolve_run_scenario(args: argparse.Namespace) -> Scenario:
    """The scenario of ``run``, with ``--set``, ``--estimator`` and ``--seed`` applied."""
    overrides = list(args.overrides)
    if args.estimator is not None:
        overrides.append(f"estimator.name={args.estimator}")
    if args.seed is not None:
        overrides.append(f"seed={args.seed}")
    return load_scenario(args.scenario, overrides)


def run_summary(trace: Trace, trial: int = 0) -> dict[str, Any]:
    """The contents of ``summary.json`` for one trial of a trace."""
    scenario = trace.scenarios[trial]
    gain = trace.gain[trial]
    return {
        "scenario": scenario.name,
        "estimator": scenario.estimator.name,
        "gain_K": None if gain != gain else float(gain),
        "seed": scenario.seed,
        "duration_s": trace.duration_s,
        "wall_time_s": trace.wall_time_s,
        "realtime_factor": trace.realtime_factor,
        "metrics": summarize(trace)[trial],
        "versions": {"mhi_mujoco": __version__, "mujoco": mujoco.__version__},
        "resolved_scenario": scenario.to_dict(),
    }


def _fmt(value: float | None, scale: float = 1.0, digits: int = 3) -> str:
    return "n/a" if value is None else f"{value * scale:.{digits}f}"


def format_summary(summary: dict[str, Any]) -> str:
    """A short, readable rendering of a run's summary."""
    m = summary["metrics"]
    gain = summary["gain_K"]
    lines = [
        f"{summary['scenario']}: estimator {summary['estimator']}"
        + (f" (K = {gain:.4f})" if gain is not None else "")
        + f", seed {summary['seed']}, {summary['duration_s']:.2f} s simulated "
        f"at {summary['realtime_factor']:.1f}x real time",
        f"  estimate error   max {_fmt(m['estimate_error_max_m'], 1e3)} mm, "
        f"rms {_fmt(m['estimate_error_rms_m'], 1e3)} mm "
        f"(bound VM·TM {_fmt(m['estimate_error_bound_m'], 1e3)} mm "
        f"+ quantization {_fmt(m['estimate_error_quantization_m'], 1e3)} mm)",
        f"  penetration      max {_fmt(m['penetration_max_m'], 1e3)} mm "
        f"(contact {m['contact_time_s']:.2f} s)",
        f"  force            max {_fmt(m['force_max_n'])} N, "
        f"largest jump between ticks {_fmt(m['force_jump_max_n'])} N",
        f"  vibration        {_fmt(m['vibration_rms_n'])} N rms in 20-500 Hz during contact "
        f"({_fmt(m['vibration_above_100hz_rms_n'])} N above 100 Hz)",
    ]
    return "\n".join(lines)


def run_scenario(scenario: Scenario, out: Path, force: bool, nthread: int = 0) -> dict[str, Any]:
    """Simulate one scenario and write ``summary.json`` and ``run.rrd`` into ``out``."""
    from mhi_mujoco.recording import write_recording  # Rerun stays at the edge

    created = prepare_folder(out, (SUMMARY_FILE, RECORDING_FILE), force)
    try:
        trace = simulate([scenario], nthread=nthread, progress=sys.stderr.isatty())
        summary = run_summary(trace)
        write_all(
            {
                out / RECORDING_FILE: lambda path: write_recording(trace, path),
                out / SUMMARY_FILE: json_writer(summary),
            }
        )
    except BaseException:
        if created and not any(out.iterdir()):
            out.rmdir()
        raise
    return summary


def _run(args: argparse.Namespace) -> int:
    scenario = resolve_run_scenario(args)
    trial_gain(scenario)  # an impossible K fails here, before any output is touched
    out = args.out if args.out is not None else Path("out") / scenario.name
    started = time.perf_counter()
    summary = run_scenario(scenario, out, args.force, args.nthread)
    print(format_summary(summary))
    print(
        f"  wrote {out / SUMMARY_FILE} and {out / RECORDING_FILE} "
        f"in {time.perf_counter() - started:.1f} s; view with: rerun {out / RECORDING_FILE}"
    )
    return 0


def _gain(args: argparse.Namespace) -> int:
    print(f"{smoother_gain(args.th, args.tm, args.vm, args.dh):.4f}")
    return 0


def _list(args: argparse.Namespace) -> int:
    del args
    found = False
    for folder in scenario_dirs():
        for path in sorted(folder.glob("*.toml")):
            try:
                scenario = load_scenario(str(path))
                line = scenario.description
            except MhiError as error:
                line = f"(invalid: {error})"
            print(f"{path.stem:<14} {line}")
            found = True
    if not found:
        raise ScenarioError("no bundled scenarios found")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    command = {"run": _run, "gain": _gain, "list": _list}[args.command]
    try:
        return command(args)
    except MhiError as error:
        print(f"mhi-mujoco: error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("mhi-mujoco: interrupted; nothing was written", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
