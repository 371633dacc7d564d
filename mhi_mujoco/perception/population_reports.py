"""The reports as the population model's likelihood uses them (``_Panel``), their checks
and the bounds of the fitted parameters.

A table (``fit_population``: one report per subject, condition and stiffness) and records
of any design (``fit_population_records``: one row per presentation) become the same
thing: per condition its distinct stimuli and each subject's counts of reports and
silences at them.

Parameters are unconstrained (μ, log σ, atanh ρ, log w) except λ, which is fitted itself
in [0, 0.5]: with no lapses in the data its maximum sits on the boundary λ = 0, where a
logit would run off to −∞ and never report convergence. A parameter that ends on a
boundary where the model stays valid (λ = 0, σ at its floor, |ρ| at 0.995) is held fixed
for the standard errors of the others and gets none itself; one that ends on any other
bound (μ beyond 3 ln units outside the grid, σ or w at their ceilings, w at its floor: the
reports have no finite optimum, e.g. all one way, or every subject a perfect step) makes
the fit a failure, NaN and ``converged=False``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from mhi_mujoco.perception.population_params import (
    _RHO_MAX,
    PopulationParams,
    _Model,
)

_SIGMA_BOUNDS = (0.01, 5.0)  # [ln units]
_WIDTH_BOUNDS = (0.01, 5.0)  # [ln units]
_LAPSE_MAX = 0.5
_MU_MARGIN = 3.0  # how far outside the grid's ln k range μ may go [ln units]


@dataclasses.dataclass(frozen=True, kw_only=True)
class _Panel:
    """The reports as the likelihood uses them: per condition its distinct stimuli and
    each subject's counts of reports and silences at them."""

    conditions: tuple[str, ...]
    xs: tuple[np.ndarray, ...]  # per condition (K_c,) distinct ln stiffnesses
    counts: tuple[np.ndarray, ...]  # per condition (S, 2K_c): [reports | silences]
    n_reports: int
    n_subjects: int
    model: _Model
    grid_start: bool = False  # a table: start from each subject's share of reports

    @classmethod
    def of(cls, reports, grid_n_per_mm, conditions) -> _Panel:
        k = _check_grid(grid_n_per_mm)
        names = _check_conditions(conditions)
        r = np.asarray(reports)
        if r.ndim != 3 or r.shape[1:] != (len(names), k.size) or r.shape[0] < 1:
            raise ValueError(
                f"reports of shape {r.shape}: must be (subjects >= 1, {len(names)}, {k.size})"
                " (subjects, conditions, stiffnesses)"
            )
        _check_codes(r)
        x = np.log(k)
        return cls(
            conditions=names,
            xs=(x,) * len(names),
            counts=tuple(
                np.concatenate([r[:, i] == 1, r[:, i] == 0], axis=1).astype(float)
                for i in range(len(names))
            ),
            n_reports=int((r >= 0).sum()),
            n_subjects=int(np.any(r >= 0, axis=(1, 2)).sum()),  # those with reports
            model=_Model(len(names)),
            grid_start=True,
        )

    @classmethod
    def of_records(cls, subject, condition, stiffness, report, names, model) -> _Panel:
        cond, k, r = _check_records(subject, condition, stiffness, report, names)
        used = r >= 0
        _, who = np.unique(np.asarray(subject)[used], return_inverse=True)  # labels: 0..S-1
        s = int(who.max()) + 1 if who.size else 0
        xs, counts = [], []
        for i in range(len(names)):
            mine = cond[used] == i
            x, at = np.unique(np.log(k[used][mine]), return_inverse=True)
            table = np.zeros((s, 2 * x.size))
            np.add.at(table, (who[mine], at + x.size * (r[used][mine] == 0)), 1.0)
            xs.append(x)
            counts.append(table)
        return cls(
            conditions=names,
            xs=tuple(xs),
            counts=tuple(counts),
            n_reports=int(used.sum()),
            n_subjects=s,
            model=model,
        )

    @property
    def ncond(self) -> int:
        return len(self.conditions)

    def _sums(self) -> tuple[float, float, int]:
        yes = sum(float(c[:, : x.size].sum()) for x, c in zip(self.xs, self.counts, strict=True))
        no = sum(float(c[:, x.size :].sum()) for x, c in zip(self.xs, self.counts, strict=True))
        seen = int((np.sum([c.sum(axis=1) for c in self.counts], axis=0) > 0).sum())
        return yes, no, seen

    def identifiable(self) -> bool:
        """Reports both ways, from at least two subjects: else no finite optimum exists."""
        yes, no, seen = self._sums()
        return bool(yes > 0 and no > 0 and seen >= 2)

    def separable(self) -> bool:
        """Every subject's reports in every condition a clean step (each silence below
        each report): the likelihood then grows as w → 0, the slope is not identified."""
        for x, c in zip(self.xs, self.counts, strict=True):
            k = x.size
            top_no = np.where(c[:, k:] > 0, x, -np.inf).max(axis=1, initial=-np.inf)
            low_yes = np.where(c[:, :k] > 0, x, np.inf).min(axis=1, initial=np.inf)
            if np.any(top_no >= low_yes):
                return False
        return True

    def bounds(self) -> list[tuple[float, float]]:
        m = self.model
        low = min(float(x[0]) for x in self.xs if x.size)
        high = max(float(x[-1]) for x in self.xs if x.size)
        mu = (low - _MU_MARGIN, high + _MU_MARGIN)
        sigma = (math.log(_SIGMA_BOUNDS[0]), math.log(_SIGMA_BOUNDS[1]))
        rho = [(-math.atanh(_RHO_MAX), math.atanh(_RHO_MAX))] if m.ncond == 2 else []
        width = [(math.log(_WIDTH_BOUNDS[0]), math.log(_WIDTH_BOUNDS[1]))] * m.n_width
        return [mu] * m.ncond + [sigma] * m.ncond + rho + width + [(0.0, _LAPSE_MAX)] * m.n_lapse

    def on_boundary(self, theta, bounds) -> np.ndarray | None:
        """The parameters to hold fixed for the covariance, or None for a failed fit."""
        m = self.model
        c = m.ncond
        lo, hi = np.array(bounds).T
        at_lo = theta <= lo + 1e-6
        at_hi = theta >= hi - 1e-6
        valid = np.zeros(theta.size, bool)  # where the model stays valid at the bound
        valid[c : 2 * c] = at_lo[c : 2 * c] & ~at_hi[c : 2 * c]  # σ at its floor
        if c == 2:
            valid[2 * c] = at_lo[2 * c] | at_hi[2 * c]
        valid[m.lapse_start :] = at_lo[m.lapse_start :]  # λ = 0, γ = 0
        if np.any((at_lo | at_hi) & ~valid):
            return None
        return valid

    def theta_of(self, params: PopulationParams) -> np.ndarray:
        m = self.model
        if len(params.mu) != m.ncond:
            raise ValueError(f"params have {len(params.mu)} conditions, reports {m.ncond}")
        rho = [math.atanh(params.rho)] if m.ncond == 2 else []
        lapse = {
            "symmetric": [params.lapse],
            "guess_and_lapse": [params.lapse / 2] * 2,
            "none": [],
        }[m.lapse]
        widths = [math.log(params.width)] * m.n_width
        return np.array([*params.mu, *np.log(params.sigma), *rho, *widths, *lapse])


def _check_conditions(conditions) -> tuple[str, ...]:
    names = tuple(conditions)
    if len(names) not in (1, 2) or len(set(names)) != len(names):
        raise ValueError(f"conditions = {list(names)!r}: must be 1 or 2 distinct names")
    return names


def _check_codes(r: np.ndarray) -> None:
    if not np.isin(r, (-1, 0, 1)).all():
        bad = r[~np.isin(r, (-1, 0, 1))].flat[0]
        raise ValueError(f"reports hold {bad!r}: codes must be 1, 0 or -1 (no report)")


def _check_records(subject, condition, stiffness, report, names):
    """The records' condition indices (N,), stiffnesses (N,) [N/mm] and codes (N,)."""
    columns = {
        "subject": np.asarray(subject),
        "condition": np.asarray(condition),
        "stiffness_n_per_mm": np.asarray(stiffness),
        "report": np.asarray(report),
    }
    n = columns["report"].shape
    for name, a in columns.items():
        if a.ndim != 1 or a.shape != n:
            raise ValueError(f"{name} of shape {a.shape}: must be 1-D of the report's {n}")
    c = columns["condition"]
    if c.dtype.kind in "iu":
        if c.size and (c.min() < 0 or c.max() >= len(names)):
            raise ValueError(
                f"condition indices {int(c.min())}..{int(c.max())}: must be in 0..{len(names) - 1}"
            )
        cond = c.astype(int)
    else:
        unknown = sorted(set(c.tolist()) - set(names))
        if unknown:
            raise ValueError(f"condition {unknown[0]!r}: not one of {', '.join(names)}")
        cond = np.array([names.index(v) for v in c.tolist()], dtype=int)
    r = columns["report"]
    _check_codes(r)
    k = columns["stiffness_n_per_mm"].astype(float)
    if not np.all(np.isfinite(k) & (k > 0)):
        bad = float(k[~(np.isfinite(k) & (k > 0))][0])
        raise ValueError(f"stiffness_n_per_mm holds {bad!r}: must be finite and > 0 [N/mm]")
    return cond, k, r.astype(int)


def _check_grid(grid_n_per_mm) -> np.ndarray:
    k = np.asarray(grid_n_per_mm, dtype=float)
    if k.ndim != 1 or k.size < 2:
        raise ValueError(f"grid_n_per_mm of shape {k.shape}: must be 1-D with >= 2 stiffnesses")
    if not np.all(np.isfinite(k) & (k > 0)):
        raise ValueError(f"grid_n_per_mm = {k.tolist()!r}: must be finite and > 0 [N/mm]")
    if np.any(np.diff(k) <= 0):
        raise ValueError(f"grid_n_per_mm = {k.tolist()!r}: must be strictly increasing")
    return k
