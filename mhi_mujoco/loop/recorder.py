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

    def __init__(self, loop: Any, keep, display_rate_hz: float | None, metrics: bool):
        # ``loop``: the engine's ClosedLoop, whose arrays (updated in place) it records; not
        # imported here, so that the engine alone imports its recorder.
        nsim, nticks = len(loop.scenarios), loop.nticks
        names = TRACE_FIELDS if keep is None else keep
        if loop.true_renderer is not None and "ee_true" in names:
            names = (*dict.fromkeys((*names, "depth_true")),)  # the proxy's, not the plane's
        self.rec = {n: np.zeros((nticks, nsim, *TRACE_FIELDS[n])) for n in names}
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
        self.reducer = (
            StreamingMetrics(loop.scenarios, nticks, loop.wall_point, loop.normal)
            if metrics
            else None
        )
        self._magnitude = np.empty(nsim)
        # The true xE's depth on an environment (the flat wall's comes from xE itself).
        self._true_depth = None if loop.true_renderer is None else loop.true_renderer.depth

    def record(self, tick: int, script: ScriptBlocks) -> None:
        for target, source in self._pairs:
            target[tick] = source
        for name in self._script:
            self.rec[name][tick] = getattr(script, name)[:, script.k]
        if self.reducer is not None:
            # |F| after the safety (applied in place)
            magnitude_rows(self._renderer.force, self._magnitude)
            self.reducer.update(
                tick, self._ee, self._ee_true, self._pose_true, self._renderer.depth,
                self._magnitude, device_force=self._device_force,
                holding=self._holds[script.phase[:, script.k]], depth_true=self._true_depth,
                force=self._renderer.force,
            )  # fmt: skip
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


def without_failed(metrics: list[dict], failures: Sequence[Failure]) -> list[dict]:
    """Metrics with those of failed trials blanked (None): their data is not used."""
    failed = {f.trial for f in failures}
    return [{k: None for k in m} if i in failed else m for i, m in enumerate(metrics)]


# The series recorded from the operator's script rather than from a source array.
_SCRIPT_SERIES = ("reference", "phase")


# Ticks of the operator's open-loop script computed at once.
_OPERATOR_BLOCK_TICKS = 250
