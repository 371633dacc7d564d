"""The inverse question over all four of Table 2's numbers: an ABC posterior of the
unknowns.

Every draw of a prior study is a simulated Table 2. Its four numbers (the raw and the
smoothed mean, the raw and the smoothed s.e.m.; the s.e.m.s in their logarithm, since
they are positive and spread over a decade) are compared with the paper's by a Euclidean
distance, each number divided by its scale (``abc.scale``: its prior-predictive MAD, or
the paper's own sampling error). The closest ``abc.quantiles`` shares of the draws are
accepted, weighted by an Epanechnikov kernel, and their numeric unknowns moved by the
local-linear regression adjustment (Beaumont, Zhang and Balding 2002) on a logit of
each prior's range; a choice's posterior is its weighted share among the accepted draws.
The Monte-Carlo error of each posterior median is the bootstrap over the draws, and over
the simulations the draws share (a simulation-level unknown has only ``simulations``
values). The maths is ``abc``; this module maps the study's rows onto it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from mhi_mujoco.studies.prior import abc

# The paper's panel: 20 subjects, whose s.e.m.s then have a relative sampling error of
# about 1 / sqrt(2 (20 - 1)) (a normal sample's).
PAPER_SUBJECTS = 20
SUMMARIES = ("raw_mean", "smoother_mean", "raw_sem", "smoother_sem")
_LOGGED = (False, False, True, True)
# An s.e.m. below this share of the paper's counts as this share (the log of 0 is not).
SEM_FLOOR = 0.1
# An unknown is "not constrained" when its posterior 5-95 % spans this share of its prior.
_UNCONSTRAINED = 0.75
# ... and not placed when its median's Monte-Carlo s.e. is this share of the prior.
_UNPLACED = 0.15


def summary_table(
    rows: Sequence[dict[str, Any]], paper: dict[str, float]
) -> tuple[list[dict[str, Any]], np.ndarray]:
    """The rows whose four numbers are finite (means positive, s.e.m.s not negative), and
    their summaries, (n, 4): the s.e.m.s logged, each at least ``SEM_FLOOR`` of the
    paper's (an s.e.m. of 0, every subject at one threshold, is far from the paper's,
    not missing)."""
    usable = [
        r
        for r in rows
        if all(_finite(r.get(k), 1e-300) for k in SUMMARIES[:2])
        and all(_finite(r.get(k), 0.0) for k in SUMMARIES[2:])
    ]
    floor = {k: SEM_FLOOR * paper[k] for k in SUMMARIES[2:]}
    table = np.array(
        [[math.log(max(r[k], floor[k])) if log else r[k]
          for k, log in zip(SUMMARIES, _LOGGED, strict=True)] for r in usable]
    ).reshape(-1, 4)  # fmt: skip
    return usable, table


def _finite(value: Any, least: float) -> bool:
    return isinstance(value, int | float) and math.isfinite(value) and value >= least


def observed_summaries(paper: dict[str, float]) -> np.ndarray:
    """The paper's four numbers as summaries, (4,)."""
    return np.array(
        [math.log(paper[k]) if log else paper[k] for k, log in zip(SUMMARIES, _LOGGED, strict=True)]
    )


def summary_scales(table: np.ndarray, scale: str, paper: dict[str, float]) -> np.ndarray:
    """Each summary's scale in the distance, (4,): the prior-predictive MAD, at least the
    paper's own sampling error (a difference smaller than that cannot tell draws apart:
    the raw mean, calibrated to the paper's in every draw, has a MAD of a few 1e-4 N/mm,
    which would otherwise make the calibration's rounding rule the distance), or that
    sampling error alone (``"paper"``)."""
    own = np.array(
        [paper["raw_sem"], paper["smoother_sem"], *[1 / math.sqrt(2 * (PAPER_SUBJECTS - 1))] * 2]
    )
    if scale == "paper" or table.shape[0] < 2:
        return own
    return np.maximum(abc.mad(table), own)


def parameter_table(priors: Sequence[Any], usable: Sequence[dict[str, Any]]) -> np.ndarray:
    """The numeric unknowns of each usable draw, (n, p)."""
    return np.array([[float(r[p.name]) for p in priors] for r in usable]).reshape(
        len(usable), len(priors)
    )


def _bounds(priors: Sequence[Any]) -> list[tuple[float, float, bool]]:
    return [(p.low, p.high, p.distribution == "loguniform") for p in priors]


def _fit(study, theta, table, observed, quantile, paper) -> abc.AbcFit:
    scales = summary_scales(table, study.abc_scale, paper)
    numeric = [p for p in study.priors if p.distribution != "choice"]
    return abc.abc_fit(theta, table, observed, scales, quantile, _bounds(numeric))


def _prior_median(prior) -> float:
    if prior.distribution == "loguniform":
        return math.sqrt(prior.low * prior.high)
    return 0.5 * (prior.low + prior.high)


def _share_of_prior(prior, low: float, high: float) -> float:
    """The share of the prior's range that [low, high] spans (in the log for a
    log-uniform prior)."""
    if not prior.high > prior.low:
        return 1.0
    if prior.distribution == "loguniform":
        return (math.log(high) - math.log(low)) / (math.log(prior.high) - math.log(prior.low))
    return (high - low) / (prior.high - prior.low)


def _quantile_summary(study, fit: abc.AbcFit, usable) -> dict[str, Any]:
    """What one acceptance share gives: the accepted draws' numbers and each unknown's
    posterior (numeric: median and 5-95 %, adjusted and as drawn; choice: shares)."""
    numeric = [p for p in study.priors if p.distribution != "choice"]
    w = fit.weights
    accepted = [usable[i] for i in fit.accepted]
    out: dict[str, Any] = {
        "accepted": len(accepted),
        "bandwidth": fit.bandwidth,
        "regressed": fit.regressed,
        "draws": [r["draw"] for r in accepted],
        "summaries": {
            k: float(abc.weighted_quantile(np.array([r[k] for r in accepted]), w, [0.5])[0])
            for k in SUMMARIES
        },
        "weights": [float(x) for x in w],
        "adjusted": {p.name: [float(x) for x in fit.adjusted[:, i]] for i, p in enumerate(numeric)},
        "parameters": {},
        "choices": {},
    }
    for i, prior in enumerate(numeric):
        adjusted = abc.weighted_quantile(fit.adjusted[:, i], w, [0.05, 0.5, 0.95])
        drawn = abc.weighted_quantile(fit.theta[:, i], w, [0.05, 0.5, 0.95])
        out["parameters"][prior.name] = {
            "key": prior.key,
            "median": float(adjusted[1]),
            "interval_90": [float(adjusted[0]), float(adjusted[2])],
            "median_unadjusted": float(drawn[1]),
            "interval_90_unadjusted": [float(drawn[0]), float(drawn[2])],
            "prior": [prior.low, prior.high],
            "prior_median": _prior_median(prior),
            "share_of_prior": _share_of_prior(prior, adjusted[0], adjusted[2]),
        }
    total = float(w.sum()) or 1.0
    for prior in (p for p in study.priors if p.distribution == "choice"):
        out["choices"][prior.name] = {
            label: {
                "posterior": float(sum(wi for wi, r in zip(w, accepted, strict=True)
                                       if r[prior.name] == label) / total),
                "prior": weight,
            }
            for label, weight in zip(prior.labels, prior.weights, strict=True)
        }  # fmt: skip
    return out


def median_errors(study, theta, table, observed, groups, paper) -> dict[str, np.ndarray]:
    """Bootstrap s.e. of each adjusted posterior median at ``study.abc_quantile``, over
    the draws and over the simulations, each (p,)."""

    def statistic(idx: np.ndarray) -> np.ndarray:
        fit = _fit(study, theta[idx], table[idx], observed, study.abc_quantile, paper)
        return np.array(
            [abc.weighted_quantile(fit.adjusted[:, i], fit.weights, [0.5])[0]
             for i in range(theta.shape[1])]
        )  # fmt: skip

    n = len(table)
    return {
        "draws": abc.bootstrap_se(statistic, n, resamples=study.bootstrap, seed=study.seed),
        "simulations": abc.bootstrap_se(
            statistic, n, groups=groups, resamples=study.bootstrap, seed=study.seed
        ),
    }


def draw_distances(
    study, rows: Sequence[dict[str, Any]], paper: dict[str, float]
) -> dict[int, float]:
    """Each usable draw's scaled ABC distance to the paper's four numbers (``paper``:
    raw_mean, smoother_mean, raw_sem, smoother_sem [N/mm])."""
    usable, table = summary_table(rows, paper)
    if not usable:
        return {}
    scales = summary_scales(table, study.abc_scale, paper)
    d = abc.scaled_distances(table, observed_summaries(paper), scales)
    return {r["draw"]: float(x) for r, x in zip(usable, d, strict=True)}


def abc_posterior(study, rows: Sequence[dict[str, Any]], paper: dict[str, float]) -> dict[str, Any]:
    """The ABC posterior of every unknown at each acceptance share (see the module
    docstring), the Monte-Carlo errors of its medians, and its statement in words.
    ``paper``: the observed raw_mean, smoother_mean, raw_sem, smoother_sem [N/mm]."""
    usable, table = summary_table(rows, paper)
    numeric = [p for p in study.priors if p.distribution != "choice"]
    observed = observed_summaries(paper)
    out: dict[str, Any] = {
        "summaries": list(SUMMARIES),
        "logged": [k for k, log in zip(SUMMARIES, _LOGGED, strict=True) if log],
        "scale": study.abc_scale,
        "scales": summary_scales(table, study.abc_scale, paper).tolist(),
        "draws": len(usable),
        "quantile": study.abc_quantile,
        "adjustment": "local-linear, Epanechnikov weights, on a logit of each prior's range "
        "(Beaumont, Zhang and Balding 2002)",
        "quantiles": {},
    }
    if not usable:
        out["statement"] = "no draw gave four finite numbers: no posterior"
        return out
    theta = parameter_table(numeric, usable)
    for q in study.abc_quantiles:
        fit = _fit(study, theta, table, observed, q, paper)
        out["quantiles"][f"{q:g}"] = _quantile_summary(study, fit, usable)
    groups = np.array([r.get("simulation", r["draw"]) for r in usable])
    errors = median_errors(study, theta, table, observed, groups, paper)
    main = out["quantiles"][f"{study.abc_quantile:g}"]
    for i, prior in enumerate(numeric):
        entry = main["parameters"][prior.name]
        entry["median_se_draws"] = float(errors["draws"][i])
        entry["median_se_simulations"] = float(errors["simulations"][i])
    out["statement"] = posterior_statement(out, study.priors, paper)
    return out


def _verdict(entry: dict[str, Any], log: bool) -> str:
    low, high = entry["prior"]
    if entry["share_of_prior"] > _UNCONSTRAINED:
        return "not constrained by the four numbers"
    f = (lambda x: math.log(x)) if log else (lambda x: x)
    width = f(high) - f(low)
    u = (f(entry["median"]) - f(low)) / width if width > 0 else 0.5
    where = "the low end" if u < 0.35 else "the high end" if u > 0.65 else "the middle"
    se = max(entry.get("median_se_draws") or 0.0, entry.get("median_se_simulations") or 0.0)
    if log and se > 0:  # the s.e. of the median, as a share of the log range
        se = math.log1p(se / entry["median"])
    if width > 0 and se > _UNPLACED * width:
        return (
            f"in {where} of its prior, but its median's Monte-Carlo error ({se / width:.0%} "
            "of the prior's range) is too large to place it"
        )
    return f"in {where} of its prior"


def _parameter_words(name: str, entry: dict[str, Any], log: bool) -> str:
    a, b = entry["interval_90"]
    return (
        f"{name} {entry['median']:.3g} (5-95 %: {a:.3g}-{b:.3g}; prior "
        f"{entry['prior'][0]:.3g}-{entry['prior'][1]:.3g}), {_verdict(entry, log)}"
    )


def _choice_words(name: str, shares: dict[str, dict[str, float]]) -> str:
    best = max(shares, key=lambda k: shares[k]["posterior"] / max(shares[k]["prior"], 1e-12))
    ratio = shares[best]["posterior"] / max(shares[best]["prior"], 1e-12)
    if ratio < 1.5:
        return f"{name}: no option favoured"
    return (
        f"{name}: {best} favoured ({shares[best]['posterior']:.0%} of the posterior weight "
        f"against {shares[best]['prior']:.0%} of the prior's)"
    )


def posterior_statement(
    post: dict[str, Any], priors: Sequence[Any], paper: dict[str, float]
) -> str:
    """What the paper's four numbers imply about its subjects and its weighting, in
    words, from the posterior at ``post["quantile"]``."""
    main = post["quantiles"][f"{post['quantile']:g}"]
    s = main["summaries"]
    head = (
        f"the closest {post['quantile']:.0%} of {post['draws']} draws ({main['accepted']}) "
        f"in all four numbers give means {s['raw_mean']:.3f} / {s['smoother_mean']:.3f} and "
        f"s.e.m.s {s['raw_sem']:.3f} / {s['smoother_sem']:.3f} N/mm (the paper: "
        f"{paper['raw_mean']:.3f} / {paper['smoother_mean']:.3f}, {paper['raw_sem']:.3f} / "
        f"{paper['smoother_sem']:.3f})"
    )
    worst = max(s["raw_sem"] / paper["raw_sem"], s["smoother_sem"] / paper["smoother_sem"])
    if worst > 2:
        head += (
            f"; even these s.e.m.s are up to {worst:.1f} times the paper's, so what follows is "
            "the prior's region nearest the paper, not a match"
        )
    groups: dict[str, list[str]] = {"subjects": [], "weighting": [], "rest": []}
    for prior in priors:
        group = (
            "subjects"
            if prior.keys and all(k.startswith("panel.") for k in prior.keys)
            else "weighting"
            if prior.keys and all(k.startswith("annoyance.") for k in prior.keys)
            else "rest"
        )
        if prior.distribution == "choice":
            groups[group].append(_choice_words(prior.name, main["choices"][prior.name]))
        else:
            entry = main["parameters"][prior.name]
            groups[group].append(
                _parameter_words(prior.name, entry, prior.distribution == "loguniform")
            )
    parts = [head]
    for group, words in (
        ("its subjects", groups["subjects"]),
        ("its weighting", groups["weighting"]),
        ("the rest", groups["rest"]),
    ):
        if words:
            parts.append(f"{group}: " + "; ".join(words))
    return ". ".join(parts)
