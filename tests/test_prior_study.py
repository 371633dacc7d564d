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
    TOUCH_RANGES,
    Prior,
    PriorStudyCfg,
    inverse,
    load_prior_study,
    plan_prior_study,
    predictive,
    predictive_errors,
    shrink_range,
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
        ("[[prior]]\nname='t'\nkey='panel.touch_spread'\nlow=-0.1\nhigh=1\n",
         r"panel.touch_spread low = -0.1, high = 1.0, scale = False: a touch spread is a "
         r"factor in \[0, 1\]"),
        ("[[prior]]\nname='t'\nkey='panel.touch_spread'\nlow=0\nhigh=1.5\n",
         "a touch spread is a factor in"),
        ("[[prior]]\nname='t'\nkey='panel.touch_spread'\nlow=0\nhigh=1\nscale=true\n",
         "scale = True: a touch spread is a factor"),
        ("[[prior]]\nname='t'\nkey='panel.touch_spread'\nvalues=[0.0, 1.0]\n",
         "panel.touch_spread takes a uniform or loguniform prior, not a choice"),
        ("[abc]\nquantile = 0.3\n[[prior]]\nname='a'\nkey='panel.sensitivity_spread_db'\n"
         "low=1\nhigh=2\n", r"abc.quantile = 0.3: must be one of abc.quantiles = \[0.02"),
        ("[abc]\nquantiles = [0.0, 0.5]\nquantile = 0.5\n[[prior]]\nname='a'\n"
         "key='panel.sensitivity_spread_db'\nlow=1\nhigh=2\n",
         r"abc.quantiles = \[0.0, 0.5\]: give shares in \(0, 1\]"),
        ("[abc]\nscale = 'sd'\n[[prior]]\nname='a'\nkey='panel.sensitivity_spread_db'\n"
         "low=1\nhigh=2\n", "abc.scale = 'sd': choose from mad, paper"),
        ("[abc]\nbootstrap = 1\n[[prior]]\nname='a'\nkey='panel.sensitivity_spread_db'\n"
         "low=1\nhigh=2\n", r"abc.bootstrap = 1: must be in \[2, 10000\]"),
        ("[abc]\nquantil = 0.1\n[[prior]]\nname='a'\nkey='panel.sensitivity_spread_db'\n"
         "low=1\nhigh=2\n", "abc: unknown key 'quantil'; valid keys: quantiles, quantile"),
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
    # A scaled prior multiplies both ends of the base range, and the touch spread then
    # shrinks the scaled range towards its midpoint.
    factor = draws[0].values["walking speed factor"]
    spread = draws[0].values["touch spread"]
    base = load_experiment(sims[0].name)
    low, high = base.panel.slide_speed_m_per_s
    mid, half = (low + high) * factor / 2, (high - low) * factor / 2
    expected = (mid - spread * half, mid + spread * half)
    assert sims[0].panel.slide_speed_m_per_s == pytest.approx(expected)
    # The same file and seed plan the same draws.
    assert [d.values for d in plan_prior_study(study, SMALL_PANEL)[1]] == [d.values for d in draws]


def test_split_overrides_sends_the_studys_keys_to_the_study():
    own, rest = split_overrides(
        ["draws=4", "protocol.subjects=3", "accept.sem_within_factor=3", "abc.quantile=0.1"]
    )
    assert own == ["draws=4", "accept.sem_within_factor=3", "abc.quantile=0.1"]
    assert rest == ["protocol.subjects=3"]
    study = load_prior_study("prior", ["abc.quantile=0.1", "abc.scale=paper"])
    assert (study.abc_quantile, study.abc_scale) == (0.1, "paper")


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
    for name in ("prior.png", "prior_pairs.png", "posterior_pairs.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG"
    # Every percentile and count carries its Monte-Carlo error; the ABC its posterior.
    for key in ("ratio", "smoother_mean", "raw_sem", "smoother_sem"):
        entry = summary["predictive"][key]
        assert entry["paper_percentile_se_draws"] >= 0
        assert entry["paper_percentile_se_simulations"] >= 0
    inv = summary["inverse"]
    assert inv["means"]["accepted_se_draws"] >= 0 and len(inv["tolerance_scan"]) == 4
    post = inv["abc"]
    assert set(post["quantiles"]) == {"0.02", "0.05", "0.1"} and post["statement"]
    assert "touch spread" in post["quantiles"]["0.05"]["parameters"]
    assert "abc_distance" in lines[0].split(",")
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


def test_the_touch_spread_shrinks_every_hand_and_touch_range_towards_its_midpoint(tmp_path):
    text = "draws = 2\nsimulations = 2\nsampling = 'random'\n[[prior]]\nname = 'touch'\n"
    text += "key = 'panel.touch_spread'\nlow = 0.0\nhigh = 1.0\nsource = 'test'\n"
    study = load_prior_study(_study_file(tmp_path, text))
    sims, draws = plan_prior_study(study, SMALL_PANEL)
    base = load_experiment(PAPER_PROTOCOL, SMALL_PANEL).panel
    for sim, draw in zip(sims, draws, strict=True):
        f = draw.values["touch"]
        assert 0 < f < 1
        for key in TOUCH_RANGES:
            field = key.split(".")[1]
            (a, b), (x, y) = getattr(base, field), getattr(sim.panel, field)
            if key == "panel.arm_stiffness_n_per_m":  # log-uniform: in the log
                a, b, x, y = (math.log(v) for v in (a, b, x, y))
            assert (x + y) / 2 == pytest.approx((a + b) / 2)  # the midpoint is kept
            assert y - x == pytest.approx(f * (b - a))  # the width scaled by f
        # Nothing else of the panel moves.
        assert sim.panel.sensitivity_spread_db == base.sensitivity_spread_db
    # At 0 every subject touches alike: the arm's stiffness is the geometric midpoint.
    assert shrink_range((150.0, 600.0), 0.0, log=True) == pytest.approx((300.0, 300.0))
    assert shrink_range((0.1, 0.3), 0.0) == pytest.approx((0.2, 0.2))
    assert shrink_range((0.1, 0.3), 1.0) == pytest.approx((0.1, 0.3))


def test_the_bundled_prior_reaches_a_homogeneous_panel_and_both_grids():
    study = load_prior_study("prior")
    by = {p.name: p for p in study.priors}
    assert by["sensitivity spread [dB]"].low == 0.0
    assert by["touch variability"].low == 0.0 and by["touch variability"].level == "simulation"
    assert by["touch spread"].low == 0.0 and by["touch spread"].key == "panel.touch_spread"
    assert "step" in by["psychometric shape"].labels
    slope = by["slope below [dB/oct]"]
    assert (slope.low, slope.high) == (6.0, 12.0)
    grid = dict(zip(by["stiffness grid"].labels, by["stiffness grid"].options, strict=True))
    assert dict(grid["0.05 N/mm (25 values)"]) == {"protocol.stiffness_count": 25}
    assert grid["30 values (0.041 N/mm)"] == ()  # the experiment's own 30
    # Drawn: a Latin hypercube over 2 simulations gives each grid one, over 10 draws the
    # step its 20 % share (2); each draw's experiment has what was drawn.
    sims, draws = plan_prior_study(
        load_prior_study("prior", ["draws=10", "simulations=2"]), SMALL_PANEL
    )
    assert sorted(c.protocol.stiffness_count for c in sims) == [6, 25]  # 6: SMALL_PANEL's
    shapes = [d.cfg.panel.psychometric for d in draws]
    assert shapes == [d.values["psychometric shape"] for d in draws] and shapes.count("step") == 2
    for d in draws:
        assert d.cfg.panel.trial_variability == pytest.approx(d.values["touch variability"])


def _synthetic_rows(n: int, simulations: int, seed: int = 0):
    """Rows whose s.e.m.s grow with the drawn spread ``a`` (the paper's at a = 0.5),
    whose means sit at the paper's with noise."""
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n):
        a = float(rng.uniform(0.0, 4.0))
        noise = rng.normal(0, [0.01, 0.02, 0.05, 0.05])
        rows.append(_row(i, 0.525 + noise[0], 0.863 + noise[1],
                         0.008 * (1 + 2 * a) / 2 * math.exp(noise[2]),
                         0.010 * (1 + 2 * a) / 2 * math.exp(noise[3]), a=a)
                    | {"simulation": i % simulations})  # fmt: skip
    return rows


def _synthetic_study(draws: int):
    prior = Prior(name="a", distribution="uniform", key="panel.sensitivity_spread_db",
                  low=0.0, high=4.0)  # fmt: skip
    return PriorStudyCfg(priors=(prior,), draws=draws, simulations=4, bootstrap=100)


def test_the_abc_posterior_finds_the_spread_that_made_the_papers_sems():
    rows = _synthetic_rows(400, 4)
    out = inverse(_synthetic_study(400), rows)["abc"]
    assert set(out["quantiles"]) == {"0.02", "0.05", "0.1"}
    main = out["quantiles"]["0.05"]
    assert main["accepted"] == 20 and main["regressed"]
    a = main["parameters"]["a"]
    # The s.e.m.s are the paper's at a = 0.5 with 5 % noise: a is pinned to ~0.05.
    assert a["median"] == pytest.approx(0.5, abs=0.1)
    assert a["interval_90"][0] < 0.5 < a["interval_90"][1]
    assert a["share_of_prior"] < 0.2  # far narrower than the prior's 0-4
    assert 0 < a["median_se_draws"] < 0.1 and a["median_se_simulations"] > 0
    assert (
        "its subjects: a 0.4" in out["statement"]
        and "in the low end of its prior" in out["statement"]
    )


def test_the_monte_carlo_errors_exist_and_shrink_with_more_draws():
    errors = {}
    for n in (40, 640):
        rows = _synthetic_rows(n, 4, seed=n)
        study = _synthetic_study(n)
        pred = predictive_errors(rows, "smoother_mean", PAPER["smoother_mean"], study)
        inv = inverse(study, rows)
        scan = inv["tolerance_scan"][0]["means"]  # the tolerance halved
        errors[n] = (pred["paper_percentile_se_draws"], pred["median_se_draws"],
                     inv["means"]["share_se_draws"], scan["share_se_draws"])  # fmt: skip
        assert pred["paper_percentile_se_simulations"] is not None
        assert inv["means"]["accepted_se_simulations"] is not None
        assert [t["factor"] for t in inv["tolerance_scan"]] == [0.5, 1.0, 2.0, 4.0]
    # 16 times the draws: each error about 4 times smaller (at least 2 allowing MC error).
    for small, large in zip(errors[40], errors[640], strict=True):
        assert large < small / 2
