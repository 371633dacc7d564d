import pytest

from mhi_mujoco.engine import simulate
from mhi_mujoco.metrics import summarize
from mhi_mujoco.scenario import load_scenario


@pytest.fixture(scope="session")
def wall_slide_pair():
    """Full-length wall_slide, smoother and raw as two trials of one batch."""
    base = load_scenario("wall_slide")
    trace = simulate([base.with_estimator("smoother"), base.with_estimator("raw")])
    smoother, raw = summarize(trace)
    return trace, smoother, raw
