"""Numerical convergence: what the physics step and integrator do to the numbers.

A stability boundary is far more sensitive to the physics than a mean force (see
:mod:`mhi_mujoco.sensing.timing`): a semi-implicit step leads a held force by dt/2 and moves
the critical stiffness of a sampled wall from 2b/TH to 2b/(TH − dt). This module holds
the reference loop that checks it, a 1-DoF mass–damper in MuJoCo with a spring
computed every TH from the sampled position and held (zero-order hold), and the
convergence study (``mhi-mujoco convergence``) that measures, at each physics setting,
the headline metrics, that loop's critical stiffness against the exact discrete-time
value (:func:`mhi_mujoco.analysis.sampled_data.exact_kmax`), a Z-width boundary of the
full model (the growth rate's root) against the full model's linearised one
(:mod:`mhi_mujoco.analysis.linearized`, at the default step), and the bare physics' cost.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable, Sequence
from typing import Annotated, cast

import mujoco
import mujoco.batch
import numpy as np

from mhi_mujoco.core.errors import PhysicsWarning, ScenarioError
from mhi_mujoco.core.tables import csv_cell
from mhi_mujoco.core.validation import Positive, check_fields, require_choice, require_positive
from mhi_mujoco.outputs.progress import overall
from mhi_mujoco.physics.failures import mujoco_warnings_captured, warned
from mhi_mujoco.physics.integrators import INTEGRATOR_ENUM, INTEGRATORS, Integrator
from mhi_mujoco.sensing.timing import TimingCfg

# The 1-DoF loop's mass: the arm's end-effector with the hand on it, along a wall's
# normal (about 0.6 kg in models/mhi.xml) [kg].
ONE_DOF_MASS_KG = 0.6
# The 1-DoF loop's stiffness grid, relative to 2b/TH: wide enough for a semi-implicit
# step at TH/2 (which doubles the boundary), fine enough (2 % steps) that interpolating
# the growth rate's zero crossing is exact to well under 1 %.
_GRID = np.geomspace(0.5, 4.0, 106)
# Simulated time of each 1-DoF trial [s], and its start: 1 mm off the spring's rest.
_ONE_DOF_S = 2.0
_START_M = 1e-3

_ONE_DOF_XML = """
<mujoco model="one_dof">
  <option timestep="{timestep}" gravity="0 0 0"/>
  <worldbody>
    <body name="mass">
      <joint name="x" type="slide" axis="1 0 0" damping="{damping}" stiffness="{spring}"/>
      <geom type="sphere" size="0.01" mass="{mass}"/>
    </body>
  </worldbody>
  <actuator><motor joint="x"/></actuator>
</mujoco>
"""


@dataclasses.dataclass(frozen=True, kw_only=True)
class OneDofCfg:
    """The 1-DoF reference loop: m ẍ = −b ẋ − k_h x + F, F = −K x(iTH) held over a tick.

    Attributes:
      damping_n_s_per_m: b, the viscous damping (device and hand) [N·s/m].
      mass_kg: m [kg].
      hand_stiffness_n_per_m: k_h, a spring to ground (the hand's) [N/m].
      timing: TH, the physics step and the integrator.
    """

    damping_n_s_per_m: Annotated[float, Positive()]
    mass_kg: Annotated[float, Positive()] = ONE_DOF_MASS_KG
    hand_stiffness_n_per_m: float = 0.0
    timing: TimingCfg = dataclasses.field(default_factory=TimingCfg)

    def __post_init__(self) -> None:
        check_fields(self, "")
        require_choice("integrator", self.timing.physics_integrator, INTEGRATORS)


def one_dof_growth_rates(
    cfg: OneDofCfg, stiffness_n_per_m: Sequence[float] | np.ndarray
) -> np.ndarray:
    """The envelope growth rate of the 1-DoF loop at each stiffness, (k,) [1/s].

    Every stiffness is one trial of a single ``mujoco.batch`` batch, started 1 mm off
    rest; the rate is ln(RMS over the last fifth / RMS over the first fifth) over the
    time between them: < 0 the held spring's oscillation dies out, > 0 it grows.
    """
    timing = cfg.timing
    model = mujoco.MjModel.from_xml_string(
        _ONE_DOF_XML.format(
            timestep=timing.physics_timestep_s,
            damping=cfg.damping_n_s_per_m,
            spring=cfg.hand_stiffness_n_per_m,
            mass=cfg.mass_kg,
        )
    )
    model.opt.integrator = INTEGRATOR_ENUM[timing.physics_integrator]
    stiffness = np.asarray(stiffness_n_per_m, dtype=float)
    batch = mujoco.batch.Batch(model, len(stiffness), nthread=1)
    qpos, ctrl = batch.bind("qpos"), batch.bind("ctrl")
    qpos[:, 0] = _START_M
    batch.forward()
    nticks = timing.ticks(_ONE_DOF_S)
    position = np.empty((nticks, len(stiffness)))
    with mujoco_warnings_captured():
        for i in range(nticks):
            position[i] = qpos[:, 0]  # the sample the controller takes at this tick
            ctrl[:, 0] = -stiffness * position[i]  # held over the tick
            batch.step(nstep=timing.substeps_per_tick)
    diverged = warned(batch.warning) | ~np.isfinite(position).all(axis=0)
    fifth = nticks // 5
    first = np.sqrt((position[:fifth] ** 2).mean(axis=0))
    last = np.sqrt((position[-fifth:] ** 2).mean(axis=0))
    span_s = (nticks - fifth) * timing.haptic_period_s
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        rate = np.log(last / first) / span_s
    return np.where(np.isfinite(rate) & ~diverged, rate, np.inf)  # a diverged trial grows


def one_dof_critical_stiffness(cfg: OneDofCfg) -> float:
    """The stiffness at which the 1-DoF MuJoCo loop's growth rate crosses zero [N/m].

    Found on a geometric grid around 2b/TH (:data:`_GRID`) by linear interpolation of
    the growth rate in log K between the last decaying and the first growing trial;
    NaN when the grid does not bracket it.
    """
    guess = 2.0 * cfg.damping_n_s_per_m / cfg.timing.haptic_period_s
    grid = guess * _GRID
    rate = one_dof_growth_rates(cfg, grid)
    growing = np.flatnonzero(rate > 0.0)
    if not growing.size or growing[0] == 0:
        return float("nan")
    j = growing[0]
    lo, hi = np.log(grid[j - 1]), np.log(grid[j])
    if not np.isfinite(rate[j]):
        return float(np.exp(0.5 * (lo + hi)))
    share = -rate[j - 1] / (rate[j] - rate[j - 1])
    return float(np.exp(lo + share * (hi - lo)))


# --- the convergence study ------------------------------------------------------------

# The physics settings the study compares, (integrator, TH / step): the semi-implicit
# step the project used before (TH/2) and finer ones, and RK4 at TH/20 (the reference:
# the finest step of the integrator without the semi-implicit lead), TH/2 and TH (one
# physics step per haptic tick).
SETTINGS: tuple[tuple[str, int], ...] = (
    ("implicitfast", 2),
    ("implicitfast", 5),
    ("implicitfast", 10),
    ("implicitfast", 20),
    ("rk4", 20),
    ("rk4", 2),
    ("rk4", 1),
)
# The headline metrics compared (wall_slide, per trial).
HEADLINE = (
    "estimate_error_max_m",
    "estimate_error_rms_m",
    "penetration_max_m",
    "force_max_n",
    "force_jump_max_n",
    "vibration_rms_n",
    "vibration_above_100hz_rms_n",
    "vibration_contact_rms_n",
    "contact_time_s",
    "wall_energy_max_j",
)
# The tolerances a default physics must meet: its 1-DoF boundary against the exact one,
# and its headline metrics against the finest step's [1].
BOUNDARY_TOLERANCE = 0.03
METRIC_TOLERANCE = 0.02
# The 1-DoF loop's damping values [N·s/m] (a light, a medium and a firm grip).
ONE_DOF_DAMPING = (1.0, 4.0, 10.0)


@dataclasses.dataclass(frozen=True, kw_only=True)
class ConvergenceCfg:
    """What the convergence study runs.

    Attributes:
      settings: (integrator, TH / step) pairs.
      seeds: seeds of each estimator's ``wall_slide`` trial.
      estimators: the estimators whose ``wall_slide`` metrics are compared.
      boundary_seeds: seeds per stiffness of the Z-width boundary (``wall_press``).
      boundary_damping_n_s_per_m: the hand's damping for that boundary.
      floor_repeat: runs of the bare-physics floor per setting (the median is kept).
    """

    settings: tuple[tuple[str, int], ...] = SETTINGS
    seeds: tuple[int, ...] = (0, 1, 2)
    estimators: tuple[str, ...] = ("smoother", "raw")
    boundary_seeds: int = 4
    boundary_damping_n_s_per_m: float = 4.0
    floor_repeat: int = 3

    def __post_init__(self) -> None:
        if not self.settings:
            raise ScenarioError("convergence: settings must name at least one physics")
        for integrator, fraction in self.settings:
            require_choice("convergence integrator", integrator, INTEGRATORS)
            if not (isinstance(fraction, int) and 1 <= fraction <= 1000):
                raise ScenarioError(
                    f"convergence step TH/{fraction!r}: must be TH divided by an integer 1–1000"
                )
        if not self.seeds or not self.estimators:
            raise ScenarioError("convergence: seeds and estimators must not be empty")
        if not 1 <= self.boundary_seeds <= 64:
            raise ScenarioError(
                f"convergence boundary_seeds = {self.boundary_seeds!r}: must be in [1, 64]"
            )
        require_positive("convergence boundary damping", self.boundary_damping_n_s_per_m)
        if not 1 <= self.floor_repeat <= 20:
            raise ScenarioError(
                f"convergence floor_repeat = {self.floor_repeat!r}: must be in [1, 20]"
            )


def setting_timing(integrator: str, fraction: int, base: TimingCfg | None = None) -> TimingCfg:
    """The clock of one setting: ``base`` (the default clock) with the step TH/fraction."""
    base = base or TimingCfg()
    return dataclasses.replace(
        base,
        physics_timestep_s=base.haptic_period_s / fraction,
        # A name TimingCfg checks (against INTEGRATORS), as ConvergenceCfg did.
        physics_integrator=cast(Integrator, integrator),
    )


def setting_label(integrator: str, fraction: int) -> str:
    return f"{integrator}, TH/{fraction}" if fraction > 1 else f"{integrator}, TH"


def _with_timing(scenario, timing: TimingCfg):
    return dataclasses.replace(scenario, timing=timing)


def _headline(timing: TimingCfg, cfg: ConvergenceCfg) -> list[dict[str, float | None]]:
    """The headline metrics of wall_slide for every estimator and seed, in that order."""
    from mhi_mujoco.loop.engine import simulate
    from mhi_mujoco.loop.metrics import summarize
    from mhi_mujoco.loop.scenario import load_scenario

    base = load_scenario("wall_slide")
    trials = [
        _with_timing(dataclasses.replace(base.with_estimator(name), seed=seed), timing)
        for name in cfg.estimators
        for seed in cfg.seeds
    ]
    return [{k: _number(m[k]) for k in HEADLINE} for m in summarize(simulate(trials))]


def _number(value: float | bool | str | None) -> float | None:
    """A headline metric as a number (HEADLINE holds no text metric)."""
    assert not isinstance(value, str)
    return None if value is None else float(value)


def boundary_scenario(cfg: ConvergenceCfg):
    """The Z-width boundary's trial: wall_press with the oracle, odometry fine enough
    (1 µm) to take its quantization out, a 3 s hold."""
    from mhi_mujoco.loop.scenario import load_scenario

    return load_scenario(
        "wall_press",
        [
            "estimator.name=oracle",
            "sensing.odometry_quantum_m=1e-6",
            f"operator.arm_damping_n_s_per_m={cfg.boundary_damping_n_s_per_m}",
            "operator.hold_s=3.0",
            "duration_s=6.0",
        ],
    )


def _zwidth_boundary(timing: TimingCfg, cfg: ConvergenceCfg, exact_n_per_m: float):
    """The simulated boundary of :func:`boundary_scenario` at ``timing`` [N/m], with its
    interval, from ``boundary_seeds`` seeds at 9 stiffness values 2^(1/8) apart around
    the exact one: the growth rate's root, as a Z-width study reads it
    (:func:`mhi_mujoco.studies.zwidth.analysis.zwidth_boundary`)."""
    from mhi_mujoco.analysis.boundary_fit import GrowthRoot
    from mhi_mujoco.loop.engine import simulate
    from mhi_mujoco.studies.zwidth.analysis import zwidth_boundary

    base = _with_timing(boundary_scenario(cfg), timing)
    grid = exact_n_per_m * 2.0 ** (np.arange(-4, 5) / 8)
    trials = [
        dataclasses.replace(
            base, seed=seed, wall=dataclasses.replace(base.wall, stiffness_n_per_mm=k / 1e3)
        )
        for k in grid
        for seed in range(cfg.boundary_seeds)
    ]
    trace = simulate(trials, keep=("force",), metrics=True)
    assert trace.metrics is not None  # reduced while running
    failed = {f.trial for f in trace.failures}
    table: dict[str, list] = {
        "k": [float(t.wall.stiffness_n_per_m) for t in trials],
        "b": [0.0] * len(trials),
        "failed": [i in failed for i in range(len(trials))],
    }
    for name in trace.metrics[0]:
        table[name] = [m[name] for m in trace.metrics]
    (row,) = zwidth_boundary(table, "k", "b")
    return GrowthRoot(
        boundary=row["boundary"], low=row["boundary_low"], high=row["boundary_high"], fit=row["fit"]
    )


def _floor_us_per_ms(timing: TimingCfg, repeat: int) -> float:
    """The bare physics' cost at one trial of wall_slide [µs per simulated ms] (the
    bench's floor: the batch stepped tick by tick, no loop around it), the median of
    ``repeat`` runs of 2 s."""
    from mhi_mujoco.loop.engine import build_loop
    from mhi_mujoco.loop.scenario import load_scenario

    scenario = _with_timing(load_scenario("wall_slide", ["duration_s=2.0"]), timing)
    loop = build_loop([scenario], nthread=1)
    runs = [loop.run_floor() for _ in range(repeat)]
    return float(np.median(runs)) / (scenario.duration_s * 1e3) * 1e6


def run_convergence(cfg: ConvergenceCfg, progress=None) -> dict:
    """Every setting's headline metrics, 1-DoF critical stiffness and Z-width boundary
    against the references, its cost, and the cheapest setting within the tolerances.

    Args:
      cfg: the study.
      progress: called with a line per step (None: silent); with it, one overall bar
        of the settings where stderr is a terminal (``outputs.progress``).

    Returns:
      JSON-ready: ``settings`` (one row each: ``integrator``, ``fraction``, ``timestep_s``,
      ``label``, ``floor_us_per_ms``, ``one_dof`` {b: critical K [N/m] and its error},
      ``boundary`` and its interval [N/m] with its error, ``metrics`` (per trial) and
      ``metric_deviation`` (the largest relative deviation per metric from the finest
      step's, over the trials), ``within`` (both tolerances met)), ``finest``,
      ``exact_boundary_n_per_m``, ``chosen`` (the cheapest setting within both), the
      default's label and whether it is the chosen one.
    """
    from mhi_mujoco.analysis.sampled_data import exact_kmax
    from mhi_mujoco.studies.zwidth.sweep import exact_for

    say = progress or (lambda line: None)
    period = TimingCfg().haptic_period_s
    exact_1dof = {b: exact_kmax(ONE_DOF_MASS_KG, b, period) for b in ONE_DOF_DAMPING}
    boundary_exact = exact_for(boundary_scenario(cfg))[0].full
    shown = None if progress is not None else False
    bar = overall(len(cfg.settings), "convergence", unit="setting", verb="", progress=shown)
    with warnings.catch_warnings(), bar as settings_done:
        warnings.simplefilter("ignore", PhysicsWarning)  # the biased steps are the point

        def above(line: str) -> None:
            with settings_done.aside():
                say(line)

        rows = []
        for integrator, fraction in cfg.settings:
            rows.append(
                _measure_setting(integrator, fraction, cfg, exact_1dof, boundary_exact, above)
            )
            settings_done.advance()
    finest = min(rows, key=lambda r: (r["timestep_s"], r["integrator"] != "rk4"))
    for row in rows:
        row.update(_against_tolerances(row, finest))
    chosen = min((r for r in rows if r["within"]), key=lambda r: r["floor_us_per_ms"], default=None)
    default_label = _default_label()
    return _finite(
        {
            "settings": rows,
            "finest": finest["label"],
            "exact_boundary_n_per_m": boundary_exact,
            "boundary_damping_n_s_per_m": cfg.boundary_damping_n_s_per_m,
            "tolerances": {"boundary": BOUNDARY_TOLERANCE, "metrics": METRIC_TOLERANCE},
            "chosen": None if chosen is None else chosen["label"],
            "default": default_label,
            "default_is_chosen": chosen is not None and chosen["label"] == default_label,
        }
    )


def _measure_setting(
    integrator: str,
    fraction: int,
    cfg: ConvergenceCfg,
    exact_1dof: dict[float, float],
    boundary_exact: float,
    say: Callable[[str], None],
) -> dict:
    """One setting's row of :func:`run_convergence` before the comparison with the
    finest: its bare physics' cost, 1-DoF critical stiffness, Z-width boundary and
    wall_slide's headline metrics."""
    timing = setting_timing(integrator, fraction)
    label = setting_label(integrator, fraction)
    say(f"{label}: the bare physics' cost")
    floor = _floor_us_per_ms(timing, cfg.floor_repeat)
    say(f"{label}: the 1-DoF loop")
    one_dof = _one_dof_errors(timing, exact_1dof)
    say(f"{label}: the Z-width boundary (wall_press, oracle)")
    fit = _zwidth_boundary(timing, cfg, boundary_exact)
    say(f"{label}: wall_slide's headline metrics")
    metrics = _headline(timing, cfg)
    return {
        "integrator": integrator,
        "fraction": fraction,
        "timestep_s": timing.physics_timestep_s,
        "label": label,
        "floor_us_per_ms": floor,
        "boundary_bias": timing.boundary_bias,
        "one_dof": one_dof,
        "boundary": _boundary_error(fit, boundary_exact),
        "metrics": metrics,
    }


def _one_dof_errors(timing: TimingCfg, exact_1dof: dict[float, float]) -> dict[str, dict]:
    """The 1-DoF loop's critical stiffness at ``timing`` per damping of
    ``ONE_DOF_DAMPING`` [N/m], with the exact one and its relative error, keyed by b."""
    one_dof = {}
    for b in ONE_DOF_DAMPING:
        k = one_dof_critical_stiffness(OneDofCfg(damping_n_s_per_m=b, timing=timing))
        one_dof[str(b)] = {
            "critical_n_per_m": k,
            "exact_n_per_m": exact_1dof[b],
            "error": k / exact_1dof[b] - 1.0,
        }
    return one_dof


def _boundary_error(fit, boundary_exact: float) -> dict:
    """A :class:`~mhi_mujoco.analysis.boundary_fit.GrowthRoot` of the Z-width boundary
    [N/m], JSON-ready, with its relative error from the exact one (None without one)."""
    return {
        "fit": fit.fit,
        "boundary_n_per_m": fit.boundary,
        "low_n_per_m": fit.low,
        "high_n_per_m": fit.high,
        "error": None if fit.boundary is None else fit.boundary / boundary_exact - 1,
    }


def _against_tolerances(row: dict, finest: dict) -> dict:
    """A setting's row's comparison: ``metric_deviation`` from the finest step's metrics
    (:func:`_deviation`) and its largest, the worst 1-DoF error, and whether both meet
    their tolerances (``within``)."""
    deviation = _deviation(row["metrics"], finest["metrics"])
    deviation_max = max((v for v in deviation.values() if v is not None), default=None)
    errors = [v["error"] for v in row["one_dof"].values()]
    # A 1-DoF boundary the grid did not bracket (NaN) fails the tolerance.
    worst_1dof = max(abs(e) if np.isfinite(e) else np.inf for e in errors)
    return {
        "metric_deviation": deviation,
        "metric_deviation_max": deviation_max,
        "one_dof_error_max": worst_1dof if np.isfinite(worst_1dof) else None,
        "within": bool(
            worst_1dof <= BOUNDARY_TOLERANCE
            and deviation_max is not None
            and deviation_max <= METRIC_TOLERANCE
        ),
    }


def _default_label() -> str:
    """The label of the default clock's physics (:class:`TimingCfg`)."""
    default = TimingCfg()
    return setting_label(
        default.physics_integrator, round(default.haptic_period_s / default.physics_timestep_s)
    )


def _finite(value):
    """``value`` with every non-finite float (a boundary the grid missed) as None, so
    that the report is valid JSON."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def _deviation(metrics: list[dict], reference: list[dict]) -> dict[str, float | None]:
    """The largest |value / reference − 1| per metric over the trials (None: undefined)."""
    out: dict[str, float | None] = {}
    for key in HEADLINE:
        pairs = [
            (m[key], r[key])
            for m, r in zip(metrics, reference, strict=True)
            if m[key] is not None and r[key] is not None and r[key] != 0.0
        ]
        out[key] = max((abs(v / ref - 1.0) for v, ref in pairs), default=None)
    return out


def format_convergence(report: dict) -> str:
    """The study as a plain-text table for the terminal."""
    header = ("physics", "floor [µs/ms]", "1-DoF error (b = 1, 4, 10)", "Z-width boundary",
              "metrics vs finest", "within")  # fmt: skip
    exact = report["exact_boundary_n_per_m"]
    body = []
    for row in report["settings"]:
        one = ", ".join(f"{v['error']:+.1%}" for v in row["one_dof"].values())
        b = row["boundary"]
        if b["boundary_n_per_m"] is None:
            boundary = b["fit"]
        else:
            boundary = (
                f"{b['boundary_n_per_m'] / 1e3:.2f} N/mm ({b['error']:+.1%}; "
                f"{_n_per_mm(b['low_n_per_m'])}–{_n_per_mm(b['high_n_per_m'])})"
            )
        worst = row["metric_deviation_max"]
        body.append(
            (
                row["label"],
                f"{row['floor_us_per_ms']:.1f}",
                one,
                boundary,
                "—" if row["label"] == report["finest"] else f"≤ {worst:.2%}",
                "yes" if row["within"] else "no",
            )
        )
    widths = [max(len(r[c]) for r in [header, *body]) for c in range(len(header))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in [header, *body]]
    lines.insert(1, "  ".join("-" * w for w in widths))
    lines.append(
        f"exact boundary of wall_press, the full model linearised (hand damping "
        f"{report['boundary_damping_n_s_per_m']:g} N·s/m): {exact / 1e3:.3f} N/mm; "
        f"tolerances: {report['tolerances']['boundary']:.0%} on the 1-DoF boundary, "
        f"{report['tolerances']['metrics']:.0%} on the metrics (against {report['finest']})"
    )
    lines.append(
        f"cheapest setting within both: {report['chosen'] or 'none'}; the default is "
        f"{report['default']}" + (" (the chosen one)" if report["default_is_chosen"] else "")
    )
    return "\n".join(line.rstrip() for line in lines)


def _n_per_mm(value: float | None) -> str:
    return "?" if value is None else f"{value / 1e3:.2f}"


CONVERGENCE_FILES = ("convergence.json", "convergence.csv", "convergence.png")


def convergence_csv(report: dict, path) -> None:
    """One row per setting: its cost, its 1-DoF and Z-width errors, each metric's largest
    deviation from the finest step's."""
    import csv

    names = [
        "label", "integrator", "timestep_s", "floor_us_per_ms", "boundary_bias",
        *(f"one_dof_error_b{b:g}" for b in ONE_DOF_DAMPING),
        "zwidth_boundary_n_per_m", "zwidth_low_n_per_m", "zwidth_high_n_per_m",
        "zwidth_error", *(f"deviation_{k}" for k in HEADLINE), "within",
    ]  # fmt: skip
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(names)
        for row in report["settings"]:
            b = row["boundary"]
            cells = (
                row["label"],
                row["integrator"],
                row["timestep_s"],
                row["floor_us_per_ms"],
                row["boundary_bias"],
                *(v["error"] for v in row["one_dof"].values()),
                b["boundary_n_per_m"],
                b["low_n_per_m"],
                b["high_n_per_m"],
                b["error"],
                *(row["metric_deviation"][k] for k in HEADLINE),
                row["within"],
            )
            writer.writerow([csv_cell(v) for v in cells])


def convergence_figure(report: dict, path) -> None:
    """Three panels over the settings: the 1-DoF and Z-width boundaries against the exact
    ones, the metrics' deviation from the finest step, the bare physics' cost."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = report["settings"]
    labels = [r["label"] for r in rows]
    x = np.arange(len(rows))
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6), layout="constrained")
    ax = axes[0]
    for j, b in enumerate(ONE_DOF_DAMPING):
        errors = [100 * r["one_dof"][str(b)]["error"] for r in rows]
        ax.plot(x + (j - 1) * 0.08, errors, "o", label=f"1-DoF loop, b = {b:g} N·s/m")
    boundary = [r["boundary"] for r in rows]
    exact = report["exact_boundary_n_per_m"]
    centre = [np.nan if b["boundary_n_per_m"] is None else 100 * b["error"] for b in boundary]
    low = [
        np.nan if b["low_n_per_m"] is None else 100 * (b["low_n_per_m"] / exact - 1)
        for b in boundary
    ]
    high = [
        np.nan if b["high_n_per_m"] is None else 100 * (b["high_n_per_m"] / exact - 1)
        for b in boundary
    ]
    ax.errorbar(
        x + 0.2, centre, yerr=[np.subtract(centre, low), np.subtract(high, centre)], fmt="s",
        color="black", capsize=3, label="Z-width boundary, wall_press (95 % interval)",
    )  # fmt: skip
    tol = 100 * report["tolerances"]["boundary"]
    ax.axhspan(-tol, tol, color="tab:green", alpha=0.15, label=f"±{tol:.0f} %")
    ax.axhline(0.0, color="0.3", lw=0.8)
    ax.set_ylabel("boundary against the exact sampled-data one [%]")
    ax.set_title("stability boundary")
    ax.legend(fontsize=7)
    ax = axes[1]
    for key in HEADLINE:
        values = [r["metric_deviation"][key] for r in rows]
        ax.plot(x, [np.nan if v is None else 100 * v for v in values], ".-", lw=0.8, label=key)
    tol = 100 * report["tolerances"]["metrics"]
    ax.axhline(tol, color="tab:green", ls="--", label=f"{tol:.0f} %")
    ax.set_yscale("symlog", linthresh=0.1)
    ax.set_ylim(bottom=0.0)
    ax.set_ylabel(f"largest deviation from {report['finest']} [%]")
    ax.set_title("wall_slide's headline metrics")
    ax.legend(fontsize=6, ncol=2)
    ax = axes[2]
    ax.bar(
        x,
        [r["floor_us_per_ms"] for r in rows],
        color=["tab:green" if r["within"] else "0.6" for r in rows],
    )
    ax.set_ylabel("bare physics, one trial [µs per simulated ms]")
    ax.set_title("cost (green: within both tolerances)")
    for a in axes:
        a.set_xticks(x, labels, rotation=30, ha="right", fontsize=8)
    fig.suptitle(f"Convergence of the physics; default {report['default']}", fontsize=10)
    fig.savefig(path, dpi=100, format="png")
    plt.close(fig)
