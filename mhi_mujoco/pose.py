"""Planar rigid transforms of the platform pose (x, y, yaw), and heading wrap.

The global end-effector estimate is x̂E = estimated platform pose ∘ arm-relative
position: a rotation by the estimated yaw, then a translation. The paper writes the
1-D case as a sum (its equation 1); in the plane the rotation matters, because the
odometry's heading quantum moves x̂E by the lever arm times the heading error.

Each function takes optional ``out`` buffers, so that the engine's per-tick loop uses
these very functions without allocating.
"""

from __future__ import annotations

import numpy as np


def wrap_angle(angle: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Angles wrapped to (−π, π] [rad]; an angle already inside is returned unchanged.

    Args:
      angle: any shape [rad].
      out: optional buffer of the same shape.
    """
    if np.maximum.reduce(np.abs(angle), axis=None, initial=0.0) < np.pi:
        # Inside already (the usual case, every tick): returned as it is, two calls.
        if out is None:
            return np.array(angle, dtype=float)
        if out is not angle:
            np.copyto(out, angle)
        return out
    return np.subtract(angle, 2 * np.pi * np.ceil((angle - np.pi) / (2 * np.pi)), out=out)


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
    if out is None:
        out = np.empty(np.shape(vector))
    x, y = vector[:, 0], vector[:, 1]
    np.multiply(cos, x, out=out[:, 0])
    out[:, 0] -= sin * y
    np.multiply(sin, x, out=out[:, 1])
    out[:, 1] += cos * y
    out[:, 2] = vector[:, 2]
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
    cos, sin = cos_sin if cos_sin is not None else (np.cos(pose[:, 2]), np.sin(pose[:, 2]))
    world = rotate_cs(local, cos, sin, out)
    world[:, 0] += pose[:, 0]
    world[:, 1] += pose[:, 1]
    world[:, 2] += base_height_m
    return world
