"""The experiment's figure (``thresholds.png``; matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mhi_mujoco.outputs.recording.style import rgb as _rgb
from mhi_mujoco.studies.experiment.protocol import PAPER_TABLE_2, ExperimentResult


def _condition_label(condition: str) -> str:
    extra = {"raw": "(without)", "smoother": "(with smoothing)", "oracle": "(bound)"}
    return f"{condition}\n{extra[condition]}" if condition in extra else condition


def thresholds_figure(result: ExperimentResult, summary: dict, path: Path) -> None:
    """Two panels: thresholds (ours beside Table 2), and the detector's measure against
    stiffness per condition (median and interquartile range over subjects)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    conditions = list(result.thresholds)
    many = len(conditions) > 3  # names are tilted and the figure widens to fit them
    width = 11 + (0.45 * (len(conditions) - 3) if many else 0)
    fig, (left, right) = plt.subplots(
        1, 2, figsize=(width, 4.8 if many else 4.2), width_ratios=[1, 1.6]
    )
    x = np.arange(len(conditions))
    for i, condition in enumerate(conditions):
        ours = summary["thresholds_n_per_mm"][condition]
        left.errorbar(
            i - 0.12,
            ours["mean"],
            yerr=ours["sem"] or 0,
            fmt="o",
            capsize=5,
            color=_rgb(condition),
            label="the paper's rule, mean ± s.e.m." if i == 0 else None,
        )
        population = (summary.get("population") or {}).get("conditions", {}).get(condition)
        if population and population.get("mean_n_per_mm") is not None:
            mean = population["mean_n_per_mm"]
            # An end of the interval is None where it is unbounded (a tiny panel).
            low, high = (mean if v is None else v for v in population.get("mean_95") or [None] * 2)
            left.errorbar(
                i,
                mean,
                yerr=[[mean - low], [high - mean]],
                fmt="D",
                capsize=5,
                color=_rgb(condition),
                mfc="white",
                label="population model, 95 %" if i == 0 else None,
            )
        truth = (summary.get("noise_free") or {}).get("true_midpoints", {})
        truth = truth.get("conditions", {}).get(condition, {})
        if truth.get("mean") is not None:
            left.plot(
                [i - 0.2, i + 0.2], [truth["mean"]] * 2, color=_rgb(condition), lw=1, ls=":",
                label="subjects' true 50 % points (mean)" if i == 0 else None,
            )  # fmt: skip
        values = np.array(ours["per_subject"], dtype=float)
        jitter = np.linspace(-0.05, 0.05, len(values))
        left.scatter(i - 0.3 + jitter, values, s=8, color=_rgb(condition), alpha=0.35)
        if condition in PAPER_TABLE_2:
            mean, sem = PAPER_TABLE_2[condition]
            left.errorbar(
                i + 0.12,
                mean,
                yerr=sem,
                fmt="s",
                capsize=5,
                color="black",
                mfc="white",
                label="paper (Table 2)" if i == 0 else None,
            )
    if many:
        left.set_xticks(x, [c.replace("\n", " ") for c in map(_condition_label, conditions)])
        left.tick_params(axis="x", labelrotation=35)
        for label in left.get_xticklabels():
            label.set_horizontalalignment("right")
    else:
        left.set_xticks(x, [_condition_label(c) for c in conditions])
    left.set_xlim(-0.6, len(conditions) - 0.4)
    left.set_ylabel("stiffness threshold [N/mm]")
    left.set_title("thresholds (dots: subjects, by the rule)")
    # With many conditions thresholds cluster at the top of the grid (censored).
    left.legend(loc="lower right" if many else "upper left", fontsize=8)
    left.grid(alpha=0.3)

    grid = result.cfg.protocol.stiffness_grid()
    measure = result.measures.felt_vibration_n
    for condition in conditions:
        table = np.full((len(result.subjects), len(grid)), np.nan)
        for trial, value in zip(result.trials, measure, strict=True):
            if trial.condition == condition:
                table[trial.subject, trial.stiffness_index] = value
        q25, q50, q75 = np.nanpercentile(table, [25, 50, 75], axis=0)
        right.plot(grid, q50, "-o", ms=3, color=_rgb(condition), label=condition)
        right.fill_between(grid, q25, q75, color=_rgb(condition), alpha=0.2)
    right.axhline(
        result.level_n,
        color="black",
        lw=1,
        ls="--",
        label=f"annoyance level {result.level_n * 1e3:.1f} mN "
        + ("(fitted on raw)" if result.level_fitted else "(given)"),
    )
    right.set_xlabel("wall stiffness [N/mm]")
    right.set_ylabel("felt vibration [N, 250 Hz-equivalent]")
    right.set_title("detector measure per trial: median and IQR over subjects")
    right.legend(fontsize=8)
    right.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120, format="png")
    plt.close(fig)
