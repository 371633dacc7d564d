"""The experiment's figure (``thresholds.png``; matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mhi_mujoco.outputs.recording.style import rgb as _rgb
from mhi_mujoco.studies.experiment.analysis import ExperimentResult
from mhi_mujoco.studies.experiment.config import PAPER_TABLE_2

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def _condition_label(condition: str) -> str:
    extra = {"raw": "(without)", "smoother": "(with smoothing)", "oracle": "(bound)"}
    return f"{condition}\n{extra[condition]}" if condition in extra else condition


def thresholds_figure(result: ExperimentResult, summary: dict, path: Path) -> None:
    """Write :func:`draw_thresholds`'s figure to the PNG ``path``."""
    fig = draw_thresholds(result, summary)
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=120, format="png")
    plt.close(fig)


def draw_thresholds(result: ExperimentResult, summary: dict) -> Figure:
    """Two panels: thresholds (ours beside Table 2), and the detector's measure against
    stiffness per condition (median and interquartile range over subjects, in mN as the
    annoyance level), as a headless matplotlib figure the caller saves and closes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    conditions = list(result.thresholds)
    many = len(conditions) > 3  # names are tilted and the figure widens to fit them
    width = 11 + (0.45 * (len(conditions) - 3) if many else 0)
    fig, (left, right) = plt.subplots(
        1, 2, figsize=(width, 4.8 if many else 4.2), width_ratios=[1, 1.6]
    )
    for i, condition in enumerate(conditions):
        _draw_thresholds(left, i, condition, summary)
    _label_thresholds(left, conditions, many)
    _draw_measures(right, result, conditions)
    fig.tight_layout()
    return fig


def _population_interval(summary: dict, condition: str) -> tuple[float, float, float] | None:
    """The population model's mean threshold of ``condition`` and its 95 % interval."""
    population = (summary.get("population") or {}).get("conditions", {}).get(condition)
    if not population or population.get("mean_n_per_mm") is None:
        return None
    mean = population["mean_n_per_mm"]
    # An end of the interval is None where it is unbounded (a tiny panel).
    low, high = (mean if v is None else v for v in population.get("mean_95") or [None] * 2)
    return mean, low, high


def _true_midpoint(summary: dict, condition: str) -> float | None:
    """The mean of the subjects' true 50 % points of ``condition``, where known."""
    truth = (summary.get("noise_free") or {}).get("true_midpoints", {})
    return truth.get("conditions", {}).get(condition, {}).get("mean")


def _draw_thresholds(ax, i: int, condition: str, summary: dict) -> None:
    """One condition's thresholds at x = ``i``: by the rule, the models', the paper's."""
    first, colour = i == 0, _rgb(condition)
    ours = summary["thresholds_n_per_mm"][condition]
    ax.errorbar(
        i - 0.12,
        ours["mean"],
        yerr=ours["sem"] or 0,
        fmt="o",
        capsize=5,
        color=colour,
        label="the paper's rule, mean ± s.e.m." if first else None,
    )
    population = _population_interval(summary, condition)
    if population is not None:
        mean, low, high = population
        ax.errorbar(
            i,
            mean,
            yerr=[[mean - low], [high - mean]],
            fmt="D",
            capsize=5,
            color=colour,
            mfc="white",
            label="population model, 95 %" if first else None,
        )
    truth = _true_midpoint(summary, condition)
    if truth is not None:
        ax.plot(
            [i - 0.2, i + 0.2], [truth] * 2, color=colour, lw=1, ls=":",
            label="subjects' true 50 % points (mean)" if first else None,
        )  # fmt: skip
    values = np.array(ours["per_subject"], dtype=float)
    jitter = np.linspace(-0.05, 0.05, len(values))
    ax.scatter(i - 0.3 + jitter, values, s=8, color=colour, alpha=0.35)
    if condition in PAPER_TABLE_2:
        mean, sem = PAPER_TABLE_2[condition]
        ax.errorbar(
            i + 0.12,
            mean,
            yerr=sem,
            fmt="s",
            capsize=5,
            color="black",
            mfc="white",
            label="paper (Table 2)" if first else None,
        )


def _label_thresholds(ax, conditions: list[str], many: bool) -> None:
    """The thresholds panel's ticks (tilted for ``many`` conditions), labels and legend."""
    x = np.arange(len(conditions))
    if many:
        ax.set_xticks(x, [c.replace("\n", " ") for c in map(_condition_label, conditions)])
        ax.tick_params(axis="x", labelrotation=35)
        for label in ax.get_xticklabels():
            label.set_horizontalalignment("right")
    else:
        ax.set_xticks(x, [_condition_label(c) for c in conditions])
    ax.set_xlim(-0.6, len(conditions) - 0.4)
    ax.set_ylabel("stiffness threshold [N/mm]")
    ax.set_title("thresholds (dots: subjects, by the rule)")
    # With many conditions thresholds cluster at the top of the grid (censored).
    ax.legend(loc="lower right" if many else "upper left", fontsize=8)
    ax.grid(alpha=0.3)


def _draw_measures(ax, result: ExperimentResult, conditions: list[str]) -> None:
    """The detector's measure over stiffness per condition, and the annoyance level."""
    grid = result.cfg.protocol.stiffness_grid()
    measure_mn = result.measures.felt_vibration_n * 1e3
    for condition in conditions:
        table = np.full((len(result.subjects), len(grid)), np.nan)
        for trial, value in zip(result.trials, measure_mn, strict=True):
            if trial.condition == condition:
                table[trial.subject, trial.stiffness_index] = value
        q25, q50, q75 = np.nanpercentile(table, [25, 50, 75], axis=0)
        ax.plot(grid, q50, "-o", ms=3, color=_rgb(condition), label=condition)
        ax.fill_between(grid, q25, q75, color=_rgb(condition), alpha=0.2)
    ax.axhline(
        result.level_n * 1e3,
        color="black",
        lw=1,
        ls="--",
        label=f"annoyance level {result.level_n * 1e3:.1f} mN "
        + ("(fitted on raw)" if result.level_fitted else "(given)"),
    )
    ax.set_xlabel("wall stiffness [N/mm]")
    ax.set_ylabel("felt vibration [mN, 250 Hz-equivalent]")
    ax.set_title("detector measure per trial: median and IQR over subjects")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
