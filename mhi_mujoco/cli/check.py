"""``mhi-mujoco check BASELINE.json``: a fresh run against a pinned baseline
(:mod:`mhi_mujoco.studies.baseline`); ``--pin SCENARIO`` writes one, ``--update``
re-pins it."""

from __future__ import annotations

import argparse

from mhi_mujoco.cli.run import estimator_names, run_measures
from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.outputs.files import json_writer, write_all
from mhi_mujoco.studies.baseline import (
    DEFAULT_METRICS,
    BaselineCfg,
    BaselineError,
    load,
    pin,
)
from mhi_mujoco.studies.baseline import check as check_baseline


def check_command(args: argparse.Namespace) -> int:
    if args.pin is not None and args.update:
        raise ScenarioError("--pin and --update: give one (--update re-pins from the file)")
    if args.pin is None and not args.update:
        return _check(args)
    if args.update:
        cfg, _ = load(args.baseline)
    else:
        if args.baseline.exists() and not args.force:
            raise ScenarioError(
                f"{args.baseline} exists; check against it without --pin, or replace it "
                "with --force"
            )
        cfg = _cfg(args)
    data = pin(cfg, args.nthread)
    write_all({args.baseline: json_writer(data)})
    trials = data["trials"]
    print(
        f"pinned {sum(len(v) for v in trials.values())} numbers of {len(trials)} trial(s) of "
        f"{cfg.scenario} over {len(cfg.seeds)} seeds in {args.baseline}"
    )
    for trial, numbers in trials.items():
        for name, number in numbers.items():
            mean, sd, tolerance = number["mean"], number["sd"], number["tolerance"]
            text = "undefined" if mean is None else f"{mean:.6g} ± {sd:.2g} (± {tolerance:.2g})"
            print(f"  {trial:<16} {name:<24} {text}")
    return 0


def _check(args: argparse.Namespace) -> int:
    changes, table = check_baseline(args.baseline, args.nthread)
    print(table)
    moved = [c for c in changes if c.moved]
    if moved:
        raise BaselineError(
            f"{len(moved)} of {len(changes)} headline numbers of {args.baseline} moved beyond "
            f"their tolerance: {', '.join(f'{c.trial} {c.metric}' for c in moved)}"
        )
    print(f"{len(changes)} headline numbers within their tolerance of {args.baseline}")
    return 0


def _cfg(args: argparse.Namespace) -> BaselineCfg:
    """The baseline ``--pin`` and its options describe (a bad scenario, override or metric
    name fails on the first seed, before anything is written)."""
    if args.seeds < 2:
        raise ScenarioError(f"--seeds {args.seeds}: at least 2 (the tolerance is their spread)")
    measures = run_measures(args.measure)
    metrics = tuple(args.metric) or (*DEFAULT_METRICS, *measures)
    return BaselineCfg(
        scenario=args.pin,
        overrides=tuple(args.overrides),
        estimators=tuple(estimator_names(args.estimator)) if args.estimator else (),
        measures=measures,
        metrics=metrics,
        seeds=tuple(range(args.seeds)),
    )
