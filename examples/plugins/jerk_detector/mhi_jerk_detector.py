"""A detector plug-in for mhi-mujoco: how jerky the force feels in contact.

The measure is the RMS of the force magnitude's second difference per tick,
|F|(i+1) − 2|F|(i) + |F|(i−1), over the ticks in contact (|F| > 0 at all three): large
for the step edges of raw odometry, small for a smooth force. A trial without contact
measures 0. Select it in an experiment with ``annoyance.measure = "force_jerk"``.
"""

from __future__ import annotations

import numpy as np

from mhi_mujoco.plugins import DetectorInput


def force_jerk(inputs: DetectorInput) -> np.ndarray:
    """The measure per trial, (n,) [N]."""
    f = inputs.force_n
    second = f[:, 2:] - 2.0 * f[:, 1:-1] + f[:, :-2]
    contact = (f[:, 2:] > 0) & (f[:, 1:-1] > 0) & (f[:, :-2] > 0)
    total = np.where(contact, second, 0.0) ** 2
    count = contact.sum(axis=1)
    return np.where(count > 0, np.sqrt(total.sum(axis=1) / np.maximum(count, 1)), 0.0)
