"""The device identification: exact on a model it can represent, within a few percent
of mhi-mujoco's own reference on a simulated hold (the pytest plug-in's ``mhi_trace``
runs it), and one-line errors for a bad log."""

import numpy as np
import pytest
from mhi_device_id import identify, read_log, reference, trace_series

from mhi_mujoco.plugins import ScenarioError


def test_a_mass_damper_spring_is_identified_exactly():
    # F = M ẍ + B ẋ + K x + c for a forced motion x (two sines) sampled at 1 kHz; a free
    # response of the same system would leave F constant and nothing to identify
    m, b, k, c = 0.6, 10.0, 300.0, -2.0
    t = np.arange(3000) * 1e-3
    x = 1e-3 * (np.sin(2 * np.pi * 3 * t) + 0.5 * np.sin(2 * np.pi * 17 * t + 1.0))
    v, a = np.gradient(x, 1e-3), np.gradient(np.gradient(x, 1e-3), 1e-3)
    force = m * a + b * v + k * x + c  # the same differences the fit takes: exact
    fit = identify(t, x, force)
    assert (fit.mass_kg, fit.damping_n_s_per_m, fit.stiffness_n_per_m) == pytest.approx(
        (m, b, k), rel=1e-9
    )
    assert fit.r2 == pytest.approx(1.0, abs=1e-12)


def test_a_simulated_hold_gives_the_models_mass_damping_and_stiffness(mhi_trace):
    trace = mhi_trace("wall_tap", ["estimator.name=raw"])
    fit = identify(*trace_series(trace, 0, "hold", 0.2))
    truth = reference(trace.scenarios[0])
    # measured: M +1.7 %, B -1.7 %, K +0.2 % (the Coulomb-free 1-DoF model of the hold)
    assert fit.mass_kg == pytest.approx(truth["mass_kg"], rel=0.05)
    assert fit.damping_n_s_per_m == pytest.approx(truth["damping_n_s_per_m"], rel=0.05)
    assert fit.stiffness_n_per_m == pytest.approx(truth["stiffness_n_per_m"], rel=0.02)
    assert fit.r2 > 0.95


@pytest.mark.parametrize(
    "text, message",
    [
        ("time_s,position_m\n0,0\n", "no column 'force_n'"),
        ("time_s,position_m,force_n\n0,x,1\n", "not a number"),
    ],
)
def test_a_bad_log_is_a_one_line_error(tmp_path, text, message):
    path = tmp_path / "log.csv"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=message):
        read_log(path)
