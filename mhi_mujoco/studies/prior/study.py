"""Table 2 as a prediction: every unknown drawn from its prior, jointly.

A prior study gives each unknown of the Table-2 prediction a prior with its source (the
detector's weighting curve, the panel's spread and psychometric slope, the touch, the
device, the heading quantum, the protocol), draws them jointly, and runs a full Table-2
experiment per draw, re-calibrated on its own raw condition. What it writes is the
predictive distribution of what the paper measured (the ratio of the mean thresholds,
the smoothed mean, both s.e.m.s), where the paper's values fall in it, and (the inverse
question) which draws reproduce the paper's numbers.

The study is split by concept, and this module gathers the names its users (the CLI,
the tests) import:

- ``file``: the study file, its priors and their checks (``load_prior_study``);
- ``draws``: the plan (the joint draws, the simulations they share) and the run;
- ``predictive``: the predictive distribution of each number, with its Monte-Carlo errors;
- ``analysis``: the inverse question by a rejection rule and ``prior.json``;
- ``posterior`` and ``abc``: the ABC posterior and its maths;
- ``report``: the files and figures.
"""

from mhi_mujoco.studies.prior.analysis import PAPER, inverse, study_summary
from mhi_mujoco.studies.prior.draws import (
    TOUCH_RANGES,
    Draw,
    PriorStudyResult,
    plan_prior_study,
    run_prior_study,
    shrink_range,
    simulated_trials,
)
from mhi_mujoco.studies.prior.file import (
    Prior,
    PriorStudyCfg,
    load_prior_study,
    split_overrides,
)
from mhi_mujoco.studies.prior.predictive import predictive, predictive_errors

__all__ = [
    "PAPER",
    "TOUCH_RANGES",
    "Draw",
    "Prior",
    "PriorStudyCfg",
    "PriorStudyResult",
    "inverse",
    "load_prior_study",
    "plan_prior_study",
    "predictive",
    "predictive_errors",
    "run_prior_study",
    "shrink_range",
    "simulated_trials",
    "split_overrides",
    "study_summary",
]
