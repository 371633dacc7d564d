"""Measures by name on a run's trace: what ``mhi-mujoco run --measure NAME`` adds to each
trial's metrics in ``summary.json`` (and to the leaderboard), and what
:func:`mhi_mujoco.summarize` adds with ``measures=``.

Each is a registered measure (:data:`mhi_mujoco.perception.base.MEASURES`: the
built-ins and installed plug-ins), called once on the whole batch with a
:class:`~mhi_mujoco.perception.base.MeasureInput` holding the trace; its ``Params`` are
its defaults (a run has no ``[annoyance]`` table), its weighting the default
``[annoyance]``'s. A failed trial's value is None.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from mhi_mujoco.loop.trace import Trace
from mhi_mujoco.perception.annoyance import AnnoyanceCfg
from mhi_mujoco.perception.base import MeasureInput, check_measures
from mhi_mujoco.perception.detectors import detect
from mhi_mujoco.signals.contact import force_magnitude

__all__ = ["check_measures", "measure_trace"]


def measure_trace(
    trace: Trace, names: Sequence[str], annoyance: AnnoyanceCfg | None = None
) -> list[dict[str, float | None]]:
    """Each trial's value of every measure of ``names``, by name (None where the trial
    failed, or where the trace has no force).

    Raises:
      MeasureError: a measure broke its contract (another shape, a non-finite value).
    """
    rows: list[dict[str, Any]] = [{} for _ in range(trace.nsim)]
    if not names:
        return rows
    failed = np.zeros(trace.nsim, dtype=bool)
    failed[[f.trial for f in trace.failures]] = True
    cfg = annoyance or AnnoyanceCfg()
    if trace.force is None:
        return [dict.fromkeys(names) for _ in rows]
    force = trace.force
    force_n, period_s = force_magnitude(force), trace.scenarios[0].timing.haptic_period_s
    for name in names:
        inputs = MeasureInput(
            force_n, force, period_s, cfg, params=cfg.parsed_params(name), trace=trace
        )
        values = detect(name, inputs, failed)
        for k, row in enumerate(rows):
            row[name] = None if failed[k] else float(values[k])
    return rows
