"""Planar rigid transforms of the platform pose (x, y, yaw).

The global end-effector estimate is x̂E = estimated platform pose ∘ arm-relative
position: a rotation by the estimated yaw, then a translation. The paper writes the
1-D case as a sum (its equation 1); in the plane the rotation matters, because the
odometry's heading quantum moves x̂E by the lever arm times the heading error.
"""

from __future__ import annotations

import numpy as np


def rotate_z(vector: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Rotate 3-vectors about the world z axis.

    Args:
      vector: (n, 3).
      yaw: (n,) angles [rad].

    Returns:
      (n, 3) rotated vectors.
    """
    c, s = np.cos(yaw), np.sin(yaw)
    x, y = vector[:, 0], vector[:, 1]
    return np.stack([c * x - s * y, s * x + c * y, vector[:, 2]], axis=1)


def compose(pose: np.ndarray, base_height_m: float, local: np.ndarray) -> np.ndarray:
    """World position of a point given in the platform frame.

    Args:
      pose: platform pose (x, y, yaw) [m, m, rad], (n, 3).
      base_height_m: height of the platform frame's origin [m].
      local: point in the platform frame, (n, 3) [m].

    Returns:
      (n, 3) world positions [m].
    """
    world = rotate_z(local, pose[:, 2])
    world[:, 0] += pose[:, 0]
    world[:, 1] += pose[:, 1]
    world[:, 2] += base_height_m
    return world
