"""The leaderboard's figure (``pareto.png``; matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from mhi_mujoco.analysis.leaderboard import Row, pareto_front, trial_names
from mhi_mujoco.outputs.recording.style import color

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

# Points nearer one another than this fraction of the axes (on both, in their scale)
# are drawn on top of one another: they are named together next to them.
COINCIDE = 0.01


def pareto_figure(rows: list[Row], path: Path, title: str) -> None:
    """Write :func:`draw_pareto`'s figure of ``rows`` to the PNG ``path``."""
    fig = draw_pareto(rows, title)
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=120, format="png")
    plt.close(fig)


def draw_pareto(rows: list[Row], title: str) -> Figure:
    """Felt vibration against estimation error, one point per leaderboard row.

    Each estimator is a point in its colour, named in the legend (a repeated name in
    a variant of the colour; the gain K where it has one), the Pareto front of the real
    estimators a dashed staircase (everything above and right of it is beaten), and
    the oracle a hollow marker: a bound, not a contender. Points that coincide (within
    COINCIDE of the axes) are also named together next to them (``smoother = fusion``),
    since the last one drawn hides the others. Rows without both values (a failed
    trial) are left out. Both axes are logarithmic when every value is positive, since
    the oracle sits orders of magnitude below the rest.

    Args:
      rows: the rows of :func:`leaderboard.leaderboard_rows`.
      title: the figure's title.

    Returns:
      The matplotlib figure (headless; the caller saves and closes it).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x_key, y_key = "felt_vibration_n", "estimate_error_rms_m"
    x_mn: dict[int, float] = {}
    y_mm: dict[int, float] = {}
    for i, row in enumerate(rows):
        x, y = row[x_key], row[y_key]
        if x is not None and y is not None:
            x_mn[i], y_mm[i] = float(x) * 1e3, float(y) * 1e3
    shown = list(x_mn)
    fig, ax = plt.subplots(figsize=(9, 5))
    labels: list[str] = []  # unique per trial, as ``recording.trial_labels`` makes them
    seen: dict[str, int] = {}
    for name in trial_names(rows):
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
    _name_coinciding(ax, [(x_mn[i], y_mm[i]) for i in shown], [labels[i] for i in shown])
    if shown:
        # Outside the axes: points of similar estimators cluster, their labels would not.
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False)
    ax.set_xlabel("felt vibration [mN, 250 Hz-equivalent]")
    ax.set_ylabel("estimation error, rms [mm]")
    fig.suptitle(title)
    ax.set_title("lower-left is better: less felt vibration, smaller error", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    return fig


def _name_coinciding(ax: Axes, points: list[tuple[float, float]], labels: list[str]) -> None:
    """Name each group of points that sit on one another together, next to the group
    (``smoother = fusion``): within COINCIDE of the axes' span on both axes, measured in
    their scale (logarithmic or not) once their limits are set."""
    if not points:
        return
    where = (ax.transScale + ax.transLimits).transform(points)  # axes fractions, (P, 2)
    groups: list[list[int]] = []
    for i, at in enumerate(where):
        group = next((g for g in groups if (abs(where[g[0]] - at) <= COINCIDE).all()), None)
        if group is None:
            groups.append([i])
        else:
            group.append(i)
    for group in groups:
        if len(group) > 1:
            ax.annotate(
                " = ".join(labels[i] for i in group),
                points[group[0]],
                xytext=(7, 7),
                textcoords="offset points",
                fontsize=8,
            )
