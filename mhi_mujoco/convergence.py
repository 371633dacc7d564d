"""Numerical convergence: what the physics step and integrator do to the numbers.

A stability boundary is far more sensitive to the physics than a mean force (see
:mod:`mhi_mujoco.timing`): a semi-implicit step leads a held force by dt/2 and moves
the critical stiffness of a sampled wall from 2b/TH to 2b/(TH − dt). This module holds
the reference loop that checks it, a 1-DoF mass–damper in MuJoCo with a spring
computed every TH from the sampled position and held (zero-order hold), and the
convergence study (``mhi-mujoco convergence``) that measures, at each physics setting,
the headline metrics, that loop's critical stiffness against the exact discrete-time
value (:func:`mhi_mujoco.zwidth.exact_kmax`), a Z-width boundary of the full model and
the bare physics' cost.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import mujoco
import mujoco.batch
import numpy as np

from mhi_mujoco.failures import mujoco_warnings_captured, warned
from mhi_mujoco.timing import INTEGRATORS, TimingCfg
from mhi_mujoco.validation import require_choice, require_positive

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

_MJCF_INTEGRATOR = {"rk4": "RK4", "implicitfast": "implicitfast", "implicit": "implicit",
                    "euler": "Euler"}  # fmt: skip

_ONE_DOF_XML = """
<mujoco model="one_dof">
  <option timestep="{timestep}" integrator="{integrator}" gravity="0 0 0"/>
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

    damping_n_s_per_m: float
    mass_kg: float = ONE_DOF_MASS_KG
    hand_stiffness_n_per_m: float = 0.0
    timing: TimingCfg = dataclasses.field(default_factory=TimingCfg)

    def __post_init__(self) -> None:
        require_positive("damping_n_s_per_m", self.damping_n_s_per_m)
        require_positive("mass_kg", self.mass_kg)
        require_choice("integrator", self.timing.physics_integrator, INTEGRATORS)


def one_dof_growth_rates(cfg: OneDofCfg, stiffness_n_per_m: Sequence[float]) -> np.ndarray:
    """The envelope growth rate of the 1-DoF loop at each stiffness, (k,) [1/s].

    Every stiffness is one trial of a single ``mujoco.batch`` batch, started 1 mm off
    rest; the rate is ln(RMS over the last fifth / RMS over the first fifth) over the
    time between them: < 0 the held spring's oscillation dies out, > 0 it grows.
    """
    timing = cfg.timing
    model = mujoco.MjModel.from_xml_string(
        _ONE_DOF_XML.format(
            timestep=timing.physics_timestep_s,
            integrator=_MJCF_INTEGRATOR[timing.physics_integrator],
            damping=cfg.damping_n_s_per_m,
            spring=cfg.hand_stiffness_n_per_m,
            mass=cfg.mass_kg,
        )
    )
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
