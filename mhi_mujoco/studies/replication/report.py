"""What a replication study leaves behind: ``power.csv``, ``power.png`` and
``replication.json``, and the lines it prints."""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from mhi_mujoco.core.tables import csv_cell
from mhi_mujoco.outputs.checkpoint import all_or_none
from mhi_mujoco.outputs.files import json_writer, write_all
from mhi_mujoco.studies.replication.figure import power_figure
from mhi_mujoco.studies.replication.study import ReplicationCfg, run_replication

REPLICATION_FILES = ("power.csv", "power.png", "replication.json")
# The columns of power.csv, in order.
POWER_COLUMNS = (
    "design",
    "subjects",
    "trials_per_subject",
    "effect",
    "true_ratio",
    "power",
    "power_se",
    "ratio_mean",
    "ratio_bias",
    "ratio_sd",
    "n_experiments",
    "reverse_rate",
    "mean_ln_difference",
    "mean_ln_difference_se",
)


def write_power_csv(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """One row per design, study size, budget and effect (``POWER_COLUMNS``)."""
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(POWER_COLUMNS))
        writer.writeheader()
        writer.writerows({k: csv_cell(row[k]) for k in POWER_COLUMNS} for row in rows)


def run_replication_files(
    cfg: ReplicationCfg,
    out: Path,
    force: bool = False,
    nthread: int = 0,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run a replication study and write its three files, all or none
    (``outputs.checkpoint.all_or_none``)."""
    with all_or_none(out, REPLICATION_FILES, force=force):
        summary, rows = run_replication(cfg, nthread=nthread, progress=progress)
        writers = {
            out / "power.csv": lambda p: write_power_csv(rows, p),
            out / "power.png": lambda p: power_figure(rows, summary, p),
            out / "replication.json": json_writer(_json_safe(summary)),
        }
        write_all(writers, folder=out)
    return summary


def _json_safe(value: Any) -> Any:
    """NaN and infinities as None (JSON has neither)."""
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _number(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.3f}"


def format_replication(summary: dict[str, Any]) -> str:
    """The check, the false-positive rates and the smallest studies, as text."""
    check = summary["power_law_check"]
    worst = check["max_abs_relative_error"]
    pop = summary["population"]
    alpha = summary["alpha"]
    lines = [
        f"  observers from {summary['experiment']}: ln tau_raw ~ N({pop['mu_ln']:.3f}, "
        f"{pop['sigma_ln']:.3f}^2) (mean tau_raw {pop['mean_tau_raw_n_per_mm']:.3f} N/mm), "
        f"width {pop['width_ln_median']:.3f} ln k (median), lapse {pop['lapse']:g}; "
        f"the testbed's own true-midpoint ratio {_number(pop['testbed_true_midpoint_ratio'])}",
        f"  power-law check: {len(check['points'])} off-grid trials, max |relative error| "
        + ("n/a" if worst is None else f"{worst:.3f}"),
        f"  false-positive rate at no effect ({summary['test']}, alpha {alpha:g}):",
    ]
    for row in summary["false_positive"]:
        flag = "ok" if row["within_3se"] else "OUTSIDE 3 s.e."
        lines.append(
            f"    {row['design']:<18}{row['subjects']:>4} subjects {row['trials_per_subject']:>4} "
            f"trials  {row['rate']:.4f} +- {row['se']:.4f}  z {row['z']:+.2f}  {flag:<15}"
            f"other side {row['reverse_rate']:.4f}, mean ln difference z {row['bias_z']:+.2f}"
        )
    lines.append(f"  smallest study with power >= {summary['power_target']:g}:")
    for row in summary["smallest_study"]:
        if row["subjects"] is None:
            found = "none of the planned studies"
        else:
            found = (
                f"{row['subjects']} subjects x {row['trials_per_subject']} trials "
                f"(power {row['power']:.3f} +- {row['power_se']:.3f})"
            )
            if row.get("smallest_planned"):
                found += ", the smallest planned: a smaller study may do"
        lines.append(f"    {row['design']:<18}ratio {row['effect']:.3f}: {found}")
    return "\n".join(lines)
