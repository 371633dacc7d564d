"""The predictive distribution of a prior study's numbers, with its Monte-Carlo errors.

Over the draws (one simulated Table 2 each): the median and the 50 % and 90 % central
intervals of each number, where the paper's value falls among them, the Monte-Carlo
error of both by bootstrap over the draws and over the simulations they share, how the
interval settles with the number of draws, and how much of the spread lies between the
simulations.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from mhi_mujoco.studies.prior.abc import bootstrap_se
from mhi_mujoco.studies.prior.file import PriorStudyCfg


def _finite(values: Sequence[float]) -> np.ndarray:
    v = np.asarray([np.nan if x is None else x for x in values], dtype=float)
    return v[np.isfinite(v)]


def predictive(values: Sequence[float], paper: float | None = None) -> dict[str, Any]:
    """Median, 50 % and 90 % central intervals of a predictive sample, and where the
    paper's value falls in it (the share of draws at or below it)."""
    v = _finite(values)
    if v.size == 0:
        return {
            "n": 0,
            "median": None,
            "interval_50": None,
            "interval_90": None,
            "paper": paper,
            "paper_percentile": None,
        }
    p5, p25, p50, p75, p95 = np.percentile(v, [5, 25, 50, 75, 95])
    out = {
        "n": int(v.size),
        "median": float(p50),
        "interval_50": [float(p25), float(p75)],
        "interval_90": [float(p5), float(p95)],
        "mean": float(v.mean()),
        "sd": float(v.std(ddof=1)) if v.size > 1 else None,
        "paper": paper,
        "paper_percentile": None if paper is None else float(100 * np.mean(v <= paper)),
    }
    return out


def predictive_errors(
    rows: Sequence[dict[str, Any]], key: str, paper: float | None, study: PriorStudyCfg
) -> dict[str, Any]:
    """The Monte-Carlo s.e. of the predictive median and of the paper's percentile, by
    bootstrap over the draws and over the simulations they share (the larger is the
    honest one where the simulation-level unknowns matter)."""
    values = np.array([np.nan if r[key] is None else r[key] for r in rows], dtype=float)
    groups = np.array([r.get("simulation", r["draw"]) for r in rows])
    keep = np.isfinite(values)
    values, groups = values[keep], groups[keep]
    out: dict[str, Any] = {}
    if values.size < 2:
        for what in ("median", "paper_percentile"):
            out |= {f"{what}_se_draws": None, f"{what}_se_simulations": None}
        return out

    def statistic(idx: np.ndarray) -> np.ndarray:
        v = values[idx]
        rank = 100 * np.mean(v <= paper) if paper is not None else np.nan
        return np.array([np.median(v), rank])

    for name, by in (("draws", None), ("simulations", groups)):
        se = bootstrap_se(
            statistic, values.size, groups=by, resamples=study.bootstrap, seed=study.seed
        )
        out[f"median_se_{name}"] = float(se[0])
        out[f"paper_percentile_se_{name}"] = None if paper is None else float(se[1])
    return out


def convergence(values: Sequence[float], steps: int = 8) -> dict[str, list]:
    """The median and the 90 % interval's ends over the first n draws, for n doubling
    up to all of them (how settled the interval is)."""
    v = np.asarray(values, dtype=float)
    counts = sorted({max(2, round(len(v) / 2**k)) for k in range(steps)} | {len(v)})
    out: dict[str, list] = {"draws": [], "median": [], "p5": [], "p95": []}
    for n in counts:
        head = v[:n][np.isfinite(v[:n])]
        if head.size < 2:
            continue
        p5, p50, p95 = np.percentile(head, [5, 50, 95])
        out["draws"].append(int(n))
        out["median"].append(float(p50))
        out["p5"].append(float(p5))
        out["p95"].append(float(p95))
    return out


def between_simulations(rows: Sequence[dict[str, Any]], key: str = "ratio") -> dict[str, Any]:
    """How much of the spread of ``key`` lies between the simulations: the standard
    deviation of the simulations' means and the pooled one within them."""
    groups: dict[int, list[float]] = {}
    for row in rows:
        if math.isfinite(row[key]):
            groups.setdefault(row["simulation"], []).append(row[key])
    means = np.array([np.mean(g) for g in groups.values()])
    within = [np.var(g, ddof=1) for g in groups.values() if len(g) > 1]
    return {
        "quantity": key,
        "sd_between_simulation_means": float(means.std(ddof=1)) if means.size > 1 else None,
        "sd_within_simulations": float(math.sqrt(np.mean(within))) if within else None,
        "simulations": len(groups),
    }
