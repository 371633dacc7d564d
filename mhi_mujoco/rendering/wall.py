"""The virtual wall's local model (the paper's Fig. 2) and its force law.

The wall is a plane through ``p_wall`` with inward unit normal ``n``. With the
estimated end-effector x̂E, the penetration is Δ = n·(x̂E − p_wall) and the rendered
force, while Δ > 0, is

    F = −(Kve Δ + Bve Δ̇) n,

never pulling (a wall only pushes) and saturated at the device's force limit.
"""

from __future__ import annotations

import dataclasses
from typing import Annotated

import numpy as np

from mhi_mujoco.core.validation import (
    NonNegative,
    Positive,
    Range,
    check_fields,
)
from mhi_mujoco.kernels import depth_rows, push_rows, render_rows, wall_force_rows, wall_law
from mhi_mujoco.kernels.fuse import CompiledLaw
from mhi_mujoco.rendering.base import RendererBase, RendererContext

N_PER_MM = 1e3  # [N/m] in one N/mm


@dataclasses.dataclass(frozen=True, kw_only=True)
class WallCfg:
    """A flat virtual wall and how it is rendered.

    Attributes:
      stiffness_n_per_mm: Kve [N/mm] (the paper sweeps 0.3 to 1.5).
      damping_n_s_per_mm: Bve [N·s/mm]; 0 by default since the paper gives none and
        a derivative of quantized positions amplifies every odometry step.
      distance_m: distance from the end-effector's start to the wall surface, along
        the normal [m].
      normal_angle_deg: direction of the inward normal in the horizontal plane,
        measured from the world x axis [deg]. Keep it off the platform's axes: only
        odometry steps along the normal reach the force.
      force_limit_n: the device's force limit; the rendered force is saturated to it [N].
    """

    stiffness_n_per_mm: Annotated[float, Range(1e-6, 100.0)] = 0.5
    damping_n_s_per_mm: Annotated[float, NonNegative(), Range(0.0, 10.0)] = 0.0
    distance_m: Annotated[float, Range(0.0, 100.0)] = 0.05
    normal_angle_deg: Annotated[float, Range(-360.0, 360.0)] = 30.0
    force_limit_n: Annotated[float, Positive(), Range(1e-6, 1e3)] = 12.0

    def __post_init__(self) -> None:
        check_fields(self, "wall.")

    @property
    def stiffness_n_per_m(self) -> float:
        return self.stiffness_n_per_mm * N_PER_MM

    @property
    def damping_n_s_per_m(self) -> float:
        return self.damping_n_s_per_mm * N_PER_MM

    @property
    def normal(self) -> np.ndarray:
        """Inward unit normal n, (3,)."""
        a = np.deg2rad(self.normal_angle_deg)
        return np.array([np.cos(a), np.sin(a), 0.0])


def penetration(
    position: np.ndarray,
    wall_point: np.ndarray,
    normal: np.ndarray,
    out: np.ndarray | None = None,
    wall_offset: np.ndarray | None = None,
) -> np.ndarray:
    """Δ = n·(x − p_wall) = n·x − n·p_wall [m], positive inside the wall.

    Args:
      position: (n, 3) [m].
      wall_point: a point of the wall surface, (n, 3) [m].
      normal: inward unit normal, (n, 3).
      out: optional (n,) buffer for Δ.
      wall_offset: n·p_wall, (n,), when already computed.

    Returns:
      (n,) penetration [m].
    """
    position = np.asarray(position, dtype=float)
    n = len(position)
    normal = np.broadcast_to(np.asarray(normal, dtype=float), (n, 3))
    if wall_offset is None:
        wall_offset = np.einsum("ij,ij->i", np.broadcast_to(wall_point, (n, 3)), normal)
    wall_offset = np.broadcast_to(np.asarray(wall_offset, dtype=float), (n,))
    out = np.empty(n) if out is None else out
    if out.shape != (n,):
        raise ValueError(f"out: shape {out.shape}, expected ({n},)")
    depth_rows(position, normal, wall_offset, out)
    return out


def wall_push(
    depth_m: np.ndarray,
    depth_rate_m_per_s: np.ndarray | None,
    stiffness_n_per_m: np.ndarray,
    damping_n_s_per_m: np.ndarray | None,
    force_limit_n: np.ndarray,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """The wall's push |F| = Kve Δ + Bve Δ̇ while Δ > 0, in [0, limit], (n,) [N].

    Args:
      depth_m: Δ, (n,) [m].
      depth_rate_m_per_s: Δ̇, (n,) [m/s]; None for an undamped wall.
      stiffness_n_per_m: Kve, (n,) [N/m].
      damping_n_s_per_m: Bve, (n,) [N·s/m]; None for an undamped wall.
      force_limit_n: device limit, (n,) [N].
      out: optional (n,) buffer.
    """
    depth = np.asarray(depth_m, dtype=float)
    n = depth.shape[0]
    if damping_n_s_per_m is None or depth_rate_m_per_s is None:  # an undamped wall
        damping, rate = np.zeros(n), np.zeros(n)
    else:
        damping = np.broadcast_to(damping_n_s_per_m, (n,))
        rate = np.broadcast_to(depth_rate_m_per_s, (n,))
    out = np.empty(n) if out is None else out
    if out.shape != (n,):
        raise ValueError(f"out: shape {out.shape}, expected ({n},)")
    push_rows(
        depth,
        np.asarray(rate, dtype=float),
        np.broadcast_to(np.asarray(stiffness_n_per_m, dtype=float), (n,)),
        np.asarray(damping, dtype=float),
        np.broadcast_to(np.asarray(force_limit_n, dtype=float), (n,)),
        out,
    )
    return out


def wall_force(
    depth_m: np.ndarray,
    depth_rate_m_per_s: np.ndarray,
    normal: np.ndarray,
    stiffness_n_per_m: np.ndarray,
    damping_n_s_per_m: np.ndarray,
    force_limit_n: np.ndarray,
) -> np.ndarray:
    """Rendered force F = −(Kve Δ + Bve Δ̇) n while Δ > 0, saturated.

    Args:
      depth_m: Δ, (n,) [m].
      depth_rate_m_per_s: Δ̇, (n,) [m/s].
      normal: inward unit normal, (n, 3).
      stiffness_n_per_m: Kve, (n,) [N/m].
      damping_n_s_per_m: Bve, (n,) [N·s/m].
      force_limit_n: device limit, (n,) [N].

    Returns:
      (n, 3) force on the end-effector [N].
    """
    push = wall_push(
        depth_m, depth_rate_m_per_s, stiffness_n_per_m, damping_n_s_per_m, force_limit_n
    )
    force = np.empty((len(push), 3))
    wall_force_rows(push, np.asarray(normal, dtype=float), force)
    return force


class WallRenderer(RendererBase):
    """Renders the flat wall from the estimated end-effector position, every TH.

    The registered renderer ``wall`` (:class:`~mhi_mujoco.rendering.base.Renderer`):
    ``reset(ee_estimate)`` at the start and ``render(ee_estimate) -> force`` every tick,
    the force (n, 3) [N] on the end-effector in the world frame, the same buffer each
    tick; ``depth`` holds the rendered penetration (n,) [m].

    Args:
      wall_point: a point of each wall's surface, (n, 3) [m].
      normal: each wall's inward unit normal, (n, 3).
      stiffness_n_per_m, damping_n_s_per_m, force_limit_n: per trial, (n,).
      haptic_period_s: TH [s], for the rate of the penetration.
    """

    def __init__(
        self,
        wall_point: np.ndarray,
        normal: np.ndarray,
        stiffness_n_per_m: np.ndarray,
        damping_n_s_per_m: np.ndarray,
        force_limit_n: np.ndarray,
        haptic_period_s: float,
    ):
        n = len(normal)
        self.wall_point, self.normal = wall_point, normal
        self.stiffness, self.limit = stiffness_n_per_m, force_limit_n
        self.damping = np.asarray(damping_n_s_per_m, dtype=float)  # 0: no rate needed
        self.period = haptic_period_s
        self.depth = np.zeros(n)
        self.force = np.zeros((n, 3))
        self.push = np.zeros(n)
        self._last_depth = np.zeros(n)
        self._offset = np.einsum("ij,ij->i", wall_point, normal)  # n·p_wall, (n,)

    @classmethod
    def from_context(cls, context: RendererContext) -> WallRenderer:
        """The flat wall of each trial's ``[wall]`` table, placed at the context's point."""
        return cls(
            context.wall_point,
            context.normal,
            context.column(lambda s: s.wall.stiffness_n_per_m),
            context.column(lambda s: s.wall.damping_n_s_per_m),
            context.column(lambda s: s.wall.force_limit_n),
            context.period_s,
        )

    def reset(self, ee_estimate: np.ndarray) -> None:
        penetration(ee_estimate, self.wall_point, self.normal, self._last_depth, self._offset)

    def render(self, ee_estimate: np.ndarray) -> np.ndarray:
        """The force for the estimated end-effector x̂E (n, 3), (n, 3) [N]."""
        render_rows(
            ee_estimate, self.normal, self._offset, self.stiffness, self.damping, self.limit,
            self.period, self._last_depth, self.depth, self.push, self.force,
        )  # fmt: skip
        return self.force

    def compiled_law(self, ee_estimate: np.ndarray) -> CompiledLaw:
        """``render`` of ``ee_estimate`` as a step law of the compiled tick (the renderer
        contract)."""
        args = (
            ee_estimate, self.normal, self._offset, self.stiffness, self.damping, self.limit,
            self.period, self._last_depth, self.depth, self.push, self.force,
        )  # fmt: skip
        return CompiledLaw(wall_law, args, "wall")
