"""An adaptive design for a Z-width study: a few stiffness values placed by the root's
current estimate instead of every value of the grid with every seed.

Per boundary (each combination of the sweep's other keys, the damping included):

1. **Search.** A bisection over the grid's stiffness values on the side of the
   boundary its ``search_seeds`` seeds are on (:func:`stiffness_grows` of their
   :func:`trial_side`: any growing verdict, else any decaying one, else the sign of their
   growth rates; the growth rate's root reads them alike): the first stage runs
   the middle value, each next one the middle of the bracket left, until two
   neighbours of the grid bracket the crossing (or it lies beyond an end). A grid of
   n values takes ⌈log₂(n + 1)⌉ stages.
2. **Refine.** ``refine_steps`` more halvings of that bracket in log K, with the same
   seeds: a √2 grid's bracket becomes 2^(1/8) ≈ 9 % wide after two.
3. **Root.** Every seed at two stiffness values about the bracket's geometric mean c,
   at c·(1 + ``root_offsets``): by default 8 % below (the ring decays slowly enough
   to be read over the hold) and at c (within 4.5 % of the root: it grows or decays
   too slowly to lose the contact within a hold). Both stay in the linear regime
   the growth rate's line needs.

The boundary is then read from every trial, as from a grid (:func:`zwidth_boundary`):
the growth rate's root with Fieller's interval, and the votes' logistic fit beside it.
A boundary beyond the grid's ends is found so by the search, and gets no more stages.

The design keeps no state of its own: each stage is read back from the results so far
(their ``stage`` column), so that a resumed sweep asks for the same stages.
"""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any

import numpy as np

from mhi_mujoco.analysis.boundary_fit import stiffness_grows
from mhi_mujoco.studies.sweep.grid import SweepPlan, plain_data, plan_points
from mhi_mujoco.studies.zwidth.analysis import GROWTH_COLUMN, trial_side

Pairs = tuple[tuple[str, Any], ...]


@dataclasses.dataclass
class _Row:
    """One boundary's search: its points' pairs less the stiffness; the grid's bracket
    (indices; −1 and n are beyond its ends); the refined bracket's stiffness values and
    the refining stages run; whether its root stage has run."""

    pairs: Pairs
    low: int
    high: int
    bracket: tuple[float, float] | None = None
    refined: int = 0
    rooted: bool = False

    @property
    def on_grid(self) -> bool:
        """Still bisecting the grid."""
        return self.high - self.low > 1

    @property
    def middle(self) -> int:
        return (self.low + self.high) // 2


class AdaptiveDesign:
    """The sweep design of the module docstring (a :class:`SweepDesign`)."""

    name = "adaptive"

    def first(self, plan: SweepPlan) -> SweepPlan | None:
        return self.next(plan, None)

    def next(self, plan: SweepPlan, table: dict[str, list] | None) -> SweepPlan | None:
        cfg = plan.cfg.zwidth
        grid = _stiffness_grid(plan)
        rows = _replayed(plan, grid, table)
        seeds = plan.cfg.seeds
        points = [_point(plan, r.pairs, grid[r.middle]) for r in rows if r.on_grid]
        if points:
            return plan_points(plan, points, seeds[: cfg.search_seeds])
        inside = [r for r in rows if r.bracket is not None]
        refining = [r for r in inside if r.refined < cfg.refine_steps]
        if refining:
            points = [_point(plan, r.pairs, _centre(r.bracket)) for r in refining]
            return plan_points(plan, points, seeds[: cfg.search_seeds])
        if not inside or any(r.rooted for r in inside):
            return None
        points = [
            _point(plan, r.pairs, _rounded(_centre(r.bracket) * (1 + offset)))
            for r in inside
            for offset in cfg.root_offsets
        ]
        return plan_points(plan, points, seeds)


def _centre(bracket: tuple[float, float] | None) -> float:
    assert bracket is not None
    return _rounded(math.sqrt(bracket[0] * bracket[1]))


def _rounded(stiffness: float) -> float:
    """A stiffness the design places, to 4 significant digits (as a grid would give it)."""
    return float(f"{stiffness:.4g}")


def _stiffness_grid(plan: SweepPlan) -> list[float]:
    """The grid's stiffness values, ascending."""
    return sorted(float(v) for v in dict(plan.cfg.grid)[plan.cfg.zwidth.stiffness])


def _rows(plan: SweepPlan) -> list[Pairs]:
    """Every boundary's pairs (a point's, less its stiffness), in the grid's order."""
    key = plan.cfg.zwidth.stiffness
    rows = (tuple(p for p in plan.point(i) if p[0] != key) for i in range(plan.cfg.npoints))
    return list(dict.fromkeys(rows))


def _point(plan: SweepPlan, pairs: Pairs, stiffness: float) -> Pairs:
    """A row's point at a stiffness, in the sweep's column order."""
    values = dict(pairs) | {plan.cfg.zwidth.stiffness: stiffness}
    return tuple((k, values[k]) for k in plan.keys)


def _label(value: Any) -> str:
    return json.dumps(plain_data(value), sort_keys=True)


def _trials_by_row(table: dict[str, list], keys: tuple[str, ...]) -> dict[tuple, np.ndarray]:
    """The table's trials of each row, by the labels of its ``keys``' values."""
    rows: dict[tuple, list[int]] = {}
    for t in range(len(table["trial"])):
        rows.setdefault(tuple(_label(table[k][t]) for k in keys), []).append(t)
    return {row: np.array(trials) for row, trials in rows.items()}


def _rate(value: Any) -> float:
    return math.nan if value is None else float(value)


def _replayed(plan: SweepPlan, grid: list[float], table: dict[str, list] | None) -> list[_Row]:
    """Every row's search as the stages so far leave it."""
    rows = [_Row(pairs, -1, len(grid)) for pairs in _rows(plan)]
    if table is None:
        return rows
    stages = np.asarray(table["stage"])
    keys = tuple(k for k, _ in rows[0].pairs)
    by_row = _trials_by_row(table, keys)
    for row in rows:
        trials = by_row.get(tuple(_label(v) for _, v in row.pairs), np.array([], dtype=int))
        for stage in sorted(set(stages[trials].tolist())):
            at = trials[stages[trials] == stage]
            up = stiffness_grows(
                [trial_side(table, int(t)) for t in at],
                [_rate(table[GROWTH_COLUMN][t]) for t in at],
            )
            if row.on_grid:
                row.low, row.high = (row.low, row.middle) if up else (row.middle, row.high)
                if not row.on_grid and row.low >= 0 and row.high < len(grid):
                    row.bracket = (grid[row.low], grid[row.high])
            elif row.bracket is not None and row.refined < plan.cfg.zwidth.refine_steps:
                middle = _centre(row.bracket)
                row.bracket = (row.bracket[0], middle) if up else (middle, row.bracket[1])
                row.refined += 1
            else:
                row.rooted = True
    return rows
