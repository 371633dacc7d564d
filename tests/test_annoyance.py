import numpy as np
import pytest

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.perception.annoyance import AnnoyanceCfg, annoyed, felt_vibration, sensation_weight

CFG = AnnoyanceCfg()
PERIOD = 0.001


def test_weight_is_one_at_the_best_frequency_and_falls_by_the_slopes():
    w = sensation_weight(np.array([250.0, 125.0, 500.0, 10.0]), CFG)
    assert w[0] == pytest.approx(1.0)
    assert w[1] == pytest.approx(10 ** (-12 / 20))  # one octave below: 12 dB
    assert w[2] == pytest.approx(10 ** (-10 / 20))  # one octave above: 10 dB
    assert w[3] == pytest.approx(10 ** (-40 / 20))  # the non-Pacinian floor


def test_felt_vibration_of_a_sine_is_its_weighted_rms():
    t = np.arange(3000) * PERIOD
    for freq in (250.0, 125.0):
        force = 3.0 + 0.1 * np.sin(2 * np.pi * freq * t)
        expected = 0.1 / np.sqrt(2) * sensation_weight(np.array([freq]), CFG)[0]
        # 2e-3: the trace ends on a crest of the sine, where the contact filter's point
        # reflection turns its phase; the weight's sharp peak at 250 Hz then scores it
        # about 0.1 % low.
        assert felt_vibration(force[None], PERIOD, CFG)[0] == pytest.approx(expected, rel=2e-3)


def test_nothing_is_felt_without_contact():
    assert felt_vibration(np.zeros((1, 1000)), PERIOD, CFG)[0] == 0.0


def test_reports_compare_the_measure_with_each_subjects_level():
    np.testing.assert_array_equal(
        annoyed(np.array([0.01, 0.03, 0.03]), 0.02, np.array([1.0, 1.0, 2.0])),
        [False, True, False],
    )


def test_bad_detector_values_are_errors():
    with pytest.raises(ScenarioError, match=r"annoyance\.level_n = -1"):
        AnnoyanceCfg(level_n=-1.0)
