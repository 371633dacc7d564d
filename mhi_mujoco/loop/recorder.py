"""What a run keeps while the loop runs: the per-tick series asked for, the streaming
metrics and the display frames (:class:`Recorder`), and the operator's open-loop script
computed a block of ticks at a time (:class:`ScriptBlocks`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import mujoco
import mujoco.batch
import numpy as np

from mhi_mujoco.kernels import magnitude_rows
from mhi_mujoco.loop.metrics import StreamingMetrics
from mhi_mujoco.loop.trace import TRACE_FIELDS, Frames
from mhi_mujoco.operators.base import Operator
from mhi_mujoco.physics.failures import (
    Failure,
)
from mhi_mujoco.signals.stability import hold_phases


class ScriptBlocks:
    """The operator's open-loop script, computed a block of ticks at a time.

    Attributes:
      reference, velocity, phase: the current block's script, (nsim, B, ...).
    """

    def __init__(self, operator: Operator, time_s: np.ndarray, feedforward_s):
        self._operator, self._time_s, self._feedforward = operator, time_s, feedforward_s
        self._block = _OPERATOR_BLOCK_TICKS

    def hand_target(self, tick: int) -> np.ndarray:
        """Where the hand's servos pull at ``tick`` (computing a new block when due)."""
        k = tick % self._block
        if k == 0:
            times = self._time_s[tick : tick + self._block]
            self.reference, self.velocity, self.phase = self._operator.references(times)
            # The hand follows r + (B_h / K_h) ṙ: see ClosedLoop.feedforward_s.
            self._hand = self.reference + self._feedforward[:, None] * self.velocity
            self._heading = self._operator.headings(times)
        self.k = k
        return self._hand[:, k]

    def heading_target(self) -> np.ndarray | None:
        """The platform's heading reference at the current tick (None: the start's)."""
        return None if self._heading is None else self._heading[:, self.k]


class Recorder:
    """What a run keeps: the per-tick series asked for, the streaming metrics and the
    display frames.

    Series are recorded time-major, (T, nsim, ...), so that each tick writes one
    contiguous block; the trace gets (nsim, T, ...) views of them. The series whose
    source arrays stay the same objects from tick to tick (views and buffers updated in
    place) are copied through a fixed list of pairs.
    """

    def __init__(
        self,
        loop: Any,
        keep,
        display_rate_hz: float | None,
        metrics: bool,
        chunk_ticks: int | None = None,
    ):
        # ``loop``: the engine's ClosedLoop, whose arrays (updated in place) it records; not
        # imported here, so that the engine alone imports its recorder. ``chunk_ticks``:
        # the buffers hold that many ticks, from tick ``start`` on (None: the whole run).
        nsim, nticks = len(loop.scenarios), loop.nticks
        rows = nticks if chunk_ticks is None else min(chunk_ticks, nticks)
        names = TRACE_FIELDS if keep is None else keep
        if loop.true_renderer is not None and "ee_true" in names:
            names = (*dict.fromkeys((*names, "depth_true")),)  # the proxy's, not the plane's
        self.rec = {n: np.zeros((rows, nsim, *TRACE_FIELDS[n])) for n in names}
        self.start = 0  # the tick the buffers' first row holds
        self.age = np.zeros(nsim)  # the odometry's age, filled by the loop when tracked
        self._ee, self._ee_true = loop.ee, loop.sensordata[:, loop.layout.ee_world]
        self._pose_true, self._renderer = loop.pose_true, loop.renderer
        self._device_force = loop.arm_ctrl  # R(−ψ̂) F, the passivity observer's force
        self._holds = hold_phases(loop.operator.phases)  # by phase index
        sources = {
            "platform_true": loop.pose_true,
            "odometry": loop.odometry.held,
            "arm_measured": loop.encoders.reading,
            "ee_estimate": loop.ee,
            "ee_true": self._ee_true,
            "force": loop.renderer.force,
            "depth_estimate": loop.renderer.depth,
            "odometry_age": self.age,
            "safety_gain": loop.safety.gain,
            "estimate": loop.estimators.output,
            **loop.renderer.series(),  # a proxy's proxy and contacts
        }
        if loop.true_renderer is not None:  # the same, rendered from the true xE
            truth = loop.true_renderer
            sources |= {f"{n}_true": s for n, s in truth.series().items()}
            sources |= {"force_true": truth.force, "depth_true": truth.depth}
        # The per-tick series without a source are what this renderer does not have,
        # except the script's (recorded from the operator's blocks).
        for name in [n for n in self.rec if n not in sources and n not in _SCRIPT_SERIES]:
            del self.rec[name]
        self._pairs = [(self.rec[n], source) for n, source in sources.items() if n in self.rec]
        self._script = [n for n in _SCRIPT_SERIES if n in self.rec]
        self.frames = None if display_rate_hz is None else loop.frame_recorder(display_rate_hz)
        if self.frames is not None and chunk_ticks is not None:
            self.frames.chunked(chunk_ticks)
        self.reducer = (
            StreamingMetrics(
                loop.scenarios, nticks, loop.wall_point, loop.normal, loop.batch.nthread
            )
            if metrics
            else None
        )
        self._magnitude = np.empty(nsim)
        # The true xE's depth on an environment (the flat wall's comes from xE itself).
        self._true_depth = None if loop.true_renderer is None else loop.true_renderer.depth

    def bare(self) -> bool:
        """Whether nothing but the streaming metrics is kept: no per-tick series and no
        display frames (what the compiled tick can record)."""
        return not self._pairs and not self._script and self.frames is None

    @property
    def holds(self) -> np.ndarray:
        """Whether each phase of the operator's script holds still, by phase index."""
        return self._holds

    def record(self, tick: int, script: ScriptBlocks) -> None:
        self.record_kept(tick, script)
        if self.reducer is not None:
            # |F| after the safety (applied in place)
            magnitude_rows(self._renderer.force, self._magnitude)
            self.reducer.update(
                tick, self._ee, self._ee_true, self._pose_true, self._renderer.depth,
                self._magnitude, device_force=self._device_force,
                holding=self._holds[script.phase[:, script.k]], depth_true=self._true_depth,
                force=self._renderer.force,
            )  # fmt: skip

    def record_kept(self, tick: int, script: ScriptBlocks) -> None:
        """The per-tick series and the display frames of ``tick``, without the metrics
        (which the compiled tick folds itself)."""
        row = tick - self.start
        for target, source in self._pairs:
            target[row] = source
        for name in self._script:
            self.rec[name][row] = getattr(script, name)[:, script.k]
        if self.frames is not None and self.frames.due(tick):
            self.frames.record()


class FrameRecorder:
    """Copies body poses (and what determines them) at the display ticks."""

    def __init__(self, batch: mujoco.batch.Batch, ticks: np.ndarray, haptic_period_s: float):
        self.ticks = ticks
        self._due = np.zeros(ticks[-1] + 1, dtype=bool)
        self._due[ticks] = True
        self._sources = {
            name: batch.bind(name) for name in ("xpos", "xquat", "qpos", "mocap_pos", "mocap_quat")
        }
        self._frames = {
            name: np.zeros((batch.nsim, len(ticks), *src.shape[1:]))
            for name, src in self._sources.items()
        }
        self._count = 0
        self._period = haptic_period_s

    def due(self, tick: int) -> bool:
        return tick < len(self._due) and bool(self._due[tick])

    def record(self) -> None:
        for name, source in self._sources.items():
            self._frames[name][:, self._count] = source
        self._count += 1

    def finish(self) -> Frames:
        return Frames(tick=self.ticks, time_s=self.ticks * self._period, **self._frames)

    def chunked(self, chunk_ticks: int) -> None:
        """Keep only the frames of one chunk of ``chunk_ticks`` ticks at a time (see
        :meth:`take`), in buffers sized for the fullest chunk."""
        most = int(np.bincount(self.ticks // chunk_ticks).max())
        self._frames = {
            name: np.zeros((frames.shape[0], most, *frames.shape[2:]))
            for name, frames in self._frames.items()
        }
        self._taken = 0

    def take(self, start: int) -> Frames:
        """The frames recorded since the last ``take`` (chunked), their ``tick`` counted
        from ``start``; views of the buffers, valid until the next frame is recorded."""
        ticks = self.ticks[self._taken : self._taken + self._count]
        frames = {name: array[:, : self._count] for name, array in self._frames.items()}
        self._taken += self._count
        self._count = 0
        return Frames(tick=ticks - start, time_s=ticks * self._period, **frames)


def blanked_series(rec: dict, failures, start: int, wall_point, normal) -> dict[str, np.ndarray]:
    """The trace's series from the recorder's time-major buffers (their first row tick
    ``start``), as (nsim, T, ...) views: a failed trial's data from its failure on blanked
    in place (the phase, an index, -1; every other series NaN), the flat wall's true
    depth added from xE, the phase as int8."""
    for failure in failures:  # a failed trial's later data is not used
        for name, array in rec.items():
            array[max(failure.tick - start, 0) :, failure.trial] = -1 if name == "phase" else np.nan
    rec = {name: array.swapaxes(0, 1) for name, array in rec.items()}
    if "ee_true" in rec and "depth_true" not in rec:  # the flat wall's, from xE
        rec["depth_true"] = np.einsum("ntj,nj->nt", rec["ee_true"] - wall_point[:, None], normal)
    if "phase" in rec:
        rec["phase"] = rec["phase"].astype(np.int8)
    return rec


def check_chunking(chunk_ticks: int | None, on_chunk) -> None:
    """Refuse a chunked run's options that do not go together.

    Raises:
      ValueError: ``chunk_ticks`` without ``on_chunk`` or the other way, or below 1.
    """
    if (chunk_ticks is None) != (on_chunk is None):
        raise ValueError("chunk_ticks and on_chunk come together")
    if chunk_ticks is not None and chunk_ticks < 1:
        raise ValueError(f"chunk_ticks = {chunk_ticks}: must be at least 1")


def without_failed(metrics: list[dict], failures: Sequence[Failure]) -> list[dict]:
    """Metrics with those of failed trials blanked (None): their data is not used."""
    failed = {f.trial for f in failures}
    return [{k: None for k in m} if i in failed else m for i, m in enumerate(metrics)]


# The series recorded from the operator's script rather than from a source array.
_SCRIPT_SERIES = ("reference", "phase")


# Ticks of the operator's open-loop script computed at once.
_OPERATOR_BLOCK_TICKS = 250
