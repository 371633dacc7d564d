"""How often the population model's 95 % intervals hold the truth: simulated panels.

For each case (a population, ``PopulationParams``) ``run_coverage`` draws ``panels``
panels of ``subjects`` subjects from the model itself (``population.simulate_reports``),
fits each (``population.fit_population``) and counts the panels whose 95 % interval of
the ratio of mean tolerances, and of each condition's mean, holds the true value. A
failed fit has no interval and counts as a miss. The shares come with Wilson's 95 %
interval (``boundary_fit.wilson_interval``): with 200 panels a share of 0.95 is known to
about ±0.03.

The default cases look like the experiment: a raw mean tolerance of 0.5 N/mm, the smoother
0.85–0.9, subjects spread by σ = 0.5–0.6 in ln units, correlated by ρ = 0.8 across the two
conditions (and once not at all), a psychometric width of 0.3–0.35 in ln stiffness, no
lapses or 5 %. Measured with the defaults (200 panels of 20 subjects, seed 0, the grid
0.3–1.5 N/mm in 30 steps; ``population``'s interval: Wald on the log ratio with the t
quantile of 19 degrees of freedom), no fit failed, and the intervals held the truth in:

    case          ratio 1.8   covered  share  Wilson 95 %   median  width  raw   smoother
    typical       ρ 0.8       192/200  0.960  0.923–0.980   1.831   0.76   0.955 0.940
    lapse         λ 0.05      200/200  1.000  0.981–1.000   1.783   0.76   0.940 0.980
    independent   ρ 0         188/200  0.940  0.898–0.965   1.765   1.40   0.950 0.930
    unequal       ratio 1.7   188/200  0.940  0.898–0.965   1.688   0.70   0.940 0.950

(median: of the ratio estimates; width: the median interval width; raw, smoother: the
share for each mean.) The lapse case's 200/200 is above the 0.98 aimed at, but chance, not
a trend: seed 1 with 300 panels gave 0.967, 0.963, 0.947, 0.953 for the ratio (means
0.93–0.96), so over those 500 panels a case: 0.964, 0.978, 0.944, 0.948. The normal
quantile 1.96 instead of 2.093 gave 0.950, 0.964, 0.930, 0.934 on the same 500 (means down
to 0.905): the observed-information errors are up to about 20 % small with 20 subjects.
A fit took 0.09 s (the 800 of the default study, on a shared two-core machine).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Annotated, Any

import numpy as np

from mhi_mujoco.analysis.boundary_fit import wilson_interval
from mhi_mujoco.core.config import convert
from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.files import read_file
from mhi_mujoco.core.validation import Name, check_fields, require_positive
from mhi_mujoco.outputs.checkpoint import all_or_none
from mhi_mujoco.outputs.files import json_writer, write_all
from mhi_mujoco.outputs.recording.style import rgb as _rgb
from mhi_mujoco.perception.population import (
    INTERVAL_METHOD,
    PopulationParams,
    fit_population,
    simulate_reports,
)

CONDITIONS = ("raw", "smoother")


@dataclasses.dataclass(frozen=True, kw_only=True)
class CoverageCase:
    """A population to simulate, by name."""

    name: Annotated[str, Name()]
    params: PopulationParams

    def __post_init__(self) -> None:
        check_fields(self, "case.")


def population_case(
    name: str,
    *,
    mean_n_per_mm: tuple[float, ...],
    sigma_ln: tuple[float, ...],
    rho: float = 0.0,
    width_ln: float,
    lapse: float = 0.0,
) -> CoverageCase:
    """A case given by its mean tolerances [N/mm] rather than μ: μ = ln(mean) − σ²/2.

    Args:
      name: the case's name.
      mean_n_per_mm: per condition, the mean tolerance exp(μ + σ²/2) [N/mm], > 0.
      sigma_ln: per condition, σ [ln units].
      rho: the conditions' correlation.
      width_ln: the psychometric width w [ln stiffness].
      lapse: the lapse share λ.
    """
    if len(mean_n_per_mm) != len(sigma_ln):
        raise ScenarioError(
            f"mean_n_per_mm = {list(mean_n_per_mm)!r}, sigma_ln = {list(sigma_ln)!r}: "
            "must hold one value per condition each"
        )
    for i, m in enumerate(mean_n_per_mm):
        require_positive(f"mean_n_per_mm[{i}]", m)
    for i, s in enumerate(sigma_ln):
        require_positive(f"sigma_ln[{i}]", s)
    mu = tuple(math.log(m) - s**2 / 2 for m, s in zip(mean_n_per_mm, sigma_ln, strict=True))
    params = PopulationParams(mu=mu, sigma=tuple(sigma_ln), rho=rho, width=width_ln, lapse=lapse)
    return CoverageCase(name=name, params=params)


DEFAULT_CASES = (
    population_case(
        "typical", mean_n_per_mm=(0.5, 0.9), sigma_ln=(0.55, 0.55), rho=0.8, width_ln=0.35
    ),
    population_case(
        "lapse",
        mean_n_per_mm=(0.5, 0.9),
        sigma_ln=(0.55, 0.55),
        rho=0.8,
        width_ln=0.35,
        lapse=0.05,
    ),
    population_case(
        "independent", mean_n_per_mm=(0.5, 0.9), sigma_ln=(0.55, 0.55), rho=0.0, width_ln=0.35
    ),
    population_case(
        "unequal", mean_n_per_mm=(0.5, 0.85), sigma_ln=(0.5, 0.6), rho=0.8, width_ln=0.3
    ),
)


@dataclasses.dataclass(frozen=True, kw_only=True)
class CoverageCfg:
    """A coverage study.

    Attributes:
      panels: panels simulated per case, >= 1.
      subjects: subjects per panel, >= 2.
      seed: panel i of case j is drawn from ``np.random.default_rng((seed, j, i))``.
      grid: the stiffness grid (min [N/mm], max [N/mm], count), as the experiment's
        ``np.linspace``.
      cases: the populations, with distinct names.
    """

    panels: int = 200
    subjects: int = 20
    seed: int = 0
    grid: tuple[float, float, int] = (0.3, 1.5, 30)
    cases: tuple[CoverageCase, ...] = DEFAULT_CASES

    def __post_init__(self) -> None:
        if self.panels < 1:
            raise ScenarioError(f"panels = {self.panels!r}: must be >= 1")
        if self.subjects < 2:
            raise ScenarioError(f"subjects = {self.subjects!r}: must be >= 2")
        if self.seed < 0:
            raise ScenarioError(f"seed = {self.seed!r}: must be >= 0")
        low, high, count = self.grid
        require_positive("stiffness_min_n_per_mm", low)
        if not high > low:
            raise ScenarioError(
                f"stiffness_max_n_per_mm = {high!r}: must exceed stiffness_min_n_per_mm = {low!r}"
            )
        if count < 2:
            raise ScenarioError(f"stiffness_count = {count!r}: must be >= 2")
        if not self.cases:
            raise ScenarioError("cases: at least one case is needed")
        names = [c.name for c in self.cases]
        if len(set(names)) != len(names):
            raise ScenarioError(f"case names {names!r}: must be distinct")

    def grid_n_per_mm(self) -> np.ndarray:
        """The stiffnesses, ascending [N/mm]."""
        low, high, count = self.grid
        return np.linspace(low, high, count)


def run_coverage(
    cfg: CoverageCfg, progress: Callable[[int, int], None] | None = None
) -> dict[str, Any]:
    """Simulate and fit every panel of every case; count the intervals that hold the truth.

    Args:
      cfg: the study.
      progress: called with (panels done, panels in all) after each fit.

    Returns:
      Plain data: the study's settings and, per case, its parameters and for the ratio
      and each condition's mean: ``covered``, ``panels``, ``share`` (covered / panels; a
      failed fit is a miss), ``share_95`` (Wilson), ``failed``, ``true``,
      ``median_estimate``, ``median_bias`` (median estimate − true) and
      ``median_interval_width``. Deterministic for a given cfg.
    """
    grid = cfg.grid_n_per_mm()
    total, done = cfg.panels * len(cfg.cases), 0
    cases = []
    for j, case in enumerate(cfg.cases):
        params = case.params
        conditions = CONDITIONS[: len(params.mu)]
        ratio_rows: list[tuple[float, float, float]] = []
        mean_rows: list[list[tuple[float, float, float]]] = [[] for _ in conditions]
        for i in range(cfg.panels):
            rng = np.random.default_rng((cfg.seed, j, i))
            reports = simulate_reports(params, grid, cfg.subjects, rng)
            fit = fit_population(reports, grid, conditions=conditions)
            ratio_rows.append((fit.ratio, fit.ratio_low, fit.ratio_high))
            for c in range(len(conditions)):
                mean_rows[c].append(
                    (fit.mean_n_per_mm[c], fit.mean_low_n_per_mm[c], fit.mean_high_n_per_mm[c])
                )
            done += 1
            if progress is not None:
                progress(done, total)
        entry: dict[str, Any] = {
            "name": case.name,
            "params": {
                "mu_ln": list(params.mu),
                "sigma_ln": list(params.sigma),
                "mean_n_per_mm": list(params.mean_n_per_mm),
                "rho": params.rho if len(params.mu) == 2 else None,
                "width_ln": params.width,
                "lapse": params.lapse,
            },
            "means": {
                name: _tally(rows, params.mean_n_per_mm[c])
                for c, (name, rows) in enumerate(zip(conditions, mean_rows, strict=True))
            },
        }
        if len(params.mu) == 2:
            entry["ratio"] = _tally(ratio_rows, params.ratio)
        cases.append(entry)
    return {
        "panels": cfg.panels,
        "subjects": cfg.subjects,
        "seed": cfg.seed,
        "grid_n_per_mm": [float(cfg.grid[0]), float(cfg.grid[1]), int(cfg.grid[2])],
        "interval_method": INTERVAL_METHOD,
        "cases": cases,
    }


def _tally(rows: list[tuple[float, float, float]], true: float) -> dict[str, Any]:
    """Coverage of one quantity's intervals: rows of (estimate, low, high), NaN if failed."""
    a = np.array(rows, dtype=float)  # (panels, 3)
    ok = np.all(np.isfinite(a), axis=1)
    covered = int(np.sum(ok & (a[:, 1] <= true) & (true <= a[:, 2])))
    panels = len(rows)
    low, high = wilson_interval(covered, panels)
    estimate = float(np.median(a[ok, 0])) if ok.any() else math.nan
    width = float(np.median(a[ok, 2] - a[ok, 1])) if ok.any() else math.nan
    return {
        "true": float(true),
        "covered": covered,
        "panels": panels,
        "share": covered / panels,
        "share_95": [float(low), float(high)],
        "failed": int(panels - ok.sum()),
        "median_estimate": _finite(estimate),
        "median_bias": _finite(estimate - true),
        "median_interval_width": _finite(width),
    }


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


_TOP_KEYS = (
    "panels",
    "subjects",
    "seed",
    "stiffness_min_n_per_mm",
    "stiffness_max_n_per_mm",
    "stiffness_count",
    "case",
)
_CASE_KEYS = ("name", "mean_n_per_mm", "sigma_ln", "rho", "width_ln", "lapse")
_CASE_HINTS = {
    "name": str,
    "mean_n_per_mm": tuple[float, ...],
    "sigma_ln": tuple[float, ...],
    "rho": float,
    "width_ln": float,
    "lapse": float,
}


def load_coverage(data: dict) -> CoverageCfg:
    """A ``CoverageCfg`` from a parsed TOML table.

    Keys: ``panels``, ``subjects``, ``seed``, ``stiffness_min_n_per_mm``,
    ``stiffness_max_n_per_mm``, ``stiffness_count`` and ``[[case]]`` tables with ``name``,
    ``mean_n_per_mm = [raw, smoother]`` [N/mm], ``sigma_ln = [raw, smoother]``, ``rho``,
    ``width_ln`` and ``lapse``; each is optional (the defaults of ``CoverageCfg``; no
    ``[[case]]``: the default cases), except a case's ``name``, ``mean_n_per_mm``,
    ``sigma_ln`` and ``width_ln``.

    Raises:
      ScenarioError: an unknown key (the message lists the valid ones), a wrong type or a
        value out of range.
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"coverage = {data!r}: must be a table")
    _check_keys(data, _TOP_KEYS, "the coverage table")
    defaults = CoverageCfg()
    kwargs: dict[str, Any] = {}
    for key in ("panels", "subjects", "seed"):
        if key in data:
            kwargs[key] = convert(int, data[key], key)
    low, high, count = defaults.grid
    grid = (
        convert(float, data.get("stiffness_min_n_per_mm", low), "stiffness_min_n_per_mm"),
        convert(float, data.get("stiffness_max_n_per_mm", high), "stiffness_max_n_per_mm"),
        convert(int, data.get("stiffness_count", count), "stiffness_count"),
    )
    kwargs["grid"] = grid
    if "case" in data:
        tables = data["case"]
        if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
            raise ScenarioError(f"case = {tables!r}: must be [[case]] tables")
        kwargs["cases"] = tuple(_load_case(t, i) for i, t in enumerate(tables))
    return CoverageCfg(**kwargs)


def _load_case(table: dict, index: int) -> CoverageCase:
    where = f"[[case]] {index + 1}"
    _check_keys(table, _CASE_KEYS, where)
    missing = [k for k in ("name", "mean_n_per_mm", "sigma_ln", "width_ln") if k not in table]
    if missing:
        raise ScenarioError(f"{where}: missing {', '.join(missing)}")
    values = {k: convert(_CASE_HINTS[k], v, f"case.{k}") for k, v in table.items()}
    return population_case(values.pop("name"), **values)


def _check_keys(table: dict, valid: tuple[str, ...], where: str) -> None:
    unknown = [k for k in table if k not in valid]
    if unknown:
        raise ScenarioError(
            f"unknown key '{unknown[0]}' in {where}; valid keys: {', '.join(valid)}"
        )


def coverage_figure(summary: dict, path: Path) -> None:
    """Coverage of the population model's 95 % intervals per case: the ratio's and each
    condition's mean's share of panels whose interval held the truth, with Wilson's 95 %
    interval, against the nominal 95 % and the 92-98 % band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = summary["cases"]
    fig, ax = plt.subplots(figsize=(1.6 * len(cases) + 3, 3.8))
    quantities = (
        ("ratio", "ratio smoother / raw", "black"),
        ("raw", "raw mean", _rgb("raw")),
        ("smoother", "smoother mean", _rgb("smoother")),
    )
    for q, (key, label, colour) in enumerate(quantities):
        for i, case in enumerate(cases):
            entry = case.get("ratio") if key == "ratio" else case["means"].get(key)
            if entry is None:
                continue
            low, high = entry["share_95"]
            x = i + (q - 1) * 0.22
            share = entry["share"]
            spread = [[max(share - low, 0.0)], [max(high - share, 0.0)]]
            ax.errorbar(
                x,
                share,
                yerr=spread,
                fmt="o" if key == "ratio" else "s",
                color=colour,
                capsize=4,
                label=label if i == 0 else None,
            )
    ax.axhspan(0.92, 0.98, color="green", alpha=0.1, label="92-98 %")
    ax.axhline(0.95, color="green", lw=1, ls="--")
    ax.set_xticks(range(len(cases)), [c["name"] for c in cases])
    ax.set_ylabel("share of panels covered")
    ax.set_ylim(0.8, 1.0)
    ax.set_title(
        f"population model, 95 % intervals: {summary['panels']} panels of "
        f"{summary['subjects']} subjects per case",
        fontsize=10,
    )
    ax.legend(fontsize=8, loc="lower left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)


COVERAGE_FILES = ("coverage.json", "coverage.png")


def load_coverage_file(name_or_path: str, overrides: Sequence[str] = ()) -> tuple[str, CoverageCfg]:
    """A coverage study file's name and configuration (``--set`` overrides applied).

    Raises:
      ScenarioError: a key other than ``description`` and ``coverage``, or a bad value.
    """
    path, data = read_file(name_or_path, "coverage", overrides)
    for key in data:
        if key not in ("description", "coverage"):
            raise ScenarioError(
                f"unknown key {key!r} in the coverage study; valid keys: description, coverage"
            )
    return path.stem, load_coverage(data["coverage"])


def run_coverage_files(
    cfg: CoverageCfg, out: Path, force: bool, progress: Callable[[int, int], None] | None = None
) -> dict[str, Any]:
    """Run a coverage study and write ``coverage.json`` and ``coverage.png``, both or none
    (``outputs.checkpoint.all_or_none``)."""
    started = time.perf_counter()
    with all_or_none(out, COVERAGE_FILES, force=force):
        summary = run_coverage(cfg, progress)
        summary["wall_time_s"] = time.perf_counter() - started
        writers = {
            out / "coverage.json": json_writer(summary),
            out / "coverage.png": lambda p: coverage_figure(summary, p),
        }
        write_all(writers, folder=out)
    return summary


def format_coverage(summary: dict[str, Any]) -> str:
    """The coverage per case, as a table."""
    lines = [
        f"  {'case':<18}{'ratio covered':>15}{'share':>8}{'Wilson 95 %':>15}"
        f"{'raw mean':>10}{'smoother mean':>15}{'median ratio':>14}{'true':>7}"
    ]
    for case in summary["cases"]:
        ratio, means = case.get("ratio"), case["means"]
        if ratio is None:
            continue
        low, high = ratio["share_95"]
        lines.append(
            f"  {case['name']:<18}{ratio['covered']:>9}/{ratio['panels']:<5}"
            f"{ratio['share']:>8.3f}{low:>9.3f}-{high:.3f}"
            f"{means['raw']['share']:>10.3f}{means['smoother']['share']:>15.3f}"
            f"{ratio['median_estimate']:>14.2f}{ratio['true']:>7.2f}"
        )
    return "\n".join(lines)
