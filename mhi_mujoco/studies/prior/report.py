"""What a prior study leaves behind: ``prior.json``, ``prior.csv`` and two figures.

``prior.png``: the predictive distributions of the ratio, the smoothed mean and both
s.e.m.s with the paper's values and the 50 % and 90 % intervals, and the interval's
convergence with the number of draws. ``prior_pairs.png``: the inverse question, every
draw in the plane of each pair of numeric priors, the draws that reproduce the paper's
means (and all four numbers) marked.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mhi_mujoco.core.tables import csv_cell
from mhi_mujoco.outputs.files import json_writer, run_and_write
from mhi_mujoco.studies.prior.study import (
    PAPER,
    PriorStudyCfg,
    PriorStudyResult,
    csv_columns,
    output_names,
    run_prior_study,
    study_summary,
)

PRIOR_FILES = output_names()


def plain(value: Any) -> Any:
    """``value`` with every NaN or infinite float as None (JSON has neither)."""
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def write_prior_csv(study: PriorStudyCfg, rows: Sequence[dict[str, Any]], path: Path) -> None:
    columns = csv_columns(study)
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: csv_cell(plain(row[k])) for k in columns})


def prior_writers(result: PriorStudyResult, out: Path) -> tuple[dict[str, Any], dict]:
    """``prior.json``'s data, and the study's four files for ``outputs.files.write_all``."""
    summary = plain(study_summary(result))
    return summary, {
        out / "prior.json": json_writer(summary),
        out / "prior.csv": lambda path: write_prior_csv(result.study, result.rows, path),
        out / "prior.png": lambda path: predictive_figure(summary, result, path),
        out / "prior_pairs.png": lambda path: pairs_figure(summary, result, path),
    }


def run_prior_files(
    study: PriorStudyCfg,
    out: Path,
    overrides: Sequence[str] = (),
    *,
    force: bool = False,
    nthread: int = 0,
    start_executor=None,
) -> dict[str, Any]:
    """Run a prior study and write its four files into ``out``, all or none."""

    def work(executor) -> tuple[dict[str, Any], dict]:
        result = run_prior_study(
            study,
            overrides,
            nthread=nthread,
            progress=sys.stderr.isatty(),
            on_step=lambda line: print(f"  {line}", file=sys.stderr, flush=True),
            executor=executor,
        )
        return prior_writers(result, out)

    return run_and_write(out, PRIOR_FILES, force, work, start_executor)


def _interval(entry: dict[str, Any], key: str, digits: int = 2) -> str:
    value = entry.get(key)
    return "n/a" if not value else f"{value[0]:.{digits}f}-{value[1]:.{digits}f}"


def format_prior(summary: dict[str, Any]) -> str:
    """The predictive distribution and the inverse result, as lines for the terminal."""
    lines = [
        f"{summary['study']}: {summary['draws']} draws, {summary['simulations']} simulations "
        f"({summary['simulated_trials']} trials) in {summary['wall_time_s']:.0f} s",
        f"  {'PREDICTIVE':<56}{'median':>8}{'50 %':>14}{'90 %':>14}{'paper':>8}{'pctl':>7}",
    ]
    for key, entry in summary["predictive"].items():
        if entry["median"] is None:
            continue
        digits = 3 if "sem" in key or "mean" in key else 2
        paper = entry["paper"]
        lines.append(
            f"  {entry['what'][:55]:<56}{entry['median']:>8.{digits}f}"
            f"{_interval(entry, 'interval_50', digits):>14}"
            f"{_interval(entry, 'interval_90', digits):>14}"
            + (f"{paper:>8.{digits}f}{entry['paper_percentile']:>6.1f}%" if paper else "")
        )
    between = summary["between_simulations"]
    if between["sd_between_simulation_means"] is not None:
        lines.append(
            f"  ratio's spread: sd {between['sd_between_simulation_means']:.3f} between the "
            f"{between['simulations']} simulations' means, {between['sd_within_simulations']:.3f}"
            " within them"
        )
    lines.append(f"  inverse: {summary['inverse']['statement']}")
    return "\n".join(lines)


def predictive_figure(summary: dict[str, Any], result: PriorStudyResult, path: Path) -> None:
    """Four predictive histograms and the convergence of the ratio's interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    rows = result.rows
    fig, axes = plt.subplots(1, 4, figsize=(17, 3.8))
    panels = (
        ("ratio", "ratio smoother / raw (the rule)", False),
        ("smoother_mean", "smoothed mean threshold [N/mm]", False),
        ("sem", "s.e.m. of the thresholds [N/mm]", True),
    )
    for ax, (key, label, log) in zip(axes[:3], panels, strict=True):
        keys = ("raw_sem", "smoother_sem") if key == "sem" else (key,)
        for k, colour in zip(keys, ("tab:red", "tab:blue"), strict=False):
            values = np.array([r[k] for r in rows], dtype=float)
            values = values[np.isfinite(values) & ((values > 0) if log else True)]
            if values.size == 0:
                continue
            bins = (
                np.geomspace(min(values.min(), PAPER[k]) * 0.8, values.max() * 1.2, 30)
                if log
                else 30
            )
            name = k.replace("_sem", "") if key == "sem" else "draws"
            ax.hist(values, bins=bins, color=colour, alpha=0.55, label=name)
            entry = summary["predictive"][k]
            if entry["interval_90"]:
                ax.axvspan(*entry["interval_90"], color=colour, alpha=0.08)
                ax.axvspan(*entry["interval_50"], color=colour, alpha=0.12)
            ax.axvline(
                PAPER[k],
                color=colour if key == "sem" else "black",
                lw=1.5,
                ls="--",
                label=f"paper {PAPER[k]:.3g} ({entry['paper_percentile']:.0f}th pctl)",
            )
        if log:
            ax.set_xscale("log")
        ax.set_xlabel(label)
        ax.set_ylabel("draws")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    axes[0].set_title("predictive: shaded 50 % and 90 %", fontsize=9)
    conv = summary["convergence"]["ratio"]
    ax = axes[3]
    ax.plot(conv["draws"], conv["median"], "-o", ms=3, color="black", label="median")
    ax.fill_between(conv["draws"], conv["p5"], conv["p95"], color="grey", alpha=0.3, label="5-95 %")
    ax.axhline(PAPER["ratio"], color="black", ls="--", lw=1, label="paper")
    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    ax.set_xlabel("draws used")
    ax.set_ylabel("ratio smoother / raw")
    ax.set_title("the interval against the number of draws", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)


def pairs_figure(summary: dict[str, Any], result: PriorStudyResult, path: Path) -> None:
    """The inverse question: a pair plot of the numeric priors of the analysis, every
    draw grey, the draws whose means match the paper's in colour, those matching all four
    numbers ringed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    # The numeric priors of the analysis: those of the simulation take only
    # ``simulations`` values each, a few columns of dots that say little.
    priors = [
        p for p in result.study.priors if p.distribution != "choice" and p.level == "analysis"
    ] or [p for p in result.study.priors if p.distribution != "choice"]
    rows = result.rows
    means = set(summary["inverse"]["means"]["draws"])
    joint = set(summary["inverse"]["joint"]["draws"])
    n = len(priors)
    fig, axes = plt.subplots(n, n, figsize=(1.9 * n + 1, 1.9 * n + 1), squeeze=False)
    picked = np.array([r["draw"] in means for r in rows])
    ringed = np.array([r["draw"] in joint for r in rows])
    for i, py in enumerate(priors):
        y = np.array([r[py.name] for r in rows], dtype=float)
        for j, px in enumerate(priors):
            ax = axes[i, j]
            x = np.array([r[px.name] for r in rows], dtype=float)
            if i == j:
                bins = np.linspace(px.low, px.high, 13) if px.high > px.low else 5
                ax.hist(x, bins=bins, color="lightgrey")
                ax.hist(x[picked], bins=bins, color="tab:blue")
            else:
                ax.scatter(x[~picked], y[~picked], s=4, color="lightgrey")
                ax.scatter(x[picked], y[picked], s=7, color="tab:blue")
                if ringed.any():
                    ax.scatter(x[ringed], y[ringed], s=40, facecolor="none", edgecolor="red")
            if px.distribution == "loguniform":
                ax.set_xscale("log")
                ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
                ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            if py.distribution == "loguniform" and i != j:
                ax.set_yscale("log")
                ax.yaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
                ax.yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            if i == n - 1:
                ax.set_xlabel(px.name, fontsize=7)
            else:
                ax.set_xticklabels([])
            if j == 0 and i != j:
                ax.set_ylabel(py.name, fontsize=7)
            ax.tick_params(labelsize=6)
    inv = summary["inverse"]
    fig.suptitle(
        f"blue: the {inv['means']['accepted']} of {inv['draws']} draws whose means match the "
        f"paper's (within {inv['mean_within_n_per_mm']:.3f} N/mm); red rings: also both "
        f"s.e.m.s within x{inv['sem_within_factor']:g} ({inv['joint']['accepted']})",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    fig.savefig(path, dpi=100, format="png")
    plt.close(fig)


@dataclasses.dataclass
class PriorCompanion:
    """The prior study beside an experiment (``experiment --prior``): ``results.json``'s
    ``prediction_interval`` becomes its predictive interval and ``prior`` its summary.

    Attributes:
      study: the prior study file's configuration.
      overrides: the ``--set`` strings the experiment was loaded with (every draw gets
        them too).
    """

    study: PriorStudyCfg
    overrides: Sequence[str] = ()
    files: tuple[str, ...] = PRIOR_FILES
    result: PriorStudyResult | None = None

    def run(self, cfg, *, executor, nthread: int, progress: bool) -> None:
        self.result = run_prior_study(
            self.study,
            self.overrides,
            nthread=nthread,
            progress=progress,
            on_step=lambda line: print(f"  {line}", file=sys.stderr, flush=True),
            executor=executor,
        )

    def add_to(self, summary: dict[str, Any], out: Path) -> dict[Path, Any]:
        assert self.result is not None, "run() first"
        prior_summary, writers = prior_writers(self.result, out)
        summary["prediction_interval"] = prior_summary["prediction_interval"]
        summary["prior"] = prior_summary
        return writers
