import numpy as np
import pytest

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.perception.panel import PanelCfg, draw_panel


def test_subjects_are_drawn_within_their_ranges():
    cfg = PanelCfg()
    subjects = draw_panel(cfg, 50, seed=3)
    for s in subjects:
        assert cfg.hand_mass_kg[0] <= s.hand_mass_kg <= cfg.hand_mass_kg[1]
        assert (
            cfg.arm_stiffness_n_per_m[0] <= s.arm_stiffness_n_per_m <= cfg.arm_stiffness_n_per_m[1]
        )
        assert cfg.press_force_n[0] <= s.press_force_n <= cfg.press_force_n[1]
        assert cfg.slide_speed_m_per_s[0] <= s.slide_speed_m_per_s <= cfg.slide_speed_m_per_s[1]
    # Sensitivities spread by about the configured 4 dB (loose: 50 draws).
    spread_db = np.std([20 * np.log10(s.sensitivity) for s in subjects])
    assert 2.5 < spread_db < 5.5


def test_a_subject_depends_only_on_seed_and_index():
    assert draw_panel(PanelCfg(), 5, seed=1)[3] == draw_panel(PanelCfg(), 8, seed=1)[3]
    assert draw_panel(PanelCfg(), 5, seed=1)[3] != draw_panel(PanelCfg(), 5, seed=2)[3]


def test_inverted_range_is_an_error():
    with pytest.raises(ScenarioError, match=r"panel\.press_force_n = \[5\.0, 2\.0\]"):
        PanelCfg(press_force_n=(5.0, 2.0))
