"""The figure of a sweep (``sweep.png``): a line plot over one swept key, or a heatmap
over two (matplotlib, headless).

Every point shown is the mean over the seeds, and over the swept keys the figure does
not show, of the trials that did not fail. Over a smoother gain key the x axis is the
gain K each trial ran with (0, "equation 3", lands on its value), and equation 3's K
for the base scenario is marked.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from mhi_mujoco.studies.sweep.grid import PlotCfg, SweepPlan, gain_keys, resolved_plot

# Axis labels and the factor from SI to the unit shown.
_LABELS: dict[str, tuple[str, float]] = {
    "felt_vibration_n": ("felt vibration [mN, 250 Hz-equivalent]", 1e3),
    "estimate_error_rms_m": ("estimation error, rms [mm]", 1e3),
    "estimate_error_max_m": ("estimation error, max [mm]", 1e3),
    "vibration_rms_n": ("force ripple 20–500 Hz [mN rms]", 1e3),
    "vibration_above_100hz_rms_n": ("force ripple above 100 Hz [mN rms]", 1e3),
    "force_jump_max_n": ("largest force step [N]", 1.0),
    "force_max_n": ("largest force [N]", 1.0),
    "penetration_max_m": ("largest penetration [mm]", 1e3),
    "gain_K": ("smoother gain K", 1.0),
    "timing.platform_period_s": ("TM, platform period [ms]", 1e3),
    "timing.haptic_period_s": ("TH, haptic period [ms]", 1e3),
    "sensing.odometry_quantum_m": ("δM, odometry quantum [mm]", 1e3),
    "sensing.encoder_quantum_m": ("δH, encoder quantum [mm]", 1e3),
    "platform.max_speed_m_per_s": ("VM, platform max speed [m/s]", 1.0),
    "wall.stiffness_n_per_mm": ("wall stiffness [N/mm]", 1.0),
    "estimator.name": ("estimator", 1.0),
}


def _label(name: str) -> tuple[str, float]:
    if name in gain_keys():
        return "smoother gain K", 1.0
    return _LABELS.get(name, (name, 1.0))


def _seeds(count: int) -> str:
    return f"{count} seed" + ("" if count == 1 else "s")


def _tick(value: float) -> str:
    """A colour bar's tick label: plain numbers, on a log scale only at 1, 2 and 5 × 10^k."""
    if value <= 0:
        return f"{value:g}"
    mantissa = value / 10 ** math.floor(math.log10(value) + 1e-9)
    return f"{value:g}" if min(abs(mantissa - m) for m in (1, 2, 5)) < 1e-6 else ""


def _hashable(value: Any) -> Any:
    return tuple(map(_hashable, value)) if isinstance(value, (list, tuple)) else value


def _text(value: Any, scale: float) -> str:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return f"{value * scale:.4g}"
    return str(value)


def _means(table: dict[str, list], by: list[str], metric: str) -> dict[tuple, np.ndarray]:
    """Per distinct values of ``by``: the metric's values of the trials that did not
    fail (means are taken by the caller)."""
    groups: dict[tuple, list[float]] = {}
    columns = [table[name] for name in by]
    for t, value in enumerate(table[metric]):
        if value is None or table["failed"][t]:
            continue
        key = tuple(_hashable(c[t]) for c in columns)
        groups.setdefault(key, []).append(value)
    return {k: np.array(v) for k, v in groups.items()}


def _order(values: list) -> list:
    """Distinct values in axis order: ascending numbers, else first appearance."""
    distinct = list(dict.fromkeys(_hashable(v) for v in values))
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in distinct):
        return sorted(distinct)
    return distinct


def sweep_figure(
    plan: SweepPlan, table: dict[str, list], summary: dict[str, Any], path: Path
) -> None:
    """Write the sweep's figure as a PNG.

    Args:
      plan: the sweep.
      table: its results by column (``studies.sweep.report.result_table``).
      summary: its ``sweep.json`` (for equation 3's K and the title).
      path: the file to write.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plot = resolved_plot(plan.cfg)
    table = dict(table)
    if plot.x in gain_keys():  # the K each trial ran with: 0 means equation 3's
        table[plot.x] = [
            k if k is not None else v for k, v in zip(table["gain_K"], table[plot.x], strict=True)
        ]
    sampled = {k for k, _, _ in plan.cfg.sample.ranges}
    heatmap = len(plot.y) == 1 and plot.y[0] in plan.keys
    fig, note = (_heatmap if heatmap else _lines)(plt, plot, table, sampled, summary)
    title = summary["sweep"] + (f": {summary['description']}" if summary["description"] else "")
    fig.suptitle(f"{title}\n{note}", fontsize=10)
    fig.savefig(path, dpi=120, format="png")
    plt.close(fig)


def _lines(plt, plot: PlotCfg, table, sampled: set[str], summary):
    """One panel per metric of ``y``, one line per value of ``hue``."""
    from mhi_mujoco.outputs.recording.style import color

    metrics = plot.y
    ncols = min(len(metrics), 3)
    nrows = math.ceil(len(metrics) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(5.2 * ncols, 4.0 * nrows), squeeze=False)
    xlabel, xscale = _label(plot.x)
    xs = _order(table[plot.x])
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in xs)
    hues = _order(table[plot.hue]) if plot.hue else [None]
    palette = plt.get_cmap("tab10")
    reference = summary.get("equation_3")
    for panel, metric in enumerate(metrics):
        ax = axes[panel // ncols][panel % ncols]
        ylabel, yscale = _label(metric)
        by = [plot.x] + ([plot.hue] if plot.hue else [])
        groups = _means(table, by, metric)
        for h, hue in enumerate(hues):
            if plot.hue == "estimator.name":
                rgb = tuple(c / 255 for c in color(str(hue)))
            else:
                rgb = palette(h % 10)
            keys = [(x, hue) if plot.hue else (x,) for x in xs]
            rows = [(k[0], groups[k]) for k in keys if k in groups]
            if not rows:
                continue
            position = [x * xscale if numeric else xs.index(x) for x, _ in rows]
            mean = np.array([v.mean() for _, v in rows]) * yscale
            low = np.array([v.min() for _, v in rows]) * yscale
            high = np.array([v.max() for _, v in rows]) * yscale
            label = (
                None
                if hue is None
                else f"{_label(plot.hue)[0]} = {_text(hue, _label(plot.hue)[1])}"
            )
            if plot.x in sampled:
                ax.plot(position, mean, "o", ms=4, color=rgb, label=label)
                continue
            ax.plot(position, mean, "-o", ms=4, color=rgb, label=label)
            ax.fill_between(position, low, high, color=rgb, alpha=0.15, lw=0)
            if hue is None:
                best = int(np.argmin(mean))
                ax.plot(
                    position[best],
                    mean[best],
                    "*",
                    ms=14,
                    color="black",
                    zorder=5,
                    label=f"lowest at {_text(rows[best][0], xscale)}",
                )
        if reference and plot.x in gain_keys():
            ax.axvline(
                reference["gain_K"],
                color="black",
                ls="--",
                lw=1,
                label=f"equation 3: K = {reference['gain_K']:.3f}",
            )
        if not numeric:
            ax.set_xticks(range(len(xs)), [_text(x, xscale) for x in xs])
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
        else:
            ax.text(0.5, 0.5, "no trial finished", ha="center", transform=ax.transAxes)
    for panel in range(len(metrics), nrows * ncols):
        axes[panel // ncols][panel % ncols].set_visible(False)
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    return fig, f"lines: the mean over {_seeds(summary['seeds'])}; bands: their range"


def _heatmap(plt, plot: PlotCfg, table, sampled: set[str], summary):
    """One row of panels per metric of ``z``, one column per value of ``hue``."""
    ykey = plot.y[0]
    xs, ys = _order(table[plot.x]), _order(table[ykey])
    hues = _order(table[plot.hue]) if plot.hue else [None]
    xlabel, xscale = _label(plot.x)
    ylabel, yscale = _label(ykey)
    xticks, yticks = [_text(x, xscale) for x in xs], [_text(y, yscale) for y in ys]
    scatter = plot.x in sampled or ykey in sampled
    nrows, ncols = len(plot.z), len(hues)
    fig, axes = plt.subplots(
        nrows,
        ncols,
        figsize=(3.6 * ncols + 1.2, 3.3 * nrows + 0.6),
        squeeze=False,
        layout="constrained",
    )
    by = [plot.x, ykey] + ([plot.hue] if plot.hue else [])
    for row, metric in enumerate(plot.z):
        label, scale = _label(metric)
        cells = {k: v.mean() * scale for k, v in _means(table, by, metric).items()}
        norm = _norm(cells)
        image = None
        for col, hue in enumerate(hues):
            ax = axes[row][col]
            hue_key = (hue,) if plot.hue else ()  # the end of this panel's cell keys
            if scatter:
                image = _draw_points(ax, cells, hue_key, norm, xscale, yscale)
            else:
                grid = _cell_grid(cells, xs, ys, hue_key)
                image = _draw_cells(ax, grid, norm, xticks, yticks)
            if row == 0 and hue is not None:
                ax.set_title(_hue_title(plot.hue, hue), fontsize=10)
            if row == nrows - 1:
                ax.set_xlabel(xlabel)
            if col == 0:
                ax.set_ylabel(ylabel)
        if image is not None:
            _colour_bar(fig, image, list(axes[row]), label, norm)
    return fig, f"each cell: the mean over {_seeds(summary['seeds'])}"


def _norm(cells: dict[tuple, float]):
    """A metric's colour scale: logarithmic where its values are positive over a decade."""
    from matplotlib.colors import LogNorm, Normalize

    finite = [v for v in cells.values() if np.isfinite(v)]
    if finite and min(finite) > 0 and max(finite) / min(finite) > 10:
        return LogNorm(min(finite), max(finite))
    return Normalize(min(finite, default=0.0), max(finite, default=1.0))


def _draw_points(ax, cells: dict[tuple, float], hue_key: tuple, norm, xscale, yscale):
    """A sampled sweep's panel: a dot per point, coloured by its mean."""
    points = [(k[0], k[1], v) for k, v in cells.items() if k[2:] == hue_key]
    return ax.scatter(
        [p[0] * xscale for p in points],
        [p[1] * yscale for p in points],
        c=[p[2] for p in points],
        norm=norm,
        cmap="viridis",
        s=25,
    )


def _cell_grid(cells: dict[tuple, float], xs: list, ys: list, hue_key: tuple) -> np.ndarray:
    """A panel's means, (y, x), NaN where no trial finished."""
    grid = np.full((len(ys), len(xs)), np.nan)
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            grid[i, j] = cells.get((x, y, *hue_key), np.nan)
    return grid


def _draw_cells(ax, grid: np.ndarray, norm, xticks: list[str], yticks: list[str]):
    """A grid sweep's panel: a cell per point, coloured by its mean and labelled with it."""
    image = ax.imshow(grid, origin="lower", aspect="auto", norm=norm, cmap="viridis")
    for i, j in np.ndindex(grid.shape):
        if np.isfinite(grid[i, j]):
            red, green, blue, _ = image.cmap(image.norm(grid[i, j]))
            dark = 0.299 * red + 0.587 * green + 0.114 * blue < 0.5
            ax.text(
                j,
                i,
                f"{grid[i, j]:.3g}",
                ha="center",
                va="center",
                fontsize=7,
                color="white" if dark else "black",
            )
    ax.set_xticks(range(len(xticks)), xticks)
    ax.set_yticks(range(len(yticks)), yticks)
    return image


def _hue_title(key: str, value: Any) -> str:
    """A column's title: an estimator by its name, another key as key = value."""
    label, scale = _label(key)
    return _text(value, scale) if key == "estimator.name" else f"{label} = {_text(value, scale)}"


def _colour_bar(fig, image, axes: list, label: str, norm) -> None:
    """A row's colour bar, with plain numbers (at 1, 2 and 5 × 10^k on a log scale)."""
    from matplotlib.colors import LogNorm
    from matplotlib.ticker import FuncFormatter, NullFormatter

    bar = fig.colorbar(image, ax=axes, label=label, shrink=0.9, pad=0.02)
    plain = FuncFormatter(lambda v, _: _tick(v))
    bar.ax.yaxis.set_major_formatter(plain)
    bar.ax.yaxis.set_minor_formatter(plain if isinstance(norm, LogNorm) else NullFormatter())
