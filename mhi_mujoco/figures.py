"""Figures of an experiment (matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mhi_mujoco.experiment import PAPER_TABLE_2, ExperimentResult
from mhi_mujoco.leaderboard import Row, pareto_front
from mhi_mujoco.recording.style import ESTIMATOR_COLORS, color


def _rgb(condition: str) -> tuple[float, float, float]:
    r, g, b = ESTIMATOR_COLORS.get(condition, (90, 90, 90))
    return r / 255, g / 255, b / 255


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


def pareto_figure(rows: list[Row], path: Path, title: str) -> None:
    """Felt vibration against estimation error, one point per leaderboard row.

    Each estimator is a point in its colour, named in the legend (a repeated name in
    a variant of the colour; the gain K where it has one), the Pareto front of the real
    estimators a dashed staircase (everything above and right of it is beaten), and
    the oracle a hollow marker: a bound, not a contender. Rows without both values (a
    failed trial) are left out. Both axes are logarithmic when every value is
    positive, since the oracle sits orders of magnitude below the rest.

    Args:
      rows: the rows of :func:`leaderboard.leaderboard_rows`.
      path: the PNG to write.
      title: the figure's title.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x_key, y_key = "felt_vibration_n", "estimate_error_rms_m"
    shown = [i for i, row in enumerate(rows) if row[x_key] is not None and row[y_key] is not None]
    x_mn = {i: float(rows[i][x_key]) * 1e3 for i in shown}
    y_mm = {i: float(rows[i][y_key]) * 1e3 for i in shown}
    fig, ax = plt.subplots(figsize=(9, 5))
    labels, seen = [], {}  # unique per trial, as ``recording.trial_labels`` makes them
    for row in rows:
        name = str(row["estimator"])
        seen[name] = seen.get(name, 0) + 1
        labels.append(name if seen[name] == 1 else f"{name}_{seen[name]}")
    for i in shown:
        row, label = rows[i], labels[i]
        rgb = tuple(c / 255 for c in color(label))
        if row["oracle"]:
            ax.plot(
                x_mn[i], y_mm[i], "o", ms=9, mfc="none", mec=rgb, mew=1.8, label="oracle (bound)"
            )
        else:
            text = label if row["gain_K"] is None else f"{label} (K = {row['gain_K']:.2f})"
            ax.plot(x_mn[i], y_mm[i], "o", ms=8, color=rgb, label=text)
    if shown and all(x_mn[i] > 0 and y_mm[i] > 0 for i in shown):
        ax.set_xscale("log")
        ax.set_yscale("log")
    ax.margins(0.15)
    ax.autoscale_view()
    front = sorted(pareto_front(rows, x_key, y_key), key=lambda i: x_mn[i])
    if front:
        # The staircase bounding what the front beats, run out to the axes' top and
        # right so that a front of one point still shows as its corner.
        (_, x_end), (_, y_top) = ax.get_xlim(), ax.get_ylim()
        xs = [x_mn[front[0]], *(x_mn[i] for i in front), x_end]
        ys = [y_top, *(y_mm[i] for i in front), y_mm[front[-1]]]
        ax.step(xs, ys, where="post", ls="--", lw=1, color="black", label="Pareto front")
        ax.set_xlim(right=x_end)
        ax.set_ylim(top=y_top)
    if shown:
        # Outside the axes: points of similar estimators cluster, their labels would not.
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False)
    ax.set_xlabel("felt vibration [mN, 250 Hz-equivalent]")
    ax.set_ylabel("estimation error, rms [mm]")
    fig.suptitle(title)
    ax.set_title("lower-left is better: less felt vibration, smaller error", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=120, format="png")
    plt.close(fig)


def coverage_figure(summary: dict, path: Path) -> None:
    """Coverage of the population model's 95 % intervals per case: the ratio's and each
    condition's mean's share of panels whose interval held the truth, with Wilson's 95 %
    interval, against the nominal 95 % and the 92-98 % band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = summary["cases"]
    fig, ax = plt.subplots(figsize=(1.6 * len(cases) + 3, 3.8))
    quantities = (
        ("ratio", "ratio smoother / raw", "black"),
        ("raw", "raw mean", _rgb("raw")),
        ("smoother", "smoother mean", _rgb("smoother")),
    )
    for q, (key, label, colour) in enumerate(quantities):
        for i, case in enumerate(cases):
            entry = case.get("ratio") if key == "ratio" else case["means"].get(key)
            if entry is None:
                continue
            low, high = entry["share_95"]
            x = i + (q - 1) * 0.22
            share = entry["share"]
            spread = [[max(share - low, 0.0)], [max(high - share, 0.0)]]
            ax.errorbar(
                x,
                share,
                yerr=spread,
                fmt="o" if key == "ratio" else "s",
                color=colour,
                capsize=4,
                label=label if i == 0 else None,
            )
    ax.axhspan(0.92, 0.98, color="green", alpha=0.1, label="92-98 %")
    ax.axhline(0.95, color="green", lw=1, ls="--")
    ax.set_xticks(range(len(cases)), [c["name"] for c in cases])
    ax.set_ylabel("share of panels covered")
    ax.set_ylim(0.8, 1.0)
    ax.set_title(
        f"population model, 95 % intervals: {summary['panels']} panels of "
        f"{summary['subjects']} subjects per case",
        fontsize=10,
    )
    ax.legend(fontsize=8, loc="lower left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)
