"""The compiled tick against the Python tick, for a component's own tests.

A component that offers a compiled law (``compiled_law``, see
:mod:`mhi_mujoco.loop.compiled`) promises the Python tick's traces, bit for bit.
:func:`tick_differences` runs a batch both ways and says what differs; the pytest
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
    from mhi_mujoco.loop.trace import TRACE_FIELDS

    python = build_loop(scenarios, nthread=nthread, tick="python").run(
        keep=None, metrics=True, display_rate_hz=_FRAMES_HZ
    )
    loop = build_loop(scenarios, nthread=nthread, tick="auto")
    compiled = loop.run(keep=None, metrics=True, display_rate_hz=_FRAMES_HZ)
    differ = [
        f"series {field!r} differs"
        for field in (*TRACE_FIELDS, "depth_true")
        if not _same(getattr(python, field, None), getattr(compiled, field, None))
    ]
    differ += [
        f"frames {field!r} differ"
        for field in ("xpos", "xquat", "qpos")
        if not _same(getattr(python.frames, field), getattr(compiled.frames, field))
    ]
    if python.metrics != compiled.metrics:
        differ.append("the metrics differ")
    if python.failures != compiled.failures:
        differ.append(f"the failures differ: {python.failures} against {compiled.failures}")
    return loop.tick_used, differ, compiled


def _same(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=True))
