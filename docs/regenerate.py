"""Rerun the commands behind the study pages and rewrite their data files.

    python docs/regenerate.py                      # every study (most of an hour)
    python docs/regenerate.py --only table2,environments
    python docs/regenerate.py --scratch DIR --reuse   # keep outputs already in DIR
    python docs/regenerate.py --scratch DIR --reuse --no-run   # only rewrite the data files
    python docs/regenerate.py --pages              # only render the pages (runs nothing)

Each study of ``docs/studies/`` reads its numbers from ``docs/data/<name>.json``
(through the tokens of its template, ``docs/templates/studies/``, that
``docs/render_pages.py`` resolves). This script runs the
study's commands (``python -m mhi_mujoco ...``, one at a time) into a scratch folder,
reads the files they wrote, and writes the data file: what the pages read, copied from
those files (a few summaries over seeds are computed here and say so), and a
``_provenance`` table with the commands (``mhi-mujoco ...``, the scratch folder written
``OUT``), the package's version and commit, the versions it ran with, when, and each
command's wall time and captured output. Then it renders the study pages again from
their templates and the data files (``docs/render_pages.py``).

``--reuse`` takes a command's outputs from the scratch folder when its output file and
its captured standard output (``<step>.stdout``) are already there, instead of running
it again; the wall time is then read from ``<step>.wall_s`` where present.
"""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import importlib.util
import json
import math
import re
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
SEEDS = (0, 1, 2)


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
    data["paper_table2_matched"] = matched = _json(out / "table2_matched" / "results.json")
    errors = [(matched["thresholds_n_per_mm"][c], matched["paper"][c]) for c in ("raw", "smoother")]
    data["derived"]["matched"] = {
        "mean_error_max": max(abs(o["mean"] / p["mean"] - 1) for o, p in errors),
        "sem_factor_max": max(max(o["sem"] / p["sem"], p["sem"] / o["sem"]) for o, p in errors),
        "computed": "the largest relative error of the two means and the largest factor "
        "between the two s.e.m.s and the paper's, by docs/regenerate.py",
    }
    data["gain"] = {"K": float(stdout["gain"].split()[0])}
    # the first-order filter's corner at TH = 1 ms: -ln(1 - K) / (2 pi TH)
    data["gain"]["corner_hz"] = -math.log(1.0 - data["gain"]["K"]) / (2 * math.pi * 1e-3)
    data["coverage"] = _json(out / "coverage" / "coverage.json")
    data["replication"] = _json(out / "replication" / "replication.json")
    data["prior"] = _json(out / "prior" / "prior.json")
    cases = data["coverage"]["cases"]
    ratio = [c["ratio"]["share"] for c in cases]
    means = [c["means"][k]["share"] for c in cases for k in ("raw", "smoother")]
    data["derived"]["coverage"] = {
        "ratio_share": {"min": min(ratio), "max": max(ratio)},
        "means_share": {"min": min(means), "max": max(means)},
        "cases": len(cases),
    }
    return data


# The seeds of the predictive's calibration check: fresh panels, none of them the bundled
# experiment's 2009, chosen before any was run.
CALIBRATION_SEEDS = tuple(range(10, 30))


def _binomial_interval(k: int, n: int, z: float = 1.96) -> dict[str, float]:
    """Wilson's 95 % interval of a share k/n."""
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return {"share": p, "low": centre - half, "high": centre + half}


def _table2_calibration(out: Path, stdout: dict[str, str]) -> dict[str, Any]:
    """Each fresh seed's rule ratio against its own re-drawn panels: where the run falls."""
    del stdout
    runs = []
    for seed in CALIBRATION_SEEDS:
        ratio = _json(out / f"seed_{seed}" / "results.json")["panel_predictive"]
        q = ratio["quantities"]["ratio"]
        runs.append(
            {
                "seed": seed, "n_panels": ratio["n_panels"], "run": q["run"],
                "median": q["median"], "p5": q["p5"], "p95": q["p95"],
                "run_percentile": q["run_percentile"],
            }
        )  # fmt: skip
    inside = sum(r["p5"] <= r["run"] <= r["p95"] for r in runs)
    percentiles = [r["run_percentile"] for r in runs]
    return {
        "runs": runs,
        "n_seeds": len(runs),
        "inside_90": inside,
        "outside_90": len(runs) - inside,
        "coverage_90": _binomial_interval(inside, len(runs)),
        "percentile_median": statistics.median(percentiles),
        "run_ratio": _median_range([r["run"] for r in runs]),
        "computed": "per seed, the run's rule ratio against the 5-95 % range of its own 100 "
        "re-drawn panels; coverage with Wilson's 95 % interval, by docs/regenerate.py",
    }


def _slug(value: Any) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", str(value)).strip("_")


def _cell(row: dict[str, Any]) -> str:
    """A boundary as the tables print it: the growth rate's root (95 % interval), a
    bracket's geometric mean marked ᵇ, beyond the grid < or >; ⁿ for a pocket."""
    fit = row["fit"]
    if fit == "above_grid":
        text = f"> {row['boundary_low']:g}"
    elif fit == "below_grid":
        text = f"< {row['boundary_high']:g}"
    elif row["boundary"] is None:
        text = "—"
    else:
        low, high = row["boundary_low"], row["boundary_high"]
        text = (
            f"{row['boundary']:#.3g} ({'open' if low is None else format(low, '#.3g')}–"
            f"{'open' if high is None else format(high, '#.3g')})"
        )
        text += " ᵇ" if fit == "bracket" else ""
    return text + (" ⁿ" if row.get("non_monotone") else "")


def _boundaries(sweep: dict[str, Any]) -> dict[str, Any]:
    """The Z-width rows of a sweep.json, keyed label → estimator → B<virtual damping N·s/m>."""
    out: dict[str, Any] = {}
    for row in sweep["zwidth"]["rows"]:
        parts = [_slug(row[k]) for k in sorted(row) if k.startswith("label.")]
        if "estimator.name" in row:
            parts.append(row["estimator.name"])
        parts.append(f"B{row['wall.damping_n_s_per_mm'] * 1000:g}")
        node = out
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = {k: v for k, v in row.items() if k != "votes"} | {"cell": _cell(row)}
    return out


def _design_gain(adaptive: dict[str, Any], grid: dict[str, Any]) -> dict[str, Any]:
    """The adaptive design against the grid on one study: trials, and per boundary the
    intervals' widths and their ratio, with the median ratio over the boundaries both
    bound (computed by docs/regenerate.py)."""

    def width(row: dict[str, Any]) -> float | None:
        low, high = row["boundary_low"], row["boundary_high"]
        return None if low is None or high is None else high - low

    def walk(a: dict[str, Any], g: dict[str, Any]) -> dict[str, Any]:
        if "fit" in a:
            widths = width(a), width(g)
            return {
                "adaptive_width": widths[0],
                "grid_width": widths[1],
                "width_ratio": None if None in widths else widths[0] / widths[1],
            }
        return {key: walk(a[key], g[key]) for key in a if key in g}

    rows = walk(adaptive["boundaries"], grid["boundaries"])

    def ratios(node: dict[str, Any]) -> list[float]:
        if "width_ratio" in node:
            return [] if node["width_ratio"] is None else [node["width_ratio"]]
        return [r for child in node.values() for r in ratios(child)]

    found = ratios(rows)
    trials = adaptive["sweep"]["trials"], grid["sweep"]["trials"]
    return {
        "adaptive_trials": trials[0],
        "grid_trials": trials[1],
        "trial_ratio": trials[1] / trials[0],
        "boundaries": rows,
        "width_ratio": _median_range(found) | {"points": len(found)} if found else None,
        "computed": "interval widths and ratios from the two sweep.json files, by "
        "docs/regenerate.py",
    }


def _unstable_table(
    rows: list[dict[str, str]],
    row_keys: tuple[str, ...],
    column: str,
    label: Callable[[dict[str, str]], str],
    head: Callable[[str], str],
) -> str:
    """A markdown table of unstable trials per point (summed over the seeds)."""
    counts: dict[tuple, dict[str, int]] = {}
    for r in rows:
        key = tuple(r[k] for k in row_keys)
        cell = counts.setdefault(key, {})
        cell[r[column]] = cell.get(r[column], 0) + (r["unstable"].lower() == "true")
        cell.setdefault("_label", label(r))  # type: ignore[arg-type]
    columns = sorted({r[column] for r in rows}, key=float)
    lines = [
        "| | " + " | ".join(head(c) for c in columns) + " |",
        "|---" * (len(columns) + 1) + "|",
    ]
    for cell in counts.values():
        lines.append(f"| {cell['_label']} | " + " | ".join(str(cell[c]) for c in columns) + " |")
    return "\n".join(lines)


def _quantization(out: Path) -> dict[str, Any]:
    sweep = _json(out / "quantization" / "sweep.json")
    rows = sweep["quantization"]["rows"]
    low = [r for r in rows if r["wall.stiffness_n_per_mm"] <= 2.0]
    high = [r for r in rows if r["wall.stiffness_n_per_mm"] > 2.0]

    def ratios(rs, a, b):
        return [r[a] / r[b] for r in rs if r[a] is not None and r[b]]

    amp_low, amp_high = (
        ratios(low, "amplitude_m", "predicted_amplitude_m"),
        ratios(high, "amplitude_m", "predicted_amplitude_m"),
    )
    force = ratios(rows, "amplitude_n", "predicted_amplitude_n")
    trials = _csv(out / "quantization" / "results.csv")
    table = _unstable_table(
        trials,
        ("sensing.odometry_quantum_m", "timing.platform_period_s"),
        "wall.stiffness_n_per_mm",
        lambda r: (
            f"{float(r['sensing.odometry_quantum_m']) * 1e3:g} mm, "
            f"{float(r['timing.platform_period_s']) * 1e3:g} ms"
        ),
        lambda c: f"{float(c):g}",
    )
    at = {
        f"{r['wall.stiffness_n_per_mm']:g}": r
        for r in rows
        if r["sensing.odometry_quantum_m"] == 1e-3 and r["timing.platform_period_s"] == 0.01
    }
    return {
        "sweep": sweep,
        "unstable_table": table,
        "amplitude_ratio_k_le_2": {**_median_range(amp_low), "points": len(amp_low)},
        "amplitude_ratio_k_gt_2": _median_range(amp_high),
        "force_ratio": _median_range(force),
        "predicted_frequency_hz": _median_range([r["predicted_frequency_hz"] for r in rows]),
        "predicted_share": _median_range([r["predicted_share"] for r in rows]),
        "share": _median_range([r["share"] for r in rows]),
        "dm_1mm_tm_10ms": {k.replace(".", "_"): v for k, v in at.items()},
        "computed": "medians and ranges over the sweep's points (quantization.csv rows in "
        "sweep.json), and unstable trials summed over seeds from results.csv, by "
        "docs/regenerate.py",
    }


def _onset(out: Path) -> dict[str, Any]:
    sweep = _json(out / "zwidth_onset" / "sweep.json")
    trials = _csv(out / "zwidth_onset" / "results.csv")
    by: dict[str, dict[str, dict[str, list[float]]]] = {}
    for r in trials:
        k = f"{float(r['wall.stiffness_n_per_mm']):g}".replace(".", "_")
        case = by.setdefault(_slug(r["label.case"]), {}).setdefault(k, {})
        for metric in (
            "vibration_contact_rms_n",
            "cycle_amplitude_n",
            "unstable",
            "wall_energy_max_j",
            "non_passive",
        ):
            text = r[metric].strip().lower()
            value = {"true": "1", "false": "0"}.get(text, text)
            if value not in ("", "none", "null", "nan"):
                case.setdefault(metric, []).append(float(value))
    means = {
        case: {
            k: {m: statistics.fmean(v) for m, v in ms.items()}
            | {"unstable_count": int(sum(ms.get("unstable", [])))}
            for k, ms in ks.items()
        }
        for case, ks in by.items()
    }
    table = _unstable_table(
        trials,
        ("label.case",),
        "wall.stiffness_n_per_mm",
        lambda r: r["label.case"],
        lambda c: f"{float(c):g}",
    )
    return {
        "sweep": sweep,
        "boundaries": _boundaries(sweep),
        "by_stiffness": means,
        "unstable_table": table,
        "computed": "means over the seeds and unstable trials per stiffness (keys: the "
        "stiffness in N/mm, _ for the point) from results.csv, by docs/regenerate.py",
    }


# The stability measure's stated thresholds, read from the code that applies them.
_METRIC_CONSTANTS = (
    "GROWTH_RATE_MIN_PER_S",
    "BOUNCE_GROWTH_MIN_PER_S",
    "CYCLE_FRACTION",
    "AIRTIME_SHARE_MIN",
    "MIN_HOLD_S",
    "SETTLE_S",
    "SETTLED_SHARE",
    "HIGH_PASS_HZ",
    "ENVELOPE_BIN_S",
    "CHATTER_GAP_S",
    "NON_PASSIVE_ENERGY_J",
    "VIBRATION_BAND_HZ",
    "GROWTH_CONFIDENCE",
    "GROWTH_RESOLUTION_PER_S",
    "GROWTH_RESOLUTION_S",
    "FORCE_JND_SHARE",
    "CYCLE_JND_MIN",
    "CV_RAYLEIGH",
    "REGULAR_MIN",
    "RANDOM_MAX",
    "LINE_SHARE_MIN",
    "SUSTAINED_RESOLUTIONS",
    "BOUNCE_PARTS",
)


def _constants() -> dict[str, Any]:
    code = (
        "import json; from mhi_mujoco.signals import contact, energy, stability, vibration; "
        "m = {**vars(contact), **vars(energy), **vars(stability), **vars(vibration)}; "
        f"print(json.dumps({{k: m[k] for k in {list(_METRIC_CONSTANTS)!r}}}))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    constants = json.loads(done.stdout)
    # the time the slowest decay the rule calls dying out takes to fall by e [s]
    constants["GROWTH_RATE_MIN_E_FOLD_S"] = -1.0 / constants["GROWTH_RATE_MIN_PER_S"]
    # the band a steady cycle's growth interval must lie in over a 3 s hold [1/s], and
    # the time a decay at its edge takes to fall by e [s]
    resolution = constants["GROWTH_RESOLUTION_PER_S"] * constants["GROWTH_RESOLUTION_S"]
    band = constants["SUSTAINED_RESOLUTIONS"] * resolution / (3.0 * constants["SETTLED_SHARE"])
    constants["SUSTAINED_BAND_3S_PER_S"] = band
    constants["SUSTAINED_E_FOLD_S"] = 1.0 / band
    # a limit cycle's least RMS, as a share of the held force
    constants["CYCLE_RMS_SHARE_MIN"] = constants["CYCLE_JND_MIN"] * constants["FORCE_JND_SHARE"]
    return {"source": "mhi_mujoco/loop/metrics.py", **constants}


def _settings_rows(convergence: dict[str, Any]) -> list[dict[str, Any]]:
    node = convergence
    while "settings" not in node:  # the rows may sit one table down
        node = next(v for v in node.values() if isinstance(v, dict) and "settings" in str(v))
    return node["settings"]


def _stability(out: Path, stdout: dict[str, str]) -> dict[str, Any]:
    convergence = _json(out / "convergence" / "convergence.json")
    data: dict[str, Any] = {"convergence": convergence}
    # the settings keyed by their label (integrator and step, e.g. rk4_TH_2)
    data["convergence_by"] = {
        _slug(r["label"]): r | {"one_dof_b": {f"b{float(b):g}": v for b, v in r["one_dof"].items()}}
        for r in _settings_rows(convergence)
    }
    for name in ("zwidth_exact", "zwidth_exact_grid", "zwidth", "zwidth_grid"):
        sweep = _json(out / name / "sweep.json")
        data[name] = {"sweep": sweep, "boundaries": _boundaries(sweep)}
    data["zwidth_exact_design"] = _design_gain(data["zwidth_exact"], data["zwidth_exact_grid"])
    data["zwidth_design"] = _design_gain(data["zwidth"], data["zwidth_grid"])
    data["constants"] = _constants()
    data["quantization"] = _quantization(out)
    data["zwidth_onset"] = _onset(out)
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


_TOUR_ROWS = (  # (label, key, factor, format)
    ("estimation error, mean [mm]", "estimate_error_mean_m", 1e3, ".1f"),
    ("estimation error, max [mm]", "estimate_error_max_m", 1e3, ".1f"),
    ("estimation error at the end [mm]", "estimate_error_end_m", 1e3, ".1f"),
    ("force error in touch, rms [N]", "force_error_rms_n", 1.0, ".2f"),
    ("vibration 20–500 Hz [N rms]", "vibration_rms_n", 1.0, ".3f"),
    ("touches (true contact, per leg)", "touch_count", 1.0, "g"),
    ("pop-throughs of the proxy", "pop_through_count", 1.0, "g"),
    ("touches a penalty renderer pops", "penalty_pop_count", 1.0, "g"),
)


def _tour_table(columns: dict[str, dict[str, Any]]) -> str:
    """A markdown table: per row a metric, per column an estimator, median (min–max)."""
    lines = [
        "| | " + " | ".join(f"`{c}`" for c in columns) + " |",
        "|---" * (len(columns) + 1) + "|",
    ]
    for label, key, factor, fmt in _TOUR_ROWS:
        cells = []
        for table in columns.values():
            m = table[key]
            lo, mid, hi = (format(m[k] * factor, fmt) for k in ("min", "median", "max"))
            cells.append(mid if lo == hi else f"{mid} ({lo}–{hi})")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _environments(out: Path, stdout: dict[str, str]) -> dict[str, Any]:
    room = _tour(out / "room_tour", ("raw", "smoother", "fusion"))
    room["fusion_latency_ignored"] = _tour(out / "room_tour_ignore", ("fusion",))["fusion"]
    corridor = _tour(out / "corridor_tour", ("raw", "smoother", "fusion"))
    scenarios = {}
    for name in ("room_tour", "corridor_tour"):
        first = _json(out / name / f"seed{SEEDS[0]}" / "summary.json")
        scenarios[name] = {
            "duration_s": first["duration_s"],
            "press_force_n": first["resolved_scenario"]["tour"]["press_force_n"],
        }
    columns = {
        **{k: room[k] for k in ("raw", "smoother", "fusion")},
        "fusion, latency ignored": room["fusion_latency_ignored"],
    }
    return {
        "seeds": list(SEEDS),
        "seeds_count": len(SEEDS),
        "summary": "median, min and max over the seeds, computed by docs/regenerate.py",
        "scenarios": scenarios,
        "room_tour": room,
        "corridor_tour": corridor,
        "tables": {"room_tour": _tour_table(columns), "corridor_tour": _tour_table(corridor)},
    }


def _performance(out: Path, stdout: dict[str, str]) -> dict[str, Any]:
    bench = _json(out / "bench" / "bench.json")
    # per case, the bare physics' cost per trial and haptic tick (TH = 1 ms) [µs]
    per_tick = {
        f"n{c['nsim']}_t{c['nthread']}": {
            "floor_us_per_trial_tick": c["floor_s"] / (c["nsim"] * c["duration_s"] * 1000) * 1e6,
            "closed_loop_us_per_trial_tick": c["closed_loop_s"]
            / (c["nsim"] * c["duration_s"] * 1000)
            * 1e6,
            "python_us_per_trial_tick": c["python_closed_loop_s"]
            / (c["nsim"] * c["duration_s"] * 1000)
            * 1e6,
        }
        for c in bench["cases"]
    }
    return {
        "bench": bench,
        "by_case": {f"n{c['nsim']}_t{c['nthread']}": c for c in bench["cases"]},
        "derived": {
            "per_tick": per_tick,
            "computed": "times per trial and tick from the cases' floor_s, "
            "closed_loop_s and python_closed_loop_s, by docs/regenerate.py",
        },
    }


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
            "table2_calibration",
            tuple(
                Step(
                    f"seed_{seed}",
                    f"experiment paper_table2 --set protocol.seed={seed} --set "
                    f"protocol.panels=100 --set protocol.recorded_subjects=0 "
                    f"--out {{out}}/seed_{seed}",
                    f"seed_{seed}/results.json",
                )
                for seed in CALIBRATION_SEEDS
            ),
            _table2_calibration,
        ),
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
                    "paper_table2_matched",
                    "experiment paper_table2_matched --out {out}/table2_matched",
                    "table2_matched/results.json",
                ),
                Step(
                    "population_coverage",
                    "sweep population_coverage --out {out}/coverage",
                    "coverage/coverage.json",
                ),
                Step("prior", "sweep prior --out {out}/prior", "prior/prior.json"),
                Step(
                    "replication",
                    "sweep replication --out {out}/replication",
                    "replication/replication.json",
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
                Step(
                    "zwidth_exact_grid",
                    "sweep zwidth_exact --set zwidth.design=grid --out {out}/zwidth_exact_grid",
                    "zwidth_exact_grid/sweep.json",
                ),
                Step(
                    "zwidth",
                    "sweep zwidth --set grid.wall.damping_n_s_per_mm=[0.0] --set seeds=4"
                    " --out {out}/zwidth",
                    "zwidth/sweep.json",
                ),
                Step(
                    "zwidth_grid",
                    "sweep zwidth --set grid.wall.damping_n_s_per_mm=[0.0] --set seeds=4"
                    " --set zwidth.design=grid --out {out}/zwidth_grid",
                    "zwidth_grid/sweep.json",
                ),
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
            (
                Step(
                    "bench",
                    "bench --repeat 3 --sizes 1,16,256 --json {out}/bench/bench.json",
                    "bench/bench.json",
                ),
            ),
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


def render_pages() -> int:
    """Render the study pages from their templates and the data files; the exit status."""
    spec = importlib.util.spec_from_file_location("render_pages", ROOT / "docs/render_pages.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module.main([])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", help=f"comma-separated studies of {sorted(STUDIES)}")
    parser.add_argument("--scratch", type=Path, help="folder for the commands' outputs")
    parser.add_argument("--reuse", action="store_true", help="keep outputs already in --scratch")
    parser.add_argument(
        "--no-run", action="store_true", help="with --reuse: fail rather than run a command"
    )
    parser.add_argument(
        "--pages", action="store_true", help="only render the pages from the data files"
    )
    args = parser.parse_args(argv)
    if args.pages:
        return render_pages()
    names = sorted(STUDIES) if args.only is None else args.only.split(",")
    unknown = [n for n in names if n not in STUDIES]
    if unknown:
        parser.error(f"unknown studies {unknown}; available: {sorted(STUDIES)}")
    scratch = args.scratch or Path(tempfile.mkdtemp(prefix="mhi-studies-"))
    scratch.mkdir(parents=True, exist_ok=True)
    for name in names:
        path = regenerate(STUDIES[name], scratch, args.reuse, not args.no_run)
        print(f"wrote {path.relative_to(ROOT)}")
    return render_pages()


if __name__ == "__main__":
    sys.exit(main())
