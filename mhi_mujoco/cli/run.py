"""``mhi-mujoco run``: a scenario, or several estimators side by side, into
``summary.json`` and ``run.rrd``."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from mhi_mujoco.cli.common import compile_notice, dry_run, report_failures
from mhi_mujoco.core.errors import MhiError, ScenarioError
from mhi_mujoco.core.files import read_toml
from mhi_mujoco.core.resources import find
from mhi_mujoco.estimators.bank import check_estimators
from mhi_mujoco.estimators.registry import builtin_estimators, registered_estimators
from mhi_mujoco.loop.scenario import Scenario, load_scenario
from mhi_mujoco.outputs.recording.scene import SceneCfg
from mhi_mujoco.outputs.viewer import check_can_spawn, serve, spawn, viewer_executable
from mhi_mujoco.studies.run import RECORDING_FILE, format_summary, run_files, run_scenarios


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


def run_measures(options: list[str]) -> tuple[str, ...]:
    """The measures of ``--measure`` (each option a name or a comma-separated list),
    checked before any trial runs."""
    from mhi_mujoco.analysis.leaderboard import summary_measures

    names = [name.strip() for option in options for name in option.split(",")]
    return summary_measures(names, field="--measure")


def resolve_run_scenarios(args: argparse.Namespace) -> list[Scenario]:
    """The trials of ``run``: the scenario with ``--set`` and ``--seed`` applied, once per
    estimator of ``--estimator`` (or with its own estimator)."""
    overrides = list(args.overrides)
    if args.seed is not None:
        overrides.append(f"seed={args.seed}")
    scenario = load_scenario(args.scenario, overrides)
    path = find("scenario", args.scenario)
    if not read_toml(path):
        print(
            f"mhi-mujoco: note: {path} is empty: running the default scenario"
            + (" with the --set/--seed overrides" if overrides else ""),
            file=sys.stderr,
        )
    renderers = (
        [scenario]
        if args.renderer is None
        else [scenario.with_renderer(name) for name in renderer_names(args.renderer)]
    )
    if args.estimator is None:
        return renderers
    if args.estimator.strip() == "all":
        return [trial for s in renderers for trial in _every_estimator(s)]
    names = estimator_names(args.estimator)
    return [s.with_estimator(name) for s in renderers for name in names]


def renderer_names(option: str) -> list[str]:
    """Split ``--renderer wall,proxy`` into names, rejecting unknown and repeated ones."""
    from mhi_mujoco.rendering.base import RENDERERS

    names = [name.strip() for name in option.split(",")]
    for name in names:
        RENDERERS.require("--renderer", name)
    if len(set(names)) != len(names):
        raise ScenarioError(f"--renderer {option!r}: each renderer may appear once")
    return names


def _every_estimator(scenario: Scenario) -> list[Scenario]:
    """``--estimator all``: the scenario once per registered estimator; an installed
    plug-in that cannot be loaded or built is skipped with a warning naming it (a
    built-in's failure is an error)."""
    trials = []
    for name in registered_estimators():
        try:
            trial = scenario.with_estimator(name)
            check_estimators([trial])
        except MhiError as error:
            if name in builtin_estimators():
                raise
            print(f"mhi-mujoco: warning: --estimator all skips {name!r}: {error}", file=sys.stderr)
            continue
        trials.append(trial)
    return trials


def run_command(args: argparse.Namespace) -> int:
    scenarios = resolve_run_scenarios(args)
    check_estimators(scenarios)  # an impossible K fails here, before any output is touched
    measures = run_measures(args.measure)
    first = scenarios[0]
    find("model", first.model, first.source_dir, field="model")  # a missing model too
    scene = SceneCfg(display_rate_hz=args.display_rate)
    if args.spawn:
        check_can_spawn()
    elif args.serve:
        viewer_executable()
    out = args.out if args.out is not None else Path("out") / scenarios[0].name
    names = run_files(len(scenarios), bool(scenarios[0].environment.file))
    if args.dry_run:
        what = f"{scenarios[0].name}: {len(scenarios)} trial(s) in one batch"
        return dry_run(args, what, out, names)
    compiling = compile_notice(environment=bool(scenarios[0].environment.file))
    started = time.perf_counter()
    summary = run_scenarios(scenarios, out, args.force, args.nthread, scene, measures)
    recording = out / RECORDING_FILE
    print(format_summary(summary))
    if compiling:
        print("  (the real-time factor includes compiling the kernels: later runs are faster)")
    written = [
        out / name for name in run_files(len(scenarios), bool(scenarios[0].environment.file))
    ]
    print(
        f"  wrote {', '.join(map(str, written))} in {time.perf_counter() - started:.1f} s;"
        f" view with: rerun {recording}"
    )
    failed = report_failures([f.to_dict() for f in summary.failures], len(scenarios))
    if args.spawn:
        spawn(recording)
    elif args.serve:
        return serve(recording) or failed
    return failed
