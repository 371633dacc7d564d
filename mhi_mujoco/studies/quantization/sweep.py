"""A sweep's quantization study (its ``[quantization]`` table): the odometry's limit cycle
measured against its describing-function prediction
(:mod:`mhi_mujoco.studies.quantization.analysis`).

Per point of the sweep (every swept key), over its seeds: the share of trials in the
limit cycle (the oscillation of the hold does not die out, growth rate ≥
``metrics.GROWTH_RATE_MIN_PER_S``, and the penetration's cycle is at least
IN_CYCLE_QUANTUM of δM), the median amplitude (force, penetration) and frequency of
those trials, beside the prediction for the point's scenario: the share of rest points
without an equilibrium, g/(1 + g) with g ≈ K/k_h, and the describing function's
amplitudes and frequency.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from mhi_mujoco.core.tables import csv_cell
from mhi_mujoco.signals.stability import GROWTH_RATE_MIN_PER_S
from mhi_mujoco.studies.quantization.analysis import loop_for, predict_limit_cycle
from mhi_mujoco.studies.sweep.grid import SweepPlan

QUANTIZATION_FILES = ("quantization.csv", "quantization.png")
# A trial is in the limit cycle when its penetration's cycle is at least this share of δM
# (and does not die out): the cycle moves the hand by about half a quantum.
IN_CYCLE_QUANTUM = 0.1
_FIELDS = (
    "n", "n_cycle", "share", "predicted_share", "amplitude_m", "predicted_amplitude_m",
    "amplitude_n", "predicted_amplitude_n", "frequency_hz", "predicted_frequency_hz",
    "platform_amplitude_m_predicted",
)  # fmt: skip


def quantization_rows(plan: SweepPlan, table: dict[str, list]) -> list[dict[str, Any]]:
    """One row per point: its swept values, the measured cycle and the prediction."""
    nseeds = len(plan.cfg.seeds)
    rows = []
    for point in range(plan.cfg.npoints):
        scenario = plan.point_scenario(point)
        quantum = scenario.sensing.odometry_quantum_m
        trials = range(point * nseeds, (point + 1) * nseeds)
        cycling = [
            t
            for t in trials
            if not table["failed"][t]
            and table["growth_rate_per_s"][t] is not None
            and table["growth_rate_per_s"][t] >= GROWTH_RATE_MIN_PER_S
            and (table["cycle_amplitude_m"][t] or 0.0) >= IN_CYCLE_QUANTUM * quantum
        ]
        valid = [
            t
            for t in trials
            if not table["failed"][t] and table["growth_rate_per_s"][t] is not None
        ]
        predicted = predict_limit_cycle(loop_for(scenario))

        rows.append(
            {
                **dict(plan.point(point)),
                "n": len(valid),
                "n_cycle": len(cycling),
                "share": len(cycling) / len(valid) if valid else None,
                "predicted_share": predicted.share,
                "amplitude_m": _median(table, "cycle_amplitude_m", cycling),
                "predicted_amplitude_m": predicted.depth_amplitude_m,
                "amplitude_n": _median(table, "cycle_amplitude_n", cycling),
                "predicted_amplitude_n": predicted.force_amplitude_n,
                "frequency_hz": _median(table, "cycle_frequency_hz", cycling),
                "predicted_frequency_hz": predicted.frequency_hz,
                "platform_amplitude_m_predicted": predicted.platform_amplitude_m,
            }
        )
    return rows


def _median(table: dict[str, list], column: str, trials: list[int]) -> float | None:
    values = [table[column][t] for t in trials if table[column][t] is not None]
    return float(np.median(values)) if values else None


def write_quantization(plan: SweepPlan, rows: list[dict[str, Any]], out: dict[Path, Any]) -> None:
    """Add the study's files' writers to ``out`` (path: writer), for ``write_all``."""
    folder = next(iter(out)).parent
    out[folder / "quantization.csv"] = lambda path: _csv(rows, path)
    out[folder / "quantization.png"] = lambda path: quantization_figure(plan, rows, path)


def quantization_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The study's part of ``sweep.json``."""
    return {"rows": rows}


def _csv(rows: list[dict[str, Any]], path: Path) -> None:
    names = list(rows[0]) if rows else list(_FIELDS)
    with Path(path).open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(names)
        for row in rows:
            writer.writerow([csv_cell(row[k]) for k in names])


def quantization_figure(plan: SweepPlan, rows: list[dict[str, Any]], path: Path) -> None:
    """Three panels against the stiffness: the share of trials in the limit cycle, the
    penetration's and the force's cycle amplitude; measured (markers) and predicted
    (lines), one colour per value of the first other swept key (δM), one marker and
    line style per value of the second (TM)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FixedLocator, NullLocator

    key = plan.cfg.quantization.stiffness
    others = [k for k in plan.cfg.keys if k != key]
    groups = list(dict.fromkeys(tuple(r[k] for k in others) for r in rows))
    colours = list(dict.fromkeys(g[0] for g in groups)) if others else [None]
    styles = list(dict.fromkeys(g[1] for g in groups)) if len(others) > 1 else [None]
    palette, markers, lines = plt.get_cmap("tab10"), "os^Dv", ("-", "--", ":", "-.")
    fig, axes = plt.subplots(1, 3, figsize=(16, 5.2), layout="constrained")
    panels = (
        ("share", "predicted_share", "share of trials in the limit cycle", 1.0),
        ("amplitude_m", "predicted_amplitude_m", "penetration's cycle amplitude [mm]", 1e3),
        ("amplitude_n", "predicted_amplitude_n", "force's cycle amplitude [N]", 1.0),
    )
    for values in groups:
        mine = [r for r in rows if tuple(r[k] for k in others) == values]
        x = [r[key] for r in mine]
        c = colours.index(values[0]) if others else 0
        m = styles.index(values[1]) if len(others) > 1 else 0
        label = ", ".join(
            f"{k.rsplit('.', 1)[-1]} = {v:g}" for k, v in zip(others, values, strict=True)
        )
        for ax, (measured, predicted, title, scale) in zip(axes, panels, strict=True):
            ax.plot(
                x, [np.nan if r[predicted] is None else scale * r[predicted] for r in mine],
                lines[m % 4], color=palette(c % 10), lw=1.0,
            )  # fmt: skip
            ax.plot(
                x, [np.nan if r[measured] is None else scale * r[measured] for r in mine],
                markers[m % 5], color=palette(c % 10), ms=5, mfc="none", label=label,
            )  # fmt: skip
            ax.set_title(title, fontsize=9)
    grid = sorted({r[key] for r in rows})
    for ax in axes:
        ax.set_xscale("log")
        ax.xaxis.set_major_locator(FixedLocator(grid))
        ax.xaxis.set_minor_locator(NullLocator())
        ax.set_xticklabels([f"{v:g}" for v in grid])
        ax.set_xlabel(key)
        ax.grid(alpha=0.3)
    axes[1].set_yscale("log")
    axes[2].set_yscale("log")
    fig.legend(
        *axes[0].get_legend_handles_labels(), loc="outside right center", fontsize=7,
        title="measured (markers, the trials in the cycle)\npredicted (lines)",
        title_fontsize=7,
    )  # fmt: skip
    fig.suptitle(
        "The odometry's quantization limit cycle against its prediction (share: rest points "
        "without an equilibrium, G/(1+G); amplitudes: the describing function)",
        fontsize=10,
    )
    fig.savefig(path, dpi=100, format="png")
    plt.close(fig)


class QuantizationAddon:
    """The quantization study as a sweep add-on (the sweep file's ``[quantization]``)."""

    files = QUANTIZATION_FILES

    def enabled(self, plan: SweepPlan) -> bool:
        return plan.cfg.quantization.enabled

    def analyse(self, plan: SweepPlan, table: dict[str, list]) -> list[dict[str, Any]]:
        return quantization_rows(plan, table)

    def summary(self, plan: SweepPlan, rows: list[dict[str, Any]]) -> dict[str, Any]:
        return quantization_summary(rows)

    def write(self, plan: SweepPlan, rows: list[dict[str, Any]], writers: dict[Path, Any]) -> None:
        write_quantization(plan, rows, writers)

    def format(self, summary: dict[str, Any]) -> str | None:
        return None


ADDON = QuantizationAddon()
