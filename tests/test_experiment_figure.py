"""The experiment's figure (``thresholds.png``), read back from its matplotlib artists."""

import re

import matplotlib.pyplot as plt
import pytest
from small_panel import PAPER_PROTOCOL

from mhi_mujoco.studies.experiment.figure import draw_thresholds
from mhi_mujoco.studies.experiment.protocol import load_experiment, run_experiment
from mhi_mujoco.studies.experiment.summary import summarize_experiment

TINY = [
    "protocol.subjects=2",
    "protocol.stiffness_count=3",
    "protocol.trial_s=0.5",
    "protocol.recorded_subjects=0",
    "protocol.panels=2",
]


@pytest.fixture(scope="module")
def figure():
    result = run_experiment(load_experiment(PAPER_PROTOCOL, TINY))
    fig = draw_thresholds(result, summarize_experiment(result))
    yield result, fig
    plt.close(fig)


def test_the_measure_panel_gives_its_axis_and_its_level_in_mn(figure):
    result, fig = figure
    _, measures = fig.axes
    assert "[mN," in measures.get_ylabel()
    legend = [t.get_text() for t in measures.get_legend().get_texts()]
    (level,) = [t for t in legend if t.startswith("annoyance level")]
    value = float(re.search(r"annoyance level ([\d.]+) mN", level).group(1))
    assert value == pytest.approx(result.level_n * 1e3, abs=0.05)
    (line,) = [line for line in measures.get_lines() if line.get_linestyle() == "--"]
    assert line.get_ydata()[0] == pytest.approx(result.level_n * 1e3)  # drawn in mN too
    medians = [line for line in measures.get_lines() if line.get_label() in result.thresholds]
    felt_mn = result.measures.felt_vibration_n * 1e3
    assert medians and all(
        felt_mn.min() <= y <= felt_mn.max() for line in medians for y in line.get_ydata()
    )
