import numpy as np
import pytest

from mhi_mujoco.operator import CONTACT_FORCE_N, OperatorCfg, ScriptedOperator

NORMAL = np.array([[1.0, 0.0, 0.0]])
START = np.zeros((1, 3))


def make(cfg: OperatorCfg, seed: int = 0) -> ScriptedOperator:
    return ScriptedOperator([cfg], NORMAL, START, np.array([seed]))


def test_approach_moves_along_the_normal_until_contact_is_felt():
    op = make(OperatorCfg(variability=0.0, approach_speed_m_per_s=0.1))
    reference, velocity = op.update(0.5, np.zeros(1))
    np.testing.assert_allclose(reference, [[0.05, 0.0, 0.0]])
    np.testing.assert_allclose(velocity, [[0.1, 0.0, 0.0]])
    assert op.phases[op.phase[0]] == "approach"
    op.update(0.6, np.array([CONTACT_FORCE_N]))
    assert op.phases[op.phase[0]] == "press"


def test_phases_follow_force_then_time():
    cfg = OperatorCfg(variability=0.0, hold_s=0.2, slide_s=0.3, release_s=0.1)
    op = make(cfg)
    op.update(0.0, np.array([1.0]))  # contact felt: approach ends
    op.update(0.1, np.array([cfg.press_force_n]))  # target force: press ends
    assert op.phases[op.phase[0]] == "hold"
    op.update(0.25, np.array([4.0]))
    assert op.phases[op.phase[0]] == "hold"
    op.update(0.31, np.array([4.0]))
    assert op.phases[op.phase[0]] == "slide"
    _, velocity = op.update(0.4, np.array([4.0]))
    # The slide runs along the tangent, perpendicular to the normal.
    assert velocity[0] @ NORMAL[0] == pytest.approx(0.0)
    assert np.linalg.norm(velocity[0]) == pytest.approx(cfg.slide_speed_m_per_s)
    for t in (0.62, 0.75, 0.9):
        op.update(t, np.array([4.0]))
    assert op.phases[op.phase[0]] == "done"


def test_reference_is_continuous_across_phase_changes():
    op = make(OperatorCfg(variability=0.0))
    before, _ = op.update(0.4, np.array([1.0]))
    after, _ = op.update(0.4, np.array([1.0]))
    np.testing.assert_allclose(after, before)


def test_variability_is_seeded_and_bounded():
    cfg = OperatorCfg(variability=0.2)
    a, b, c = make(cfg, 1), make(cfg, 1), make(cfg, 2)
    np.testing.assert_array_equal(a.velocity, b.velocity)
    assert not np.array_equal(a.velocity, c.velocity)
    speeds = np.linalg.norm(a.velocity[0, :-1], axis=1)
    nominal = np.array(
        [
            cfg.approach_speed_m_per_s,
            cfg.press_speed_m_per_s,
            0.0,
            cfg.slide_speed_m_per_s,
            cfg.approach_speed_m_per_s,
        ]
    )
    assert np.all(np.abs(speeds - nominal) <= 0.2 * nominal + 1e-12)
