"""The measure kind: its contract and its registry, without the signal processing of
the built-ins (:mod:`mhi_mujoco.perception.detectors`, :mod:`mhi_mujoco.perception.annoyance`),
so that naming the measures (``mhi-mujoco list``) imports no filter.

A measure is a function called with a :class:`MeasureInput` for the trials of one batch;
it returns one number per trial, (n,) (0 for a trial with nothing to measure). It is
chosen by name everywhere: ``mhi-mujoco run --measure NAME`` adds it to ``summary.json``
(and the leaderboard); an experiment's subjects report a trial when the measure named by
``annoyance.measure`` exceeds their level (a measure used that way is what the older
documents call a detector). Installed packages join through the entry-point group
``mhi_mujoco.measures``; the older group ``mhi_mujoco.detectors`` is still read. The kind
is declared once, in :data:`MEASURE` (its registry :data:`MEASURES`; its table is
``perception.annoyance.AnnoyanceCfg``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from mhi_mujoco.core.components import ComponentKind
from mhi_mujoco.core.errors import MhiError, ScenarioError


class MeasureError(MhiError):
    """A measure is unknown, badly configured, or broke its contract."""


@dataclasses.dataclass(frozen=True)
class MeasureInput:
    """The force of a batch's trials, as a measure reads it.

    Attributes:
      force_n: the rendered force's magnitude per haptic tick, (n, T) [N] (after the
        safety; contact is where it is > 0).
      force: the rendered force per tick, (n, T, 3) [N].
      period_s: TH, the haptic period [s].
      annoyance: the ``[annoyance]`` table (the weighting curve; its defaults in a run).
      params: the measure's ``Params`` (None for one without).
      trace: the whole :class:`~mhi_mujoco.loop.trace.Trace` where there is one (a run),
        for a measure of more than the force; None in an experiment's batches.
    """

    force_n: np.ndarray
    force: np.ndarray
    period_s: float
    annoyance: Any
    params: Any = None
    trace: Any = None


Measure = Callable[[MeasureInput], np.ndarray]

MEASURE: ComponentKind[Measure] = ComponentKind(
    name="measure",
    group="mhi_mujoco.measures",
    builtins={
        "felt": "mhi_mujoco.perception.annoyance:felt_detector",
        "flat_band_20_500hz": "mhi_mujoco.perception.detectors:flat_band",
        "above_100hz": "mhi_mujoco.perception.detectors:above_100hz",
        "force_step": "mhi_mujoco.perception.detectors:force_step",
    },
    # Its parameters are [annoyance.<name>], and annoyance.measure chooses one. A measure
    # is a function of the force, called with a MeasureInput per batch (what it returns
    # is checked by perception.detectors.detect), not an object made once per run.
    prefix="annoyance.",
    context=MeasureInput,
    error=MeasureError,
    selector="measure",
    reserved=("name", "measure"),
    legacy_groups=("mhi_mujoco.detectors",),
)
MEASURES = MEASURE.registry


def check_measures(
    names: Iterable[str], taken: Iterable[str] = (), field: str = "--measure"
) -> tuple[str, ...]:
    """The measures ``names`` (each registered, none twice, none a key already in
    ``taken``, the metrics a summary has), in order.

    Raises:
      ScenarioError: an unknown name (listing the registered ones), a repeated one, or a
        name that a summary's metrics already hold.
    """
    out: list[str] = []
    used = set(taken)
    for name in names:
        MEASURES.require(field, name)
        if name in out:
            raise ScenarioError(f"{field} = {name!r}: given twice")
        if name in used:
            raise ScenarioError(
                f"{field} = {name!r}: already a metric of every summary; name another measure"
            )
        out.append(name)
    return tuple(out)


# The names the experiment's code and older plug-ins use: the same kind.
DetectorError = MeasureError
DetectorInput = MeasureInput
Detector = Measure
DETECTORS = MEASURES
