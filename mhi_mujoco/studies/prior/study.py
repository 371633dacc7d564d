"""Table 2 as a prediction: every unknown drawn from its prior, jointly.

A prior study gives each unknown of the Table-2 prediction a prior with its source (the
detector's weighting curve, the panel's spread and psychometric slope, the touch, the
device, the heading quantum, the protocol), draws them jointly, and runs a full Table-2
experiment per draw, re-calibrated on its own raw condition. What it writes is the
predictive distribution of what the paper measured (the ratio of the mean thresholds,
the smoothed mean, both s.e.m.s), where the paper's values fall in it, and (the inverse
question) which draws reproduce the paper's numbers. A study file::

    experiment = "paper_table2"      # the base experiment every draw starts from
    draws = 240                      # full Table-2 experiments
    simulations = 12                 # distinct simulated sets of trials among them

    [[prior]]
    name = "best frequency"
    key = "annoyance.best_frequency_hz"   # an experiment key, as --set takes it
    distribution = "uniform"              # uniform, loguniform or choice
    low = 200.0
    high = 300.0
    source = "Verrillo 1963; Bolanowski et al. 1988"

    [[prior]]
    name = "protocol"
    key = "experiment"                    # the experiment file itself
    distribution = "choice"
    values = ["paper_table2", "paper_table2_taps"]

``scale = true`` makes a draw a factor on the base value (on both ends of a range such as
``panel.slide_speed_m_per_s``). A ``choice`` may list ``variants`` (tables of several keys
at once) instead of a ``key`` and ``values``; ``weights`` give its probabilities.

``key = "panel.touch_spread"`` is a key of the study's own (a uniform or log-uniform prior
on [0, 1], not scaled): a factor that shrinks each of the panel's hand and touch ranges
(``TOUCH_RANGES``: hand mass, arm stiffness and damping, approach speed, press force,
slide speed) towards its midpoint once every other prior has drawn them, the arm's
stiffness (drawn log-uniformly) towards its geometric midpoint: 1 leaves them as they
are, 0 makes every subject touch alike. With ``panel.trial_variability`` at 0 (each
touch as the subject's own), ``panel.sensitivity_spread_db`` at 0 and
``panel.psychometric = "step"``, the panel is homogeneous: its s.e.m.s are then scatter
around one threshold, as the paper's may be.

The inverse. ``[accept]`` is a rejection rule (means within a tolerance, s.e.m.s within a
factor; its counts are also given with both tolerances scaled by 0.5, 1, 2 and 4). ``[abc]``
is the ABC over all four numbers jointly (``posterior.py``, maths in ``abc.py``)::

    [abc]
    quantiles = [0.02, 0.05, 0.1]   # the closest shares of the draws accepted
    quantile = 0.05                  # the one for the MC errors, the figure and the words
    scale = "mad"                    # or "paper": each number's scale in the distance
    bootstrap = 200                  # resamples of every Monte-Carlo error

Every percentile, median and count the study reports carries its Monte-Carlo error: the
bootstrap over the draws (``*_se_draws``) and over the simulations they share
(``*_se_simulations``, the larger where a simulation-level unknown matters).

Sharing simulations. An unknown that only the analysis reads (the weighting curve, which
is applied to each trial's stored force series, ``experiment.protocol.reweighted``; the panel's
sensitivity spread, its psychometric function; the calibration) needs no new simulation.
The simulation-level unknowns are drawn ``simulations`` times (a Latin hypercube, so that a
discrete prior's shares are kept exactly), the analysis-level ones ``draws`` times (a
second Latin hypercube, independent of the first), and draw i re-analyses simulation
i mod ``simulations``. Each draw is thus a joint draw from the prior, with the
simulation-level unknowns represented by ``simulations`` points: the study reports how
much of the predictive spread lies between simulations and how its interval settles
with the number of draws, so that a reader can see whether either is too few.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from typing import Annotated, Any, Literal, cast

import numpy as np
from scipy.stats import qmc

from mhi_mujoco.core.config import convert
from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.files import read_file
from mhi_mujoco.core.validation import Name, OneLine, check_fields
from mhi_mujoco.perception.noise_free import felt_ratio, true_midpoints
from mhi_mujoco.perception.thresholds import ANNOYED_AT_LOWEST, NEVER_ANNOYED, mean_sem
from mhi_mujoco.studies.executors import Executor
from mhi_mujoco.studies.experiment.protocol import (
    PAPER_TABLE_2,
    ExperimentCfg,
    analyse,
    detector_measure,
    fit_population_of,
    load_experiment,
    measure_trials,
    plan_trials,
    reweighted,
    stored_force,
    trial_scenario,
)
from mhi_mujoco.studies.prior.abc import bootstrap_se
from mhi_mujoco.studies.prior.posterior import abc_posterior
from mhi_mujoco.studies.sweep.file import plain_data

Distribution = Literal["uniform", "loguniform", "choice"]
DISTRIBUTIONS = ("uniform", "loguniform", "choice")
Sampling = Literal["latin_hypercube", "random"]
SAMPLINGS = ("latin_hypercube", "random")

# Keys only the analysis reads: a prior on one of them re-analyses stored trials.
ANALYSIS_KEYS = frozenset(
    {
        "panel.sensitivity_spread_db",
        "panel.psychometric",
        "panel.psychometric_width_db",
        "annoyance.best_frequency_hz",
        "annoyance.slope_below_db_per_octave",
        "annoyance.slope_above_db_per_octave",
        "annoyance.floor_db",
        "annoyance.measure",
        "annoyance.level_n",
        "annoyance.calibrate_to_n_per_mm",
        "annoyance.calibrate_estimator",
        "annoyance.calibrate_tie",
        "protocol.threshold_rule",
        "protocol.panels",
    }
)
# A pseudo-key the study reads itself: a factor in [0, 1] that shrinks each of the panel's
# hand and touch ranges towards its midpoint (0: every subject touches alike; 1: the
# ranges as they are). The arm's stiffness, drawn log-uniformly, shrinks in its log.
TOUCH_SPREAD_KEY = "panel.touch_spread"
TOUCH_RANGES = (
    "panel.hand_mass_kg",
    "panel.arm_stiffness_n_per_m",
    "panel.arm_damping_n_s_per_m",
    "panel.approach_speed_m_per_s",
    "panel.press_force_n",
    "panel.slide_speed_m_per_s",
)
_LOG_RANGES = frozenset({"panel.arm_stiffness_n_per_m"})
# The paper's four numbers (Table 2) and the ratio of its means.
PAPER = {
    "raw_mean": PAPER_TABLE_2["raw"][0],
    "smoother_mean": PAPER_TABLE_2["smoother"][0],
    "raw_sem": PAPER_TABLE_2["raw"][1],
    "smoother_sem": PAPER_TABLE_2["smoother"][1],
    "ratio": PAPER_TABLE_2["smoother"][0] / PAPER_TABLE_2["raw"][0],
}
# What the predictive distribution is given of (columns of prior.csv).
QUANTITIES = {
    "ratio": "ratio of the mean thresholds, smoother / raw, by the paper's rule",
    "smoother_mean": "mean smoothed threshold, the rule [N/mm]",
    "raw_sem": "s.e.m. of the raw thresholds, the rule [N/mm]",
    "smoother_sem": "s.e.m. of the smoothed thresholds, the rule [N/mm]",
    "raw_mean": "mean raw threshold, the rule [N/mm] (calibrated)",
    "population_ratio": "ratio of the population model's mean tolerances",
    "felt_ratio": "felt vibration raw / smoother per trial, the median",
    "true_ratio": "ratio of the subjects' true 50 % points (means)",
}
_STUDY_KEYS = (
    "name",
    "description",
    "experiment",
    "draws",
    "simulations",
    "seed",
    "sampling",
    "prior",
    "accept",
    "abc",
)
_PRIOR_KEYS = (
    "name",
    "key",
    "distribution",
    "low",
    "high",
    "values",
    "variants",
    "labels",
    "weights",
    "scale",
    "source",
)
_ACCEPT_KEYS = ("mean_within_n_per_mm", "sem_within_factor")
_ABC_KEYS = ("quantiles", "quantile", "scale", "bootstrap")
AbcScale = Literal["mad", "paper"]
ABC_SCALES = ("mad", "paper")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Prior:
    """One unknown and its prior.

    Attributes:
      name: what it is, for the tables and figures.
      distribution: ``"uniform"``, ``"loguniform"`` or ``"choice"``.
      key: the experiment key drawn (``"experiment"``: the experiment file); empty for a
        choice of ``variants``.
      low, high: the range of a uniform or log-uniform prior.
      options: a choice's options, each a tuple of (dotted key, value) pairs.
      labels: a choice's label per option.
      weights: a choice's probabilities (they sum to 1).
      scale: the draw multiplies the base experiment's value of ``key``.
      source: where the prior comes from.
    """

    name: str
    distribution: Distribution
    key: str = ""
    low: float = math.nan
    high: float = math.nan
    options: tuple[tuple[tuple[str, Any], ...], ...] = ()
    labels: tuple[str, ...] = ()
    weights: tuple[float, ...] = ()
    scale: bool = False
    source: str = ""

    def __post_init__(self) -> None:
        where = f"prior {self.name!r}"
        if self.distribution not in DISTRIBUTIONS:
            raise ScenarioError(
                f"{where}: distribution = {self.distribution!r}: "
                f"choose from {', '.join(DISTRIBUTIONS)}"
            )
        if self.distribution == "choice":
            if any(k == TOUCH_SPREAD_KEY for o in self.options for k, _ in o):
                raise ScenarioError(
                    f"{where}: {TOUCH_SPREAD_KEY} takes a uniform or loguniform prior, not a choice"
                )
            if not self.options:
                raise ScenarioError(f"{where}: a choice needs values (with key) or variants")
            if len(self.weights) != len(self.options) or any(w < 0 for w in self.weights):
                raise ScenarioError(
                    f"{where}: weights = {list(self.weights)!r}: give one "
                    "non-negative weight per option"
                )
            if not math.isclose(sum(self.weights), 1.0, rel_tol=1e-9):
                raise ScenarioError(
                    f"{where}: weights = {list(self.weights)!r} sum to "
                    f"{sum(self.weights):g}; they must sum to 1"
                )
            return
        if not self.key:
            raise ScenarioError(f"{where}: a {self.distribution} prior needs a key")
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low <= self.high):
            raise ScenarioError(
                f"{where}: low = {self.low!r}, high = {self.high!r}: need finite low <= high"
            )
        if self.distribution == "loguniform" and self.low <= 0:
            raise ScenarioError(f"{where}: low = {self.low!r}: a log-uniform prior needs low > 0")
        if self.key == TOUCH_SPREAD_KEY and (self.scale or not 0 <= self.low <= self.high <= 1):
            raise ScenarioError(
                f"{where}: {TOUCH_SPREAD_KEY} low = {self.low!r}, high = {self.high!r}, "
                f"scale = {self.scale!r}: a touch spread is a factor in [0, 1], not scaled"
            )

    @property
    def keys(self) -> tuple[str, ...]:
        """The experiment keys this prior sets."""
        if self.key:
            return (self.key,)
        return tuple(dict.fromkeys(k for option in self.options for k, _ in option))

    @property
    def level(self) -> str:
        """``"analysis"`` when every key it sets is read only by the analysis, else
        ``"simulation"``."""
        return "analysis" if all(k in ANALYSIS_KEYS for k in self.keys) else "simulation"

    def value(self, u: float) -> float | int:
        """The prior's quantile at ``u`` in [0, 1): its value, or a choice's index."""
        if self.distribution == "uniform":
            return self.low + u * (self.high - self.low)
        if self.distribution == "loguniform":
            return math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        edges = np.cumsum(self.weights)
        return min(int(np.searchsorted(edges, u, side="right")), len(self.options) - 1)


@dataclasses.dataclass(frozen=True, kw_only=True)
class PriorStudyCfg:
    """A prior study (see the module docstring).

    Attributes:
      name: names the output folder.
      description: one line for ``mhi-mujoco list``.
      experiment: the base experiment (a bundled name or a file).
      priors: the unknowns.
      draws: full Table-2 experiments drawn.
      simulations: distinct simulations they share (at most ``draws``).
      seed: seeds both Latin hypercubes.
      sampling: ``"latin_hypercube"`` or ``"random"``.
      mean_within_n_per_mm: the inverse question's tolerance on each mean [N/mm].
      sem_within_factor: its tolerance on each s.e.m. (a factor either way).
      abc_quantiles: the shares of closest draws the ABC posterior is given at.
      abc_quantile: the one of them the posterior's Monte-Carlo error, the pair plot and
        the plain-words statement use.
      abc_scale: each summary's scale in the ABC distance: ``"mad"``, its prior-predictive
        median absolute deviation (at least the paper's sampling error), or ``"paper"``,
        the paper's own sampling error (the s.e.m. for a mean, 1/sqrt(2 (n - 1)) in the
        log for an s.e.m.).
      bootstrap: resamples of every Monte-Carlo error.
    """

    name: Annotated[str, Name()] = "prior"
    description: Annotated[str, OneLine()] = ""
    experiment: str = "paper_table2"
    priors: tuple[Prior, ...] = ()
    draws: int = 240
    simulations: int = 12
    seed: int = 0
    sampling: Sampling = "latin_hypercube"
    mean_within_n_per_mm: float = 0.0414
    sem_within_factor: float = 2.0
    abc_quantiles: tuple[float, ...] = (0.02, 0.05, 0.1)
    abc_quantile: float = 0.05
    abc_scale: AbcScale = "mad"
    bootstrap: int = 200

    def __post_init__(self) -> None:
        check_fields(self, "")
        if not self.priors:
            raise ScenarioError("the study draws nothing: give at least one [[prior]]")
        names = [p.name for p in self.priors]
        if len(set(names)) != len(names):
            raise ScenarioError("prior.name: each prior may appear once")
        keys = [k for p in self.priors for k in p.keys]
        if len(set(keys)) != len(keys):
            raise ScenarioError("[[prior]]: each key may be drawn by one prior only")
        if not 1 <= self.draws <= 100_000:
            raise ScenarioError(f"draws = {self.draws}: must be in [1, 100000]")
        if not 1 <= self.simulations <= self.draws:
            raise ScenarioError(
                f"simulations = {self.simulations}: must be in [1, draws = {self.draws}]"
            )
        if not 0 <= self.seed < 2**63:
            raise ScenarioError(f"seed = {self.seed}: must be in [0, 2**63)")
        if self.sampling not in SAMPLINGS:
            raise ScenarioError(f"sampling = {self.sampling!r}: choose from {', '.join(SAMPLINGS)}")
        if not self.mean_within_n_per_mm > 0:
            raise ScenarioError(
                f"accept.mean_within_n_per_mm = {self.mean_within_n_per_mm!r}: must be > 0"
            )
        if not self.sem_within_factor > 1:
            raise ScenarioError(
                f"accept.sem_within_factor = {self.sem_within_factor!r}: must be > 1"
            )
        self._check_abc()

    def _check_abc(self) -> None:
        if not self.abc_quantiles or not all(0 < q <= 1 for q in self.abc_quantiles):
            raise ScenarioError(
                f"abc.quantiles = {list(self.abc_quantiles)!r}: give shares in (0, 1]"
            )
        if self.abc_quantile not in self.abc_quantiles:
            raise ScenarioError(
                f"abc.quantile = {self.abc_quantile!r}: must be one of abc.quantiles = "
                f"{list(self.abc_quantiles)!r}"
            )
        if self.abc_scale not in ABC_SCALES:
            raise ScenarioError(
                f"abc.scale = {self.abc_scale!r}: choose from {', '.join(ABC_SCALES)}"
            )
        if not 2 <= self.bootstrap <= 10_000:
            raise ScenarioError(f"abc.bootstrap = {self.bootstrap}: must be in [2, 10000]")


def split_overrides(overrides: Sequence[str]) -> tuple[list[str], list[str]]:
    """``--set`` strings of the study's own keys (``draws=20``), and the rest, which apply
    to every experiment of it (``protocol.subjects=4``)."""
    own = [o for o in overrides if o.split("=", 1)[0].split(".", 1)[0].strip() in _STUDY_KEYS]
    return own, [o for o in overrides if o not in own]


def load_prior_study(name_or_path: str, overrides: Sequence[str] = ()) -> PriorStudyCfg:
    """Read and check a prior study file (see the module docstring).

    ``overrides``: ``--set`` strings of the study's own keys (``draws=20``; see
    ``split_overrides``).
    """
    path, data = read_file(name_or_path, "prior", overrides)
    for key in data:
        if key not in _STUDY_KEYS:
            raise ScenarioError(
                f"unknown key {key!r} in the prior study; valid keys: {', '.join(_STUDY_KEYS)}"
            )
    tables = data.get("prior", [])
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        raise ScenarioError("prior: must be a list of tables, written [[prior]]")
    accept = data.get("accept", {})
    if not isinstance(accept, dict):
        raise ScenarioError("accept: must be a table, written [accept]")
    for key in accept:
        if key not in _ACCEPT_KEYS:
            raise ScenarioError(
                f"accept: unknown key {key!r}; valid keys: {', '.join(_ACCEPT_KEYS)}"
            )
    abc = data.get("abc", {})
    if not isinstance(abc, dict):
        raise ScenarioError("abc: must be a table, written [abc]")
    for key in abc:
        if key not in _ABC_KEYS:
            raise ScenarioError(f"abc: unknown key {key!r}; valid keys: {', '.join(_ABC_KEYS)}")
    quantiles = abc.get("quantiles", [0.02, 0.05, 0.1])
    if not isinstance(quantiles, list):
        raise ScenarioError(f"abc.quantiles = {quantiles!r}: must be a list of shares")
    experiment = str(data.get("experiment", "paper_table2"))
    local = path.resolve().parent / experiment
    return PriorStudyCfg(
        name=str(data.get("name", path.stem)),
        description=str(data.get("description", "")),
        experiment=str(local) if local.is_file() else experiment,
        priors=tuple(_prior(t, i) for i, t in enumerate(tables)),
        draws=convert(int, data.get("draws", 240), "draws"),
        simulations=convert(int, data.get("simulations", 12), "simulations"),
        seed=convert(int, data.get("seed", 0), "seed"),
        # A name PriorStudyCfg checks (against SAMPLINGS).
        sampling=cast(Sampling, str(data.get("sampling", "latin_hypercube"))),
        mean_within_n_per_mm=convert(
            float, accept.get("mean_within_n_per_mm", 0.0414), "accept.mean_within_n_per_mm"
        ),
        sem_within_factor=convert(
            float, accept.get("sem_within_factor", 2.0), "accept.sem_within_factor"
        ),
        abc_quantiles=tuple(convert(float, q, "abc.quantiles") for q in quantiles),
        abc_quantile=convert(float, abc.get("quantile", 0.05), "abc.quantile"),
        # A name PriorStudyCfg checks (against ABC_SCALES).
        abc_scale=cast(AbcScale, str(abc.get("scale", "mad"))),
        bootstrap=convert(int, abc.get("bootstrap", 200), "abc.bootstrap"),
    )


def _prior(table: dict[str, Any], index: int) -> Prior:
    where = f"prior[{index}]"
    for key in table:
        if key not in _PRIOR_KEYS:
            raise ScenarioError(
                f"{where}: unknown key {key!r}; valid keys: {', '.join(_PRIOR_KEYS)}"
            )
    name = table.get("name")
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"{where}.name: missing; name the unknown")
    default = "choice" if "variants" in table or "values" in table else "uniform"
    distribution = table.get("distribution", default)
    options: tuple = ()
    labels: tuple = ()
    if distribution == "choice":
        if ("variants" in table) == ("values" in table):
            raise ScenarioError(
                f"prior {name!r}: a choice gives either key and values, or "
                "variants (a list of tables)"
            )
        if "values" in table:
            values = table["values"]
            if not isinstance(values, list) or not values or not isinstance(table.get("key"), str):
                raise ScenarioError(
                    f"prior {name!r}: key must be a dotted key and values a non-empty list"
                )
            options = tuple(((table["key"], v),) for v in values)
            labels = tuple(str(plain_data(v)) for v in values)
        else:
            variants = table["variants"]
            if not isinstance(variants, list) or not all(isinstance(v, dict) for v in variants):
                raise ScenarioError(f"prior {name!r}: variants must be a list of tables")
            options = tuple(tuple(v.items()) for v in variants)
            labels = tuple(
                ", ".join(f"{k}={plain_data(x)}" for k, x in o) or "none" for o in options
            )
        labels = tuple(table.get("labels", labels))
        if len(labels) != len(options):
            raise ScenarioError(
                f"prior {name!r}: {len(labels)} labels for {len(options)} "
                "options; give one label per option"
            )
        weights = tuple(float(w) for w in table.get("weights", [1 / len(options)] * len(options)))
        return Prior(
            name=name,
            distribution="choice",
            key=str(table.get("key", "")),
            options=options,
            labels=labels,
            weights=weights,
            source=str(table.get("source", "")),
        )
    low, high = (convert(float, table.get(b), f"prior {name!r}: {b}") for b in ("low", "high"))
    scale = convert(bool, table.get("scale", False), f"prior {name!r}: scale")
    return Prior(
        name=name,
        distribution=distribution,
        key=str(table.get("key", "")),
        low=low,
        high=high,
        scale=scale,
        source=str(table.get("source", "")),
    )


def unit_samples(count: int, dimensions: int, sampling: str, seed: Sequence[int]) -> np.ndarray:
    """``count`` points in [0, 1)^dimensions: a Latin hypercube or independent uniforms,
    (count, dimensions)."""
    rng = np.random.default_rng(list(seed))
    if dimensions == 0:
        return np.zeros((count, 0))
    if sampling == "latin_hypercube":
        return qmc.LatinHypercube(d=dimensions, rng=rng).random(count)
    return rng.random((count, dimensions))


@dataclasses.dataclass(frozen=True)
class Draw:
    """One joint draw: its simulation, what each prior gave, and its experiment."""

    index: int
    simulation: int
    values: dict[str, Any]  # prior name -> drawn value (a choice: its label)
    cfg: ExperimentCfg


def _base_value(data: dict[str, Any], key: str) -> Any:
    entry: Any = data
    for part in key.split("."):
        entry = entry[part]
    return entry


def _pairs(prior: Prior, u: float, base: dict[str, Any]) -> tuple[list[tuple[str, Any]], Any]:
    """The overrides a prior's draw ``u`` gives, and the value to report."""
    value = prior.value(u)
    if prior.distribution == "choice":
        index = int(value)  # a choice's value is its index
        return [(k, plain_data(v)) for k, v in prior.options[index]], prior.labels[index]
    if prior.scale:
        current = _base_value(base, prior.key)
        scaled = (
            [x * value for x in current] if isinstance(current, list | tuple) else current * value
        )
        return [(prior.key, scaled)], value
    return [(prior.key, value)], value


def shrink_range(
    interval: Sequence[float], factor: float, log: bool = False
) -> tuple[float, float]:
    """A range shrunk towards its midpoint by ``factor`` (0: the midpoint twice; 1: as
    it is); ``log``: towards its geometric midpoint, in the logarithm."""
    a, b = (math.log(x) for x in interval) if log else (float(x) for x in interval)
    mid = 0.5 * (a + b)
    low, high = mid + factor * (a - mid), mid + factor * (b - mid)
    return (math.exp(low), math.exp(high)) if log else (low, high)


def touch_spread_pairs(
    factor: float, pairs: Sequence[tuple[str, Any]], base: dict[str, Any]
) -> list[tuple[str, Any]]:
    """``pairs`` with each of the panel's hand and touch ranges (``TOUCH_RANGES``, as the
    other priors left them, else the base experiment's) shrunk by ``factor``."""
    current = dict(pairs)
    for key in TOUCH_RANGES:
        interval = current.get(key, _base_value(base, key))
        current[key] = list(shrink_range(interval, factor, key in _LOG_RANGES))
    return list(current.items())


def plan_prior_study(
    study: PriorStudyCfg, overrides: Sequence[str] = ()
) -> tuple[list[ExperimentCfg], list[Draw]]:
    """The simulated experiments and every draw, each loaded and checked before anything
    runs.

    Args:
      study: the study.
      overrides: ``--set`` strings applied to every experiment (before each draw's own).

    Returns:
      One configuration per simulation, and the draws (draw i re-analyses simulation
      i mod ``study.simulations``).
    """
    from mhi_mujoco.studies.experiment.protocol import resolved_dict

    sim_priors = [p for p in study.priors if p.level == "simulation"]
    analysis_priors = [p for p in study.priors if p.level == "analysis"]
    u_sim = unit_samples(study.simulations, len(sim_priors), study.sampling, (study.seed, 1))
    u_an = unit_samples(study.draws, len(analysis_priors), study.sampling, (study.seed, 2))

    def load(pairs: list[tuple[str, Any]], what: str) -> ExperimentCfg:
        experiment = dict(pairs).get("experiment", study.experiment)
        rest = [(k, v) for k, v in pairs if k != "experiment"]
        try:
            return load_experiment(str(experiment), overrides, rest, "[[prior]] ")
        except ScenarioError as error:
            raise ScenarioError(f"{what}: {error}") from None

    # A scaled prior scales the value of the experiment the draw's protocol chose.
    protocol = next((p for p in sim_priors if p.key == "experiment"), None)
    sims: list[tuple[list[tuple[str, Any]], dict[str, Any]]] = []
    for j in range(study.simulations):
        pairs: list[tuple[str, Any]] = []
        values: dict[str, Any] = {}
        if protocol is not None:
            chosen, label = _pairs(protocol, u_sim[j, sim_priors.index(protocol)], {})
            pairs += chosen
            values[protocol.name] = label
        base = resolved_dict(load(pairs, f"simulation {j}"))
        base_data = {
            "panel": base["panel"],
            "annoyance": base["annoyance"],
            "scenario": base["scenario"],
            "protocol": base["protocol"],
        }
        spread = None
        for d, prior in enumerate(sim_priors):
            if prior is protocol:
                continue
            chosen, label = _pairs(prior, u_sim[j, d], base_data)
            if prior.key == TOUCH_SPREAD_KEY:
                spread = label  # applied once every other range is drawn
            else:
                pairs += chosen
            values[prior.name] = label
        if spread is not None:
            pairs = touch_spread_pairs(spread, pairs, base_data)
        sims.append((pairs, values))
    sim_cfgs = [load(pairs, f"simulation {j}") for j, (pairs, _) in enumerate(sims)]
    for cfg in sim_cfgs:
        if not {"raw", "smoother"} <= set(cfg.protocol.conditions):
            raise ScenarioError(
                f"protocol.conditions = {list(cfg.protocol.conditions)!r} ({cfg.name}): a prior "
                "study predicts the smoother / raw ratio; the conditions must include raw "
                "and smoother"
            )

    draws = []
    for i in range(study.draws):
        j = i % study.simulations
        pairs, values = list(sims[j][0]), dict(sims[j][1])
        base = resolved_dict(sim_cfgs[j])
        for d, prior in enumerate(analysis_priors):
            chosen, label = _pairs(prior, u_an[i, d], base)
            pairs += chosen
            values[prior.name] = label
        draws.append(Draw(i, j, values, load(pairs, f"draw {i}")))
    return sim_cfgs, draws


def simulated_trials(sim_cfgs: Sequence[ExperimentCfg]) -> int:
    """Trials the study simulates."""
    return sum(
        c.protocol.subjects * c.protocol.stiffness_count * len(c.protocol.conditions)
        for c in sim_cfgs
    )


@dataclasses.dataclass(frozen=True)
class PriorStudyResult:
    study: PriorStudyCfg
    draws: list[Draw]
    rows: list[dict[str, Any]]  # one per draw (prior.csv)
    simulations: int
    simulated_trials: int
    wall_time_s: float  # simulating and analysing, all of it


def _rule(rows: list) -> tuple[float, float, int, int]:
    """Mean, s.e.m. and the counts censored below and above of one condition's rule
    thresholds."""
    mean, sem, _ = mean_sem([r.value for r in rows])
    below = sum(ANNOYED_AT_LOWEST in r.cases for r in rows)
    above = sum(NEVER_ANNOYED in r.cases for r in rows)
    return mean, sem, below, above


def draw_row(draw: Draw, result) -> dict[str, Any]:
    """One line of ``prior.csv``: what the draw was and what its experiment gave."""
    cfg = result.cfg
    grid = cfg.protocol.stiffness_grid()
    row: dict[str, Any] = {
        "draw": draw.index,
        "simulation": draw.simulation,
        "experiment": cfg.name,
        **draw.values,
    }
    raw = _rule(result.thresholds["raw"])
    smoother = _rule(result.thresholds["smoother"])
    row |= {
        "raw_mean": raw[0],
        "raw_sem": raw[1],
        "smoother_mean": smoother[0],
        "smoother_sem": smoother[1],
        "ratio": smoother[0] / raw[0] if raw[0] else math.nan,
        "raw_censored_below": raw[2],
        "smoother_censored_above": smoother[3],
        "level_n": result.level_n,
    }
    population = fit_population_of(result)
    row |= {
        "population_ratio": population.ratio,
        "population_ratio_low": population.ratio_low,
        "population_ratio_high": population.ratio_high,
        "population_raw_mean": population.mean_n_per_mm[0],
        "population_smoother_mean": population.mean_n_per_mm[1],
        "population_lapse": population.lapse,
    }
    measure = detector_measure(result.measures, cfg.annoyance.measure)
    felt = felt_ratio(result.trials, measure, len(result.subjects), len(grid))
    sensitivity = np.array([s.sensitivity for s in result.subjects])
    truth = true_midpoints(
        result.trials, measure, result.level_n, sensitivity, grid, ("raw", "smoother")
    )
    row["felt_ratio"] = felt["median"] if felt["median"] is not None else math.nan
    row["true_ratio"] = truth["ratio"] if truth["ratio"] is not None else math.nan
    row["failed_trials"] = len(result.measures.failures)
    return row


def run_prior_study(
    study: PriorStudyCfg,
    overrides: Sequence[str] = (),
    *,
    nthread: int = 0,
    progress: bool = False,
    on_step: Callable[[str], None] | None = None,
    executor: Executor | None = None,
) -> PriorStudyResult:
    """Simulate each simulation once, analyse every draw of it, and collect the rows.

    The force series of one simulation are held while its draws are analysed (about
    15 MB for 1,200 trials of 3 s), then dropped.
    """
    started = time.perf_counter()
    sim_cfgs, draws = plan_prior_study(study, overrides)
    rows: dict[int, dict[str, Any]] = {}
    for j, sim_cfg in enumerate(sim_cfgs):
        if on_step is not None:
            on_step(f"simulation {j + 1} of {len(sim_cfgs)}: {sim_cfg.name}")
        subjects, trials = plan_trials(sim_cfg)
        by_index = {s.index: s for s in subjects}
        scenarios = [trial_scenario(sim_cfg, by_index[t.subject], t) for t in trials]
        measures = measure_trials(
            sim_cfg,
            scenarios,
            nthread=nthread,
            progress=progress,
            keep_force=range(len(trials)),
            executor=executor,
        )
        force = stored_force(measures)  # once: every draw of the simulation re-weights it
        for draw in draws[j :: study.simulations]:
            measured = reweighted(measures, draw.cfg.annoyance, force)
            result = analyse(draw.cfg, trials, measured, other_detectors=False)
            rows[draw.index] = draw_row(draw, result)
        if on_step is not None:
            done = len(rows)
            on_step(f"  {done} of {len(draws)} draws analysed")
    ordered = [rows[i] for i in range(len(draws))]
    return PriorStudyResult(
        study,
        draws,
        ordered,
        len(sim_cfgs),
        simulated_trials(sim_cfgs),
        time.perf_counter() - started,
    )


def _finite(values: Sequence[float]) -> np.ndarray:
    v = np.asarray([np.nan if x is None else x for x in values], dtype=float)
    return v[np.isfinite(v)]


def predictive(values: Sequence[float], paper: float | None = None) -> dict[str, Any]:
    """Median, 50 % and 90 % central intervals of a predictive sample, and where the
    paper's value falls in it (the share of draws at or below it)."""
    v = _finite(values)
    if v.size == 0:
        return {
            "n": 0,
            "median": None,
            "interval_50": None,
            "interval_90": None,
            "paper": paper,
            "paper_percentile": None,
        }
    p5, p25, p50, p75, p95 = np.percentile(v, [5, 25, 50, 75, 95])
    out = {
        "n": int(v.size),
        "median": float(p50),
        "interval_50": [float(p25), float(p75)],
        "interval_90": [float(p5), float(p95)],
        "mean": float(v.mean()),
        "sd": float(v.std(ddof=1)) if v.size > 1 else None,
        "paper": paper,
        "paper_percentile": None if paper is None else float(100 * np.mean(v <= paper)),
    }
    return out


def predictive_errors(
    rows: Sequence[dict[str, Any]], key: str, paper: float | None, study: PriorStudyCfg
) -> dict[str, Any]:
    """The Monte-Carlo s.e. of the predictive median and of the paper's percentile, by
    bootstrap over the draws and over the simulations they share (the larger is the
    honest one where the simulation-level unknowns matter)."""
    values = np.array([np.nan if r[key] is None else r[key] for r in rows], dtype=float)
    groups = np.array([r.get("simulation", r["draw"]) for r in rows])
    keep = np.isfinite(values)
    values, groups = values[keep], groups[keep]
    out: dict[str, Any] = {}
    if values.size < 2:
        for what in ("median", "paper_percentile"):
            out |= {f"{what}_se_draws": None, f"{what}_se_simulations": None}
        return out

    def statistic(idx: np.ndarray) -> np.ndarray:
        v = values[idx]
        rank = 100 * np.mean(v <= paper) if paper is not None else np.nan
        return np.array([np.median(v), rank])

    for name, by in (("draws", None), ("simulations", groups)):
        se = bootstrap_se(
            statistic, values.size, groups=by, resamples=study.bootstrap, seed=study.seed
        )
        out[f"median_se_{name}"] = float(se[0])
        out[f"paper_percentile_se_{name}"] = None if paper is None else float(se[1])
    return out


def convergence(values: Sequence[float], steps: int = 8) -> dict[str, list]:
    """The median and the 90 % interval's ends over the first n draws, for n doubling
    up to all of them (how settled the interval is)."""
    v = np.asarray(values, dtype=float)
    counts = sorted({max(2, round(len(v) / 2**k)) for k in range(steps)} | {len(v)})
    out: dict[str, list] = {"draws": [], "median": [], "p5": [], "p95": []}
    for n in counts:
        head = v[:n][np.isfinite(v[:n])]
        if head.size < 2:
            continue
        p5, p50, p95 = np.percentile(head, [5, 50, 95])
        out["draws"].append(int(n))
        out["median"].append(float(p50))
        out["p5"].append(float(p5))
        out["p95"].append(float(p95))
    return out


def between_simulations(rows: Sequence[dict[str, Any]], key: str = "ratio") -> dict[str, Any]:
    """How much of the spread of ``key`` lies between the simulations: the standard
    deviation of the simulations' means and the pooled one within them."""
    groups: dict[int, list[float]] = {}
    for row in rows:
        if math.isfinite(row[key]):
            groups.setdefault(row["simulation"], []).append(row[key])
    means = np.array([np.mean(g) for g in groups.values()])
    within = [np.var(g, ddof=1) for g in groups.values() if len(g) > 1]
    return {
        "quantity": key,
        "sd_between_simulation_means": float(means.std(ddof=1)) if means.size > 1 else None,
        "sd_within_simulations": float(math.sqrt(np.mean(within))) if within else None,
        "simulations": len(groups),
    }


def inverse(study: PriorStudyCfg, rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Which draws reproduce the paper (approximate-Bayesian rejection on its numbers).

    Two questions, each a rejection rule on the paper's four Table-2 numbers:

    - ``means``: both mean thresholds within ``mean_within_n_per_mm`` of the paper's
      (by default one grid step, 0.041 N/mm): the draws whose prediction of the ratio
      matches;
    - ``joint``: that, and both s.e.m.s within a factor ``sem_within_factor`` of the
      paper's (0.008 and 0.010 N/mm): the draws that reproduce the paper's panel too.

    For each, the accepted draws' share and the range of each prior among them (the
    region of the unknowns that reproduces the paper), and the draw nearest the paper
    in all four numbers (the largest of the four relative misses, the means' misses
    in units of the tolerance and the s.e.m.s' as log-factors over log(factor)).
    """
    tol, factor = study.mean_within_n_per_mm, study.sem_within_factor

    def log_miss(sem: float, paper: float) -> float:
        # An s.e.m. of 0 (every subject at one threshold) is a draw, infinitely far.
        return abs(math.log(sem / paper)) / math.log(factor) if sem > 0 else math.inf

    def misses(row: dict[str, Any]) -> np.ndarray:
        return np.array(
            [
                abs(row["raw_mean"] - PAPER["raw_mean"]) / tol,
                abs(row["smoother_mean"] - PAPER["smoother_mean"]) / tol,
                log_miss(row["raw_sem"], PAPER["raw_sem"]),
                log_miss(row["smoother_sem"], PAPER["smoother_sem"]),
            ]
        )

    usable = [
        r
        for r in rows
        if all(math.isfinite(r[k]) and r[k] > 0 for k in ("raw_mean", "smoother_mean"))
        and all(math.isfinite(r[k]) and r[k] >= 0 for k in ("raw_sem", "smoother_sem"))
    ]
    miss = np.array([misses(r) for r in usable]).reshape(-1, 4)
    means_ok = np.all(miss[:, :2] <= 1.0, axis=1)
    joint_ok = np.all(miss <= 1.0, axis=1)
    groups = np.array([r.get("simulation", r["draw"]) for r in usable])
    out: dict[str, Any] = {
        "paper": {k: PAPER[k] for k in ("raw_mean", "smoother_mean", "raw_sem", "smoother_sem")},
        "mean_within_n_per_mm": tol,
        "sem_within_factor": factor,
        "draws": len(usable),
    }
    for name, ok in (("means", means_ok), ("joint", joint_ok)):
        accepted = [r for r, a in zip(usable, ok, strict=True) if a]
        out[name] = {
            "accepted": len(accepted),
            "share": len(accepted) / len(usable) if usable else None,
            "draws": [r["draw"] for r in accepted],
            "region": _region(study, accepted, rows),
            **count_errors(ok, groups, study),
        }
    out["tolerance_scan"] = tolerance_scan(miss, groups, study)
    if usable:
        worst = miss.max(axis=1)
        nearest = usable[int(np.argmin(worst))]
        out["nearest"] = {
            "draw": nearest["draw"],
            "largest_miss_in_tolerances": float(worst.min()),
            "values": {
                k: nearest[k]
                for k in ("raw_mean", "smoother_mean", "raw_sem", "smoother_sem", "ratio")
            },
            "priors": {p.name: nearest[p.name] for p in study.priors},
        }
        out["smallest_sem"] = {
            "raw": float(min(r["raw_sem"] for r in usable)),
            "smoother": float(min(r["smoother_sem"] for r in usable)),
        }
    out["statement"] = inverse_statement(out)
    out["abc"] = abc_posterior(study, rows, PAPER)
    return out


def count_errors(ok: np.ndarray, groups: np.ndarray, study: PriorStudyCfg) -> dict[str, Any]:
    """The Monte-Carlo s.e. of an accepted count (and its share) by bootstrap over the
    draws and over the simulations they share."""
    n = len(ok)
    if n == 0:
        return {"accepted_se_draws": None, "accepted_se_simulations": None}

    def share(idx: np.ndarray) -> float:
        return float(np.mean(ok[idx]))

    by = {
        "draws": bootstrap_se(share, n, resamples=study.bootstrap, seed=study.seed),
        "simulations": bootstrap_se(
            share, n, groups=groups, resamples=study.bootstrap, seed=study.seed
        ),
    }
    return {
        **{f"accepted_se_{k}": float(v * n) for k, v in by.items()},
        **{f"share_se_{k}": float(v) for k, v in by.items()},
    }


# The rejection rule's tolerances scaled by these factors (the s.e.m. factor's log).
TOLERANCE_FACTORS = (0.5, 1.0, 2.0, 4.0)


def tolerance_scan(miss: np.ndarray, groups: np.ndarray, study: PriorStudyCfg) -> list[dict]:
    """The rejection rule's accepted counts, with their Monte-Carlo s.e., as both
    tolerances are scaled (the means' by a factor f, the s.e.m.s' factor to its f-th
    power); ``miss`` is in units of the tolerances, (n, 4)."""
    scan = []
    for f in TOLERANCE_FACTORS:
        means_ok = np.all(miss[:, :2] <= f, axis=1)
        joint_ok = np.all(miss <= f, axis=1)
        scan.append(
            {
                "factor": f,
                "mean_within_n_per_mm": study.mean_within_n_per_mm * f,
                "sem_within_factor": study.sem_within_factor**f,
                "means": {"accepted": int(means_ok.sum()), **count_errors(means_ok, groups, study)},
                "joint": {"accepted": int(joint_ok.sum()), **count_errors(joint_ok, groups, study)},
            }
        )
    return scan


def _region(study: PriorStudyCfg, accepted: Sequence[dict], rows: Sequence[dict]) -> dict:
    """Each prior's values among the accepted draws against all draws: a numeric prior's
    median and range, a choice's share per option."""
    region: dict[str, Any] = {}
    for prior in study.priors:
        if prior.distribution == "choice":
            region[prior.name] = {
                label: {
                    "accepted": sum(r[prior.name] == label for r in accepted),
                    "all": sum(r[prior.name] == label for r in rows),
                }
                for label in prior.labels
            }
            continue
        values = np.array([r[prior.name] for r in accepted], dtype=float)
        region[prior.name] = {
            "prior": [prior.low, prior.high],
            "accepted_median": float(np.median(values)) if values.size else None,
            "accepted_range": [float(values.min()), float(values.max())] if values.size else None,
        }
    return region


def _count_error(entry: dict[str, Any]) -> str:
    """`` (± s.e.)`` of an accepted count: the larger of its two bootstraps."""
    found = [entry.get(f"accepted_se_{k}") for k in ("draws", "simulations")]
    errors = [float(e) for e in found if e is not None and math.isfinite(e)]
    return f" (± {max(errors):.1f})" if errors else ""


def inverse_statement(inv: dict[str, Any]) -> str:
    """The inverse result in plain words, from its numbers."""
    n = inv["draws"]
    means, joint = inv["means"], inv["joint"]
    parts = [
        f"{means['accepted']}{_count_error(means)} of {n} draws put both means within "
        f"{inv['mean_within_n_per_mm']:.3f} N/mm of the paper's"
    ]
    if joint["accepted"]:
        parts.append(
            f"{joint['accepted']}{_count_error(joint)} of them also reproduce both s.e.m.s "
            f"within a factor "
            f"{inv['sem_within_factor']:g}: a plausible region reproduces all four numbers"
        )
    elif _reaches_below(inv.get("smallest_sem", {}), inv["paper"]):
        small = inv["smallest_sem"]
        parts.append(
            f"none also reproduces both s.e.m.s within a factor {inv['sem_within_factor']:g}, "
            f"though each condition's s.e.m. reaches below the paper's in some draw (down to "
            f"{small['raw']:.3f} and {small['smoother']:.3f} N/mm against "
            f"{inv['paper']['raw_sem']:.3f} and {inv['paper']['smoother_sem']:.3f}): these "
            "priors hold panels as alike as the paper's, but not with its means; see the ABC "
            "posterior"
        )
    else:
        small = inv.get("smallest_sem", {})
        parts.append(
            f"none also reproduces both s.e.m.s within a factor {inv['sem_within_factor']:g} "
            f"(the smallest s.e.m.s drawn are {small.get('raw', math.nan):.3f} and "
            f"{small.get('smoother', math.nan):.3f} N/mm against the paper's "
            f"{inv['paper']['raw_sem']:.3f} and {inv['paper']['smoother_sem']:.3f}): "
            "no region of these priors reproduces the paper's four numbers jointly; its panel "
            "was more alike, or its procedure other, than these priors allow"
        )
    return "; ".join(parts)


def _reaches_below(small: dict[str, float], paper: dict[str, float]) -> bool:
    return bool(small) and (
        small["raw"] <= paper["raw_sem"] and small["smoother"] <= paper["smoother_sem"]
    )


def study_summary(result: PriorStudyResult) -> dict[str, Any]:
    """``prior.json``."""
    study, rows = result.study, result.rows
    column = {k: [r[k] for r in rows] for k in QUANTITIES}
    distribution = {
        k: {
            "what": what,
            **predictive(column[k], PAPER.get(k)),
            **predictive_errors(rows, k, PAPER.get(k), study),
        }
        for k, what in QUANTITIES.items()
    }
    ratio = distribution["ratio"]
    interval = {
        "quantity": QUANTITIES["ratio"],
        "method": (
            f"prior predictive: the 5-95 % central interval of the ratio over {len(rows)} "
            f"joint draws of every unknown from its prior ({study.sampling.replace('_', ' ')}, "
            f"{result.simulations} simulations shared by the draws), each a full Table-2 "
            "experiment re-calibrated on its own raw condition"
        ),
        "median": ratio["median"],
        "low": ratio["interval_90"][0] if ratio["interval_90"] else None,
        "high": ratio["interval_90"][1] if ratio["interval_90"] else None,
        "interval_50": ratio["interval_50"],
        "paper": PAPER["ratio"],
        "paper_percentile": ratio["paper_percentile"],
        "paper_percentile_se_draws": ratio["paper_percentile_se_draws"],
        "paper_percentile_se_simulations": ratio["paper_percentile_se_simulations"],
        "contains_paper": (
            ratio["interval_90"][0] <= PAPER["ratio"] <= ratio["interval_90"][1]
            if ratio["interval_90"]
            else None
        ),
        "draws": len(rows),
        "simulations": result.simulations,
    }
    return {
        "study": study.name,
        "experiment": study.experiment,
        "draws": len(rows),
        "simulations": result.simulations,
        "simulated_trials": result.simulated_trials,
        "wall_time_s": result.wall_time_s,
        "priors": [_prior_dict(p) for p in study.priors],
        "predictive": distribution,
        "prediction_interval": interval,
        "convergence": {k: convergence(column[k]) for k in ("ratio", "smoother_mean")},
        "between_simulations": between_simulations(rows),
        "inverse": inverse(study, rows),
        "failed_trials": int(sum(r["failed_trials"] for r in rows)),
    }


def _prior_dict(prior: Prior) -> dict[str, Any]:
    out: dict[str, Any] = {
        "name": prior.name,
        "distribution": prior.distribution,
        "level": prior.level,
        "source": prior.source,
    }
    if prior.distribution == "choice":
        out |= {
            "options": {
                label: {k: plain_data(v) for k, v in o}
                for label, o in zip(prior.labels, prior.options, strict=True)
            },
            "weights": list(prior.weights),
        }
    else:
        out |= {"key": prior.key, "low": prior.low, "high": prior.high, "scale": prior.scale}
    return copy.deepcopy(out)


def csv_columns(study: PriorStudyCfg) -> list[str]:
    """The columns of ``prior.csv``."""
    return [
        "draw",
        "simulation",
        "experiment",
        *[p.name for p in study.priors],
        "raw_mean",
        "raw_sem",
        "smoother_mean",
        "smoother_sem",
        "ratio",
        "raw_censored_below",
        "smoother_censored_above",
        "level_n",
        "population_ratio",
        "population_ratio_low",
        "population_ratio_high",
        "population_raw_mean",
        "population_smoother_mean",
        "population_lapse",
        "felt_ratio",
        "true_ratio",
        "failed_trials",
    ]


def output_names() -> tuple[str, ...]:
    return ("prior.json", "prior.csv", "prior.png", "prior_pairs.png", "posterior_pairs.png")
