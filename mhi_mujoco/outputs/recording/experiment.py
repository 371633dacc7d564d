"""The recording of an experiment: the trials of a few representative subjects.

    subject_07/{condition}/k{index}/force          |F| of one trial on ``trial_time``
    subject_07/{condition}/felt_vibration          the detector's measure per stiffness
    subject_07/{condition}/annoyed                 the report per stiffness (0/1)
    subject_07/level                               the subject's annoyance level

Per-stiffness values are on the ``stiffness_index`` sequence timeline.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import rerun as rr

from mhi_mujoco.outputs.recording.style import APPLICATION_ID, color, time_column

TRIAL_TIMELINE = "trial_time"
STIFFNESS_TIMELINE = "stiffness_index"


def write_experiment_recording(result, subjects: Sequence[int], path: Path) -> None:
    """Write the trials of ``subjects`` of an ``ExperimentResult`` to an ``.rrd``."""
    measures = result.measures
    nticks = len(next(iter(measures.force_n.values()))) if measures.force_n else 0
    trial_time = time_column(np.arange(nticks) * measures.period_s, TRIAL_TIMELINE)
    rec = rr.RecordingStream(APPLICATION_ID)
    rec.save(str(path))
    rec.send_recording_name(f"{result.cfg.name}: subjects {', '.join(map(str, subjects))}")
    grid = result.cfg.protocol.stiffness_grid()
    by_index = {s.index: s for s in result.subjects}
    for subject in subjects:
        root = f"subject_{subject:02d}"
        level = result.level_n * by_index[subject].sensitivity
        rec.log(
            f"{root}/level",
            rr.TextDocument(
                f"annoyance level {level * 1e3:.2f} mN; "
                + ", ".join(f"{k}: {v:.3g}" for k, v in vars(by_index[subject]).items())
            ),
            static=True,
        )
        for condition in result.thresholds:
            rows = [
                i
                for i, t in enumerate(result.trials)
                if t.subject == subject and t.condition == condition
            ]
            rows.sort(key=lambda i: result.trials[i].stiffness_index)
            for i in rows:
                trial = result.trials[i]
                entity = f"{root}/{condition}/k{trial.stiffness_index:02d}/force"
                rec.log(
                    entity,
                    rr.SeriesLines(
                        colors=[color(condition)],
                        names=[f"{condition} {trial.stiffness_n_per_mm:.3f} N/mm"],
                    ),
                    static=True,
                )
                rec.send_columns(
                    entity,
                    indexes=[trial_time],
                    columns=rr.Scalars.columns(scalars=measures.force_n[i].astype(np.float64)),
                )
            index = rr.TimeColumn(
                STIFFNESS_TIMELINE, sequence=[result.trials[i].stiffness_index for i in rows]
            )
            rec.send_columns(
                f"{root}/{condition}/felt_vibration",
                indexes=[index],
                columns=rr.Scalars.columns(scalars=measures.felt_vibration_n[rows]),
            )
            rec.send_columns(
                f"{root}/{condition}/annoyed",
                indexes=[index],
                columns=rr.Scalars.columns(scalars=result.reports[rows].astype(np.float64)),
            )
            rec.send_columns(
                f"{root}/{condition}/stiffness_n_per_mm",
                indexes=[index],
                columns=rr.Scalars.columns(
                    scalars=grid[[result.trials[i].stiffness_index for i in rows]]
                ),
            )
    rec.flush()
    rec.disconnect()
