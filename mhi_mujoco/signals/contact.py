"""Contact: where the rendered force is on, its stretches, episodes and breaks, and the
force's magnitude and largest jump between two ticks.

Chatter. A wall that makes the hand bounce shows as contact breaks (:func:`contact_breaks`):
a gap shorter than CHATTER_GAP_S is chatter, a longer one a release.
"""

from __future__ import annotations

import numpy as np

from mhi_mujoco.kernels import magnitude_rows

# Contact edges excluded from the ripple [s]: making and breaking contact are
# deliberate force changes whose broadband edges are not vibration.
CONTACT_EDGE_S = 0.05


# Gaps in contact shorter than this are chatter, not releases [s]: a hand bouncing off
# a wall re-makes contact within tens of milliseconds (wall_slide's hand off walls of
# 1–4 N/mm with raw odometry: gaps of 1 to 70 ms), while a deliberate release and
# re-touch takes longer (voluntary motion stays under about 10 Hz, so a lift and a
# return take 0.1 s or more).
CHATTER_GAP_S = 0.1


def force_magnitude(force: np.ndarray) -> np.ndarray:
    """|F| per tick, (n, T) [N], of forces (n, T, 3)."""
    rows = np.ascontiguousarray(force, dtype=float).reshape(-1, 3)
    out = np.empty(len(rows))
    magnitude_rows(rows, out)  # the law the streaming metrics fold every tick
    return out.reshape(np.shape(force)[:-1])


def force_jump_max(force: np.ndarray) -> np.ndarray:
    """Largest |F(i + 1) − F(i)| between two haptic ticks of forces (n, T, 3), (n,) [N]."""
    return np.linalg.norm(np.diff(force, axis=1), axis=2).max(axis=1)


def steady_contact(contact: np.ndarray, edge_ticks: int) -> np.ndarray:
    """Contact ticks at least ``edge_ticks`` away from any make or break, (n, T) bool.

    The trace's two ends count as edges: what came before and comes after is unknown.

    Args:
      contact: ticks with a rendered force, (n, T) bool.
      edge_ticks: ticks to drop on either side of every contact edge.
    """
    if edge_ticks <= 0:
        return contact.copy()
    # Erosion: keep a tick when all 2w + 1 ticks centred on it are in contact (outside
    # the trace counts as without): of each stretch [a, b), the ticks [a + w, b − w).
    trial, start, stop = contact_stretches(contact)
    first, end = start + edge_ticks, stop - edge_ticks
    kept = first < end
    return _marked(contact.shape, trial[kept], first[kept], end[kept])


def _marked(shape: tuple[int, ...], rows, first, end) -> np.ndarray:
    """(n, T) bool, True on the ticks ``first[k]`` to ``end[k]`` (exclusive) of row
    ``rows[k]``: disjoint spans in row then time order, each starting past the last
    one's end. A +1 at a span's first tick and a −1 one past its last, summed along the
    row, mark its ticks."""
    marks = np.zeros((shape[0], shape[1] + 1), np.int8)
    marks[rows, first], marks[rows, end] = 1, -1
    return np.cumsum(marks[:, :-1], axis=1, dtype=np.int8) > 0


def contact_breaks(contact: np.ndarray) -> np.ndarray:
    """Contact breaks (a contact tick followed by one without), per trial, (n,).

    A trial still in contact at its last tick has no break for that contact.

    Args:
      contact: ticks with a rendered force, (n, T) bool.
    """
    return (contact[:, :-1] & ~contact[:, 1:]).sum(axis=1)


def contact_episodes(contact: np.ndarray, gap_ticks: int) -> np.ndarray:
    """Contact with its short gaps filled: the ticks of whole episodes, (n, T) bool.

    An episode is a run of contact merged across gaps (ticks without contact between
    two contact ticks) of fewer than ``gap_ticks`` ticks: chatter stays inside it.

    Args:
      contact: ticks with a rendered force, (n, T) bool.
      gap_ticks: the shortest gap that separates two episodes [ticks].
    """
    trial, start, stop = contact_stretches(contact)
    # The gap after each stretch, up to the next stretch of the same trial.
    short = (trial[1:] == trial[:-1]) & (start[1:] - stop[:-1] < gap_ticks)
    gaps = _marked(contact.shape, trial[1:][short], stop[:-1][short], start[1:][short])
    return contact | gaps


def contact_stretches(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every run of True in ``mask`` (n, T): its trial, first tick and end (one past the
    last tick), three (k,) integer arrays in trial then time order."""
    edges = np.diff(np.pad(mask.astype(np.int8), ((0, 0), (1, 1))), axis=1)
    trial, start = np.nonzero(edges == 1)
    _, stop = np.nonzero(edges == -1)
    return trial, start, stop
