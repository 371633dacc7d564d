"""A run's recording written while the run goes: one chunk of the trace at a time.

:class:`StreamedRecording` opens the ``.rrd`` file's sink at the first chunk (so that
everything logged after streams to the file) and sends each chunk's series and 3D
frames as columns, at the rates ``rates`` picks, as ``write_recording`` does for a
whole trace; what needs the whole run (the events, the bound with its quantization
terms) is logged at the end, from the run's
:class:`~mhi_mujoco.analysis.streaming.RunReduction`. A chunk's edges differ from the
whole trace's in two ways that draw the same: the last ``CONTACT_MARGIN_S`` of a chunk
counts as near a contact (the next ticks are not known yet), and each series keeps
its first and last sample of every chunk. A tour (an environment) is written from the
whole trace (``write_recording``).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import rerun as rr

from mhi_mujoco.loop.metrics import estimate_error
from mhi_mujoco.loop.trace import Trace, display_ticks
from mhi_mujoco.outputs.recording import log_events, open_recording, trial_labels
from mhi_mujoco.outputs.recording.blueprint import default_blueprint
from mhi_mujoco.outputs.recording.rates import Ticks, contact_margin_ticks
from mhi_mujoco.outputs.recording.scene import (
    SceneCfg,
    log_body_poses,
    log_geometry,
    log_markers,
)
from mhi_mujoco.outputs.recording.series import PerTick, log_bounds, log_trial_series
from mhi_mujoco.outputs.recording.style import run_colors
from mhi_mujoco.physics.model import scenario_model
from mhi_mujoco.signals.contact import force_magnitude
from mhi_mujoco.signals.energy import applied_force, device_force, wall_energy

if TYPE_CHECKING:
    from mhi_mujoco.analysis.streaming import RunReduction


class StreamedRecording:
    """The ``.rrd`` of a run (every trial, the flat wall), written chunk by chunk.

    Args:
      path: the file to write.
      nticks: ticks the run will have.
      scene: how the 3D scene is drawn.
    """

    def __init__(self, path: Path, nticks: int, scene: SceneCfg | None = None):
        self.path, self.nticks, self.scene = path, nticks, scene or SceneCfg()
        self._rec: rr.RecordingStream | None = None
        self._energy: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def _open(self, chunk: Trace) -> None:
        """The file's sink, what is logged once (the header, the geometry) and what the
        later chunks carry over."""
        trials = list(range(chunk.nsim))
        self.labels = trial_labels(chunk)
        self.colors = run_colors(self.labels)
        rec = open_recording(chunk, self.path, trials, default_blueprint(self.labels))
        self._rec = rec
        period_s = chunk.scenarios[0].timing.haptic_period_s
        self.display = np.zeros(self.nticks, dtype=bool)
        self.display[display_ticks(self.nticks, period_s, self.scene.display_rate_hz)] = True
        self.display[[0, -1]] = True
        self.margin = contact_margin_ticks(period_s)
        self.touching = np.zeros((chunk.nsim, 0), dtype=bool)  # the last ticks before
        assert chunk.platform_true is not None
        self.origin = chunk.platform_true[:, 0, :2].copy()
        if chunk.frames is not None:
            self.model = scenario_model(chunk.scenarios[0])
            for label in self.labels:
                log_geometry(rec, self.model, f"{label}/scene")

    def add(self, start: int, chunk: Trace) -> None:
        """Log the chunk of ticks ``start`` on (a ``ClosedLoop.run`` ``on_chunk``)."""
        first = self._rec is None
        if first:
            self._open(chunk)
        rec = self._rec
        assert rec is not None and chunk.force is not None
        stop = start + len(chunk.time_s)
        per_tick = PerTick(estimate_error(chunk), force_magnitude(chunk.force), self._wall(chunk))
        touching = per_tick.force_n > 0
        if chunk.force_true is not None:
            touching |= force_magnitude(chunk.force_true) > 0
        for k, label in enumerate(self.labels):
            ticks = Ticks.of_chunk(
                self.display[start:stop], touching[k], self.touching[k], stop == self.nticks,
                self.margin,
            )  # fmt: skip
            origin = self.origin[k]
            log_trial_series(rec, chunk, k, label, self.colors, per_tick, ticks, origin, first)
        both = np.concatenate([self.touching, touching], axis=1)
        self.touching = both[:, max(0, both.shape[1] - self.margin) :]
        if chunk.frames is not None and len(chunk.frames.tick):
            for k, label in enumerate(self.labels):
                root = f"{label}/scene"
                log_body_poses(rec, self.model, chunk, k, root)
                log_markers(rec, chunk, k, self.colors[label], root, self.scene)

    def _wall(self, chunk: Trace) -> np.ndarray:
        """The passivity observer E over the chunk, (n, c) [J], carried on from the last
        tick of the chunk before (``loop.metrics.trace_wall_energy``'s law)."""
        assert chunk.force is not None and chunk.estimate is not None
        assert chunk.platform_true is not None and chunk.ee_true is not None
        command = device_force(chunk.force, chunk.estimate[..., 2])
        force, position = applied_force(command, chunk.platform_true[..., 2]), chunk.ee_true
        if self._energy is None:
            energy = wall_energy(force, position)
        else:
            force_before, position_before, energy_before = self._energy
            force = np.concatenate([force_before[:, None], force], axis=1)
            position = np.concatenate([position_before[:, None], position], axis=1)
            energy = wall_energy(force, position)[:, 1:] + energy_before[:, None]
        self._energy = (force[:, -1].copy(), position[:, -1].copy(), energy[:, -1].copy())
        return energy

    def finish(self, trace: Trace, reduction: RunReduction) -> None:
        """Log what needs the whole run (the bound, the events) and close the file.

        Args:
          trace: the run's trace (no series: its time, failures and fault plan).
          reduction: the run's reduction, fed every chunk.
        """
        rec = self._rec
        assert rec is not None, "no chunk was added"
        vm, quantization = reduction.bounds(trace)
        log_bounds(rec, trace.time_s[[0, -1]], vm[0], quantization[0])
        for k, label in enumerate(self.labels):
            log_events(rec, trace, k, label, reduction.events(trace, k))
        rec.flush()
        rec.disconnect()
