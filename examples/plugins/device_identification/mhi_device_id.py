"""A study plug-in for mhi-mujoco: identify a haptic device and its hand from a trace.

Along the wall's normal n the device and the hand on it move as one mass driven by the
force the device renders and held by the hand's arm (a spring and a damper to where the
hand means to be). While the hand holds still (the script's ``hold``):

    F(t) = M ẍ(t) + B ẋ(t) + K x(t) + c,    x = n·x_E, F = n·F_rendered

so a least-squares fit of F on (ẍ, ẋ, x, 1), the rates by central differences, gives the
effective mass M [kg], the damping B [N·s/m] (the hand's and the device's), the stiffness
K [N/m] (the hand's arm) and an offset c [N]. A file of ``kind = "device_id"`` names the
source: a scenario run on several seeds (its ``[source] scenario``, ``set``, ``seeds``,
the fit over its ``phase`` after ``skip_s``), whose model also gives the exact
reference (the effective mass 1/(nᵀ J M⁻¹ Jᵀ n) at the workspace centre, the hand's K
and B and the device's damping), or a CSV a real device logged (``[source] csv``, with
columns ``time_s``, ``position_m``, ``force_n``). ``mhi-mujoco sweep FILE`` writes
``identified.json`` (each fit, their mean and spread, the reference and the errors
against it) and ``fit.csv`` (the first fit's data and prediction).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from mhi_mujoco.plugins import ScenarioError, StudyContext, StudyResult

FIELDS = ("mass_kg", "damping_n_s_per_m", "stiffness_n_per_m")


@dataclasses.dataclass(frozen=True)
class Fit:
    """One identification: the coefficients, the fit's R² and its residual RMS [N]."""

    mass_kg: float
    damping_n_s_per_m: float
    stiffness_n_per_m: float
    offset_n: float
    r2: float
    residual_rms_n: float
    samples: int


def identify(time_s: np.ndarray, position_m: np.ndarray, force_n: np.ndarray) -> Fit:
    """The least-squares fit of F = M ẍ + B ẋ + K x + c (the module's docstring).

    Raises:
      ScenarioError: fewer than 20 samples, or samples not evenly spaced in time.
    """
    t, x, f = (np.asarray(a, dtype=float) for a in (time_s, position_m, force_n))
    if len(t) < 20:
        raise ScenarioError(f"device_id: {len(t)} samples; the fit needs at least 20")
    dt = np.diff(t)
    if not np.allclose(dt, dt[0], rtol=1e-6, atol=1e-12) or dt[0] <= 0:
        raise ScenarioError("device_id: time_s must rise in equal steps (one sample rate)")
    v = np.gradient(x, dt[0])
    a = np.gradient(v, dt[0])
    inner = slice(2, -2)  # the differences' one-sided ends left out
    design = np.stack([a, v, x, np.ones_like(x)], axis=1)[inner]
    coef, *_ = np.linalg.lstsq(design, f[inner], rcond=None)
    residual = f[inner] - design @ coef
    spread = np.sum((f[inner] - f[inner].mean()) ** 2)
    r2 = 1.0 - float(np.sum(residual**2) / spread) if spread > 0 else math.nan
    mass, damping, stiffness, offset = (float(c) for c in coef)
    rms = float(np.sqrt(np.mean(residual**2)))
    return Fit(mass, damping, stiffness, offset, r2, rms, len(residual))


def trace_series(trace: Any, trial: int, phase: str, skip_s: float) -> tuple[np.ndarray, ...]:
    """A trial's time, position and force along its wall's normal over ``phase`` (after
    its first ``skip_s``)."""
    normal = trace.wall_normal[trial]
    names = list(trace.phase_names)
    if phase not in names:
        raise ScenarioError(
            f"fit.phase = {phase!r}: not a phase of the script ({', '.join(names)})"
        )
    inside = np.flatnonzero(trace.phase[trial] == names.index(phase))
    period = trace.scenarios[trial].timing.haptic_period_s
    inside = inside[round(skip_s / period) :]
    if len(inside) < 20:
        raise ScenarioError(f"fit.phase = {phase!r}: {len(inside)} ticks after skip_s; too few")
    time = np.arange(len(trace.phase[trial]))[inside] * period
    return time, trace.ee_true[trial][inside] @ normal, trace.force[trial][inside] @ normal


def reference(scenario: Any) -> dict[str, float]:
    """The exact values from the scenario's own model: the effective mass along n at the
    workspace centre (mhi-mujoco's own 1/(nᵀ J M⁻¹ Jᵀ n)), the hand's stiffness, and its
    damping plus the device's at the end-effector."""
    from mhi_mujoco.studies.zwidth.sweep import effective_mass_kg

    return {
        "mass_kg": effective_mass_kg(scenario),
        "damping_n_s_per_m": scenario.operator.arm_damping_n_s_per_m
        + scenario.device.damping_n_s_per_m,
        "stiffness_n_per_m": scenario.operator.arm_stiffness_n_per_m,
    }


@dataclasses.dataclass(frozen=True)
class DeviceIdCfg:
    name: str
    scenario: str | None
    overrides: tuple[str, ...]
    seeds: tuple[int, ...]
    csv: Path | None
    phase: str
    skip_s: float


class DeviceIdentification:
    """The study (``kind = "device_id"``)."""

    what = "a device identification"
    files = ("identified.json", "fit.csv")

    def load(self, data: dict[str, Any], source_dir: Path) -> DeviceIdCfg:
        source, fit = dict(data.pop("source", {})), dict(data.pop("fit", {}))
        name = data.pop("name", "device_id")
        if data:
            raise ScenarioError(f"unknown key {sorted(data)[0]!r}; valid: name, [source], [fit]")
        unknown = set(source) - {"scenario", "set", "seeds", "csv"} or set(fit) - {
            "phase",
            "skip_s",
        }
        if unknown:
            raise ScenarioError(f"unknown key {sorted(unknown)[0]!r} in [source] or [fit]")
        if ("scenario" in source) == ("csv" in source):
            raise ScenarioError("source: give one of scenario (a run to identify) or csv (a log)")
        seeds = tuple(int(s) for s in source.get("seeds", [0]))
        if not seeds or len(set(seeds)) != len(seeds):
            raise ScenarioError(f"source.seeds = {list(seeds)!r}: distinct seeds, at least one")
        skip = float(fit.get("skip_s", 0.2))
        if not 0.0 <= skip <= 10.0:
            raise ScenarioError(f"fit.skip_s = {skip!r}: must be in [0, 10]")
        path = None if "csv" not in source else source_dir / str(source["csv"])
        return DeviceIdCfg(
            name=str(name),
            scenario=source.get("scenario"),
            overrides=tuple(str(o) for o in source.get("set", [])),
            seeds=seeds,
            csv=path,
            phase=str(fit.get("phase", "hold")),
            skip_s=skip,
        )

    def describe(self, cfg: DeviceIdCfg) -> str:
        if cfg.csv is not None:
            return f"identify M, B, K from the log {cfg.csv}"
        return f"identify M, B, K from {cfg.scenario}'s {cfg.phase} on {len(cfg.seeds)} seed(s)"

    def run(self, cfg: DeviceIdCfg, context: StudyContext) -> StudyResult:
        fits, series, truth = self._fits(cfg, context.nthread)
        values = {f: [getattr(fit, f) for fit in fits] for f in FIELDS}
        summary: dict[str, Any] = {
            "fits": [dataclasses.asdict(fit) for fit in fits],
            "mean": {f: float(np.mean(v)) for f, v in values.items()},
            "sd": {f: float(np.std(v, ddof=1)) if len(v) > 1 else None for f, v in values.items()},
            "reference": truth,
        }
        if truth is not None:
            summary["relative_error"] = {f: summary["mean"][f] / truth[f] - 1.0 for f in FIELDS}
        lines = [f"{cfg.name}: {self.describe(cfg)}"]
        for f in FIELDS:
            ref = (
                ""
                if truth is None
                else f"  (model: {truth[f]:.4g}, {summary['relative_error'][f]:+.1%})"
            )
            sd = summary["sd"][f]
            lines.append(
                f"  {f:<20} {summary['mean'][f]:.4g}" + ("" if sd is None else f" ± {sd:.2g}") + ref
            )
        first = fits[0]
        time, position, force = series

        def write_csv(path: Path) -> None:
            step = time[1] - time[0]
            v = np.gradient(position, step)
            predicted = (
                first.mass_kg * np.gradient(v, step)
                + first.damping_n_s_per_m * v
                + first.stiffness_n_per_m * position
                + first.offset_n
            )
            with path.open("w", newline="", encoding="utf-8") as handle:
                writer = csv.writer(handle, lineterminator="\n")
                writer.writerow(["time_s", "position_m", "force_n", "predicted_n"])
                writer.writerows(zip(time, position, force, predicted, strict=True))

        writers = {
            "identified.json": lambda path: path.write_text(json.dumps(summary, indent=1) + "\n"),
            "fit.csv": write_csv,
        }
        return StudyResult("\n".join(lines), writers)

    def _fits(self, cfg: DeviceIdCfg, nthread: int):
        if cfg.csv is not None:
            series = read_log(cfg.csv)
            return [identify(*series)], series, None
        from mhi_mujoco.loop.engine import simulate
        from mhi_mujoco.loop.scenario import load_scenario

        assert cfg.scenario is not None
        trials = [load_scenario(cfg.scenario, [*cfg.overrides, f"seed={s}"]) for s in cfg.seeds]
        trace = simulate(trials, nthread=nthread)
        every = [trace_series(trace, k, cfg.phase, cfg.skip_s) for k in range(len(trials))]
        return [identify(*s) for s in every], every[0], reference(trials[0])


def read_log(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A device's log: the columns ``time_s``, ``position_m``, ``force_n`` of a CSV."""
    try:
        with Path(path).open(newline="", encoding="utf-8") as handle:
            rows = list(csv.DictReader(handle))
    except OSError as error:
        raise ScenarioError(f"source.csv = {str(path)!r}: cannot be read ({error})") from None
    missing = [c for c in ("time_s", "position_m", "force_n") if not rows or c not in rows[0]]
    if missing:
        raise ScenarioError(
            f"source.csv = {str(path)!r}: no column {missing[0]!r} (it needs time_s, "
            "position_m and force_n)"
        )
    try:
        return tuple(
            np.array([float(r[c]) for r in rows]) for c in ("time_s", "position_m", "force_n")
        )  # type: ignore[return-value]
    except ValueError as error:
        raise ScenarioError(f"source.csv = {str(path)!r}: not a number ({error})") from None


STUDY = DeviceIdentification()
