"""Z-width: the stability boundary a sweep over stiffness and damping finds, against the
passivity bounds and the exact boundary of the 1-DoF model
(:mod:`mhi_mujoco.analysis.passivity`).

A sweep's boundary (:func:`zwidth_boundary`) is read from its results table: the
grid's bracket from majority verdicts (whether the grid brackets the boundary or it
lies beyond one of its edges), and a logistic fit of P(unstable) over all the trials'
votes with a 95 % profile-likelihood interval (:mod:`mhi_mujoco.analysis.boundary_fit`);
:func:`zwidth_points` gives each stiffness's unstable share with its Wilson interval.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mhi_mujoco.analysis.boundary_fit import growth_root, logistic_boundary, wilson_interval
from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.tables import csv_cell

# --- the boundary a sweep finds ---------------------------------------------------------

# The exact references' fields of a boundary row, the sweep's to fill
# (``studies.zwidth.sweep._with_exact``).
EXACT_FIELDS = (
    "exact",
    "exact_1dof",
    "exact_platform_locked",
    "exact_reference",
    "exact_mass_kg",
    "exact_damping_n_s_per_m",
    "boundary_over_exact",
)

# Fields of a boundary row besides its group values and its damping value.
ROW_FIELDS = (
    "stable_max",
    "unstable_min",
    "status",
    "non_monotone",
    "n_stiffness",
    "n_trials",
    "n_failed",
    "n_undefined",
    "stiffness_key",
    "damping_key",
    "boundary",
    "boundary_low",
    "boundary_high",
    "fit",
    "growth_slope",
    "n_growth",
    "boundary_votes",
    "boundary_votes_low",
    "boundary_votes_high",
    "fit_votes",
    "n_seeds_min",
    "votes",
    *EXACT_FIELDS,
)

# Fields of a points row (zwidth_points) besides its group, damping and stiffness values.
POINT_FIELDS = (
    "n_trials",
    "n_failed",
    "n",
    "n_unstable",
    "share",
    "share_low",
    "share_high",
    "pocket",
    "stiffness_key",
    "damping_key",
)

# The per-trial columns the growth-rate boundary reads (the stability measure's,
# :mod:`mhi_mujoco.loop.metrics`).
GROWTH_COLUMN = "growth_rate_per_s"
AIRTIME_COLUMN = "airtime_share"
VERDICT_COLUMN = "verdict"
# A trial is in the linear regime its growth rate's line needs while the hand stays on
# the wall for all but LINEAR_AIRTIME_MAX of the settled window and its verdict is
# neither ``forced`` (a random envelope: no growth rate of the loop's) nor
# ``limit_cycle`` (a saturated cycle reads ≈ 0 whatever the loop's rate: wall_press at
# b = 10 and 22.6 N/mm, 11 % above its boundary, cycles at 0.00 /s where the
# linearisation gives +0.92). Measured on
# wall_press (oracle, b = 4, 8 seeds): at 8.56 N/mm (4 % above the boundary) airtimes of
# 0–0.05 read 0.09–0.13 /s against the linearisation's 0.128; airtimes of 0.12–0.14
# read 0.06, and bouncing at 9.98 N/mm (airtime 0.36) 0.01–0.05 against 0.71.
LINEAR_AIRTIME_MAX = 0.05
NONLINEAR_VERDICTS = frozenset({"forced", "limit_cycle"})
# The columns of each trial's growth-rate interval, and its level (the stability
# measure's GROWTH_CONFIDENCE): the line's weights.
GROWTH_INTERVAL_COLUMNS = ("growth_rate_low_per_s", "growth_rate_high_per_s")
GROWTH_INTERVAL_CONFIDENCE = 0.95
# The verdicts (:mod:`mhi_mujoco.loop.metrics`) that say which side a trial is on.
GROWING_VERDICTS = frozenset({"unstable", "limit_cycle"})
DECAYING_VERDICTS = frozenset({"stable", "forced"})

# Seeds per stiffness below which format_zwidth warns that the intervals are wide.
FEW_SEEDS = 8


def _hashable(value: Any) -> Any:
    return tuple(map(_hashable, value)) if isinstance(value, (list, tuple)) else value


def _numeric(values: Sequence[Any]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def _order(values: Sequence[Any]) -> list[Any]:
    """Distinct values (or tuples of them): ascending numbers, else in order of first
    appearance."""
    distinct = list(dict.fromkeys(values))
    flat = [x for v in distinct for x in (v if isinstance(v, tuple) else (v,))]
    return sorted(distinct) if _numeric(flat) else distinct


def _verdict(unstable: Any, failed: Any) -> bool | None:
    """A trial's vote: True unstable, False stable, None undefined (no vote).

    A failed trial (the simulation diverged) is unstable whatever its metric says.
    """
    if failed:
        return True
    if unstable is None or (isinstance(unstable, float) and math.isnan(unstable)):
        return None
    return bool(unstable)


def _boundary(stiffness: list[float], unstable: list[bool]) -> dict[str, Any]:
    """The boundary over an ascending stiffness grid with one verdict per value.

    stable_max is the largest stiffness that, with every smaller one, is stable;
    unstable_min the next one up. An unstable stiffness below a stable one is counted
    in non_monotone and does not move the boundary up.
    """
    if not stiffness:
        return {"stable_max": None, "unstable_min": None, "status": "undefined", "non_monotone": 0}
    first = next((i for i, u in enumerate(unstable) if u), None)
    stable = [i for i, u in enumerate(unstable) if not u]
    top_stable = stable[-1] if stable else -1
    non_monotone = sum(1 for i in range(top_stable) if unstable[i])
    if first is None:
        status, low, high = "above_grid", stiffness[-1], None
    elif first == 0:
        status, low, high = "below_grid", None, stiffness[0]
    else:
        status, low, high = "bracketed", stiffness[first - 1], stiffness[first]
    return {"stable_max": low, "unstable_min": high, "status": status, "non_monotone": non_monotone}


def _fitted(votes: list[list], confidence: float) -> dict[str, Any]:
    """The row's logistic boundary from its votes [[K, trials, failed, n, unstable], ...]
    (stiffness values ≤ 0 have no logarithm and take no part)."""
    usable = [v for v in votes if isinstance(v[0], (int, float)) and v[0] > 0]
    fit = logistic_boundary(
        [v[0] for v in usable], [v[3] for v in usable], [v[4] for v in usable], confidence
    )
    return {
        "boundary_votes": fit.boundary,
        "boundary_votes_low": fit.low,
        "boundary_votes_high": fit.high,
        "fit_votes": fit.fit,
    }


def _growth_fitted(trials: list[tuple], confidence: float) -> dict[str, Any]:
    """The row's boundary from its trials' growth rates [(K, growth, linear, side,
    spread), ...] (:func:`growth_root`; stiffness values ≤ 0 take no part)."""
    usable = [t for t in trials if isinstance(t[0], (int, float)) and t[0] > 0]
    fit = growth_root(
        [t[0] for t in usable],
        [t[1] for t in usable],
        [t[2] for t in usable],
        confidence,
        sides=[t[3] for t in usable],
        spread=[t[4] for t in usable],
    )
    return {
        "boundary": fit.boundary,
        "boundary_low": fit.low,
        "boundary_high": fit.high,
        "fit": fit.fit,
        "growth_slope": fit.slope,
        "n_growth": fit.n_fit,
    }


def _require_columns(table: Mapping[str, Sequence[Any]], names: Sequence[str]) -> int:
    missing = [name for name in names if name not in table]
    if missing:
        raise ScenarioError(
            f"results table: no column {missing[0]!r}; columns: {', '.join(sorted(table))}"
        )
    lengths = {name: len(table[name]) for name in names}
    if len(set(lengths.values())) > 1:
        raise ScenarioError(f"results table: columns of unequal length {lengths}")
    return next(iter(lengths.values()), 0)


def zwidth_boundary(
    table: Mapping[str, Sequence[Any]],
    stiffness_key: str,
    damping_key: str,
    group_keys: Sequence[str] = (),
    unstable_column: str = "unstable",
    unstable_fraction: float = 0.5,
    confidence: float = 0.95,
) -> list[dict[str, Any]]:
    """The simulated stability boundary per group and per damping value.

    For each combination of the ``group_keys`` values and each damping value, a
    stiffness is unstable when at least ``unstable_fraction`` of its trials with a
    verdict are unstable (the grid's bracket). A failed trial (diverged simulation:
    ``failed`` true) counts as unstable; a trial whose ``unstable`` is None (or NaN)
    without having failed has no verdict and is counted in ``n_undefined``. The
    estimate with its uncertainty is :func:`logistic_boundary` over every vote (its
    50 % crossing, whatever ``unstable_fraction`` is).

    Args:
      table: results by column, one entry per trial (``studies.sweep.report.result_table``);
        a missing ``failed`` column means no trial failed.
      stiffness_key: the swept stiffness column, e.g. ``wall.stiffness_n_per_mm``.
      damping_key: the swept damping column, e.g. ``wall.damping_n_s_per_mm``.
      group_keys: columns whose values each get their own boundary (``estimator.name``).
      unstable_column: the per-trial verdict column (bool, or None).
      unstable_fraction: in (0, 1].
      confidence: of the logistic boundary's interval, in (0, 1).

    Returns:
      One row per group and damping value, groups in order of first appearance (numbers
      ascending), damping ascending. A row holds each group key's value and the damping
      value under their column names, and:

      - ``stable_max``: the largest stiffness that, with every smaller one on the grid,
        is stable (None when ``below_grid``), in the stiffness column's unit;
      - ``unstable_min``: the smallest unstable stiffness above it (None when
        ``above_grid``);
      - ``status``: ``bracketed`` (the boundary lies between the two), ``below_grid``
        (the smallest stiffness is already unstable: the boundary is below
        ``unstable_min``), ``above_grid`` (all are stable: the boundary is above
        ``stable_max``), or ``undefined`` (no trial has a verdict);
      - ``non_monotone``: unstable stiffness values below a stable one;
      - ``n_stiffness``, ``n_trials``, ``n_failed``, ``n_undefined``: grid values with a
        verdict, trials, failed trials, trials without a verdict;
      - ``stiffness_key``, ``damping_key``: the two column names (their units);
      - ``boundary``, ``boundary_low``, ``boundary_high``: the estimate (P(unstable) =
        1/2) and its interval, in the stiffness column's unit, None where
        :class:`BoundaryFit` has none; ``fit``: how it was found (``logistic``,
        ``separated``, ``below_grid``, ``above_grid``, ``undefined``);
      - ``n_seeds_min``: the fewest verdicts at any stiffness of the row;
      - ``votes``: the evidence, ``[[stiffness, trials, failed, verdicts, unstable
        verdicts], ...]`` per stiffness, ascending (:func:`points_of` expands it).
    """
    if not (math.isfinite(unstable_fraction) and 0.0 < unstable_fraction <= 1.0):
        raise ScenarioError(f"unstable_fraction = {unstable_fraction!r}: must be in (0, 1]")
    if not 0.0 < confidence < 1.0:
        raise ScenarioError(f"confidence = {confidence!r}: must be in (0, 1)")
    n = _require_columns(table, [stiffness_key, damping_key, *group_keys, unstable_column])
    failed = _failed_column(table, n)
    cells = _tally(table, failed, stiffness_key, damping_key, group_keys, unstable_column)
    growth = _growth_cells(table, failed, stiffness_key, damping_key, group_keys)
    rows = []
    for group in _order([g for g, _ in cells]):
        for damping in _order([d for g, d in cells if g == group]):
            fields = _row_fields(
                cells[(group, damping)], stiffness_key, damping_key, unstable_fraction, confidence
            )
            if growth is None:  # a table without growth rates: the votes' boundary
                fields |= _votes_as_boundary(fields)
            else:
                fields |= _growth_fitted(growth.get((group, damping), []), confidence)
            rows.append(
                {
                    **dict(zip(group_keys, group, strict=True)),
                    damping_key: damping,
                    **{name: fields.get(name) for name in ROW_FIELDS if name in fields},
                }
            )
    return rows


def _votes_as_boundary(fields: Mapping[str, Any]) -> dict[str, Any]:
    return {
        "boundary": fields["boundary_votes"],
        "boundary_low": fields["boundary_votes_low"],
        "boundary_high": fields["boundary_votes_high"],
        "fit": fields["fit_votes"],
        "growth_slope": None,
        "n_growth": 0,
    }


def trial_side(table: Mapping[str, Sequence[Any]], trial: int) -> float:
    """Which side of the boundary a trial is on: 1.0 growing (it diverged, or its verdict
    is ``unstable`` or ``limit_cycle``), 0.0 decaying (``stable`` or ``forced``: its
    growth rate then reads noise), NaN undecided; in a table without verdicts, its
    vote (``unstable``), NaN without one."""
    failed = table.get("failed")
    if failed is not None and failed[trial]:
        return 1.0
    if VERDICT_COLUMN in table:
        verdict = table[VERDICT_COLUMN][trial]
        if verdict in GROWING_VERDICTS or verdict in DECAYING_VERDICTS:
            return float(verdict in GROWING_VERDICTS)
        return math.nan
    vote = table["unstable"][trial] if "unstable" in table else None
    return math.nan if vote is None else float(bool(vote))


def _growth_cells(
    table: Mapping[str, Sequence[Any]],
    failed: Sequence[Any],
    stiffness_key: str,
    damping_key: str,
    group_keys: Sequence[str],
) -> dict[tuple, list[tuple[float, float, bool, bool]]] | None:
    """Every trial's (stiffness, growth rate, linear, side, spread) in its cell (group,
    damping), None when the table has no GROWTH_COLUMN. A failed trial's growth is
    +inf; a trial without a growth rate takes no part. Linear: see
    LINEAR_AIRTIME_MAX; side: :func:`trial_side`; spread: the growth rate's standard
    error from its interval (GROWTH_INTERVAL_COLUMNS, GROWTH_INTERVAL_CONFIDENCE), NaN
    where the table has none."""
    if GROWTH_COLUMN not in table:
        return None
    airtime = table.get(AIRTIME_COLUMN)
    verdict = table.get(VERDICT_COLUMN, [None] * len(failed))
    z = 2.0 * _normal_quantile(0.5 + GROWTH_INTERVAL_CONFIDENCE / 2)
    low_column, high_column = (table.get(name) for name in GROWTH_INTERVAL_COLUMNS)
    cells: dict[tuple, list[tuple]] = {}
    for t in range(len(failed)):
        value = math.inf if failed[t] else _number(table[GROWTH_COLUMN][t])
        if value is None:
            continue
        share = None if airtime is None else _number(airtime[t])
        linear = (
            not failed[t]
            and share is not None
            and share <= LINEAR_AIRTIME_MAX
            and verdict[t] not in NONLINEAR_VERDICTS
        )
        low = None if low_column is None else _number(low_column[t])
        high = None if high_column is None else _number(high_column[t])
        spread = math.nan if low is None or high is None else (high - low) / z
        group = tuple(_hashable(table[key][t]) for key in group_keys)
        cells.setdefault((group, table[damping_key][t]), []).append(
            (table[stiffness_key][t], value, linear, trial_side(table, t), spread)
        )
    return cells


def _normal_quantile(p: float) -> float:
    from scipy.stats import norm

    return float(norm.ppf(p))


def _number(value: Any) -> float | None:
    """A table cell as a float, None where empty or NaN."""
    if value is None or isinstance(value, bool):
        return None
    number = float(value)
    return None if math.isnan(number) else number


def _failed_column(table: Mapping[str, Sequence[Any]], n: int) -> Sequence[Any]:
    """The table's ``failed`` column (all False when it has none), n entries."""
    failed = table.get("failed")
    failed = [False] * n if failed is None else failed
    if len(failed) != n:
        raise ScenarioError(f"results table: 'failed' has {len(failed)} entries, not {n}")
    return failed


def _tally(
    table: Mapping[str, Sequence[Any]],
    failed: Sequence[Any],
    stiffness_key: str,
    damping_key: str,
    group_keys: Sequence[str],
    unstable_column: str,
) -> dict[tuple, dict[Any, list[int]]]:
    """Every trial's vote (:func:`_verdict`) counted in its cell: (group, damping) ->
    stiffness -> [votes, unstable votes, trials, failed, undefined], cells and stiffness
    values in order of first appearance."""
    cells: dict[tuple, dict[Any, list[int]]] = {}
    for t in range(len(failed)):
        stiffness, damping = table[stiffness_key][t], table[damping_key][t]
        if stiffness is None or damping is None:
            raise ScenarioError(f"results table: trial {t} has no {stiffness_key} or {damping_key}")
        group = tuple(_hashable(table[key][t]) for key in group_keys)
        counts = cells.setdefault((group, damping), {}).setdefault(stiffness, [0, 0, 0, 0, 0])
        verdict = _verdict(table[unstable_column][t], failed[t])
        counts[2] += 1
        counts[3] += bool(failed[t])
        if verdict is None:
            counts[4] += 1
        else:
            counts[0] += 1
            counts[1] += verdict
    return cells


def _row_fields(
    by_stiffness: Mapping[Any, list[int]],
    stiffness_key: str,
    damping_key: str,
    unstable_fraction: float,
    confidence: float,
) -> dict[str, Any]:
    """A boundary row's fields after its group and damping values (``ROW_FIELDS`` up to
    ``votes``; the sweep adds the exact boundary), from its cell of :func:`_tally`: the
    grid's bracket from majority verdicts (:func:`_boundary`), the counts, and the
    logistic boundary over every vote (:func:`_fitted`)."""
    grid = [k for k in sorted(by_stiffness) if by_stiffness[k][0] > 0]
    verdicts = [by_stiffness[k][1] / by_stiffness[k][0] >= unstable_fraction for k in grid]
    totals = np.sum(list(by_stiffness.values()), axis=0)
    votes = [[k, c[2], c[3], c[0], c[1]] for k, c in sorted(by_stiffness.items())]
    return {
        **_boundary(grid, verdicts),
        "n_stiffness": len(grid),
        "n_trials": int(totals[2]),
        "n_failed": int(totals[3]),
        "n_undefined": int(totals[4]),
        "stiffness_key": stiffness_key,
        "damping_key": damping_key,
        **_fitted(votes, confidence),
        "n_seeds_min": min(v[3] for v in votes),
        "votes": votes,
    }


def points_of(rows: Sequence[Mapping[str, Any]], confidence: float = 0.95) -> list[dict[str, Any]]:
    """The points table of boundary rows: one row per (group, damping, stiffness).

    Each holds the group keys' and the damping value, the stiffness under its column
    name, and ``n_trials``, ``n_failed``, ``n`` (verdicts), ``n_unstable``, ``share``
    (n_unstable/n; None without verdicts), ``share_low`` and ``share_high`` (the Wilson
    interval, :func:`wilson_interval`), ``pocket`` (True where the share is above that
    of a larger stiffness: a stable-above-unstable pocket, not the boundary), and the
    ``stiffness_key`` and ``damping_key``.
    """
    points = []
    for row in rows:
        stiffness_key, damping_key = row["stiffness_key"], row["damping_key"]
        keys = group_keys_of(row)
        votes = sorted(row.get("votes") or [], key=lambda v: v[0])
        counts = np.array([[v[3], v[4]] for v in votes], dtype=float).reshape(-1, 2)
        low, high = wilson_interval(counts[:, 1], counts[:, 0], confidence)
        shares = [v[4] / v[3] if v[3] else None for v in votes]
        for i, (stiffness, trials, failed, n, unstable) in enumerate(votes):
            later = [s for s in shares[i + 1 :] if s is not None]
            points.append(
                {
                    **{k: row[k] for k in keys},
                    damping_key: row[damping_key],
                    stiffness_key: stiffness,
                    "n_trials": trials,
                    "n_failed": failed,
                    "n": n,
                    "n_unstable": unstable,
                    "share": shares[i],
                    "share_low": float(low[i]) if n else None,
                    "share_high": float(high[i]) if n else None,
                    "pocket": bool(shares[i] is not None and later and shares[i] > min(later)),
                    "stiffness_key": stiffness_key,
                    "damping_key": damping_key,
                }
            )
    return points


def zwidth_points(
    table: Mapping[str, Sequence[Any]],
    stiffness_key: str,
    damping_key: str,
    group_keys: Sequence[str] = (),
    unstable_column: str = "unstable",
    confidence: float = 0.95,
) -> list[dict[str, Any]]:
    """Per (group, damping, stiffness): the votes, the unstable share and its Wilson
    interval (the rows of :func:`points_of`; arguments as :func:`zwidth_boundary`)."""
    rows = zwidth_boundary(
        table, stiffness_key, damping_key, group_keys, unstable_column, confidence=confidence
    )
    return points_of(rows, confidence)


# Units read from a key's suffix: (label, SI per unit).
_UNITS = (
    ("_n_s_per_mm", "N·s/mm", 1e3),
    ("_n_s_per_m", "N·s/m", 1.0),
    ("_n_per_mm", "N/mm", 1e3),
    ("_n_per_m", "N/m", 1.0),
)


def key_unit(key: str) -> tuple[str, float] | None:
    """The unit a key's name gives (``wall.stiffness_n_per_mm``: N/mm, 1000 N/m per unit),
    or None when its name gives none."""
    for suffix, label, si in _UNITS:
        if key.endswith(suffix):
            return label, si
    return None


def _cell(value: Any) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _bracket(row: Mapping[str, Any]) -> str:
    """Where the boundary lies, never a grid edge presented as the boundary."""
    low, high = _cell(row["stable_max"]), _cell(row["unstable_min"])
    return {
        "bracketed": f"{low} – {high}",
        "below_grid": f"< {high} (below grid)",
        "above_grid": f"> {low} (above grid)",
    }.get(row["status"], "no verdict")


def _estimate(row: Mapping[str, Any], prefix: str = "") -> str:
    """A fitted boundary with its interval (the growth rate's, or with ``prefix`` "votes"
    the votes'), or where it lies when there is none."""
    name = f"boundary_{prefix}" if prefix else "boundary"
    fit = row.get(f"fit_{prefix}" if prefix else "fit")
    if fit is None:
        return "—"
    if fit == "below_grid":
        return f"< {_cell(row[f'{name}_high'])}"
    if fit == "above_grid":
        return f"> {_cell(row[f'{name}_low'])}"
    if row.get(name) is None:
        return "—"
    low, high = row.get(f"{name}_low"), row.get(f"{name}_high")
    return (
        f"{_cell(row[name])} ({'open' if low is None else _cell(low)} – "
        f"{'open' if high is None else _cell(high)})"
    )


def group_keys_of(row: Mapping[str, Any]) -> list[str]:
    """The group keys of a boundary (or points) row: every field that is neither the
    damping value nor one of ``ROW_FIELDS`` (nor, in a points row, the stiffness value
    or one of ``POINT_FIELDS``)."""
    skip = {row["damping_key"], *ROW_FIELDS}
    if "pocket" in row:
        skip |= {row["stiffness_key"], *POINT_FIELDS}
    return [k for k in row if k not in skip]


def format_boundary(rows: Sequence[Mapping[str, Any]]) -> str:
    """The boundary rows as a plain-text table for the terminal."""
    if not rows:
        return "(no boundary rows)"
    first = rows[0]
    stiffness_unit = (key_unit(first["stiffness_key"]) or ("",))[0]
    unit = f" [{stiffness_unit}]" if stiffness_unit else ""
    damping_key = first["damping_key"]
    header = [
        *group_keys_of(first),
        damping_key,
        f"boundary (95 % interval){unit}",
        "fit",
        f"votes' boundary{unit}",
        f"grid's bracket{unit}",
        "status",
        "non-monotone",
        "trials",
        "failed",
    ]
    exact = any(row.get("exact") is not None for row in rows)
    if exact:
        header += [f"exact{unit}", "boundary / exact", f"exact 1-DoF{unit}"]
    body = [
        [
            *(_cell(row[k]) for k in group_keys_of(row)),
            _cell(row[damping_key]),
            _estimate(row),
            str(row.get("fit", "—")),
            _estimate(row, "votes"),
            _bracket(row),
            row["status"],
            str(row["non_monotone"]),
            str(row["n_trials"]),
            str(row["n_failed"]),
            *(
                (
                    _cell(row.get("exact")),
                    _cell(row.get("boundary_over_exact")),
                    _cell(row.get("exact_1dof")),
                )
                if exact
                else ()
            ),
        ]
        for row in rows
    ]
    widths = [max(len(r[c]) for r in [header, *body]) for c in range(len(header))]
    lines = [
        "  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=True)) for r in [header, *body]
    ]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(line.rstrip() for line in lines)


def format_groups(rows: list[dict[str, Any]]) -> str:
    """One line per group of boundary rows (its keys' values): the fitted boundary's
    range over the damping values and how many the grid brackets."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        label = ", ".join(f"{k}={_cell(row[k])}" for k in group_keys_of(row)) or "all"
        groups.setdefault(label, []).append(row)
    first = rows[0]
    unit = (key_unit(first["stiffness_key"]) or ("",))[0]
    damping = first["damping_key"]
    lines = [
        f"{len(rows)} boundaries ({len(groups)} groups × {damping}); the table is in "
        "zwidth.csv, the picture in zwidth.png"
    ]
    for label, members in groups.items():
        fitted = [r["boundary"] for r in members if r.get("boundary") is not None]
        span = f"{min(fitted):.3g}–{max(fitted):.3g} {unit}".rstrip() if fitted else "none fitted"
        values = [r[damping] for r in members]
        bracketed = sum(r["status"] == "bracketed" for r in members)
        lines.append(
            f"  {label}: boundary {span} over {damping} {min(values):g}–{max(values):g}; "
            f"{bracketed} of {len(members)} bracketed"
        )
    return "\n".join(lines)


def _write_csv(rows: Sequence[Mapping[str, Any]], path: Path, empty: Sequence[str]) -> None:
    names = list(dict.fromkeys(k for row in rows for k in row)) if rows else list(empty)
    with Path(path).open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(names)
        for row in rows:
            writer.writerow([csv_cell(row.get(name)) for name in names])


def boundary_csv(rows: Sequence[Mapping[str, Any]], path: Path) -> None:
    """Write the boundary rows as CSV: one column per field, None as an empty cell,
    lists as JSON (``core.tables.csv_cell``)."""
    _write_csv(rows, path, ROW_FIELDS)


def points_csv(points: Sequence[Mapping[str, Any]], path: Path) -> None:
    """Write the points table (:func:`points_of`) as CSV, as :func:`boundary_csv`."""
    _write_csv(points, path, POINT_FIELDS)
