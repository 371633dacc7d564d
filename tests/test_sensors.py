"""The sensor kind: the loop's own sensors made through the registry, and the
``[sensors]`` table's extra sensors, whose readings every estimator sees."""

from typing import ClassVar

import numpy as np
import pytest

from mhi_mujoco import plugins
from mhi_mujoco.core.errors import MhiError
from mhi_mujoco.loop.engine import simulate
from mhi_mujoco.loop.scenario import load_scenario, scenario_from_dict
from mhi_mujoco.sensing.base import BUILTIN_SENSORS, SENSORS


def test_the_loops_own_sensors_are_registered_built_ins():
    assert SENSORS.builtin() == BUILTIN_SENSORS
    assert plugins.registry("sensor") is SENSORS


@pytest.mark.parametrize(
    "table, message",
    [
        (
            {"extra": ["nope"]},
            r"sensors.extra\[0\] = 'nope': not a registered sensor; registered: encoders",
        ),
        ({"extra": ["odometry"]}, r"sensors.extra\[0\] = 'odometry': the loop has it already"),
        ({"exta": ["x"]}, r"unknown key 'sensors.exta'"),
    ],
)
def test_a_bad_sensors_table_is_a_one_line_error(table, message):
    with pytest.raises(MhiError, match=message) as caught:
        scenario_from_dict({"sensors": table})
    assert "\n" not in str(caught.value)


class _Clock(plugins.SensorBase):
    """A sensor whose reading is the tick it last sampled (every 3 ticks)."""

    def __init__(self, context):
        self.reading = np.zeros((len(context.seeds), 1))
        self.new = np.zeros(len(context.seeds), dtype=bool)

    def sense(self, tick, time_s, pose):
        if not plugins.sample_due(tick, 3, self.new):
            return False
        self.reading[:] = tick
        self.new[:] = True
        return True


class _Reader(plugins.EstimatorBase):
    """Raw odometry, recording what the clock sensor showed it each tick."""

    seen: ClassVar[list] = []

    def __init__(self, context):
        pass

    def reset(self, inputs):
        type(self).seen = []

    def update(self, inputs):
        clock = inputs.sensors["clock"]
        assert not clock.reading.flags.writeable  # read-only, as every input
        type(self).seen.append((float(clock.reading[0, 0]), bool(clock.new[0])))
        return inputs.odometry


def test_an_extra_sensor_is_sensed_every_tick_and_read_by_the_estimator():
    plugins.register("sensor", "clock", _Clock, replace=True)
    plugins.register("estimator", "clock_reader", _Reader, replace=True)
    try:
        scenario = load_scenario(
            "wall_press",
            ["duration_s=0.01", 'sensors.extra=["clock"]', "estimator.name=clock_reader"],
        )
        simulate([scenario, scenario.with_estimator("raw")])
        # sampled at ticks 0, 3, 6, 9: held in between, new on its own ticks only
        assert _Reader.seen == [(float(3 * (i // 3)), i % 3 == 0) for i in range(10)]
    finally:
        plugins.unregister("sensor", "clock")
        plugins.unregister("estimator", "clock_reader")
