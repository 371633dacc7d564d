"""The ``mhi-mujoco`` command line: ``run``, ``gain`` and ``list``.

``main()`` parses and reports; the work is in functions that take configurations.
A user's mistake is one line on stderr and a non-zero exit, never a traceback.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from mhi_mujoco import __version__
from mhi_mujoco.engine import simulate, trial_gain
from mhi_mujoco.errors import MhiError, OutputError, ScenarioError
from mhi_mujoco.estimators import ESTIMATORS
from mhi_mujoco.metrics import summarize
from mhi_mujoco.outputs import json_writer, prepare_folder, write_all
from mhi_mujoco.recording import write_recording
from mhi_mujoco.recording.scene import SceneCfg
from mhi_mujoco.scenario import Scenario, load_scenario, read_toml, scenario_dirs
from mhi_mujoco.smoother import smoother_gain
from mhi_mujoco.trace import Trace
from mhi_mujoco.viewer import check_can_spawn, serve, spawn, viewer_executable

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
        help="estimator between odometry and impedance controller: "
        f"{' or '.join(ESTIMATORS)}, or a comma-separated list (raw,smoother) to run them "
        "side by side as trials of one batch, with the same operator and seed",
    )
    run.add_argument("--seed", type=int, default=None, help="seed (overrides the scenario's)")
    run.add_argument("--force", action="store_true", help="replace results already in --out")
    run.add_argument("--nthread", type=int, default=0, help="batch threads (0: all cores)")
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
    exp.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a key, e.g. protocol.subjects=5",
    )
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
    exp.add_argument("--nthread", type=int, default=0, help="batch threads (0: all cores)")
    exp.add_argument(
        "--measure-floor",
        action="store_true",
        help="also time the same batches stepped without controllers (the bare-physics floor)",
    )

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

    sub.add_parser("list", help="list the bundled scenarios and experiments")
    return parser


def estimator_names(option: str) -> list[str]:
    """Split ``--estimator raw,smoother`` into names, rejecting unknown and repeated ones."""
    names = [name.strip() for name in option.split(",")]
    for name in names:
        if name not in ESTIMATORS:
            raise ScenarioError(
                f"--estimator {option!r}: {name!r} is not an estimator; "
                f"choose from {', '.join(ESTIMATORS)} (comma-separated to compare)"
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
    if args.estimator is None:
        return [scenario]
    return [scenario.with_estimator(name) for name in estimator_names(args.estimator)]


def run_summary(trace: Trace) -> dict[str, Any]:
    """The contents of ``summary.json``.

    The top-level ``estimator``, ``gain_K`` and ``metrics`` describe the first trial
    (the only one of a plain run); ``trials`` lists every trial of a comparison.
    """
    metrics = summarize(trace)
    trials = [
        {
            "estimator": s.estimator.name,
            "gain_K": None if np.isnan(trace.gain[k]) else float(trace.gain[k]),
            "metrics": metrics[k],
        }
        for k, s in enumerate(trace.scenarios)
    ]
    first = trace.scenarios[0]
    return {
        "scenario": first.name,
        **trials[0],
        "seed": first.seed,
        "duration_s": trace.duration_s,
        "wall_time_s": trace.wall_time_s,
        "realtime_factor": trace.realtime_factor,
        "trials": trials,
        "failed_trials": [
            {**f.to_dict(), "estimator": trace.scenarios[f.trial].estimator.name}
            for f in trace.failures
        ],
        "versions": {"mhi_mujoco": __version__, "mujoco": mujoco.__version__},
        "resolved_scenario": first.to_dict(),
    }


def _fmt(value: float | None, scale: float = 1.0, digits: int = 3) -> str:
    return "n/a" if value is None else f"{value * scale:.{digits}f}"


_COMPARED = (
    ("force_jump_max_n", "largest force jump [N]", 1.0),
    ("vibration_rms_n", "vibration 20-500 Hz [N rms]", 1.0),
    ("vibration_above_100hz_rms_n", "vibration above 100 Hz [N rms]", 1.0),
    ("force_max_n", "largest force [N]", 1.0),
    ("penetration_max_m", "largest penetration [mm]", 1e3),
    ("estimate_error_max_m", "estimate error max [mm]", 1e3),
    ("estimate_error_rms_m", "estimate error rms [mm]", 1e3),
)


def format_comparison(summary: dict[str, Any]) -> str:
    """The trials of a comparison side by side."""
    trials = summary["trials"]
    names = [t["estimator"] + (f" K={t['gain_K']:.4f}" if t["gain_K"] else "") for t in trials]
    width = max(14, *(len(n) for n in names))
    first = trials[0]["metrics"]
    lines = [
        f"{summary['scenario']}: {len(trials)} trials, seed {summary['seed']}, "
        f"{summary['duration_s']:.2f} s simulated at {summary['realtime_factor']:.1f}x real time",
        f"  {'':<32}" + "".join(f"{n:>{width + 2}}" for n in names),
    ]
    for key, title, scale in _COMPARED:
        cells = "".join(f"{_fmt(t['metrics'][key], scale):>{width + 2}}" for t in trials)
        lines.append(f"  {title:<32}{cells}")
    lines.append(
        f"  {'bound VM·TM (+ quantization) [mm]':<32}"
        f"{_fmt(first['estimate_error_bound_m'], 1e3):>{width + 2}}"
        f" (+ {_fmt(first['estimate_error_quantization_m'], 1e3)})"
    )
    return "\n".join(lines)


def format_summary(summary: dict[str, Any]) -> str:
    """A short, readable rendering of a run's summary."""
    if len(summary["trials"]) > 1:
        return format_comparison(summary)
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


def run_scenarios(
    scenarios: Sequence[Scenario],
    out: Path,
    force: bool,
    nthread: int = 0,
    scene: SceneCfg | None = None,
) -> dict[str, Any]:
    """Simulate the trials as one batch; write ``summary.json`` and ``run.rrd`` into ``out``.

    Args:
      scenarios: one per trial (one for a plain run, one per estimator to compare).
      out: output folder; created if missing, and removed again on failure if so.
      force: replace results already in ``out``.
      nthread: batch threads (0: all cores).
      scene: how the recording's 3D scene is drawn.
    """
    scene = scene or SceneCfg()
    created = prepare_folder(out, (SUMMARY_FILE, RECORDING_FILE), force)
    try:
        trace = simulate(
            scenarios,
            nthread=nthread,
            progress=sys.stderr.isatty(),
            display_rate_hz=scene.display_rate_hz,
        )
        summary = run_summary(trace)
        write_all(
            {
                out / RECORDING_FILE: lambda path: write_recording(trace, path, scene=scene),
                out / SUMMARY_FILE: json_writer(summary),
            }
        )
    except BaseException:
        if created and not any(out.iterdir()):
            out.rmdir()
        raise
    return summary


def _run(args: argparse.Namespace) -> int:
    scenarios = resolve_run_scenarios(args)
    for scenario in scenarios:
        trial_gain(scenario)  # an impossible K fails here, before any output is touched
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
    print(
        f"  wrote {out / SUMMARY_FILE} and {recording} in {time.perf_counter() - started:.1f} s;"
        f" view with: rerun {recording}"
    )
    failed = _report_failures(summary["failed_trials"], len(scenarios))
    if args.spawn:
        spawn(recording)
    elif args.serve:
        return serve(recording) or failed
    return failed


EXPERIMENT_FILES = ("results.json", "trials.csv", "thresholds.png", "experiment.rrd")


def _experiment(args: argparse.Namespace) -> int:
    from mhi_mujoco.experiment import load_experiment

    cfg = load_experiment(args.protocol, args.overrides)
    out = args.out if args.out is not None else Path("out") / cfg.name
    started = time.perf_counter()
    summary = run_experiment_files(
        cfg, out, args.force, args.nthread, args.measure_floor, args.resume
    )
    print(format_experiment(summary))
    failed = _report_failures(summary["failed_trials"], summary["trials"])
    print(
        f"  wrote {', '.join(str(out / n) for n in EXPERIMENT_FILES)} "
        f"in {time.perf_counter() - started:.1f} s"
    )
    return failed


PARTIAL = ".partial"  # finished chunks of an experiment still running or interrupted


def _checkpoint(cfg, out: Path, force: bool, resume: bool) -> Path:
    """The checkpoint folder of an experiment in ``out``, checked against ``cfg``."""
    from mhi_mujoco.experiment import resolved_dict

    partial = out / PARTIAL
    identity = json.loads(json.dumps(resolved_dict(cfg)))
    if partial.exists():
        if resume:
            try:
                saved = json.loads((partial / "experiment.json").read_text())
            except (OSError, ValueError):
                raise OutputError(
                    f"--resume: {partial} is not a readable checkpoint; pass --force to start over"
                ) from None
            if saved != identity:
                raise OutputError(
                    f"--resume: the run in {out} was made with another "
                    "experiment configuration; pass --force to start over"
                )
            return partial
        if not force:
            raise OutputError(
                f"--out {out}: holds an interrupted run; pass --resume to "
                "continue it or --force to start over"
            )
        shutil.rmtree(partial)
    elif resume:
        raise OutputError(f"--resume: {out} holds no interrupted run to continue")
    partial.mkdir(parents=True)
    write_all({partial / "experiment.json": json_writer(identity)})
    return partial


def run_experiment_files(
    cfg,
    out: Path,
    force: bool,
    nthread: int = 0,
    measure_floor: bool = False,
    resume: bool = False,
) -> dict[str, Any]:
    """Run an experiment and write its four files into ``out``, all or none.

    Finished chunks are kept in ``out/.partial`` while it runs, so that an interrupted
    run can be continued with ``resume``; the folder goes once the results are written.
    """
    from mhi_mujoco.experiment import (
        TRIAL_COLUMNS,
        run_experiment,
        summarize_experiment,
        trial_rows,
    )
    from mhi_mujoco.figures import thresholds_figure
    from mhi_mujoco.recording.experiment import write_experiment_recording

    created = prepare_folder(out, EXPERIMENT_FILES, force or resume)
    checkpoint = _checkpoint(cfg, out, force, resume)
    tty = sys.stderr.isatty()

    def on_chunk(done: int, total: int) -> None:
        if not tty:
            print(f"  {done} of {total} trials simulated", file=sys.stderr, flush=True)

    try:
        result = run_experiment(
            cfg,
            nthread=nthread,
            progress=tty,
            measure_floor=measure_floor,
            on_chunk=on_chunk,
            checkpoint=checkpoint,
        )
        summary = summarize_experiment(result)

        def write_csv(path: Path) -> None:
            with path.open("w", newline="", encoding="utf-8") as handle:
                writer = csv.DictWriter(handle, fieldnames=TRIAL_COLUMNS)
                writer.writeheader()
                writer.writerows(trial_rows(result))

        write_all(
            {
                out / "results.json": json_writer(summary),
                out / "trials.csv": write_csv,
                out / "thresholds.png": lambda path: thresholds_figure(result, summary, path),
                out / "experiment.rrd": lambda path: write_experiment_recording(
                    result, result.recorded_subjects, path
                ),
            }
        )
        shutil.rmtree(checkpoint)
    except BaseException:
        if created and not any(out.iterdir()):
            out.rmdir()
        raise
    return summary


def format_experiment(summary: dict[str, Any]) -> str:
    """The thresholds side by side with the paper's Table 2."""
    ours, paper = summary["thresholds_n_per_mm"], summary["paper"]
    names = {"raw": "without smoothing (raw)", "smoother": "with smoothing (smoother)"}

    def cell(d: dict | None) -> str:
        if not d or d.get("mean") is None:
            return "n/a"
        sem = d.get("sem")
        return f"{d['mean']:.3f} ± {sem:.3f}" if sem is not None else f"{d['mean']:.3f}"

    lines = [
        f"{summary['experiment']}: {summary['trials']} trials",
        f"  {'STIFFNESS THRESHOLDS [N/mm]':<30}{'this simulation':>18}{'paper (Table 2)':>18}",
    ]
    for condition, d in ours.items():
        lines.append(
            f"  {names.get(condition, condition):<30}{cell(d):>18}{cell(paper.get(condition)):>18}"
        )
    if summary["ratio"] is not None:
        lines.append(
            f"  {'ratio with / without':<30}{summary['ratio']:>18.2f}{paper['ratio']:>18.2f}"
        )
    paired = summary["paired"]
    if paired:
        lines.append(
            f"  paired, {paired['subjects_compared']} subjects: smoother − raw = "
            f"{paired['mean_difference']:.3f} ± {paired['sem_difference'] or 0:.3f} N/mm, "
            f"{paired['subjects_smoother_at_least_raw']} at least as high; Wilcoxon "
            f"signed-rank W+ = {paired['statistic_w_plus']:g} (n = {paired['n']}), "
            f"p = {paired['p_value']:.2g}"
        )
    for condition, d in ours.items():
        cases = ", ".join(f"{len(v)} {k.replace('_', ' ')}" for k, v in d["edge_cases"].items())
        if cases:
            lines.append(f"  edge cases, {condition}: {cases}")
    cal = summary["calibration"]
    lines.append(
        f"  calibration: annoyance level {cal['value'] * 1e3:.2f} mN, "
        + ("fitted on raw only" if cal["fitted"] else "given")
    )
    others = summary.get("other_detectors") or {}
    if others:
        lines.append(
            "  ratio with other detector measures (each fitted on raw): "
            + ", ".join(
                f"{k} {v['ratio']:.2f}" for k, v in others.items() if v["ratio"] is not None
            )
        )
    if summary["failed_trials"]:
        lines.append(
            f"  FAILED TRIALS: {len(summary['failed_trials'])} (their subjects have no "
            "threshold in that condition; see failed_trials in results.json)"
        )
    timing = f"  simulated in {summary['wall_time_s']:.1f} s"
    if summary["floor_wall_time_s"]:
        timing += (
            f"; bare-physics floor {summary['floor_wall_time_s']:.1f} s, closed-loop "
            f"overhead {100 * summary['overhead_vs_floor']:.0f}%"
        )
    lines.append(timing)
    return "\n".join(lines)


def _numbers(option: str, value: str, kind: type, minimum: float) -> tuple:
    try:
        numbers = tuple(kind(v) for v in value.split(","))
    except ValueError:
        raise ScenarioError(f"--{option} {value!r}: expected comma-separated numbers") from None
    if not numbers or any(not (n >= minimum) for n in numbers):
        raise ScenarioError(f"--{option} {value!r}: every value must be >= {minimum:g}")
    return numbers


def _bench(args: argparse.Namespace) -> int:
    from mhi_mujoco.bench import BenchCfg, format_bench, run_bench

    cfg = BenchCfg(
        sizes=_numbers("sizes", args.sizes, int, 1),
        threads=_numbers("threads", args.threads, int, 0),
        durations_s=_numbers("duration", args.duration, float, 1e-3),
    )
    if args.json is not None:
        prepare_folder(args.json.parent, (), force=True)  # fail before the run, not after
    report = run_bench(cfg, progress=lambda line: print(line, file=sys.stderr, flush=True))
    print(format_bench(report))
    if args.json is not None:
        write_all({args.json: json_writer(report)})
        print(f"wrote {args.json}")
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
            print(f"{path.stem:<14} {line}")
            found = True
    if not found:
        raise ScenarioError("no bundled scenarios found")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    command = {
        "run": _run,
        "experiment": _experiment,
        "bench": _bench,
        "gain": _gain,
        "list": _list,
    }[args.command]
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
