"""Figures of an experiment (matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mhi_mujoco.experiment import PAPER_TABLE_2, ExperimentResult
from mhi_mujoco.recording.style import ESTIMATOR_COLORS


def _rgb(condition: str) -> tuple[float, float, float]:
    r, g, b = ESTIMATOR_COLORS.get(condition, (90, 90, 90))
    return r / 255, g / 255, b / 255


def thresholds_figure(result: ExperimentResult, summary: dict, path: Path) -> None:
    """Two panels: thresholds (ours beside Table 2), and the detector's measure against
    stiffness per condition (median and interquartile range over subjects)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    conditions = list(result.thresholds)
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2), width_ratios=[1, 1.6])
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
            label="simulation" if i == 0 else None,
        )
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
    left.set_xticks(
        x, [f"{c}\n(with smoothing)" if c == "smoother" else f"{c}\n(without)" for c in conditions]
    )
    left.set_xlim(-0.6, len(conditions) - 0.4)
    left.set_ylabel("stiffness threshold [N/mm]")
    left.set_title("thresholds: mean ± s.e.m. (dots: subjects)")
    left.legend(loc="upper left", fontsize=8)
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
