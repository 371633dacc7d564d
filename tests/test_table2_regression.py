"""Table 2's headline numbers, pinned: the paper's protocol run whole (1,200 trials).

After a deliberate change of behaviour, regenerate the file and review its diff:

    MHI_UPDATE_REGRESSION=1 python -m pytest tests/test_table2_regression.py
"""

import json
import os
from pathlib import Path

import numpy as np
import pytest

from mhi_mujoco.studies.experiment.predictive import panel_predictive
from mhi_mujoco.studies.experiment.protocol import load_experiment, run_experiment
from mhi_mujoco.studies.experiment.summary import summarize_experiment

PINNED = Path(__file__).parent / "regression" / "table2.json"
# The headline protocol and the configuration that reproduces the paper (1,200 trials
# each, about a minute); the taps protocol's numbers are those of the Table 2 page's data
# file (docs/data/table2.json), which records the command.
PROTOCOLS = ("paper_table2", "paper_table2_matched")
PANELS = 100  # re-drawn panels of the headline protocol (the experiment's default is 200)
# Bit-for-bit on one machine; a little room for another CPU's floating point (and the
# population model's optimiser, which stops at a tolerance of its own).
RELATIVE_TOLERANCE = 1e-4


def headline(summary: dict) -> dict:
    """The numbers the README's Table-2 section quotes."""
    thresholds, population = summary["thresholds_n_per_mm"], summary["population"]
    out = {"ratio": summary["ratio"], "ratio_mle": summary["ratio_mle"],
           "level_n": summary["calibration"]["value"],
           "population_ratio": population["ratio"],
           "population_ratio_low": population["ratio_95"][0],
           "population_ratio_high": population["ratio_95"][1],
           "population_lapse": population["lapse"]["value"],
           "felt_ratio": summary["noise_free"]["felt_ratio_raw_over_smoother"]["median"],
           "true_ratio": summary["noise_free"]["true_midpoints"]["ratio"],
           "wilcoxon_p": summary["paired"]["p_value"]}  # fmt: skip
    for key in ("ratio", "population_ratio") if summary["panel_predictive"] else ():
        entry = summary["panel_predictive"]["quantities"][key]
        out |= {f"{key}_panels_{q}": entry[q] for q in ("median", "p5", "p95")}
    for condition in ("raw", "smoother"):
        entry = thresholds[condition]
        out |= {f"{condition}_mean": entry["mean"], f"{condition}_sem": entry["sem"],
                f"{condition}_mle_mean": entry["mle"]["mean"],
                f"{condition}_population_mean":
                    population["conditions"][condition]["mean_n_per_mm"]}  # fmt: skip
    return out


def _summary(result):
    panels = PANELS if result.cfg.name == "paper_table2" else 0  # the matched one: its means
    return summarize_experiment(result, predictive=panel_predictive(result, panels))


@pytest.fixture(scope="module")
def summaries():
    return {name: _summary(run_experiment(load_experiment(name))) for name in PROTOCOLS}


@pytest.mark.slow
def test_table2_headline_numbers_match_the_pinned_values(summaries):
    now = {name: headline(summaries[name]) for name in PROTOCOLS}
    if os.environ.get("MHI_UPDATE_REGRESSION"):
        PINNED.write_text(json.dumps(now, indent=2, sort_keys=True) + "\n")
        pytest.skip(f"regenerated {PINNED.name}")
    pinned = json.loads(PINNED.read_text())
    rows = [
        f"  {name:<18} {key:<28} pinned {pinned[name][key]!s:>22}  now {value!s:>22}"
        for name in PROTOCOLS
        for key, value in now[name].items()
        if key not in pinned.get(name, {})
        or not np.isclose(value, pinned[name][key], rtol=RELATIVE_TOLERANCE, atol=1e-12)
    ]
    assert not rows, "Table-2 numbers drifted:\n" + "\n".join(rows)


@pytest.mark.slow
def test_the_headline_comes_with_the_distribution_it_was_drawn_from(summaries):
    predictive = summaries["paper_table2"]["panel_predictive"]
    assert predictive["n_panels"] >= 100
    ratio = predictive["quantities"]["ratio"]
    assert ratio["run"] == summaries["paper_table2"]["ratio"]
    assert ratio["paper_percentile"] is not None
    # The run is one panel of the same model: its percentile is where its value falls
    # among the panels' (about the 2nd, below the 5 % point: a low draw, measured).
    assert (ratio["run_percentile"] < 5) == (ratio["run"] < ratio["p5"])
    assert ratio["p5"] < ratio["median"] < ratio["p95"]
    for key in ("raw_mean", "smoother_mean", "raw_sem", "smoother_sem", "ratio_mle",
                "population_ratio", "true_ratio"):  # fmt: skip
        entry = predictive["quantities"][key]
        assert entry["n_panels"] >= 100 and entry["p5"] <= entry["median"] <= entry["p95"]


@pytest.mark.slow
def test_the_matched_configuration_reproduces_all_four_of_the_papers_numbers(summaries):
    thresholds = summaries["paper_table2_matched"]["thresholds_n_per_mm"]
    paper = summaries["paper_table2_matched"]["paper"]
    for condition in ("raw", "smoother"):
        ours, theirs = thresholds[condition], paper[condition]
        assert abs(ours["mean"] / theirs["mean"] - 1) <= 0.03, condition
        assert 0.5 <= ours["sem"] / theirs["sem"] <= 2.0, condition
