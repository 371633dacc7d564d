"""Headline metrics of every bundled scenario, pinned: a drift fails with a readable diff.

After a deliberate change of behaviour, regenerate the file and review its diff:

    MHI_UPDATE_REGRESSION=1 python -m pytest tests/test_regression.py
"""

import json
import os
from pathlib import Path

import numpy as np
import pytest

from mhi_mujoco.loop.engine import simulate
from mhi_mujoco.loop.metrics import summarize
from mhi_mujoco.loop.scenario import load_scenario

PINNED = Path(__file__).parent / "regression" / "headline_metrics.json"
SCENARIOS = ("wall_press", "wall_slide", "free_walk", "faults", "wall_tap")
ESTIMATORS = ("raw", "smoother")
# Bit-for-bit on one machine; a little room for another CPU's floating point.
RELATIVE_TOLERANCE = 1e-6


def measured() -> dict:
    out = {}
    for name in SCENARIOS:
        base = load_scenario(name)
        trace = simulate([base.with_estimator(e) for e in ESTIMATORS])
        for estimator, metrics in zip(ESTIMATORS, summarize(trace), strict=True):
            out[f"{name}/{estimator}"] = metrics
    return out


def _differs(expected, actual) -> bool:
    if expected is None or actual is None:
        return expected is not actual
    if isinstance(expected, str) or isinstance(actual, str):  # a verdict and its reason
        return expected != actual
    return not np.isclose(actual, expected, rtol=RELATIVE_TOLERANCE, atol=1e-12)


@pytest.mark.slow
def test_headline_metrics_match_the_pinned_values():
    now = measured()
    if os.environ.get("MHI_UPDATE_REGRESSION"):
        PINNED.write_text(json.dumps(now, indent=2, sort_keys=True) + "\n")
        pytest.skip(f"regenerated {PINNED.name}")
    pinned = json.loads(PINNED.read_text())
    rows = []
    for case in sorted(set(pinned) | set(now)):
        expected, actual = pinned.get(case, {}), now.get(case, {})
        for key in sorted(set(expected) | set(actual)):
            e, a = expected.get(key), actual.get(key)
            if _differs(e, a):
                numbers = all(isinstance(v, (int, float)) for v in (e, a)) and e != 0
                change = f"{(a - e) / abs(e):+.2%}" if numbers else ""
                rows.append(f"  {case:<22} {key:<32} pinned {e!s:>24}  now {a!s:>24}  {change}")
    assert not rows, "headline metrics drifted:\n" + "\n".join(rows)


def test_results_do_not_depend_on_the_thread_count():
    # MuJoCo's batch is bit-identical at any thread count; so must the whole loop be.
    base = load_scenario("faults", ["duration_s=2.0"])
    scenarios = [base.with_estimator("raw"), base.with_estimator("smoother"), base]
    one, two = simulate(scenarios, nthread=1), simulate(scenarios, nthread=2)
    for field in ("force", "ee_true", "odometry", "estimate", "safety_gain"):
        np.testing.assert_array_equal(getattr(one, field), getattr(two, field), err_msg=field)
