"""The compiled tick against the Python tick, for a component's own tests.

A component that offers a compiled law (``compiled_law``, see
:mod:`mhi_mujoco.loop.compiled`) promises the Python tick's traces, bit for bit.
:func:`tick_differences` runs a batch both ways and says what differs
(:func:`trace_differences`); the pytest
fixture ``mhi_compiled_tick`` fails a test on any difference, or when the batch did not
take the compiled tick at all (naming the component that kept it in Python).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

# The display rate both runs record frames at (the frames are compared too) [Hz].
_FRAMES_HZ = 60.0


def tick_differences(scenarios: Sequence[Any], nthread: int = 1) -> tuple[str, list[str], Any]:
    """Run ``scenarios`` (one batch) on the Python tick and on the compiled one, every
    series kept, the metrics reduced and the display frames recorded.

    Returns:
      The tick the second run took (``ClosedLoop.tick_used``), what differs (each a
      line naming the series), and the compiled run's trace.
    """
    from mhi_mujoco.loop.engine import build_loop

    python = build_loop(scenarios, nthread=nthread, tick="python").run(
        keep=None, metrics=True, display_rate_hz=_FRAMES_HZ
    )
    loop = build_loop(scenarios, nthread=nthread, tick="auto")
    compiled = loop.run(keep=None, metrics=True, display_rate_hz=_FRAMES_HZ)
    return loop.tick_used, trace_differences(python, compiled), compiled


def trace_differences(a: Any, b: Any) -> list[str]:
    """What differs between two traces of one batch, to the bit: each series, the
    display frames (where either has them), the metrics and the failures; a line each."""
    from mhi_mujoco.loop.trace import TRACE_FIELDS

    differ = [
        f"series {field!r} differs"
        for field in (*TRACE_FIELDS, "depth_true")
        if not _same(getattr(a, field, None), getattr(b, field, None))
    ]
    if (a.frames is None) != (b.frames is None):
        differ.append("only one of them has display frames")
    elif a.frames is not None:
        differ += [
            f"frames {field!r} differ"
            for field in ("xpos", "xquat", "qpos")
            if not _same(getattr(a.frames, field), getattr(b.frames, field))
        ]
    if a.metrics != b.metrics:
        differ.append("the metrics differ")
    if a.failures != b.failures:
        differ.append(f"the failures differ: {a.failures} against {b.failures}")
    return differ


def _same(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=True))
