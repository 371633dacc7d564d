"""The prior study: priors, their joint draws, the shared simulations, the predictive
distribution and the inverse question."""

import json
import math

import numpy as np
import pytest
from small_panel import PAPER_PROTOCOL, SMALL_PANEL

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.studies.experiment.protocol import (
    load_experiment,
    measure_trials,
    plan_trials,
    reweighted,
    trial_scenario,
)
from mhi_mujoco.studies.prior.study import (
    PAPER,
    Prior,
    PriorStudyCfg,
    inverse,
    load_prior_study,
    plan_prior_study,
    predictive,
    split_overrides,
)

TINY = {"draws": 6, "simulations": 2}


def _study_file(tmp_path, text: str):
    path = tmp_path / "study.toml"
    path.write_text(f'experiment = "{PAPER_PROTOCOL}"\n' + text)
    return str(path)


def test_the_bundled_study_loads_and_sorts_its_priors_into_the_two_levels():
    study = load_prior_study("prior")
    levels = {p.name: p.level for p in study.priors}
    assert study.draws >= 200  # the minimum of joint draws
    # The weighting curve, spread and psychometric function are re-analysed; the touch,
    # the device and the protocol are simulated.
    assert levels["best frequency [Hz]"] == levels["psychometric width [dB]"] == "analysis"
    assert (
        levels["protocol"]
        == levels["device mount"]
        == levels["heading quantum [rad]"]
        == ("simulation")
    )
    assert all(p.source for p in study.priors)  # every prior names its source


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("draws = 4\n[[prior]]\nname='a'\nkey='panel.sensitivity_spread_db'\nlow=3\nhigh=1\n",
         "need finite low <= high"),
        ("[[prior]]\nname='a'\nkey='panel.sensitivity_spread_db'\ndistribution='gauss'\n"
         "low=1\nhigh=2\n", "distribution = 'gauss': choose from uniform, loguniform, choice"),
        ("[[prior]]\nname='a'\nkey='annoyance.best_frequency_hz'\ndistribution='loguniform'\n"
         "low=0\nhigh=2\n", "a log-uniform prior needs low > 0"),
        ("[[prior]]\nname='a'\nkey='panel.psychometric'\nvalues=['normal','weibull']\n"
         "weights=[0.5,0.6]\n", "sum to 1.1; they must sum to 1"),
        ("[[prior]]\nname='a'\nkey='panel.sensitivity_spread_db'\nlow=1\nhigh=2\nspread=3\n",
         "unknown key 'spread'"),
        ("drawz = 3\n[[prior]]\nname='a'\nkey='panel.sensitivity_spread_db'\nlow=1\nhigh=2\n",
         "unknown key 'drawz' in the prior study"),
        ("draws = 3\nsimulations = 4\n[[prior]]\nname='a'\nkey='panel.sensitivity_spread_db'\n"
         "low=1\nhigh=2\n", r"simulations = 4: must be in \[1, draws = 3\]"),
    ],
)  # fmt: skip
def test_a_bad_study_file_is_refused_with_the_field_named(tmp_path, text, message):
    with pytest.raises(ScenarioError, match=message):
        load_prior_study(_study_file(tmp_path, text))


def test_a_typo_in_a_drawn_key_is_refused_before_anything_runs(tmp_path):
    text = "draws = 2\nsimulations = 1\n[[prior]]\nname='a'\n"
    text += "key='panel.sensitivity_sprad_db'\nlow=1\nhigh=2\n"
    study = load_prior_study(_study_file(tmp_path, text))
    with pytest.raises(ScenarioError, match=r"simulation 0: unknown key 'panel\.sensitivity_sprad"):
        plan_prior_study(study)


def test_a_prior_maps_its_quantile_to_its_range():
    uniform = Prior(name="u", distribution="uniform", key="k", low=2.0, high=6.0)
    log = Prior(name="l", distribution="loguniform", key="k", low=1.0, high=100.0)
    choice = Prior(name="c", distribution="choice", key="k", options=((("k", 1),), (("k", 2),)),
                   labels=("one", "two"), weights=(0.25, 0.75))  # fmt: skip
    assert uniform.value(0.25) == pytest.approx(3.0)
    assert log.value(0.5) == pytest.approx(10.0)  # the geometric middle
    assert [choice.value(u) for u in (0.0, 0.2499, 0.25, 0.9999)] == [0, 0, 1, 1]


def test_draws_share_simulations_and_keep_a_discrete_priors_shares(tmp_path):
    study = load_prior_study("prior", ["draws=8", "simulations=4"])
    sims, draws = plan_prior_study(study, SMALL_PANEL)
    # A Latin hypercube over 4 simulations gives the 50/50 protocol prior exactly 2 each.
    assert sorted(c.name for c in sims) == ["paper_table2"] * 2 + ["paper_table2_taps"] * 2
    assert [d.simulation for d in draws] == [0, 1, 2, 3, 0, 1, 2, 3]
    for draw in draws:  # a draw keeps its simulation's trials: its simulated keys agree
        sim = sims[draw.simulation]
        assert draw.cfg.scenario == sim.scenario and draw.cfg.name == sim.name
        assert draw.cfg.panel.slide_speed_m_per_s == sim.panel.slide_speed_m_per_s
    # The analysis-level unknowns are drawn afresh for every draw.
    assert len({d.values["best frequency [Hz]"] for d in draws}) == len(draws)
    # A scaled prior multiplies both ends of the base range.
    factor = draws[0].values["walking speed factor"]
    base = load_experiment(sims[0].name)
    low, high = base.panel.slide_speed_m_per_s
    assert sims[0].panel.slide_speed_m_per_s == pytest.approx((low * factor, high * factor))
    # The same file and seed plan the same draws.
    assert [d.values for d in plan_prior_study(study, SMALL_PANEL)[1]] == [d.values for d in draws]


def test_split_overrides_sends_the_studys_keys_to_the_study():
    own, rest = split_overrides(["draws=4", "protocol.subjects=3", "accept.sem_within_factor=3"])
    assert own == ["draws=4", "accept.sem_within_factor=3"] and rest == ["protocol.subjects=3"]


@pytest.mark.slow
def test_reweighting_stored_force_with_the_simulated_curve_gives_the_simulated_measure():
    cfg = load_experiment(PAPER_PROTOCOL, SMALL_PANEL)
    subjects, trials = plan_trials(cfg)
    by = {s.index: s for s in subjects}
    measures = measure_trials(
        cfg, [trial_scenario(cfg, by[t.subject], t) for t in trials],
        keep_force=range(len(trials)),
    )  # fmt: skip
    same = reweighted(measures, cfg.annoyance)
    # The force is kept as float32: a relative 1e-6 of rounding.
    np.testing.assert_allclose(same.felt_vibration_n, measures.felt_vibration_n, rtol=1e-5)
    import dataclasses

    flatter = dataclasses.replace(cfg.annoyance, slope_below_db_per_octave=3.0)
    other = reweighted(measures, flatter).felt_vibration_n
    # A flatter curve below the best frequency weighs the 20-250 Hz ripple more.
    felt = measures.felt_vibration_n > 0
    assert np.all(other[felt] > measures.felt_vibration_n[felt])


def test_the_predictive_summary_is_numpys_percentiles_and_the_papers_rank():
    values = np.arange(1.0, 101.0)  # 1..100
    out = predictive(values, paper=25.0)
    assert out["median"] == pytest.approx(np.percentile(values, 50))
    assert out["interval_90"] == pytest.approx(list(np.percentile(values, [5, 95])))
    assert out["paper_percentile"] == pytest.approx(25.0)  # 25 of 100 draws at or below


def _row(draw, raw_mean, smoother_mean, raw_sem, smoother_sem, **values):
    return {"draw": draw, "raw_mean": raw_mean, "smoother_mean": smoother_mean,
            "raw_sem": raw_sem, "smoother_sem": smoother_sem,
            "ratio": smoother_mean / raw_mean, "a": values.get("a", 1.0)}  # fmt: skip


def test_the_inverse_question_accepts_exactly_the_draws_within_the_tolerances():
    prior = Prior(name="a", distribution="uniform", key="panel.sensitivity_spread_db",
                  low=0.0, high=10.0)  # fmt: skip
    study = PriorStudyCfg(priors=(prior,), draws=3, simulations=1)
    rows = [
        _row(0, 0.525, 0.863, 0.009, 0.012, a=1.0),  # the paper, near enough
        _row(1, 0.525, 0.870, 0.070, 0.080, a=5.0),  # the means, not the spread
        _row(2, 0.525, 0.700, 0.009, 0.012, a=9.0),  # the spread, not the means
    ]
    out = inverse(study, rows)
    assert out["means"]["draws"] == [0, 1] and out["joint"]["draws"] == [0]
    assert out["nearest"]["draw"] == 0
    assert out["means"]["region"]["a"]["accepted_range"] == [1.0, 5.0]
    assert "a plausible region reproduces all four numbers" in out["statement"]
    out = inverse(study, rows[1:])
    assert out["joint"]["accepted"] == 0
    assert "no region of these priors reproduces" in out["statement"]


@pytest.mark.slow
def test_a_small_study_writes_its_distribution_and_holds_its_own_median(tmp_path):
    from mhi_mujoco.cli import main

    out = tmp_path / "prior"
    args = ["sweep", "prior", "--out", str(out), "--set", "draws=6", "--set", "simulations=2"]
    for override in SMALL_PANEL:
        args += ["--set", override]
    assert main(args) == 0
    summary = json.loads((out / "prior.json").read_text())
    interval = summary["prediction_interval"]
    assert interval["low"] <= interval["median"] <= interval["high"]
    assert interval["method"].startswith("prior predictive")
    assert summary["draws"] == 6 and summary["simulations"] == 2
    assert summary["predictive"]["ratio"]["paper"] == pytest.approx(PAPER["ratio"])
    lines = (out / "prior.csv").read_text().splitlines()
    assert len(lines) == 1 + 6  # one row per draw
    for name in ("prior.png", "prior_pairs.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG"
    ratios = [r for r in (json.loads(json.dumps(summary))["convergence"]["ratio"]["median"])]
    assert all(math.isfinite(r) for r in ratios)


def test_a_study_without_both_conditions_is_refused_before_anything_runs():
    study = load_prior_study("prior", ["draws=2", "simulations=1"])
    with pytest.raises(ScenarioError, match="must include raw and smoother"):
        plan_prior_study(study, ['protocol.conditions=["raw","kalman"]'])


@pytest.mark.slow
def test_the_experiment_with_a_prior_study_takes_its_predictive_interval(tmp_path):
    from mhi_mujoco.cli import main

    text = "draws = 3\nsimulations = 1\n[[prior]]\nname = 'spread'\n"
    text += "key = 'panel.sensitivity_spread_db'\nlow = 2.0\nhigh = 6.0\nsource = 'test'\n"
    study = _study_file(tmp_path, text)
    out = tmp_path / "exp"
    args = ["experiment", "paper_table2", "--out", str(out), "--prior", study]
    for override in SMALL_PANEL:
        args += ["--set", override]
    assert main(args) == 0
    results = json.loads((out / "results.json").read_text())
    interval = results["prediction_interval"]
    assert interval["method"].startswith("prior predictive") and interval["draws"] == 3
    assert interval == results["prior"]["prediction_interval"]
    # The population model and the noise-free numbers stand beside the rule's.
    assert results["population"]["conditions"]["raw"]["mean_n_per_mm"] is not None
    assert results["noise_free"]["true_midpoints"]["ratio"] is not None
    for name in ("prior.json", "prior.csv", "prior.png", "prior_pairs.png", "results.json"):
        assert (out / name).is_file()
