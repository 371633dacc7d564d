"""What a sensitivity study leaves behind: ``sensitivity.csv``, ``sensitivity.json`` and
the tornado figure ``sensitivity.png``, written together, all or none."""

from __future__ import annotations

import csv
import dataclasses
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mhi_mujoco.core.tables import csv_cell
from mhi_mujoco.outputs.checkpoint import all_or_none
from mhi_mujoco.outputs.files import json_writer, write_all
from mhi_mujoco.studies.executors import started
from mhi_mujoco.studies.experiment.protocol import PAPER_TABLE_2
from mhi_mujoco.studies.sensitivity.study import (
    PAPER_RATIO,
    StudyCfg,
    StudyResult,
    paper_spread_variants,
    run_study,
    swing_size,
)

SENSITIVITY_FILES = ("sensitivity.csv", "sensitivity.json", "sensitivity.png")


def study_summary(result: StudyResult) -> dict[str, Any]:
    """``sensitivity.json``: the interval, every variant's row, the paper-spread probes."""
    return {
        "study": result.study.name,
        "experiment": result.baseline.cfg.name,
        "prediction_interval": result.interval,
        "variants": result.rows,
        "paper_spread": {
            "criterion": "s.e.m. of the rule's thresholds at most 0.02 N/mm in both conditions "
            f"(the paper's: {PAPER_TABLE_2['raw'][1]} and {PAPER_TABLE_2['smoother'][1]})",
            "variants": paper_spread_variants(result.rows),
        },
        "simulations": result.simulations,
        "wall_time_s": result.wall_time_s,
    }


def write_study_csv(rows: Sequence[dict[str, Any]], path: Path) -> None:
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows({k: csv_cell(v) for k, v in row.items()} for row in rows)


def study_writers(result: StudyResult, out: Path) -> dict[Path, Any]:
    """The study's three files, for ``outputs.files.write_all``."""
    return {
        out / "sensitivity.csv": lambda path: write_study_csv(result.rows, path),
        out / "sensitivity.json": json_writer(study_summary(result)),
        out / "sensitivity.png": lambda path: tornado_figure(result, path),
    }


def run_study_files(
    study: StudyCfg,
    out: Path,
    overrides: Sequence[str] = (),
    *,
    force: bool = False,
    nthread: int = 0,
    start_executor=None,
) -> dict[str, Any]:
    """Run a study and write its files into ``out``, all or none
    (``outputs.checkpoint.all_or_none``); return the summary."""
    with all_or_none(out, SENSITIVITY_FILES, force=force):
        with started(start_executor) as executor:
            result = run_study(
                study,
                overrides,
                nthread=nthread,
                progress=sys.stderr.isatty(),
                on_variant=print_variant,
                executor=executor,
            )
        summary = study_summary(result)
        write_all(study_writers(result, out), folder=out)
    return summary


def print_variant(number: int, total: int, label: str) -> None:
    print(f"  experiment {number + 1} of {total}: {label}", file=sys.stderr, flush=True)


def format_study(summary: dict[str, Any]) -> str:
    """The interval and each unknown's swing, as lines for the terminal."""
    iv = summary["prediction_interval"]
    lines = [f"{summary['study']}: {len(summary['variants'])} experiments "
             f"({summary['simulations']} simulated) around {summary['experiment']}"]  # fmt: skip
    if iv["baseline"] is None:
        return "\n".join([*lines, "  no ratio: the baseline lacks raw or smoother"])
    lines.append(f"  ratio smoother / raw (the paper's rule): baseline {iv['baseline']:.2f}, "
                 f"paper {iv['paper']:.2f}")  # fmt: skip
    for swing in sorted(iv["swings"], key=lambda w: _order(w, iv["baseline"]), reverse=True):
        if swing["low"] is None:
            continue
        probe = "" if swing["in_interval"] else " (probe, not in the interval)"
        variants = ", ".join(f"{k} {v:.2f}" for k, v in swing["variants"].items() if v is not None)
        lines.append(f"    {swing['unknown']:<44}{swing['low']:.2f}-{swing['high']:.2f}  "
                     f"({variants}){probe}")  # fmt: skip
    if iv["sampling_95"]:
        lo, hi = iv["sampling_95"]
        lines.append(f"    {'panel sample (bootstrap 95 %)':<44}{lo:.2f}-{hi:.2f}")
    lines.append(
        f"  first-order interval (in quadrature) {iv['low']:.2f}-{iv['high']:.2f} (envelope "
        f"{iv['envelope'][0]:.2f}-{iv['envelope'][1]:.2f}); the paper's "
        f"{iv['paper']:.2f} lies {'inside' if iv['contains_paper'] else 'outside'} it; "
        f"most influential: {iv['most_influential']}"
    )
    spread = summary["paper_spread"]["variants"]
    lines.append(
        "  the paper's spread (s.e.m. <= 0.02 N/mm in both conditions): "
        + (
            "; ".join(
                f"{v['unknown']} {v['variant']} (s.e.m. {v['raw_sem_n_per_mm']:.3f} / "
                f"{v['smoother_sem_n_per_mm']:.3f}, ratio {v['ratio']:.2f})"
                for v in spread
            )
            if spread
            else "no variant"
        )
    )
    return "\n".join(lines)


def _order(swing: dict[str, Any], base: float | None) -> float:
    """Sort key: the largest swing first, the probes after the rest."""
    return swing_size(swing, base) + (0 if swing["in_interval"] else -100)


def tornado_figure(result: StudyResult, path: Path) -> None:
    """Left: each unknown's ratio range around the baseline (a tornado), its variants
    marked and named, the interval shaded, the paper's ratio dashed. Right: the raw
    condition's s.e.m. per unknown against the paper's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    iv = result.interval
    base = iv["baseline"]
    swings = [s for s in iv["swings"] if s["low"] is not None]
    swings.sort(key=lambda w: _order(w, base))  # the largest at the top
    rows_by_unknown: dict[str, list[dict]] = {}
    for row in result.rows[1:]:
        rows_by_unknown.setdefault(row["unknown"], []).append(row)
    height = 2.2 + 0.6 * len(swings)
    fig, (left, right) = plt.subplots(
        1, 2, figsize=(12.5, height), width_ratios=[2.4, 1], sharey=True
    )
    if base is not None and iv.get("low") is not None:
        left.axvspan(iv["low"], iv["high"], color="0.85", zorder=0, label="first-order interval")
        if iv["sampling_95"]:
            left.axvspan(*iv["sampling_95"], color="0.72", zorder=0, label="panel sample (95 %)")
        left.axvline(base, color="k", lw=1.2, label=f"baseline {base:.2f}")
    left.axvline(PAPER_RATIO, color="tab:red", ls="--", lw=1.5, label=f"paper {PAPER_RATIO:.2f}")
    for y, swing in enumerate(swings):
        colour = "tab:blue" if swing["in_interval"] else "tab:orange"
        low, high = swing["low"], swing["high"]
        lo, hi = (min(low, base), max(high, base)) if base is not None else (low, high)
        left.barh(y, hi - lo, left=lo, height=0.5, color=colour, alpha=0.35, edgecolor=colour)
        marked = sorted(
            ((value, label) for label, value in swing["variants"].items() if value is not None)
        )
        for value, _ in marked:
            left.plot(value, y, "o", color=colour, ms=5)
        # The variants named above the bar, in the order of their ratios.
        left.annotate(
            ",  ".join(f"{label} {value:.2f}" for value, label in marked),
            (lo, y + 0.28),
            ha="left",
            va="bottom",
            fontsize=7,
        )
        sems = [r["raw_sem_n_per_mm"] for r in rows_by_unknown.get(swing["unknown"], [])]
        sems = [s for s in sems if s is not None]
        if sems:
            right.plot(sems, [y] * len(sems), "o", color=colour, ms=5)
            right.hlines(y, min(sems), max(sems), color=colour, lw=2, alpha=0.5)
    names = [s["unknown"] + ("" if s["in_interval"] else " *") for s in swings]
    left.set_yticks(np.arange(len(swings)), names, fontsize=8)
    left.set_ylim(-0.6, len(swings) - 0.1)
    left.set_xlabel("threshold ratio, smoother / raw (the paper's rule)")
    interval = (
        f"first-order interval {iv['low']:.2f}-{iv['high']:.2f}"
        if iv.get("low") is not None
        else "no interval (the baseline has no ratio)"
    )
    left.set_title(
        f"Sensitivity of the ratio: {iv['experiment']}, one unknown at a time\n"
        f"{interval}; * a probe, not in the interval",
        fontsize=10,
    )
    left.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=4)
    left.grid(axis="x", alpha=0.3)
    baseline_sem = result.rows[0]["raw_sem_n_per_mm"]
    if baseline_sem is not None:
        right.axvline(baseline_sem, color="k", lw=1.2, label="baseline")
    right.axvline(PAPER_TABLE_2["raw"][1], color="tab:red", ls="--", lw=1.5, label="paper")
    right.set_xlabel("s.e.m. of the raw thresholds [N/mm]")
    right.set_xlim(left=0)
    right.set_title("the panel's spread", fontsize=10)
    right.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=2)
    right.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120, format="png")
    plt.close(fig)


@dataclasses.dataclass
class SensitivityCompanion:
    """The sensitivity study around an experiment (``experiment --sensitivity``): its
    baseline is the experiment itself; ``results.json`` gains ``sensitivity``.

    Attributes:
      study: the study file's configuration.
      overrides: the ``--set`` strings the experiment was loaded with (every variant
        gets them too).
    """

    study: StudyCfg
    overrides: Sequence[str] = ()
    files: tuple[str, ...] = SENSITIVITY_FILES
    result: StudyResult | None = None

    def run(self, cfg, *, executor, nthread: int, progress: bool, times=None):
        self.result = run_study(
            self.study,
            self.overrides,
            baseline=cfg,
            nthread=nthread,
            progress=progress,
            on_variant=print_variant,
            executor=executor,
            times=times,
        )
        return self.result.baseline

    def add_to(self, summary: dict[str, Any], out: Path) -> dict[Path, Any]:
        assert self.result is not None, "run() first"
        summary["sensitivity"] = study_summary(self.result)
        return study_writers(self.result, out)
