"""A small version of the paper's Table-2 experiment, for tests: 3 subjects, 6 stiffnesses
from 0.3 to 1.3 N/mm, 1.5 s trials (36 trials), 20 re-drawn panels."""

from pathlib import Path

PAPER_PROTOCOL = str(Path(__file__).parents[1] / "scenarios" / "paper_table2.toml")
SMALL_PANEL = [
    "protocol.subjects=3",
    "protocol.stiffness_count=6",
    "protocol.trial_s=1.5",
    "protocol.recorded_subjects=1",
    "protocol.stiffness_max_n_per_mm=1.3",
    "protocol.panels=20",
]
