"""``power.png``: power against study size, a line per design and budget, a panel per
effect (at no effect, the false-positive rate against alpha)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

_LINESTYLES = ("-", "--", ":", "-.")


def power_figure(rows: Sequence[dict[str, Any]], summary: dict[str, Any], path: Path) -> None:
    """Power (± 2 s.e.) against subjects, per design (colour) and trials per subject (line
    style), one panel per effect; the target power and alpha as horizontal lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    effects = sorted({r["effect"] for r in rows})
    designs = list(dict.fromkeys(r["design"] for r in rows))
    budgets = sorted({r["trials_per_subject"] for r in rows})
    colours = plt.get_cmap("tab10")
    fig, axes = plt.subplots(
        1, len(effects), figsize=(4.2 * len(effects) + 2.2, 3.8), squeeze=False
    )
    for ax, effect in zip(axes[0], effects, strict=True):
        for d, design in enumerate(designs):
            for b, budget in enumerate(budgets):
                line = sorted(
                    (r for r in rows if (r["design"], r["trials_per_subject"], r["effect"])
                     == (design, budget, effect)),
                    key=lambda r: r["subjects"],
                )  # fmt: skip
                if not line:
                    continue
                x = [r["subjects"] for r in line]
                y = [r["power"] for r in line]
                err = [2 * r["power_se"] for r in line]
                ax.errorbar(
                    x, y, yerr=err, color=colours(d), ls=_LINESTYLES[b % len(_LINESTYLES)],
                    marker="o", ms=3, capsize=2,
                    label=f"{design}, {budget} trials" if ax is axes[0][-1] else None,
                )  # fmt: skip
        ax.axhline(summary["alpha"], color="grey", lw=0.8, ls=":")
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xticks(sorted({r["subjects"] for r in rows}))
        ax.set_xticklabels([str(s) for s in sorted({r["subjects"] for r in rows})])
        ax.set_xlabel("subjects")
        if effect == 1.0:
            ax.set_title("no effect: false-positive rate", fontsize=10)
            ax.set_ylabel("share of experiments rejecting")
        else:
            ax.axhline(summary["power_target"], color="black", lw=0.8, ls="--")
            ax.set_title(f"true ratio {effect:.3f}", fontsize=10)
            ax.set_ylim(0, 1.02)
            ax.set_ylabel("power")
        ax.grid(alpha=0.3)
    fig.legend(fontsize=7, loc="center right")
    fig.suptitle(
        f"{summary['name']}: paired one-sided t-test on ln thresholds, alpha "
        f"{summary['alpha']:g}, observers from {summary['experiment']}",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0, 1 - 2.2 / fig.get_figwidth(), 1))
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)
