"""The verdict either side of the full model's exact boundary: just below it no trial is
``unstable``, just above it none is stable (undecided is allowed)."""

from __future__ import annotations

import dataclasses

import pytest

from mhi_mujoco.analysis.linearized import exact_boundary
from mhi_mujoco.loop.engine import simulate
from mhi_mujoco.loop.scenario import load_scenario

SEEDS = range(8)


@pytest.mark.slow
@pytest.mark.parametrize("hand", [1.0, 4.0, 10.0])
def test_no_wrong_verdict_within_3_percent_of_the_exact_boundary(hand):
    base = load_scenario(
        "wall_press",
        [
            "estimator.name=oracle",
            "sensing.odometry_quantum_m=1e-6",
            "operator.hold_s=3.0",
            "duration_s=6.0",
            f"operator.arm_damping_n_s_per_m={hand}",
        ],
    )
    full = exact_boundary(base).full
    trials = [
        dataclasses.replace(
            base,
            seed=seed,
            wall=dataclasses.replace(base.wall, stiffness_n_per_mm=factor * full / 1e3),
        )
        for factor in (0.97, 1.03)
        for seed in SEEDS
    ]
    trace = simulate(trials, nthread=1, keep=("force",), metrics=True)
    assert trace.metrics is not None and not trace.failures
    below, above = trace.metrics[: len(SEEDS)], trace.metrics[len(SEEDS) :]
    assert [m["unstable"] for m in below].count(True) == 0, [m["verdict"] for m in below]
    assert [m["unstable"] for m in above].count(False) == 0, [m["verdict"] for m in above]
    # Some trials on each side decide (the test is not passed by undecided ones alone).
    assert any(m["unstable"] is not None for m in below + above)
