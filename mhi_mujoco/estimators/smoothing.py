"""The step of the paper's first-order smoother (equation 2), per trial and component.

    yM(i + 1) = yM(i) + K (x̂M(i) − yM(i))                                  (2)

with K from equation 3 (:mod:`mhi_mujoco.estimators.gain`).
"""

from __future__ import annotations

import numpy as np

from mhi_mujoco.kernels import equation_2_rows


def smoother_step(
    y: np.ndarray,
    odometry: np.ndarray,
    gain: np.ndarray | float,
    out: np.ndarray | None = None,
    *,
    heading_axis: int | None = None,
) -> np.ndarray:
    """One step of equation 2: ``y + K (odometry − y)``.

    Args:
      y: yM(i), (..., d).
      odometry: x̂M(i), the held odometry, same shape.
      gain: K, a scalar or broadcastable against ``y`` (per trial: (nsim, 1)).
      out: optional buffer for the result (``y`` itself for an in-place step).
      heading_axis: the component that is a heading (2 for a pose (x, y, yaw)): its
        innovation is wrapped to (−π, π] before the gain, ``y += K·wrap(ψ̂ − y)``, and the
        result too, so that a heading reported near ±π is smoothed the short way round.

    Returns:
      yM(i + 1).
    """
    if (
        type(y) is np.ndarray and type(odometry) is np.ndarray and type(gain) is np.ndarray
        and y.ndim == 2 and odometry.shape == y.shape and gain.shape == (len(y), 1)
        and out is not None and out.shape == y.shape
    ):  # fmt: skip
        # Every tick of the Smoother: straight to the loop.
        heading = -1 if heading_axis is None else heading_axis % y.shape[1]
        equation_2_rows(y, odometry, gain, heading, out)
        return out
    y = np.asarray(y, dtype=float)
    if out is None:
        out = np.empty(y.shape)
    d = y.shape[-1] if y.ndim else 1
    rows = (-1, d)
    result = out.reshape(rows)  # a view for every buffer the callers pass
    odometry = np.asarray(odometry, dtype=float)
    if odometry.shape != y.shape:
        odometry = np.broadcast_to(odometry, y.shape)
    gain = np.asarray(gain, dtype=float)
    # K as rows of 1 or d columns (a scalar, one per trial (n, 1), or per component).
    gain_rows = gain.reshape(-1, 1) if gain.ndim == 0 or gain.shape[-1] == 1 else gain
    if gain_rows.shape[0] not in (1, result.shape[0]):
        gain_rows = np.broadcast_to(gain, y.shape).reshape(rows)
    equation_2_rows(
        y.reshape(rows),
        odometry.reshape(rows),
        gain_rows.reshape(-1, gain_rows.shape[-1]),
        -1 if heading_axis is None else heading_axis % d,
        result,
    )
    if not np.may_share_memory(result, out):  # reshape had to copy
        out[...] = result.reshape(out.shape)
    return out


class Smoother:
    """Equation 2 applied to each component of the odometry pose, per trial.

    Attributes:
      gain: K per trial, (nsim, 1).
    """

    def __init__(self, gain: np.ndarray):
        self.gain = np.asarray(gain, dtype=float).reshape(-1, 1)  # (nsim, 1)
        self._y: np.ndarray | None = None

    def reset(self, pose: np.ndarray) -> None:
        """Start at ``pose`` (nsim, 3): the odometry's known initial pose (the paper's yM(0))."""
        self._y = np.array(pose, dtype=float)

    @property
    def state(self) -> np.ndarray:
        """yM, (nsim, 3), updated in place by ``update`` (after ``reset``)."""
        if self._y is None:
            raise RuntimeError("Smoother.state read before reset")
        return self._y

    def update(self, odometry: np.ndarray) -> np.ndarray:
        """Advance one haptic tick with the held odometry (nsim, 3); return yM(i + 1)."""
        if self._y is None:
            raise RuntimeError("Smoother.update called before reset")
        # In place: this runs every haptic tick.
        return smoother_step(self._y, odometry, self.gain, out=self._y, heading_axis=2)
