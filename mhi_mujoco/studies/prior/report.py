"""What a prior study leaves behind: ``prior.json``, ``prior.csv`` and three figures.

``prior.png``: the predictive distributions of the ratio, the smoothed mean and both
s.e.m.s with the paper's values and the 50 % and 90 % intervals, and the interval's
convergence with the number of draws. ``prior_pairs.png``: the inverse question, every
draw in the plane of each pair of numeric priors, the draws that reproduce the paper's
means (and all four numbers) marked. ``posterior_pairs.png``: the ABC posterior given
all four numbers (``inverse.abc``), every numeric unknown against every other, the
accepted draws as drawn and as regression-adjusted, sized by their kernel weight.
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
from mhi_mujoco.outputs.checkpoint import all_or_none
from mhi_mujoco.outputs.files import json_writer, write_all
from mhi_mujoco.studies.executors import started
from mhi_mujoco.studies.prior.analysis import PAPER, csv_columns, output_names, study_summary
from mhi_mujoco.studies.prior.draws import PriorStudyResult, run_prior_study
from mhi_mujoco.studies.prior.file import PriorStudyCfg
from mhi_mujoco.studies.prior.posterior import draw_distances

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
    """``prior.csv``: one row per draw, with its ABC distance to the paper's four numbers
    (``abc_distance``, empty where a number is missing)."""
    columns = [*csv_columns(study), "abc_distance"]
    distance = draw_distances(study, rows, PAPER)
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            full = {**row, "abc_distance": distance.get(row["draw"], math.nan)}
            writer.writerow({k: csv_cell(plain(full[k])) for k in columns})


def prior_writers(result: PriorStudyResult, out: Path) -> tuple[dict[str, Any], dict]:
    """``prior.json``'s data, and the study's four files for ``outputs.files.write_all``."""
    summary = plain(study_summary(result))
    return summary, {
        out / "prior.json": json_writer(summary),
        out / "prior.csv": lambda path: write_prior_csv(result.study, result.rows, path),
        out / "prior.png": lambda path: predictive_figure(summary, result, path),
        out / "prior_pairs.png": lambda path: pairs_figure(summary, result, path),
        out / "posterior_pairs.png": lambda path: posterior_figure(summary, result, path),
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
    """Run a prior study and write its five files into ``out``, all or none
    (``outputs.checkpoint.all_or_none``)."""
    with all_or_none(out, PRIOR_FILES, force=force):
        with started(start_executor) as executor:
            result = run_prior_study(
                study,
                overrides,
                nthread=nthread,
                progress=sys.stderr.isatty(),
                on_step=lambda line: print(f"  {line}", file=sys.stderr, flush=True),
                executor=executor,
            )
        summary, writers = prior_writers(result, out)
        write_all(writers, folder=out)
    return summary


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
            + _percentile_error(entry)
        )
    between = summary["between_simulations"]
    if between["sd_between_simulation_means"] is not None:
        lines.append(
            f"  ratio's spread: sd {between['sd_between_simulation_means']:.3f} between the "
            f"{between['simulations']} simulations' means, {between['sd_within_simulations']:.3f}"
            " within them"
        )
    inv = summary["inverse"]
    lines.append(f"  inverse: {inv['statement']}")
    lines += _abc_lines(inv)
    return "\n".join(lines)


def _percentile_error(entry: dict[str, Any]) -> str:
    """`` ± s.e.`` of the paper's percentile (the larger of the two bootstraps)."""
    found = [entry.get(f"paper_percentile_se_{k}") for k in ("draws", "simulations")]
    errors = [float(e) for e in found if e is not None]
    return f" ± {max(errors):.1f}" if errors and entry.get("paper") else ""


def _abc_lines(inv: dict[str, Any]) -> list[str]:
    """The tolerance scan and the ABC posterior, as terminal lines."""
    lines = ["  rejection rule by tolerance (accepted ± MC s.e. over simulations):"]
    for t in inv.get("tolerance_scan", []):
        lines.append(
            f"    x{t['factor']:g}: means within {t['mean_within_n_per_mm']:.3f} N/mm "
            f"{t['means']['accepted']} ± {t['means'].get('accepted_se_simulations') or 0:.1f}; "
            f"also s.e.m.s within x{t['sem_within_factor']:.3g} {t['joint']['accepted']} ± "
            f"{t['joint'].get('accepted_se_simulations') or 0:.1f}"
        )
    post = inv.get("abc", {})
    for q, fit in post.get("quantiles", {}).items():
        s = fit["summaries"]
        lines.append(
            f"  ABC closest {float(q):.0%}: {fit['accepted']} draws, means {s['raw_mean']:.3f} /"
            f" {s['smoother_mean']:.3f}, s.e.m.s {s['raw_sem']:.3f} / {s['smoother_sem']:.3f} "
            f"N/mm{'' if fit['regressed'] else ' (too few to regress)'}"
        )
    main = post.get("quantiles", {}).get(f"{post.get('quantile', 0):g}")
    for name, e in (main or {}).get("parameters", {}).items():
        se = max(e.get("median_se_draws") or 0, e.get("median_se_simulations") or 0)
        lines.append(
            f"    {name[:40]:<41}{e['median']:>10.4g} ± {se:<9.2g}"
            f"{e['interval_90'][0]:>10.4g} - {e['interval_90'][1]:<10.4g}"
            f" prior {e['prior'][0]:.3g} - {e['prior'][1]:.3g}"
        )
    if "statement" in post:
        lines.append(f"  posterior: {post['statement']}")
    return lines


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
                label=f"paper {PAPER[k]:.3g} ({entry['paper_percentile']:.0f}"
                f"{_percentile_error(entry)}th pctl)",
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
            _label_pair_axis(ax, i, j, n, px.name, py.name, 7)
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


def posterior_figure(summary: dict[str, Any], result: PriorStudyResult, path: Path) -> None:
    """The ABC posterior given all four numbers: a pair plot of every numeric unknown,
    all draws grey, the accepted ones as drawn (orange) and regression-adjusted (blue,
    sized by their Epanechnikov weight); the diagonal the prior's draws against the
    weighted adjusted posterior."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    post = summary["inverse"]["abc"]
    main = post.get("quantiles", {}).get(f"{post['quantile']:g}")
    priors = [p for p in result.study.priors if p.distribution != "choice"]
    n = max(1, len(priors))
    fig, axes = plt.subplots(n, n, figsize=(1.5 * n + 1, 1.5 * n + 1), squeeze=False)
    by_draw = {r["draw"]: r for r in result.rows}
    accepted = [by_draw[d] for d in main["draws"]] if main else []
    weights = np.array(main["weights"] if main else [])
    size = 4 + 40 * weights / (weights.max() if weights.size and weights.max() > 0 else 1)
    for i, py in enumerate(priors):
        for j, px in enumerate(priors):
            ax = axes[i, j]
            x_all = np.array([r[px.name] for r in result.rows], dtype=float)
            x_adj = np.array(main["adjusted"][px.name]) if main else np.array([])
            if i == j:
                bins = np.linspace(px.low, px.high, 13) if px.high > px.low else 5
                ax.hist(x_all, bins=bins, color="lightgrey", density=True)
                if x_adj.size:
                    ax.hist(x_adj, bins=bins, weights=weights, color="tab:blue", density=True,
                            alpha=0.7)  # fmt: skip
            else:
                y_all = np.array([r[py.name] for r in result.rows], dtype=float)
                ax.scatter(x_all, y_all, s=3, color="lightgrey")
                ax.scatter([r[px.name] for r in accepted], [r[py.name] for r in accepted],
                           s=size, color="tab:orange", alpha=0.6)  # fmt: skip
                if x_adj.size:
                    ax.scatter(x_adj, main["adjusted"][py.name], s=size, color="tab:blue")
            # The prior's range on each axis: the posterior is seen against it.
            for scale, limit, prior, on in (
                (ax.set_xscale, ax.set_xlim, px, True),
                (ax.set_yscale, ax.set_ylim, py, i != j),
            ):
                if not on:
                    continue
                if prior.distribution == "loguniform":
                    scale("log")
                if prior.high > prior.low:
                    limit(prior.low, prior.high)
            _label_pair_axis(ax, i, j, n, px.name, py.name, 6)
    fig.suptitle(
        f"ABC posterior given all four numbers: the closest {post['quantile']:.0%} of "
        f"{post['draws']} draws ({main['accepted'] if main else 0}); orange as drawn, blue "
        "regression-adjusted (Beaumont et al. 2002), size: kernel weight",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    fig.savefig(path, dpi=80, format="png")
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

    def run(self, cfg, *, executor, nthread: int, progress: bool, times=None) -> None:
        self.result = run_prior_study(
            self.study,
            self.overrides,
            nthread=nthread,
            progress=progress,
            on_step=lambda line: print(f"  {line}", file=sys.stderr, flush=True),
            executor=executor,
            times=times,
        )

    def add_to(self, summary: dict[str, Any], out: Path) -> dict[Path, Any]:
        assert self.result is not None, "run() first"
        prior_summary, writers = prior_writers(self.result, out)
        summary["prediction_interval"] = prior_summary["prediction_interval"]
        summary["prior"] = prior_summary
        return writers


def _label_pair_axis(ax, i: int, j: int, n: int, x_name: str, y_name: str, size: int) -> None:
    """A pair plot's labels: the x name under the bottom row, the y name left of the first
    column (not on the diagonal), tick labels elsewhere left off."""
    if i == n - 1:
        ax.set_xlabel(x_name, fontsize=size)
    else:
        ax.set_xticklabels([])
    if j == 0 and i != j:
        ax.set_ylabel(y_name, fontsize=size)
    ax.tick_params(labelsize=size - 1)
