"""``mhi-mujoco bench`` and ``convergence``: speed against the bare physics, and the
physics step against the exact theory."""

from __future__ import annotations

import argparse
import sys

from mhi_mujoco.cli.common import compile_notice, dry_run
from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.outputs.files import json_writer, prepare_folder, write_all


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


def bench_command(args: argparse.Namespace) -> int:
    from mhi_mujoco.studies.bench import BenchCfg, format_bench, run_bench

    cfg = BenchCfg(
        sizes=_numbers("sizes", args.sizes, int, 1),
        threads=_numbers("threads", args.threads, int, 0),
        durations_s=_numbers("duration", args.duration, float, 1e-3),
        repeat=_repeat(args.repeat),
    )
    if args.dry_run:
        cases = len(cfg.sizes) * len(cfg.threads) * len(cfg.durations_s)
        what = f"bench: {cases} case(s), {cfg.repeat} time(s) each"
        return dry_run(args, what, None if args.json is None else args.json.parent, ())
    if args.json is not None:
        prepare_folder(args.json.parent, (), force=True)  # fail before the run, not after
    compile_notice()
    report = run_bench(cfg, progress=lambda line: print(line, file=sys.stderr, flush=True))
    print(format_bench(report))
    if args.json is not None:
        write_all({args.json: json_writer(report)})
        print(f"wrote {args.json}")
    return 0


def convergence_command(args: argparse.Namespace) -> int:
    from mhi_mujoco.studies.convergence import (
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
    if args.dry_run:
        what = f"convergence: {len(settings)} physics settings, {args.seeds} seed(s)"
        return dry_run(args, what, args.out, CONVERGENCE_FILES)
    prepare_folder(args.out, CONVERGENCE_FILES, args.force)  # fail before the run, not after
    report = run_convergence(cfg, progress=lambda line: print(line, file=sys.stderr, flush=True))
    print(format_convergence(report))
    paths = [args.out / name for name in CONVERGENCE_FILES]
    write_all(
        {
            paths[0]: json_writer(report),
            paths[1]: lambda path: convergence_csv(report, path),
            paths[2]: lambda path: convergence_figure(report, path),
        },
        folder=args.out,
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
