"""``midpoint`` against its pinned baseline, with mhi-mujoco's pytest plug-in: what this
package's CI runs (``pip install mhi-mujoco .`` then ``pytest tests``). After a change
you meant, re-pin with ``pytest tests --mhi-update-baselines``; the baseline says what it
runs (``mhi-mujoco check tests/baseline.json`` does the same from the shell)."""


def test_midpoint_keeps_its_headline_numbers(mhi_baseline):
    changes = mhi_baseline("baseline.json")
    assert changes, "the baseline pins no number"


def test_midpoint_takes_the_compiled_tick_bit_for_bit(mhi_compiled_tick):
    """Its compiled law, beside the built-ins' in one batch, gives the Python tick's
    traces to the bit (the fixture fails otherwise, or if the batch kept Python)."""
    trace = mhi_compiled_tick(
        "wall_slide", ["duration_s=0.5"], estimators=["midpoint", "smoother", "midpoint"]
    )
    # it moved: half-way behind each odometry step, never the held odometry itself
    behind = abs(trace.estimate[0] - trace.odometry[0]).max(axis=0)
    assert behind[:2].max() > 0
