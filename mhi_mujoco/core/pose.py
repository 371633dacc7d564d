"""Planar rigid transforms of the platform pose (x, y, yaw), and heading wrap.

The global end-effector estimate is x̂E = estimated platform pose ∘ arm-relative
position: a rotation by the estimated yaw, then a translation. The paper writes the
1-D case as a sum (its equation 1); in the plane the rotation matters, because the
odometry's heading quantum moves x̂E by the lever arm times the heading error.

Each function takes optional ``out`` buffers, so that the engine's per-tick loop uses
these very functions without allocating. The rotation and the composition are compiled
(numba) loops over the trials: one implementation, as cheap for one trial as for many.
"""

from __future__ import annotations

from typing import overload

import numpy as np

from mhi_mujoco.kernels import compose_rows, rotate_rows, wrap


@overload
def wrap_angle(angle: float, out: None = None) -> float: ...
@overload
def wrap_angle(angle: np.ndarray, out: np.ndarray | None = None) -> np.ndarray: ...


def wrap_angle(angle: np.ndarray | float, out: np.ndarray | None = None) -> np.ndarray | float:
    """Angles wrapped to (−π, π] [rad]; an angle already inside is returned unchanged.

    Args:
      angle: any shape [rad].
      out: optional buffer of the same shape.

    Returns:
      The wrapped angles, a float for a scalar ``angle`` (``out`` when given).
    """
    if out is None:
        if np.ndim(angle) == 0:
            return float(wrap(angle))
        return np.asarray(wrap(angle), dtype=float)
    return wrap(angle, out=out)


def rotate_cs(
    vector: np.ndarray, cos: np.ndarray, sin: np.ndarray, out: np.ndarray | None = None
) -> np.ndarray:
    """Rotate 3-vectors about the world z axis by the angle whose cosine and sine are given.

    Args:
      vector: (n, 3).
      cos, sin: (n,) cosine and sine of the angle (negate ``sin`` for the inverse).
      out: optional (n, 3) buffer, not ``vector`` itself.

    Returns:
      (n, 3) rotated vectors (``out`` when given).
    """
    vector = np.asarray(vector, dtype=float)
    if vector.ndim != 2 or vector.shape[1] != 3:
        raise ValueError(f"vector: shape {vector.shape}, expected (n, 3)")
    if out is None:
        out = np.empty(vector.shape)
    elif out.shape != vector.shape:
        raise ValueError(f"out: shape {out.shape}, expected {vector.shape}")
    n = vector.shape[0]
    cos, sin = np.asarray(cos, dtype=float), np.asarray(sin, dtype=float)
    if cos.shape != (n,) or sin.shape != (n,):  # one angle for all, say
        cos, sin = np.broadcast_to(cos, (n,)), np.broadcast_to(sin, (n,))
    rotate_rows(vector, cos, sin, out)
    return out


def rotate_z(vector: np.ndarray, yaw: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Rotate 3-vectors about the world z axis.

    Args:
      vector: (n, 3).
      yaw: (n,) angles [rad].
      out: optional (n, 3) buffer, not ``vector`` itself.

    Returns:
      (n, 3) rotated vectors.
    """
    return rotate_cs(vector, np.cos(yaw), np.sin(yaw), out)


def compose(
    pose: np.ndarray,
    base_height_m: float,
    local: np.ndarray,
    out: np.ndarray | None = None,
    cos_sin: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """World position of a point given in the platform frame.

    Args:
      pose: platform pose (x, y, yaw) [m, m, rad], (n, 3).
      base_height_m: height of the platform frame's origin [m].
      local: point in the platform frame, (n, 3) [m].
      out: optional (n, 3) buffer, not ``local`` itself.
      cos_sin: the cosine and sine of ``pose``'s yaw, when already computed.

    Returns:
      (n, 3) world positions [m].
    """
    pose, local = np.asarray(pose, dtype=float), np.asarray(local, dtype=float)
    cos, sin = cos_sin if cos_sin is not None else (np.cos(pose[:, 2]), np.sin(pose[:, 2]))
    n = local.shape[0]
    if pose.shape[0] != n:  # one pose for every point
        pose = np.broadcast_to(pose, (n, 3))
    cos, sin = np.asarray(cos, dtype=float), np.asarray(sin, dtype=float)
    if cos.shape != (n,) or sin.shape != (n,) or not (cos.flags.writeable and sin.flags.writeable):
        cos, sin = np.broadcast_to(cos, (n,)).copy(), np.broadcast_to(sin, (n,)).copy()
    if out is None:
        out = np.empty(local.shape)
    compose_rows(pose, float(base_height_m), local, _NO_OFFSET, cos, sin, out, True)
    return out


_NO_OFFSET = np.zeros(3)
