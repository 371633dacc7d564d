"""The public API: what ``import mhi_mujoco`` offers."""

import mhi_mujoco

CONTRACT = (
    "load_scenario",
    "simulate",
    "summarize",
    "run_experiment",
    "Estimator",
    "EstimatorInput",
    "register_estimator",
    "registered_estimators",
)


def test_the_package_exports_the_contract():
    for name in CONTRACT:
        assert name in mhi_mujoco.__all__, name
        assert getattr(mhi_mujoco, name) is not None
    assert set(mhi_mujoco.__all__) <= set(dir(mhi_mujoco))


def test_exports_are_the_implementations_themselves():
    from mhi_mujoco.estimators import register_estimator
    from mhi_mujoco.loop.engine import simulate

    assert mhi_mujoco.simulate is simulate
    assert mhi_mujoco.register_estimator is register_estimator


def test_the_library_pieces_of_the_api_page_are_exported():
    # The API page's examples (docs/reference/api.md) run, and print what the page says
    # they print, in tests/test_docs.py.
    assert {"load_environment", "ProxyRenderer", "tour_metrics"} <= set(mhi_mujoco.__all__)
