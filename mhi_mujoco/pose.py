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

import numba
import numpy as np


def wrap_angle(angle: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Angles wrapped to (−π, π] [rad]; an angle already inside is returned unchanged.

    Args:
      angle: any shape [rad].
      out: optional buffer of the same shape.
    """
    if out is None:
        return np.asarray(wrap_scalar(angle), dtype=float)
    return wrap_scalar(angle, out=out)


@numba.vectorize(["float64(float64)"], cache=True)
def wrap_scalar(angle):
    if abs(angle) < np.pi:  # inside already (the usual case, every tick)
        return angle
    return angle - 2 * np.pi * np.ceil((angle - np.pi) / (2 * np.pi))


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
    if out is None:
        out = np.empty(vector.shape)
    n = vector.shape[0]
    cos, sin = np.asarray(cos, dtype=float), np.asarray(sin, dtype=float)
    if cos.shape != (n,) or sin.shape != (n,):  # one angle for all, say
        cos, sin = np.broadcast_to(cos, (n,)), np.broadcast_to(sin, (n,))
    _rotate_rows(vector, cos, sin, out)
    return out


@numba.njit(cache=True)
def rotate_xy(cos: float, sin: float, x: float, y: float) -> tuple[float, float]:
    """The rotation of (x, y) by the angle of (cos, sin): the one law of this module."""
    return cos * x - sin * y, sin * x + cos * y


@numba.njit(cache=True)
def _rotate_rows(vector, cos, sin, out):
    for i in range(vector.shape[0]):
        x, y = rotate_xy(cos[i], sin[i], vector[i, 0], vector[i, 1])
        out[i, 0], out[i, 1], out[i, 2] = x, y, vector[i, 2]


@numba.njit(cache=True)
def compose_rows(pose, base_height_m, local, offset, cos, sin, out):
    """The engine's tick: ``out`` = pose ∘ (``local`` + ``offset``), with the pose's
    heading cosine and sine written into ``cos`` and ``sin`` for the rest of the tick
    (the same law as ``compose``, in one call)."""
    for i in range(pose.shape[0]):
        cos[i], sin[i] = np.cos(pose[i, 2]), np.sin(pose[i, 2])
        x, y = rotate_xy(cos[i], sin[i], local[i, 0] + offset[0], local[i, 1] + offset[1])
        out[i, 0], out[i, 1] = x + pose[i, 0], y + pose[i, 1]
        out[i, 2] = (local[i, 2] + offset[2]) + base_height_m


@numba.njit(cache=True)
def rotate_back_rows(vector, cos, sin, out):
    """``out`` = R(−ψ)·``vector`` for the heading of (cos, sin): ``rotate_cs`` with the
    negated sine, in one call."""
    for i in range(vector.shape[0]):
        x, y = rotate_xy(cos[i], -sin[i], vector[i, 0], vector[i, 1])
        out[i, 0], out[i, 1], out[i, 2] = x, y, vector[i, 2]


@numba.njit(cache=True)
def _compose_rows(pose, base_height_m, local, cos, sin, out):
    for i in range(pose.shape[0]):
        x, y = rotate_xy(cos[i], sin[i], local[i, 0], local[i, 1])
        out[i, 0], out[i, 1] = x + pose[i, 0], y + pose[i, 1]
        out[i, 2] = local[i, 2] + base_height_m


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
    if cos.shape != (n,) or sin.shape != (n,):
        cos, sin = np.broadcast_to(cos, (n,)), np.broadcast_to(sin, (n,))
    if out is None:
        out = np.empty(local.shape)
    _compose_rows(pose, float(base_height_m), local, cos, sin, out)
    return out
