"""Every estimator's colour reads on the Rerun viewer's dark background (WCAG contrast)."""

import itertools
import zlib

import numpy as np
import pytest
from rrd import read_columns

from mhi_mujoco.estimators import ESTIMATORS
from mhi_mujoco.loop.engine import simulate
from mhi_mujoco.loop.scenario import load_scenario
from mhi_mujoco.outputs.recording import write_recording
from mhi_mujoco.outputs.recording.style import color

# The background of the plots and the 3D view of Rerun 0.41's (dark) viewer, read off a
# screenshot of a recording.
VIEWER_BACKGROUND = (13, 13, 13)
# WCAG 2's floor for graphics and large text (1.4.11 "non-text contrast").
MIN_CONTRAST = 3.0
PLUGIN_NAMES = ["my_ekf", "ukf", "particle_filter", *(f"plugin{i}" for i in range(40))]


def relative_luminance(rgb) -> float:
    """WCAG 2's relative luminance of an sRGB colour (0–255)."""
    c = np.asarray(rgb, dtype=float) / 255
    linear = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return float(linear @ [0.2126, 0.7152, 0.0722])


def contrast(a, b) -> float:
    low, high = sorted((relative_luminance(a), relative_luminance(b)))
    return (high + 0.05) / (low + 0.05)


def test_contrast_matches_wcag_reference_values():
    assert contrast((0, 0, 0), (255, 255, 255)) == pytest.approx(21.0)
    assert contrast((118, 118, 118), (255, 255, 255)) == pytest.approx(4.54, abs=0.01)


@pytest.mark.parametrize("name", [*ESTIMATORS.names(), *PLUGIN_NAMES])
def test_every_estimator_colour_reads_on_the_viewer_background(name):
    # The name itself and its repeats in one run (smoother_2, …: lighter variants).
    for label in [name, *(f"{name}_{i}" for i in range(2, 7))]:
        assert contrast(color(label), VIEWER_BACKGROUND) >= MIN_CONTRAST, (label, color(label))


def test_built_in_colours_still_read_on_the_white_figures():
    # The same colours draw the matplotlib figures (pareto.png, tour.png), on white.
    for name in ESTIMATORS.builtin():
        assert contrast(color(name), (255, 255, 255)) >= 2.0, name


def _colliding_plugin_names() -> tuple[str, str]:
    """Two plug-in names whose checksums pick the same palette entry."""
    seen: dict[tuple, str] = {}
    for i in itertools.count():
        name = f"ext{i}"
        if color(name) in seen:
            return seen[color(name)], name
        seen[color(name)] = name
    raise AssertionError  # unreachable: the palette is finite


def test_estimators_of_one_run_get_distinct_colours():
    from mhi_mujoco.outputs.recording.style import run_colors

    a, b = _colliding_plugin_names()
    assert zlib.crc32(a.encode()) != zlib.crc32(b.encode())
    labels = [*ESTIMATORS.builtin(), a, b, "smoother_2", "smoother_3", f"{a}_2"]
    colors = run_colors(labels)
    for x, y in itertools.combinations(labels, 2):
        # 60 of 441 (the RGB cube's diagonal), as test_style asks of the built-ins.
        assert np.linalg.norm(np.subtract(colors[x], colors[y], dtype=float)) > 60.0, (x, y)
        assert contrast(colors[x], VIEWER_BACKGROUND) >= MIN_CONTRAST, x


def _rgb(packed: int) -> tuple[int, int, int]:
    """Rerun's 0xRRGGBBAA colour as RGB."""
    return (packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255


def test_a_recording_draws_each_estimator_in_a_readable_distinct_colour(tmp_path):
    base = load_scenario("wall_slide", ["duration_s=0.3"])
    labels = ["raw", "smoother", "fusion"]
    trace = simulate([base.with_estimator(name) for name in labels])
    write_recording(trace, tmp_path / "run.rrd")
    drawn = {}
    for label in labels:
        packed = read_columns(tmp_path / "run.rrd", f"/{label}/estimate_error")
        drawn[label] = _rgb(packed["SeriesLines:colors"][0][0])
        assert contrast(drawn[label], VIEWER_BACKGROUND) >= MIN_CONTRAST, (label, drawn[label])
    assert len(set(drawn.values())) == len(labels)
