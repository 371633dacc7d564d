import pytest

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.sensing.timing import TimingCfg


def test_paper_rates_give_integer_step_counts():
    timing = TimingCfg(physics_timestep_s=0.0005, haptic_period_s=0.001, platform_period_s=0.01)
    assert timing.substeps_per_tick == 2
    assert timing.ticks_per_platform_tick == 10  # the paper's m
    assert timing.ticks(3.0) == 3000


def test_timestep_that_does_not_divide_the_haptic_period_quotes_both_numbers():
    with pytest.raises(
        ScenarioError,
        match=r"haptic_period_s = 0\.001 .*physics_timestep_s = "
        r"0\.0003",
    ):
        TimingCfg(physics_timestep_s=0.0003)


def test_platform_period_must_be_a_multiple_of_the_haptic_period():
    with pytest.raises(ScenarioError, match=r"platform_period_s = 0\.0105 is not an integer"):
        TimingCfg(platform_period_s=0.0105)


def test_timestep_longer_than_haptic_period_is_rejected():
    with pytest.raises(ScenarioError, match="not an integer multiple"):
        TimingCfg(physics_timestep_s=0.002)


@pytest.mark.parametrize("field", ["physics_timestep_s", "haptic_period_s", "platform_period_s"])
@pytest.mark.parametrize("value", [0.0, -0.001])
def test_non_positive_periods_are_rejected(field, value):
    with pytest.raises(ScenarioError, match=rf"timing\.{field} = .*must be > 0"):
        TimingCfg(**{field: value})
