"""The prior study file: its unknowns and their priors, the draws, the inverse's rules.

A prior study gives each unknown of the Table-2 prediction a prior with its source (the
detector's weighting curve, the panel's spread and psychometric slope, the touch, the
device, the heading quantum, the protocol); :mod:`mhi_mujoco.studies.prior.draws` draws
them jointly and runs a full Table-2 experiment per draw. A study file::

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
(``draws.TOUCH_RANGES``: hand mass, arm stiffness and damping, approach speed, press force,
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
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Annotated, Any, Literal, cast

import numpy as np

from mhi_mujoco.core.config import convert
from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.files import read_file
from mhi_mujoco.core.validation import Name, OneLine, check_fields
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
