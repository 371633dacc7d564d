"""``flow`` (and its sensor ``optical_flow``) against its pinned baseline, with
mhi-mujoco's pytest plug-in: what this package's CI runs (``pip install mhi-mujoco .``
then ``pytest tests``). After a change you meant, re-pin with ``pytest tests
--mhi-update-baselines``; the baseline says what it runs (``mhi-mujoco check
tests/baseline.json`` does the same from the shell)."""


def test_flow_keeps_its_headline_numbers(mhi_baseline):
    changes = mhi_baseline("baseline.json")
    assert changes, "the baseline pins no number"
