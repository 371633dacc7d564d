"""Rerun the commands behind the study pages and rewrite their data files.

    python docs/regenerate.py                      # every study (about an hour and a half)
    python docs/regenerate.py --only table2,environments
    python docs/regenerate.py --scratch DIR --reuse   # keep outputs already in DIR
    python docs/regenerate.py --scratch DIR --reuse --no-run   # only rewrite the data files

Each study of ``docs/studies/`` reads its numbers from ``docs/data/<name>.json``
(through the tokens that ``docs/hooks/study_numbers.py`` resolves). This script runs the
study's commands (``python -m mhi_mujoco ...``, one at a time) into a scratch folder,
reads the files they wrote, and writes the data file: what the pages read, copied from
those files (a few summaries over seeds are computed here and say so), and a
``_provenance`` table with the commands (``mhi-mujoco ...``, the scratch folder written
``OUT``), the package's version and commit, the versions it ran with, when, and each
command's wall time and captured output.

``--reuse`` takes a command's outputs from the scratch folder when its output file and
its captured standard output (``<step>.stdout``) are already there, instead of running
it again; the wall time is then read from ``<step>.wall_s`` where present.
"""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import json
import math
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "docs" / "data"
SEEDS = (0, 1, 2, 3, 4)


@dataclass(frozen=True)
class Step:
    """One command: ``mhi-mujoco <args>``, with ``{out}`` the scratch folder."""

    id: str
    args: str
    output: str  # the file (relative to the scratch folder) that shows it has run


@dataclass(frozen=True)
class Study:
    name: str
    steps: tuple[Step, ...]
    extract: Callable[[Path, dict[str, str]], dict[str, Any]]
    notes: tuple[str, ...] = field(default=())


# --- reading what the commands wrote ------------------------------------------------


def _json(path: Path) -> Any:
    return json.loads(path.read_text(encoding="utf-8"))


def _csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def _clean(value: Any) -> Any:
    """JSON without NaN or infinity (written as null)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    return value


def _median_range(values: list[float]) -> dict[str, float]:
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


# --- the studies ----------------------------------------------------------------------


def _table2(out: Path, stdout: dict[str, str]) -> dict[str, Any]:
    data: dict[str, Any] = {"derived": {}}
    for step, folder in (("paper_table2", "table2"), ("paper_table2_taps", "table2_taps")):
        data[step] = _json(out / folder / "results.json")
        # the spread of the subjects' true 50 % points, in ln units (sample sd)
        midpoints = data[step]["noise_free"]["true_midpoints"]["conditions"]
        data["derived"][step] = {
            "true_midpoints_sd_ln": {
                c: statistics.stdev(math.log(v) for v in midpoints[c]["per_subject"])
                for c in ("raw", "smoother")
            }
        }
    data["gain"] = {"K": float(stdout["gain"].split()[0])}
    # the first-order filter's corner at TH = 1 ms: -ln(1 - K) / (2 pi TH)
    data["gain"]["corner_hz"] = -math.log(1.0 - data["gain"]["K"]) / (2 * math.pi * 1e-3)
    data["coverage"] = _json(out / "coverage" / "coverage.json")
    return data


def _stability(out: Path, stdout: dict[str, str]) -> dict[str, Any]:
    data: dict[str, Any] = {}
    for name in ("zwidth_exact", "quantization", "zwidth_onset", "zwidth"):
        data[name] = _json(out / name / "sweep.json")
    data["convergence"] = _json(out / "convergence" / "convergence.json")
    return data


def _tour(folder: Path, estimators: tuple[str, ...]) -> dict[str, Any]:
    """Per estimator, the tour metrics of each seed's summary.json and their medians."""
    runs = [_json(folder / f"seed{s}" / "summary.json") for s in SEEDS]
    per: dict[str, dict[str, list]] = {}
    for run in runs:
        for trial in run["trials"]:
            est = trial["estimator"]
            if est not in estimators:
                continue
            metrics = {**trial.get("metrics", {}), **trial.get("tour", {})}
            for key, value in metrics.items():
                if isinstance(value, int | float) and not isinstance(value, bool):
                    per.setdefault(est, {}).setdefault(key, []).append(value)
    return {
        est: {
            key: {**_median_range(values), "seeds": values}
            for key, values in table.items()
            if len(values) == len(SEEDS)
        }
        for est, table in per.items()
    }


def _environments(out: Path, stdout: dict[str, str]) -> dict[str, Any]:
    room = _tour(out / "room_tour", ("raw", "smoother", "fusion"))
    room["fusion_latency_ignored"] = _tour(out / "room_tour_ignore", ("fusion",))["fusion"]
    return {
        "seeds": list(SEEDS),
        "summary": "median, min and max over the seeds, computed by docs/regenerate.py",
        "room_tour": room,
        "corridor_tour": _tour(out / "corridor_tour", ("raw", "smoother", "fusion")),
    }


def _performance(out: Path, stdout: dict[str, str]) -> dict[str, Any]:
    return {"bench": _json(out / "bench" / "bench.json")}


def _tour_steps(name: str, flags: str, folder: str) -> tuple[Step, ...]:
    return tuple(
        Step(
            f"{folder}_s{s}",
            f"run {name} {flags} --seed {s} --out {{out}}/{folder}/seed{s}",
            f"{folder}/seed{s}/summary.json",
        )
        for s in SEEDS
    )


STUDIES = {
    s.name: s
    for s in (
        Study(
            "table2",
            (
                Step("gain", "gain", ""),
                Step(
                    "paper_table2",
                    "experiment paper_table2 --out {out}/table2",
                    "table2/results.json",
                ),
                Step(
                    "paper_table2_taps",
                    "experiment paper_table2_taps --out {out}/table2_taps",
                    "table2_taps/results.json",
                ),
                Step(
                    "population_coverage",
                    "sweep population_coverage --out {out}/coverage",
                    "coverage/coverage.json",
                ),
            ),
            _table2,
        ),
        Study(
            "stability",
            (
                Step(
                    "convergence",
                    "convergence --out {out}/convergence",
                    "convergence/convergence.json",
                ),
                Step(
                    "zwidth_exact",
                    "sweep zwidth_exact --out {out}/zwidth_exact",
                    "zwidth_exact/sweep.json",
                ),
                Step("zwidth", "sweep zwidth --out {out}/zwidth", "zwidth/sweep.json"),
                Step(
                    "quantization",
                    "sweep quantization --out {out}/quantization",
                    "quantization/sweep.json",
                ),
                Step(
                    "zwidth_onset",
                    "sweep zwidth_onset --out {out}/zwidth_onset",
                    "zwidth_onset/sweep.json",
                ),
            ),
            _stability,
        ),
        Study(
            "environments",
            (
                *_tour_steps("room_tour", "--estimator raw,smoother,fusion", "room_tour"),
                *_tour_steps(
                    "room_tour",
                    "--estimator fusion --set estimator.fusion.latency=ignore",
                    "room_tour_ignore",
                ),
                *_tour_steps("corridor_tour", "--estimator raw,smoother,fusion", "corridor_tour"),
            ),
            _environments,
        ),
        Study(
            "performance",
            (Step("bench", "bench --repeat 3 --json {out}/bench/bench.json", "bench/bench.json"),),
            _performance,
        ),
    )
}


# --- running -----------------------------------------------------------------------


def _git(*args: str) -> str:
    try:
        done = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return done.stdout.strip()


def _versions() -> dict[str, str]:
    done = subprocess.run(
        [
            sys.executable,
            "-c",
            "import json; from mhi_mujoco.core.versions import versions;"
            " print(json.dumps(versions('scipy', 'numba')))",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(done.stdout)


def run_step(step: Step, scratch: Path, reuse: bool, run: bool = True) -> tuple[str, float | None]:
    """Run one command (or reuse its outputs); its standard output and wall time [s]."""
    captured = scratch / f"{step.id}.stdout"
    timing = scratch / f"{step.id}.wall_s"
    done = captured.is_file() and (not step.output or (scratch / step.output).is_file())
    if reuse and done:
        wall = float(timing.read_text()) if timing.is_file() else None
        return captured.read_text(encoding="utf-8"), wall
    if not run:
        raise SystemExit(f"regenerate: {step.id}: no outputs in {scratch} (--no-run)")
    argv = [sys.executable, "-m", "mhi_mujoco", *shlex.split(step.args.format(out=scratch))]
    if step.args.split()[0] in ("run", "experiment", "sweep", "convergence"):
        argv.append("--force")
    print(f"regenerate: mhi-mujoco {step.args.format(out='OUT')}", file=sys.stderr, flush=True)
    started = time.perf_counter()
    result = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - started
    # exit status 3: written, some trials failed (listed in the files); anything else fails
    if result.returncode not in (0, 3):
        raise SystemExit(
            f"regenerate: {step.id} exited {result.returncode}:\n{result.stderr[-2000:]}"
        )
    captured.write_text(result.stdout, encoding="utf-8")
    timing.write_text(f"{wall:.1f}\n")
    return result.stdout, wall


def regenerate(study: Study, scratch: Path, reuse: bool, run: bool = True) -> Path:
    """Run a study's commands and write ``docs/data/<study>.json``."""
    stdout: dict[str, str] = {}
    walls: dict[str, float | None] = {}
    for step in study.steps:
        stdout[step.id], walls[step.id] = run_step(step, scratch, reuse, run)
    data = _clean(study.extract(scratch, stdout))
    # what each command printed, its scratch folder written as "out"
    data["stdout"] = {
        k: v.replace(str(scratch.resolve()), "out").replace(str(scratch), "out").rstrip("\n")
        for k, v in stdout.items()
    }
    data["_provenance"] = {
        "study": study.name,
        "written_by": "docs/regenerate.py",
        "commands": [f"mhi-mujoco {s.args.format(out='OUT')}" for s in study.steps],
        "out": "OUT is a scratch folder",
        "version": _versions(),
        "commit": _git("rev-parse", "HEAD"),
        "dirty": bool(_git("status", "--porcelain", "--untracked-files=no", "--", "mhi_mujoco")),
        "written": dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "wall_s": walls,
        "timings": "wall times of the commands on the machine that ran them; they hold only "
        "for an idle machine",
    }
    DATA.mkdir(parents=True, exist_ok=True)
    path = DATA / f"{study.name}.json"
    path.write_text(json.dumps(data, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", help=f"comma-separated studies of {sorted(STUDIES)}")
    parser.add_argument("--scratch", type=Path, help="folder for the commands' outputs")
    parser.add_argument("--reuse", action="store_true", help="keep outputs already in --scratch")
    parser.add_argument(
        "--no-run", action="store_true", help="with --reuse: fail rather than run a command"
    )
    args = parser.parse_args(argv)
    names = sorted(STUDIES) if args.only is None else args.only.split(",")
    unknown = [n for n in names if n not in STUDIES]
    if unknown:
        parser.error(f"unknown studies {unknown}; available: {sorted(STUDIES)}")
    scratch = args.scratch or Path(tempfile.mkdtemp(prefix="mhi-studies-"))
    scratch.mkdir(parents=True, exist_ok=True)
    for name in names:
        print(f"wrote {regenerate(STUDIES[name], scratch, args.reuse, not args.no_run).relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
