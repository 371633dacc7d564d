"""The Z-width figure (matplotlib, headless): the simulated stability boundary over the
rendered damping B, per group, with the analytic curves drawn over it.

x is B and y the stiffness K (log), both in the units the sweep keys name
(``wall.damping_n_s_per_mm``: N·s/mm, ``wall.stiffness_n_per_mm``: N/mm); the curves
of :mod:`mhi_mujoco.studies.zwidth.analysis` are computed in SI and converted once.

The curves answer two questions and are drawn apart: the device's passivity (its own
damping, black), and the stability of the device coupled to the hand (b = device +
hand: the Colgate–Schenkel estimate, blue dashed, and the exact boundary of the 1-DoF
model, green, with the full model's linearised boundary of each row as a green star);
the other bounds (Abbott–Okamura, TM, Diolaiti) in grey and red. Each group's simulated
boundary is its estimate (diamond: the growth rate's root, or the votes' 50 % crossing
for a table without growth rates; open where it is a bracket's geometric mean) with
its 95 % interval as an error bar, over a light band between the largest stable and
smallest unstable stiffness that ran.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mhi_mujoco.analysis.passivity import (
    COUPLED_BOUND,
    DEVICE_PASSIVITY,
    EXACT_BOUNDARY,
    ZwidthTheory,
)
from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.studies.zwidth.analysis import (
    group_keys_of,
    key_unit,
)

# Each analytic curve's style, by the start of its label (ZwidthTheory.curves).
_CURVE_STYLES = (
    (DEVICE_PASSIVITY, {"color": "black", "ls": "-", "lw": 1.6}),
    (COUPLED_BOUND, {"color": "tab:blue", "ls": "--", "lw": 1.4}),
    (EXACT_BOUNDARY, {"color": "tab:green", "ls": "-", "lw": 2.2, "alpha": 0.85}),
    ("Abbott–Okamura, TH", {"color": "0.35", "ls": "-.", "lw": 1.0}),
    ("Abbott–Okamura, TM", {"color": "0.6", "ls": "-.", "lw": 1.0}),
    ("Colgate–Schenkel, T = TM", {"color": "0.6", "ls": "--", "lw": 1.0}),
    ("Diolaiti", {"color": "tab:red", "ls": ":", "lw": 1.6}),
)
_OTHER_STYLE = {"color": "tab:purple", "ls": "-", "lw": 1.0}
# Points along each analytic curve: the exact boundary costs a few ms per point.
_SAMPLES = 160
_DECADE = 30.0  # how far beyond the simulated values the K axis may reach for the curves


def _unit(key: str) -> tuple[str, float]:
    unit = key_unit(key)
    if unit is None:
        raise ScenarioError(
            f"{key!r}: its unit cannot be read from its name; "
            "name it with _n_per_mm, _n_per_m, _n_s_per_mm or _n_s_per_m"
        )
    return unit


def _tick(value: float, mantissas: tuple[int, ...]) -> str:
    """A log axis's tick label: a plain number, only at the given m × 10^k."""
    if value <= 0:
        return ""
    mantissa = value / 10 ** np.floor(np.log10(value) + 1e-9)
    return f"{value:g}" if min(abs(mantissa - m) for m in mantissas) < 1e-6 else ""


def _group_label(keys: list[str], values: tuple) -> str:
    """A group's legend entry: an estimator by its name, other keys as key = value."""
    if not keys:
        return "simulated"
    return ", ".join(
        str(v) if k == "estimator.name" else f"{k} = {v}" for k, v in zip(keys, values, strict=True)
    )


def _group_colour(keys: list[str], values: tuple, index: int, palette) -> tuple:
    if keys == ["estimator.name"]:
        from mhi_mujoco.outputs.recording.style import color

        return tuple(c / 255 for c in color(str(values[0])))
    return palette(index % 10)


def _style(label: str) -> dict[str, Any]:
    return next((style for start, style in _CURVE_STYLES if label.startswith(start)), _OTHER_STYLE)


def _value(row: Mapping[str, Any], field: str) -> float:
    """A row's field as a float, NaN where it is missing or None (old rows)."""
    value = row.get(field)
    return np.nan if value is None else float(value)


def _k_range(data: np.ndarray, curves: list[np.ndarray]) -> tuple[float, float]:
    """The K axis: the simulated values with some margin, widened to take in the curves
    up to a decade beyond them."""
    data = data[np.isfinite(data) & (data > 0)]
    theory = np.concatenate([c[np.isfinite(c) & (c > 0)] for c in curves])
    if not data.size:
        data = theory if theory.size else np.array([1e-3, 1.0])
    low, high = data.min() / 2.0, data.max() * 2.0
    if theory.size:
        low = max(min(low, theory.min() / 1.5), data.min() / _DECADE)
        high = min(max(high, theory.max() * 1.5), data.max() * _DECADE)
    return low, high


def _b_range(values: np.ndarray, zero_at: float) -> tuple[float, float]:
    """The B axis: the simulated damping values with a margin; for a single value, wide
    enough to show where the passivity bounds reach zero."""
    low, high = float(values.min()), float(values.max())
    if high == low:
        high = low + max(abs(low), zero_at, 1e-12) * 1.2
    pad = 0.04 * (high - low)
    return low - pad, high + pad


def zwidth_figure(
    rows: Sequence[Mapping[str, Any]],
    theory: ZwidthTheory,
    path: Path,
    stiffness_label: str | None = None,
    damping_label: str | None = None,
) -> None:
    """Write the Z-width figure of one device as a PNG.

    Args:
      rows: boundary rows (``zwidth.zwidth_boundary``), of one stiffness and one damping
        key.
      theory: the device and rates the analytic curves are drawn for.
      path: the file to write.
      stiffness_label, damping_label: axis labels; by default the quantity and the unit
        the keys name.
    """
    zwidth_panels([("", rows, theory)], path, stiffness_label, damping_label)


def zwidth_panels(
    panels: Sequence[tuple[str, Sequence[Mapping[str, Any]], ZwidthTheory]],
    path: Path,
    stiffness_label: str | None = None,
    damping_label: str | None = None,
) -> None:
    """Write a Z-width figure with one panel per device (an imperfection, a grip), each
    with its own analytic curves, as a PNG.

    Args:
      panels: (title, boundary rows, theory) per panel.
      path: the file to write.
      stiffness_label, damping_label: axis labels (see :func:`zwidth_figure`).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not panels or not all(rows for _, rows, _ in panels):
        raise ScenarioError("zwidth figure: no boundary rows to draw")
    ncols = min(3, len(panels))
    nrows = -(-len(panels) // ncols)
    fig, axes = plt.subplots(
        nrows, ncols, figsize=(6.4 * ncols, 7.6 * nrows + 0.8), layout="constrained",
        squeeze=False,
    )  # fmt: skip
    for ax, (title, rows, theory) in zip(axes.flat, panels, strict=False):
        handles, labels = _draw(ax, rows, theory, title, stiffness_label, damping_label)
        # Below the axes: the curves and estimates stay visible.
        ax.legend(
            handles, labels, fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.09),
            ncol=1, framealpha=0.85,
        )  # fmt: skip
    for ax in list(axes.flat)[len(panels) :]:
        ax.set_visible(False)
    fig.suptitle(
        "Z-width: simulated boundary (diamonds: the growth rate's root, 95 % interval; "
        "bands: bracket)\nover the device's passivity (sufficient, not necessary)\nand the "
        "device + hand boundary (exact: the 1-DoF model's line, the full model's stars)",
        fontsize=8,
    )
    fig.savefig(path, dpi=120 if len(panels) == 1 else 90, format="png")
    plt.close(fig)


def _draw(ax, rows, theory: ZwidthTheory, title: str, stiffness_label, damping_label):
    """One panel: the curves, the groups' boundaries; returns its legend entries."""
    if not rows:
        raise ScenarioError("zwidth figure: no boundary rows to draw")
    stiffness_key, damping_key = rows[0]["stiffness_key"], rows[0]["damping_key"]
    if any((r["stiffness_key"], r["damping_key"]) != (stiffness_key, damping_key) for r in rows):
        raise ScenarioError("zwidth figure: the rows come from different stiffness or damping keys")
    k_unit, k_si = _unit(stiffness_key)
    b_unit, b_si = _unit(damping_key)

    damping = np.array([r[damping_key] for r in rows], dtype=float)
    b_low, b_high = _b_range(damping, theory.coupled_damping_n_s_per_m / b_si)
    b_grid = np.linspace(max(b_low, 0.0) if damping.min() >= 0 else b_low, b_high, _SAMPLES)
    curves = {
        label: k / k_si for label, k in theory.curves(b_grid * b_si).items()
    }  # [stiffness unit] over b_grid [damping unit]
    k_low, k_high = _k_range(_simulated_stiffness(rows), list(curves.values()))

    _draw_bounds(ax, b_grid, curves, k_low, k_high)
    seen = _draw_groups(ax, rows, damping_key, b_high - b_low, k_low, k_high)
    handles, labels = _panel_legend(ax, seen)
    _format_axes(
        ax,
        (b_low, b_high),
        (k_low, k_high),
        damping_label or f"virtual damping B [{b_unit}]",
        stiffness_label or f"virtual stiffness K [{k_unit}]",
    )
    ax.set_title((f"{title}\n" if title else "") + _panel_note(theory, rows), fontsize=8)
    return handles, labels


def _simulated_stiffness(rows) -> np.ndarray:
    """Every stiffness the rows report (grid brackets, estimates and their intervals)."""
    return np.array(
        [
            v
            for r in rows
            for v in (
                r["stable_max"], r["unstable_min"], r.get("boundary"), r.get("boundary_low"),
                r.get("boundary_high"),
            )
            if v is not None
        ],
        dtype=float,
    )  # fmt: skip


def _draw_bounds(ax, b_grid: np.ndarray, curves: dict[str, np.ndarray], k_low, k_high) -> None:
    """The analytic curves, each labelled where it repeats another or lies off the axes."""
    drawn: dict[str, np.ndarray] = {}
    for label, k in curves.items():
        style = _style(label)
        shown = np.where(k > 0, k, np.nan)
        finite = shown[np.isfinite(shown)]
        same = next((d for d, v in drawn.items() if np.allclose(v, shown, equal_nan=True)), None)
        drawn[label] = shown
        if same is not None:
            label += f" (= {same.split(' (')[0]} here)"
        elif not finite.size:
            label += " (0 over this range)"
        elif finite.min() > k_high:
            label += f" (above: ≥ {finite.min():.3g})"
        elif finite.max() < k_low:
            label += f" (below: ≤ {finite.max():.3g})"
        # Clipped just past the axes, so a curve leaves the plot at its edge.
        ax.plot(b_grid, np.clip(shown, k_low / 2, k_high * 2), label=label, **style)


def _draw_groups(ax, rows, damping_key: str, span: float, k_low, k_high) -> set[str]:
    """Each group's brackets and estimates, side by side; returns the kinds of marker drawn."""
    import matplotlib.pyplot as plt

    keys = group_keys_of(rows[0])
    palette = plt.get_cmap("tab10")
    groups = list(dict.fromkeys(tuple(r[k] for k in keys) for r in rows))
    seen: set[str] = set()
    for g, values in enumerate(groups):
        mine = sorted(
            (r for r in rows if tuple(r[k] for k in keys) == values), key=lambda r: r[damping_key]
        )
        rgb = _group_colour(keys, values, g, palette)
        x = np.array([r[damping_key] for r in mine], dtype=float)
        # Groups side by side, not on top of one another.
        xs = x + (g - (len(groups) - 1) / 2) * 0.012 * span
        seen |= _draw_brackets(ax, mine, x, xs, rgb, _group_label(keys, values))
        seen |= _estimates(ax, mine, xs, rgb, k_low, k_high)
        exact = np.array([_value(r, "exact") for r in mine])
        if np.isfinite(exact).any():
            ax.plot(x, exact, "*", ms=9, color="tab:green", mec="black", mew=0.5, zorder=4)
            seen.add("exact")
    return seen


def _draw_brackets(ax, rows, x: np.ndarray, xs: np.ndarray, rgb, label: str) -> set[str]:
    """A group's grid brackets: a band over them, a marker at each end; returns the statuses."""
    low = np.array(
        [np.nan if r["stable_max"] is None else r["stable_max"] for r in rows], dtype=float
    )
    high = np.array(
        [np.nan if r["unstable_min"] is None else r["unstable_min"] for r in rows], dtype=float
    )
    status = [r["status"] for r in rows]
    bracketed = np.array([s == "bracketed" for s in status])
    ax.fill_between(x, low, high, where=bracketed, color=rgb, alpha=0.22, lw=0, interpolate=False)
    ax.plot([], [], color=rgb, lw=6, alpha=0.5, label=label)
    for i, s in enumerate(status):
        if s == "bracketed":
            ax.plot(xs[i], low[i], "o", ms=3.5, color=rgb, alpha=0.7)
            ax.plot(xs[i], high[i], "o", ms=3.5, color=rgb, mfc="white", alpha=0.7)
        elif s == "below_grid":
            ax.plot(xs[i], high[i], "v", ms=8, color=rgb, mfc="white")
        elif s == "above_grid":
            ax.plot(xs[i], low[i], "^", ms=8, color=rgb, mfc="white")
    return set(status)


def _panel_legend(ax, seen: set[str]) -> tuple[list, list[str]]:
    """The panel's legend entries: its curves and groups, then the kinds of marker drawn."""
    from matplotlib.lines import Line2D

    markers = {
        "growth_root": [
            _estimate_marker(Line2D, "estimate (growth rate's root) and 95 % interval")
        ],
        "bracket": [
            _estimate_marker(
                Line2D, "no line of growth rates: bracket, its geometric mean", mfc="white"
            )
        ],
        "exact": [
            Line2D(
                [],
                [],
                marker="*",
                color="tab:green",
                mec="black",
                mew=0.5,
                ls="",
                ms=9,
                label="full model, linearised (exact)",
            )
        ],
        "logistic": [_estimate_marker(Line2D, "estimate (logistic 50 %) and 95 % interval")],
        "separated": [
            _estimate_marker(Line2D, "votes separate: bracket, its geometric mean", mfc="white")
        ],
        "bracketed": [
            Line2D([], [], marker="o", color="0.3", ls="", label="largest stable K"),
            Line2D(
                [], [], marker="o", color="0.3", mfc="white", ls="", label="smallest unstable K"
            ),
        ],
        "below_grid": [_open_marker(Line2D, "v", "boundary below the grid")],
        "above_grid": [_open_marker(Line2D, "^", "boundary above the grid")],
    }
    handles, labels = ax.get_legend_handles_labels()
    for s, extra in markers.items():
        if s in seen:
            handles += extra
            labels += [h.get_label() for h in extra]
    return handles, labels


def _format_axes(ax, b_range: tuple, k_range: tuple, xlabel: str, ylabel: str) -> None:
    """The panel's axes: B linear, K logarithmic with plain-number ticks, and a grid."""
    from matplotlib.ticker import FuncFormatter

    ax.set_yscale("log")
    ax.set_ylim(*k_range)
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: _tick(v, (1,))))
    ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _: _tick(v, (2, 5))))
    ax.set_xlim(*b_range)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3, which="both")


def _panel_note(theory: ZwidthTheory, rows) -> str:
    """The panel's subtitle: the device and rates the curves are drawn for."""
    non_monotone = sum(r["non_monotone"] for r in rows)
    mass = "" if theory.mass_kg is None else f"m = {theory.mass_kg:.3g} kg, "
    return (
        f"b = {theory.own_damping_n_s_per_m:.3g} (device) + "
        f"{theory.hand_damping_n_s_per_m:.3g} (hand) N·s/m, {mass}"
        f"k_h = {theory.hand_stiffness_n_per_m:g} N/m, f_c = {theory.coulomb_friction_n:g} N\n"
        f"TH = {theory.haptic_period_s * 1e3:g} ms, TM = {theory.platform_period_s * 1e3:g} ms, "
        f"δH = {theory.encoder_quantum_m * 1e3:g} mm, δM = {theory.odometry_quantum_m * 1e3:g} mm"
        + (f"; {non_monotone} non-monotone grid value(s)" if non_monotone else "")
    )


def _estimates(ax, rows, xs: np.ndarray, rgb, k_low: float, k_high: float) -> set[str]:
    """Each row's estimate with its interval as an error bar (an open side reaches the
    axis's edge); returns the fits drawn."""
    drawn = set()
    for x, row in zip(xs, rows, strict=True):
        fit, estimate = row.get("fit"), _value(row, "boundary")
        if fit not in _ESTIMATES or not np.isfinite(estimate):
            continue
        low, high = _value(row, "boundary_low"), _value(row, "boundary_high")
        low = k_low / 2 if np.isnan(low) else low  # open: off the axis
        high = k_high * 2 if np.isnan(high) else high
        ax.errorbar(
            x, estimate, yerr=[[estimate - low], [high - estimate]], fmt="D", ms=5, color=rgb,
            mfc=rgb if _ESTIMATES[fit] else "white", lw=1.4, capsize=3, zorder=3,
        )  # fmt: skip
        drawn.add(fit)
    return drawn


# The fits drawn as an estimate, and whether filled (a fit) or open (a bracket's mean).
_ESTIMATES = {"growth_root": True, "bracket": False, "logistic": True, "separated": False}


def _estimate_marker(line2d, label: str, **style):
    """A legend entry for a boundary estimate: a diamond on its interval's line."""
    return line2d([], [], marker="D", color="0.3", ls="-", lw=1.0, ms=5, label=label, **style)


def _open_marker(line2d, marker: str, label: str):
    """A legend entry: an open marker alone."""
    return line2d([], [], marker=marker, color="0.3", mfc="white", ls="", ms=8, label=label)
