"""The sensor contract: what the loop reads every haptic tick.

Every sensor of the loop (the encoders, the odometry, the wheel velocity, the tracker,
and the faults wrapped around them) is called the same way, once a tick and in that
order, with the simulator's true platform pose; a sensor slower than the haptic loop
samples on its own ticks, holds its value in between, and clears its own ``new`` flag.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np


class Sensor(Protocol):
    """One sensor of the loop."""

    def sense(self, tick: int, time_s: float, pose: np.ndarray) -> bool:
        """Take this tick's sample, if it is due, from the true platform pose (n, 3) now
        (and the simulator's own views); return whether a new sample came."""
        ...


def sample_due(tick: int, every: int, new: np.ndarray) -> bool:
    """Whether a sensor sampling every ``every`` ticks samples at ``tick``; on the tick
    after a sample, its ``new`` flags (n,) are cleared (the held value is no longer new)."""
    if tick % every == 0:
        return True
    if (tick - 1) % every == 0:
        new[:] = False
    return False
