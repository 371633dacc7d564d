"""The analysis of a prior study's draws: the inverse question and ``prior.json``.

The paper's four Table-2 numbers (``PAPER``); the inverse question by a rejection rule
(the draws whose means, and s.e.m.s, fall within the study's ``[accept]`` tolerances of
the paper's, with the Monte-Carlo error of every count, the counts as both tolerances
are scaled, the region of the priors the accepted draws span, and the result in plain
words; the ABC posterior over all four numbers is ``posterior``'s); and what the run
comes to: ``prior.json``'s contents (the predictive distribution of each of
``QUANTITIES``, from ``predictive``, the prediction interval of the ratio, the inverse
question, the priors as run) and ``prior.csv``'s columns, which ``report`` writes.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from mhi_mujoco.studies.experiment.protocol import PAPER_TABLE_2
from mhi_mujoco.studies.prior.abc import bootstrap_se
from mhi_mujoco.studies.prior.file import Prior, PriorStudyCfg
from mhi_mujoco.studies.prior.posterior import abc_posterior
from mhi_mujoco.studies.prior.predictive import (
    between_simulations,
    convergence,
    predictive,
    predictive_errors,
)
from mhi_mujoco.studies.sweep.file import plain_data

# Only the result's type: importing the run (which imports the experiment's protocol)
# would put one more module on the longest chain of imports (tests/test_layers.py).
if TYPE_CHECKING:
    from mhi_mujoco.studies.prior.draws import PriorStudyResult

# The paper's four numbers (Table 2) and the ratio of its means.
PAPER = {
    "raw_mean": PAPER_TABLE_2["raw"][0],
    "smoother_mean": PAPER_TABLE_2["smoother"][0],
    "raw_sem": PAPER_TABLE_2["raw"][1],
    "smoother_sem": PAPER_TABLE_2["smoother"][1],
    "ratio": PAPER_TABLE_2["smoother"][0] / PAPER_TABLE_2["raw"][0],
}
# What the predictive distribution is given of (columns of prior.csv).
QUANTITIES = {
    "ratio": "ratio of the mean thresholds, smoother / raw, by the paper's rule",
    "smoother_mean": "mean smoothed threshold, the rule [N/mm]",
    "raw_sem": "s.e.m. of the raw thresholds, the rule [N/mm]",
    "smoother_sem": "s.e.m. of the smoothed thresholds, the rule [N/mm]",
    "raw_mean": "mean raw threshold, the rule [N/mm] (calibrated)",
    "population_ratio": "ratio of the population model's mean tolerances",
    "felt_ratio": "felt vibration raw / smoother per trial, the median",
    "true_ratio": "ratio of the subjects' true 50 % points (means)",
}


def inverse(study: PriorStudyCfg, rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Which draws reproduce the paper (approximate-Bayesian rejection on its numbers).

    Two questions, each a rejection rule on the paper's four Table-2 numbers:

    - ``means``: both mean thresholds within ``mean_within_n_per_mm`` of the paper's
      (by default one grid step, 0.041 N/mm): the draws whose prediction of the ratio
      matches;
    - ``joint``: that, and both s.e.m.s within a factor ``sem_within_factor`` of the
      paper's (0.008 and 0.010 N/mm): the draws that reproduce the paper's panel too.

    For each, the accepted draws' share and the range of each prior among them (the
    region of the unknowns that reproduces the paper), and the draw nearest the paper
    in all four numbers (the largest of the four relative misses, the means' misses
    in units of the tolerance and the s.e.m.s' as log-factors over log(factor)).
    """
    tol, factor = study.mean_within_n_per_mm, study.sem_within_factor

    def log_miss(sem: float, paper: float) -> float:
        # An s.e.m. of 0 (every subject at one threshold) is a draw, infinitely far.
        return abs(math.log(sem / paper)) / math.log(factor) if sem > 0 else math.inf

    def misses(row: dict[str, Any]) -> np.ndarray:
        return np.array(
            [
                abs(row["raw_mean"] - PAPER["raw_mean"]) / tol,
                abs(row["smoother_mean"] - PAPER["smoother_mean"]) / tol,
                log_miss(row["raw_sem"], PAPER["raw_sem"]),
                log_miss(row["smoother_sem"], PAPER["smoother_sem"]),
            ]
        )

    usable = [
        r
        for r in rows
        if all(math.isfinite(r[k]) and r[k] > 0 for k in ("raw_mean", "smoother_mean"))
        and all(math.isfinite(r[k]) and r[k] >= 0 for k in ("raw_sem", "smoother_sem"))
    ]
    miss = np.array([misses(r) for r in usable]).reshape(-1, 4)
    means_ok = np.all(miss[:, :2] <= 1.0, axis=1)
    joint_ok = np.all(miss <= 1.0, axis=1)
    groups = np.array([r.get("simulation", r["draw"]) for r in usable])
    out: dict[str, Any] = {
        "paper": {k: PAPER[k] for k in ("raw_mean", "smoother_mean", "raw_sem", "smoother_sem")},
        "mean_within_n_per_mm": tol,
        "sem_within_factor": factor,
        "draws": len(usable),
    }
    for name, ok in (("means", means_ok), ("joint", joint_ok)):
        accepted = [r for r, a in zip(usable, ok, strict=True) if a]
        out[name] = {
            "accepted": len(accepted),
            "share": len(accepted) / len(usable) if usable else None,
            "draws": [r["draw"] for r in accepted],
            "region": _region(study, accepted, rows),
            **count_errors(ok, groups, study),
        }
    out["tolerance_scan"] = tolerance_scan(miss, groups, study)
    if usable:
        worst = miss.max(axis=1)
        nearest = usable[int(np.argmin(worst))]
        out["nearest"] = {
            "draw": nearest["draw"],
            "largest_miss_in_tolerances": float(worst.min()),
            "values": {
                k: nearest[k]
                for k in ("raw_mean", "smoother_mean", "raw_sem", "smoother_sem", "ratio")
            },
            "priors": {p.name: nearest[p.name] for p in study.priors},
        }
        out["smallest_sem"] = {
            "raw": float(min(r["raw_sem"] for r in usable)),
            "smoother": float(min(r["smoother_sem"] for r in usable)),
        }
    out["statement"] = inverse_statement(out)
    out["abc"] = abc_posterior(study, rows, PAPER)
    return out


def count_errors(ok: np.ndarray, groups: np.ndarray, study: PriorStudyCfg) -> dict[str, Any]:
    """The Monte-Carlo s.e. of an accepted count (and its share) by bootstrap over the
    draws and over the simulations they share."""
    n = len(ok)
    if n == 0:
        return {"accepted_se_draws": None, "accepted_se_simulations": None}

    def share(idx: np.ndarray) -> float:
        return float(np.mean(ok[idx]))

    by = {
        "draws": bootstrap_se(share, n, resamples=study.bootstrap, seed=study.seed),
        "simulations": bootstrap_se(
            share, n, groups=groups, resamples=study.bootstrap, seed=study.seed
        ),
    }
    return {
        **{f"accepted_se_{k}": float(v * n) for k, v in by.items()},
        **{f"share_se_{k}": float(v) for k, v in by.items()},
    }


# The rejection rule's tolerances scaled by these factors (the s.e.m. factor's log).
TOLERANCE_FACTORS = (0.5, 1.0, 2.0, 4.0)


def tolerance_scan(miss: np.ndarray, groups: np.ndarray, study: PriorStudyCfg) -> list[dict]:
    """The rejection rule's accepted counts, with their Monte-Carlo s.e., as both
    tolerances are scaled (the means' by a factor f, the s.e.m.s' factor to its f-th
    power); ``miss`` is in units of the tolerances, (n, 4)."""
    scan = []
    for f in TOLERANCE_FACTORS:
        means_ok = np.all(miss[:, :2] <= f, axis=1)
        joint_ok = np.all(miss <= f, axis=1)
        scan.append(
            {
                "factor": f,
                "mean_within_n_per_mm": study.mean_within_n_per_mm * f,
                "sem_within_factor": study.sem_within_factor**f,
                "means": {"accepted": int(means_ok.sum()), **count_errors(means_ok, groups, study)},
                "joint": {"accepted": int(joint_ok.sum()), **count_errors(joint_ok, groups, study)},
            }
        )
    return scan


def _region(study: PriorStudyCfg, accepted: Sequence[dict], rows: Sequence[dict]) -> dict:
    """Each prior's values among the accepted draws against all draws: a numeric prior's
    median and range, a choice's share per option."""
    region: dict[str, Any] = {}
    for prior in study.priors:
        if prior.distribution == "choice":
            region[prior.name] = {
                label: {
                    "accepted": sum(r[prior.name] == label for r in accepted),
                    "all": sum(r[prior.name] == label for r in rows),
                }
                for label in prior.labels
            }
            continue
        values = np.array([r[prior.name] for r in accepted], dtype=float)
        region[prior.name] = {
            "prior": [prior.low, prior.high],
            "accepted_median": float(np.median(values)) if values.size else None,
            "accepted_range": [float(values.min()), float(values.max())] if values.size else None,
        }
    return region


def _count_error(entry: dict[str, Any]) -> str:
    """`` (± s.e.)`` of an accepted count: the larger of its two bootstraps."""
    found = [entry.get(f"accepted_se_{k}") for k in ("draws", "simulations")]
    errors = [float(e) for e in found if e is not None and math.isfinite(e)]
    return f" (± {max(errors):.1f})" if errors else ""


def inverse_statement(inv: dict[str, Any]) -> str:
    """The inverse result in plain words, from its numbers."""
    n = inv["draws"]
    means, joint = inv["means"], inv["joint"]
    parts = [
        f"{means['accepted']}{_count_error(means)} of {n} draws put both means within "
        f"{inv['mean_within_n_per_mm']:.3f} N/mm of the paper's"
    ]
    if joint["accepted"]:
        parts.append(
            f"{joint['accepted']}{_count_error(joint)} of them also reproduce both s.e.m.s "
            f"within a factor "
            f"{inv['sem_within_factor']:g}: a plausible region reproduces all four numbers"
        )
    elif _reaches_below(inv.get("smallest_sem", {}), inv["paper"]):
        small = inv["smallest_sem"]
        parts.append(
            f"none also reproduces both s.e.m.s within a factor {inv['sem_within_factor']:g}, "
            f"though each condition's s.e.m. reaches below the paper's in some draw (down to "
            f"{small['raw']:.3f} and {small['smoother']:.3f} N/mm against "
            f"{inv['paper']['raw_sem']:.3f} and {inv['paper']['smoother_sem']:.3f}): these "
            "priors hold panels as alike as the paper's, but not with its means; see the ABC "
            "posterior"
        )
    else:
        small = inv.get("smallest_sem", {})
        parts.append(
            f"none also reproduces both s.e.m.s within a factor {inv['sem_within_factor']:g} "
            f"(the smallest s.e.m.s drawn are {small.get('raw', math.nan):.3f} and "
            f"{small.get('smoother', math.nan):.3f} N/mm against the paper's "
            f"{inv['paper']['raw_sem']:.3f} and {inv['paper']['smoother_sem']:.3f}): "
            "no region of these priors reproduces the paper's four numbers jointly; its panel "
            "was more alike, or its procedure other, than these priors allow"
        )
    return "; ".join(parts)


def _reaches_below(small: dict[str, float], paper: dict[str, float]) -> bool:
    return bool(small) and (
        small["raw"] <= paper["raw_sem"] and small["smoother"] <= paper["smoother_sem"]
    )


def study_summary(result: PriorStudyResult) -> dict[str, Any]:
    """``prior.json``."""
    study, rows = result.study, result.rows
    column = {k: [r[k] for r in rows] for k in QUANTITIES}
    distribution = {
        k: {
            "what": what,
            **predictive(column[k], PAPER.get(k)),
            **predictive_errors(rows, k, PAPER.get(k), study),
        }
        for k, what in QUANTITIES.items()
    }
    ratio = distribution["ratio"]
    interval = {
        "quantity": QUANTITIES["ratio"],
        "method": (
            f"prior predictive: the 5-95 % central interval of the ratio over {len(rows)} "
            f"joint draws of every unknown from its prior ({study.sampling.replace('_', ' ')}, "
            f"{result.simulations} simulations shared by the draws), each a full Table-2 "
            "experiment re-calibrated on its own raw condition"
        ),
        "median": ratio["median"],
        "low": ratio["interval_90"][0] if ratio["interval_90"] else None,
        "high": ratio["interval_90"][1] if ratio["interval_90"] else None,
        "interval_50": ratio["interval_50"],
        "paper": PAPER["ratio"],
        "paper_percentile": ratio["paper_percentile"],
        "paper_percentile_se_draws": ratio["paper_percentile_se_draws"],
        "paper_percentile_se_simulations": ratio["paper_percentile_se_simulations"],
        "contains_paper": (
            ratio["interval_90"][0] <= PAPER["ratio"] <= ratio["interval_90"][1]
            if ratio["interval_90"]
            else None
        ),
        "draws": len(rows),
        "simulations": result.simulations,
    }
    return {
        "study": study.name,
        "experiment": study.experiment,
        "draws": len(rows),
        "simulations": result.simulations,
        "simulated_trials": result.simulated_trials,
        "wall_time_s": result.wall_time_s,
        "priors": [_prior_dict(p) for p in study.priors],
        "predictive": distribution,
        "prediction_interval": interval,
        "convergence": {k: convergence(column[k]) for k in ("ratio", "smoother_mean")},
        "between_simulations": between_simulations(rows),
        "inverse": inverse(study, rows),
        "failed_trials": int(sum(r["failed_trials"] for r in rows)),
    }


def _prior_dict(prior: Prior) -> dict[str, Any]:
    out: dict[str, Any] = {
        "name": prior.name,
        "distribution": prior.distribution,
        "level": prior.level,
        "source": prior.source,
    }
    if prior.distribution == "choice":
        out |= {
            "options": {
                label: {k: plain_data(v) for k, v in o}
                for label, o in zip(prior.labels, prior.options, strict=True)
            },
            "weights": list(prior.weights),
        }
    else:
        out |= {"key": prior.key, "low": prior.low, "high": prior.high, "scale": prior.scale}
    return copy.deepcopy(out)


def csv_columns(study: PriorStudyCfg) -> list[str]:
    """The columns of ``prior.csv``."""
    return [
        "draw",
        "simulation",
        "experiment",
        *[p.name for p in study.priors],
        "raw_mean",
        "raw_sem",
        "smoother_mean",
        "smoother_sem",
        "ratio",
        "raw_censored_below",
        "smoother_censored_above",
        "level_n",
        "population_ratio",
        "population_ratio_low",
        "population_ratio_high",
        "population_raw_mean",
        "population_smoother_mean",
        "population_lapse",
        "felt_ratio",
        "true_ratio",
        "failed_trials",
    ]


def output_names() -> tuple[str, ...]:
    return ("prior.json", "prior.csv", "prior.png", "prior_pairs.png", "posterior_pairs.png")
