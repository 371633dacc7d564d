"""A sweep's Z-width study (its ``[zwidth]`` table): the boundary tables and the figure.

The boundary (:func:`mhi_mujoco.studies.zwidth.analysis.zwidth_boundary`) is found per
damping value and per combination of the other swept keys; ``zwidth.csv`` holds it
(the grid's bracket,
and the logistic estimate with its 95 % interval), ``zwidth_points.csv`` the votes it
was read from (per stiffness: the unstable share with its Wilson interval, pockets
marked). The figure has one panel per device: per row of the sweep's [zip] (one
imperfection at a time), or a single panel; within a panel, one band per value of the
remaining [grid] keys (the estimators).

Each panel's analytic curves are those of its own device and hand
(:func:`theory_for`), with the two questions apart: the device's passivity takes the
device's own damping (the model's joint damping at the handle, the weakest joint's,
plus the scenario's added ``device.damping_n_s_per_m``: about 0.06 N·s/m for the ideal
device); the coupled-stability curves add the operator's arm damping (and the exact
boundary its stiffness). The mass is the arm's effective mass at the end-effector
along the wall's normal with the platform held fixed, hand included
(:func:`effective_mass_kg`: 0.612 kg for ``wall_press``, its normal at 30°; 0.602 kg
for ``wall_tap``, along x). Diolaiti's delay term takes T = TM and the scenario's
odometry delay ``faults.odometry_delay_s`` in samples of TM, none by default: the hold's
own half sample is in the bound already, and is not counted again as a delay.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from pathlib import Path
from typing import Any

import numpy as np

from mhi_mujoco.analysis.linearized import (
    FULL_MODEL,
    ExactBoundary,
    OperatingPoint,
    exact_boundary,
    operating_point,
    reduced_1dof,
    trial_model,
)
from mhi_mujoco.analysis.passivity import (
    ZwidthTheory,
)
from mhi_mujoco.core.validation import Range
from mhi_mujoco.loop.scenario import Scenario
from mhi_mujoco.rendering.wall import N_PER_MM, WallCfg
from mhi_mujoco.studies.sweep.grid import LABEL_PREFIX, SweepPlan
from mhi_mujoco.studies.zwidth.adaptive import AdaptiveDesign
from mhi_mujoco.studies.zwidth.analysis import (
    EXACT_FIELDS,
    FEW_SEEDS,
    boundary_csv,
    format_boundary,
    format_groups,
    key_unit,
    points_csv,
    points_of,
    zwidth_boundary,
)

ZWIDTH_FILES = ("zwidth.csv", "zwidth_points.csv", "zwidth.png")
# The largest wall stiffness a scenario takes (``wall.stiffness_n_per_mm``'s range) [N/m]:
# the exact boundary's scan stops there.
_WALL_RANGE_N_PER_M = N_PER_MM * next(
    m.high
    for m in typing.get_type_hints(WallCfg, include_extras=True)["stiffness_n_per_mm"].__metadata__
    if isinstance(m, Range)
)


def zwidth_rows(plan: SweepPlan, table: dict[str, list]) -> list[dict[str, Any]]:
    """The boundary rows of a sweep with a [zwidth] table, grouped by every swept key
    other than the stiffness and the damping, each with its exact references."""
    z = plan.cfg.zwidth
    groups = tuple(k for k in plan.keys if k not in (z.stiffness, z.damping))
    rows = zwidth_boundary(
        table, z.stiffness, z.damping, groups, unstable_fraction=z.unstable_fraction
    )
    points: dict[str, OperatingPoint] = {}
    return [_with_exact(plan, row, groups, points) for row in rows]


def _with_exact(
    plan: SweepPlan, row: dict[str, Any], groups: tuple[str, ...], points: dict
) -> dict[str, Any]:
    """The row with the exact boundaries of its device and hand (:func:`exact_for`, in
    the stiffness key's unit): ``exact`` the full model's, ``exact_1dof`` the 1-DoF
    reduction's, ``exact_platform_locked`` the full model's with the platform held,
    ``exact_reference`` what ``exact`` is, ``exact_mass_kg`` and
    ``exact_damping_n_s_per_m`` the reduction's m and b (device along n + hand); and the
    boundary's ratio to ``exact``. None
    where a key's unit cannot be read. ``points`` caches the operating points (one run
    per device and hand, whatever the estimator and stiffness)."""
    z = plan.cfg.zwidth
    stiffness_unit, damping_unit = key_unit(z.stiffness), key_unit(z.damping)
    empty = dict.fromkeys(EXACT_FIELDS)
    if stiffness_unit is None or damping_unit is None:
        return {**row, **empty}
    keys, values = (*groups, z.damping), (*(row[k] for k in groups), row[z.damping])
    point = next(i for i in range(plan.cfg.npoints) if _matches(plan, i, keys, values))
    scenario = plan.point_scenario(point)
    scenario = dataclasses.replace(
        scenario,
        wall=dataclasses.replace(
            scenario.wall, damping_n_s_per_mm=row[z.damping] * damping_unit[1] / 1e3
        ),
    )
    exact, reference = exact_for(scenario, points)
    unit = stiffness_unit[1]
    estimate = row.get("boundary")

    def scaled(value: float) -> float | None:  # inf: stable up to the wall's range
        return value / unit if math.isfinite(value) else None

    if not math.isfinite(exact.full):
        reference += f"; stable up to K = {_WALL_RANGE_N_PER_M / unit:g}, the wall's range"
    return {
        **row,
        "exact": scaled(exact.full),
        "exact_1dof": scaled(exact.one_dof),
        "exact_platform_locked": scaled(exact.locked),
        "exact_reference": reference,
        "exact_mass_kg": exact.mass_kg,
        "exact_damping_n_s_per_m": exact.damping_n_s_per_m,
        "boundary_over_exact": (
            None
            if estimate is None or not 0 < exact.full < math.inf
            else estimate * unit / exact.full
        ),
    }


def exact_for(scenario: Scenario, points: dict | None = None) -> tuple[ExactBoundary, str]:
    """The exact boundaries of a scenario's device, hand and rendered damping
    (:func:`mhi_mujoco.analysis.linearized.exact_boundary`), and the name of the
    reference ``exact`` is (``FULL_MODEL``, with what the linearisation leaves out of
    this scenario: Coulomb friction, the platform's controller, the estimator's own law).

    Args:
      scenario: a trial of the row (its stiffness is not read).
      points: a cache of operating points by device and hand, or None.
    """
    linear = _linearisable(scenario)
    key = _point_key(linear)
    point = None if points is None else points.get(key)
    if point is None:
        point = operating_point(linear)
        if points is not None:
            points[key] = point
    left_out = []
    if scenario.device.friction_n > 0:
        left_out.append("Coulomb friction")
    if scenario.platform.control != "velocity":
        left_out.append(f"the platform's {scenario.platform.control} loop")
    if scenario.estimator.name not in ("oracle",):
        left_out.append(f"{scenario.estimator.name}'s odometry samples")
    reference = FULL_MODEL + ("; leaves out " + ", ".join(left_out) if left_out else "")
    return exact_boundary(linear, point), reference


def _linearisable(scenario: Scenario) -> Scenario:
    """The scenario as the linearisation takes it: no Coulomb friction (a stuck joint has
    no derivative)."""
    if scenario.device.friction_n == 0:
        return scenario
    return dataclasses.replace(
        scenario, device=dataclasses.replace(scenario.device, friction_n=0.0)
    )


def _point_key(scenario: Scenario) -> str:
    """What the operating point depends on: the scenario less its wall's stiffness and
    damping and its estimator (the point's run sets them)."""
    neutral = dataclasses.replace(
        scenario,
        wall=dataclasses.replace(scenario.wall, stiffness_n_per_mm=1.0, damping_n_s_per_mm=0.0),
        estimator=dataclasses.replace(scenario.estimator, name="oracle", params={}),
    )
    return repr(neutral)


def panel_keys(plan: SweepPlan) -> tuple[str, ...]:
    """The keys whose values make a panel: the [zip]'s (one device per row)."""
    return tuple(k for k, _ in plan.cfg.zipped)


def effective_mass_kg(scenario: Scenario) -> float:
    """The mass the wall's force moves along its normal n [kg]: 1/(nᵀ J M⁻¹ Jᵀ n)
    (:func:`mhi_mujoco.analysis.linearized.reduced_1dof`).

    J is the translational Jacobian of the site ``ee`` over the arm's three dofs and M
    their block of the mass matrix (armature included), at the arm's workspace centre
    (where the platform's controller keeps it during a hold) with the platform (and a
    compliant mount) held fixed; the hand, welded to the end-effector, moves with it.
    The platform yaw is 0 there, so n (world frame) is also the arm base's.
    """
    model, layout = trial_model(scenario)
    return reduced_1dof(model, layout, scenario.wall.normal, np.zeros(3))[0]


def theory_for(scenario: Scenario) -> ZwidthTheory:
    """The analytic curves' device and hand for one scenario (see the module docstring).

    The device's own damping is the model's along the wall's normal, nᵀ J⁻ᵀ D J⁻¹ n
    (D the arm joints' damping with the scenario's ``device.damping_n_s_per_m`` through
    the lever arms), and the mass 1/(nᵀ J M⁻¹ Jᵀ n), both at the workspace centre
    (:func:`mhi_mujoco.analysis.linearized.reduced_1dof`); the hand's damping and
    stiffness are the operator's arm impedance; Diolaiti's delay is
    ``faults.odometry_delay_s`` in samples of TM.
    """
    model, layout = trial_model(scenario)
    mass, own = reduced_1dof(model, layout, scenario.wall.normal, np.zeros(3))
    timing = scenario.timing
    return ZwidthTheory.for_rates(
        timing,
        scenario.sensing,
        device_damping_n_s_per_m=own,
        hand_damping_n_s_per_m=scenario.operator.arm_damping_n_s_per_m,
        hand_stiffness_n_per_m=scenario.operator.arm_stiffness_n_per_m,
        mass_kg=mass,
        coulomb_friction_n=scenario.device.friction_n,
        delay_samples=scenario.faults.odometry_delay_s / timing.platform_period_s,
        delay_period_s=timing.platform_period_s,
    )


def exact_boundary_for(scenario: Scenario, virtual_damping_n_s_per_m: float = 0.0) -> float:
    """The exact boundary of the scenario's 1-DoF model [N/m]:
    :meth:`ZwidthTheory.exact` of :func:`theory_for` (m = :func:`effective_mass_kg`,
    b = device + hand, k_h = the hand's stiffness, T = TH, no delay).

    It compares with a simulated boundary in N/m (a ``wall.stiffness_n_per_mm`` value
    × 1000). What the 1-DoF model leaves out (the platform's motion and odometry, the
    arm's other directions, friction, quantization, the estimator) moves the simulated
    boundary away from it.

    Args:
      scenario: the trial's scenario.
      virtual_damping_n_s_per_m: B, the rendered damping [N·s/m] (a
        ``wall.damping_n_s_per_mm`` value × 1000).
    """
    return float(theory_for(scenario).exact(virtual_damping_n_s_per_m))


def panels(plan: SweepPlan, rows: list[dict[str, Any]]) -> list[tuple[str, list, ZwidthTheory]]:
    """(title, rows, theory) per panel of the figure."""
    keys = panel_keys(plan)
    out = []
    for values in dict.fromkeys(tuple(r[k] for k in keys) for r in rows):
        # Within a panel the rows differ only by their other keys (the estimators).
        mine = [
            {k: v for k, v in r.items() if k not in keys}
            for r in rows
            if tuple(r[k] for k in keys) == values
        ]
        point = next(i for i in range(plan.cfg.npoints) if _matches(plan, i, keys, values))
        pairs = list(zip(keys, values, strict=True))
        labels = [(k, v) for k, v in pairs if k.startswith(LABEL_PREFIX)]
        title = ", ".join(_short(k, v) for k, v in labels or pairs)
        out.append((title, mine, theory_for(plan.point_scenario(point))))
    return out


def _matches(plan: SweepPlan, point: int, keys, values) -> bool:
    pairs = dict(plan.point(point))
    return all(pairs[k] == v for k, v in zip(keys, values, strict=True))


def _short(key: str, value: Any) -> str:
    return f"{value}" if key.startswith(LABEL_PREFIX) else f"{key.rsplit('.', 1)[-1]} = {value}"


def write_zwidth(plan: SweepPlan, rows: list[dict[str, Any]], out: dict[Path, Any]) -> None:
    """Add the Z-width files' writers to ``out`` (path: writer), for ``write_all``:
    zwidth.csv (the boundary rows), zwidth_points.csv (:func:`zwidth.points_of`, from
    the rows' votes) and zwidth.png."""
    from mhi_mujoco.studies.zwidth.figure import zwidth_panels

    folder = next(iter(out)).parent
    out[folder / "zwidth.csv"] = lambda path: boundary_csv(rows, path)
    out[folder / "zwidth_points.csv"] = lambda path: points_csv(points_of(rows), path)
    out[folder / "zwidth.png"] = lambda path: zwidth_panels(panels(plan, rows), path)


def zwidth_summary(plan: SweepPlan, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The study's part of ``sweep.json``: the keys, the rows and how many are bracketed."""
    status = [r["status"] for r in rows]
    return {
        "stiffness": plan.cfg.zwidth.stiffness,
        "damping": plan.cfg.zwidth.damping,
        "unstable_fraction": plan.cfg.zwidth.unstable_fraction,
        "bracketed": status.count("bracketed"),
        "below_grid": status.count("below_grid"),
        "above_grid": status.count("above_grid"),
        "rows": [{k: _plain(v) for k, v in r.items()} for r in rows],
    }


# Above this many boundary rows the terminal gets one line per group, not the table.
TERMINAL_ROWS = 24


def format_zwidth(rows: list[dict[str, Any]]) -> str:
    """The boundary table for the terminal (one line per group of rows when there are
    more than :data:`TERMINAL_ROWS`: the table is in ``zwidth.csv``), with a line on
    boundaries beyond the grid, one on boundaries without a line of growth rates, and
    what ``exact`` is."""
    text = format_boundary(rows) if len(rows) <= TERMINAL_ROWS else format_groups(rows)
    edges = sum(r["fit"] in ("below_grid", "above_grid") for r in rows)
    if edges:
        text += (
            f"\n{edges} of {len(rows)} boundaries lie outside the stiffness grid (shown as "
            "< or >): widen the grid to bracket them"
        )
    lineless = sum(r["fit"] in ("bracket", "undefined") for r in rows)
    if lineless:
        text += (
            f"\n{lineless} of {len(rows)} boundaries have no line of growth rates near their "
            "crossing (fit 'bracket': the trials there bounce, cycle or are driven by noise): "
            "their interval is the grid's bracket"
        )
    voted = [r["n_seeds_min"] for r in rows if r["fit"] in ("logistic", "separated")]
    voted = [n for n in voted if n is not None and n < FEW_SEEDS]
    if voted:  # a table without growth rates: the votes' boundary
        text += (
            f"\n{len(voted)} of {len(rows)} boundaries rest on fewer than {FEW_SEEDS} seeds "
            f"per point: the interval is wide (fewest verdicts at a stiffness: {min(voted)})"
        )
    few = [r["n_growth"] for r in rows if r["fit"] == "growth_root" and r["n_growth"] < FEW_SEEDS]
    if few:
        text += (
            f"\n{len(few)} of {len(rows)} boundaries rest on fewer than {FEW_SEEDS} trials in "
            f"their line (fewest: {min(few)}): the interval is wide"
        )
    references = list(dict.fromkeys(r["exact_reference"] for r in rows if r.get("exact_reference")))
    if len(references) == 1:
        text += f"\nexact: {references[0]}"
    elif references:
        text += (
            f"\nexact: {FULL_MODEL}; what it leaves out of each row: exact_reference in zwidth.csv"
        )
    return text


def _plain(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


class ZwidthAddon:
    """The Z-width study as a sweep add-on (the sweep file's ``[zwidth]`` table)."""

    files = ZWIDTH_FILES

    def enabled(self, plan: SweepPlan) -> bool:
        return plan.cfg.zwidth.enabled

    def analyse(self, plan: SweepPlan, table: dict[str, list]) -> list[dict[str, Any]]:
        return zwidth_rows(plan, table)

    def summary(self, plan: SweepPlan, rows: list[dict[str, Any]]) -> dict[str, Any]:
        return zwidth_summary(plan, rows)

    def write(self, plan: SweepPlan, rows: list[dict[str, Any]], writers: dict[Path, Any]) -> None:
        write_zwidth(plan, rows, writers)

    def format(self, summary: dict[str, Any]) -> str | None:
        return format_zwidth(summary["rows"])

    def design(self, plan: SweepPlan) -> AdaptiveDesign | None:
        return AdaptiveDesign() if plan.cfg.zwidth.design == "adaptive" else None


ADDON = ZwidthAddon()
