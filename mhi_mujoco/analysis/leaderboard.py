"""The estimator leaderboard: one row per trial, ranking estimators side by side.

Every estimator trades one thing for another: the smoother removes the odometry's
step edges (less felt vibration) at the price of delay (more estimation error while
the platform moves). A row puts the two sides together, the metrics of
:func:`metrics.summarize`, the detector's felt vibration of
:func:`annoyance.felt_vibration` and the estimate's lag behind the true pose, and
:func:`pareto_front` picks the estimators no other one beats on both felt vibration
and estimation error. The ``oracle`` reads the true pose: its row is a bound that no
real estimator can reach, shown but never ranked.

:func:`trial_metrics` gives every trial's metrics with the two headline numbers (and
any registered measures) as :class:`~mhi_mujoco.analysis.results.TrialMetrics`;
:func:`summarize` gives the same as dicts (``mhi_mujoco.summarize``).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from mhi_mujoco.analysis.results import HEADLINE_KEYS, Row, TrialMetrics, Value, leaderboard_row
from mhi_mujoco.core.errors import MhiError
from mhi_mujoco.core.tables import csv_cell
from mhi_mujoco.loop.metrics import METRIC_NAMES
from mhi_mujoco.loop.metrics import summarize as metric_rows
from mhi_mujoco.loop.trace import Trace
from mhi_mujoco.perception.annoyance import AnnoyanceCfg, felt_vibration
from mhi_mujoco.perception.base import check_measures
from mhi_mujoco.signals.contact import force_magnitude

# The console table: header, row key, scale from SI to the shown unit, and format.
_COLUMNS: tuple[tuple[str, str, float, str], ...] = (
    ("K", "gain_K", 1.0, "{:.3f}"),
    ("felt vib. [mN]", "felt_vibration_n", 1e3, "{:.2f}"),
    ("vib. 20–500 Hz [mN]", "vibration_rms_n", 1e3, "{:.2f}"),
    ("force jump [N]", "force_jump_max_n", 1.0, "{:.3f}"),
    ("err. max [mm]", "estimate_error_max_m", 1e3, "{:.3f}"),
    ("err. rms [mm]", "estimate_error_rms_m", 1e3, "{:.3f}"),
    ("lag [ms]", "lag_s", 1e3, "{:.2f}"),
)
_ORACLE_LABEL = "oracle (bound)"


# The lag search's reach [s]: five odometry periods of the paper's TM either way.
MAX_LAG_S = 0.05
# A lag is reported only where the cost at the best lag is at most (1 − MIN_DEPTH) of the
# worst lag's in reach: elsewhere an offset (drift, slip) sets the minimum, not a delay.
MIN_DEPTH = 0.5


def estimate_lag(
    estimate: np.ndarray, truth: np.ndarray, period_s: float, max_lag_s: float = MAX_LAG_S
) -> np.ndarray:
    """Delay of the estimated platform position behind the true one, per trial, (n,) [s].

    For every whole tick lag L in [−max_lag_s, +max_lag_s] the cost is the mean, over
    the ticks where both overlap, of |p̂(t) − p(t − L)|², p = (x, y) (the heading is
    left out: its unit is not the position's). Since |a − b|² = |a|² + |b|² − 2 a·b,
    and the two signals keep (nearly) the same energy over every overlap, minimising
    the cost is maximising the cross-correlation of p̂ and p; the difference form is
    kept because it is exact where the two nearly coincide (no cancellation of large
    terms). The integer minimum is refined below a tick by the vertex of the parabola
    through it and its two neighbours: a pure delay of a ramp makes the cost exactly
    that parabola.

    Args:
      estimate: estimated platform poses (x, y, yaw), (n, T, 3) [m, m, rad].
      truth: true platform poses, (n, T, 3) [m, m, rad].
      period_s: tick period [s].
      max_lag_s: largest delay searched, either way [s].

    Returns:
      The lag per trial [s], positive when the estimate is late. A minimum at the
      edge of the search reads as ±max_lag_s (the lag is at least that). NaN for a
      trial whose data hold a NaN or Inf (a failed trial), whose true position never
      moves (no delay to see), or where the cost has no valley: the best lag's cost is
      more than (1 − :data:`MIN_DEPTH`) of the worst lag's in reach (an offset along
      the motion, drift or slip, would otherwise read as a lag, even a negative one).

    Raises:
      MhiError: the arrays are not both (n, T, 3), or the search spans less than a tick.
    """
    est = np.asarray(estimate, dtype=np.float64)[..., :2]  # (n, T, 2)
    true = np.asarray(truth, dtype=np.float64)[..., :2]  # (n, T, 2)
    if est.ndim != 3 or est.shape != true.shape:
        raise MhiError(
            f"estimate_lag: estimate {np.shape(estimate)} and truth {np.shape(truth)}; "
            "give both as (n, T, 3)"
        )
    nticks = est.shape[1]
    if max_lag_s < period_s or nticks < 4:
        raise MhiError(
            f"estimate_lag: max_lag_s = {max_lag_s} s over {nticks} ticks of "
            f"{period_s} s; search at least one tick over at least 4 ticks"
        )
    max_lag = lag_ticks(nticks, period_s, max_lag_s)
    broken = ~(np.all(np.isfinite(est), axis=(1, 2)) & np.all(np.isfinite(true), axis=(1, 2)))
    est = np.where(broken[:, None, None], 0.0, est)  # computed, then replaced by NaN
    true = np.where(broken[:, None, None], 0.0, true)
    undefined = broken | (np.ptp(true, axis=1).max(axis=1) == 0.0)

    lags = np.arange(-max_lag, max_lag + 1)
    cost = np.empty((est.shape[0], lags.size))  # (n, 2 max_lag + 1)
    for j, lag in enumerate(lags):  # one pass per lag; every trial at once
        if lag >= 0:
            diff = est[:, lag:] - true[:, : nticks - lag]
        else:
            diff = est[:, : nticks + lag] - true[:, -lag:]
        cost[:, j] = np.einsum("ntk,ntk->n", diff, diff) / diff.shape[1]
    return lag_of_cost(cost, undefined, period_s)


def lag_ticks(nticks: int, period_s: float, max_lag_s: float = MAX_LAG_S) -> int:
    """The lag search's reach in whole ticks, either way: at least two ticks of overlap,
    and a neighbour either side of every lag."""
    return min(round(max_lag_s / period_s), nticks - 2)


def lag_of_cost(cost: np.ndarray, undefined: np.ndarray, period_s: float) -> np.ndarray:
    """:func:`estimate_lag`'s lag per trial, (n,) [s], from its cost at every whole tick
    lag −L … +L, (n, 2L + 1), and the trials where no lag is defined, (n,) bool."""
    lags = np.arange(cost.shape[1]) - cost.shape[1] // 2
    best = np.argmin(cost, axis=1)  # (n,)
    inner = np.clip(best, 1, lags.size - 2)
    rows = np.arange(cost.shape[0])
    below, at, above = cost[rows, inner - 1], cost[rows, inner], cost[rows, inner + 1]
    curvature = below - 2.0 * at + above
    # The vertex of a parabola whose middle point is its lowest lies within ±½ tick.
    offset = np.where(
        curvature > 0.0, 0.5 * (below - above) / np.where(curvature > 0.0, curvature, 1.0), 0.0
    )
    at_edge = best != inner
    ticks = np.where(at_edge, lags[best], lags[inner] + offset)
    # A delay makes the cost a valley: the best lag far below the worst in reach. An
    # offset along the motion (drift, slip) tilts a shallow cost instead, whose minimum
    # is no delay (a raw odometry "34 ms early" on a corridor tour).
    worst = cost.max(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        depth = np.where(worst > 0.0, 1.0 - cost[rows, best] / worst, 0.0)
    unexplained = depth < MIN_DEPTH
    return np.where(undefined | unexplained, np.nan, ticks * period_s)


def leaderboard_rows(
    trace: Trace,
    metrics: Sequence[Mapping[str, Value]],
    annoyance_cfg: AnnoyanceCfg,
    headline: list[dict[str, float | None]] | None = None,
) -> list[Row]:
    """One JSON-ready row per trial, in trial order.

    Args:
      trace: the batch; it must hold ``estimate``, ``platform_true`` and ``force``
        unless ``headline`` is given.
      metrics: the per-trial metrics of :func:`metrics.summarize` (or ``trace.metrics``,
        or :func:`trial_metrics`).
      annoyance_cfg: the detector whose felt vibration the rows report.
      headline: the trials' :func:`headline_measures`, already reduced (a chunked run's:
        ``analysis.streaming``); None: computed from the trace.

    Returns:
      Dicts with keys, in order: ``estimator`` (name), ``renderer`` (name), ``oracle``
      (the trial read the true pose), ``gain_K`` (the smoother gain, or None), every key of
      the trial's metrics, ``felt_vibration_n`` [N] and ``lag_s`` [s]. Values are str,
      bool, float or None (None where a value is undefined, e.g. a failed trial).

    Raises:
      MhiError: a series the leaderboard needs was not recorded, or the metrics do
        not have one entry per trial.
    """
    missing = [
        name for name in ("estimate", "platform_true", "force") if getattr(trace, name) is None
    ]
    if missing and headline is None:
        raise MhiError(
            f"leaderboard: the trace lacks {', '.join(missing)}; "
            "simulate with keep=None or a keep that includes them"
        )
    if len(metrics) != trace.nsim:
        raise MhiError(
            f"leaderboard: {len(metrics)} metrics rows for {trace.nsim} trials; "
            "give one per trial, in trial order"
        )
    if headline is None:
        headline = headline_measures(trace, annoyance_cfg)
    return [
        leaderboard_row(
            scenario.estimator.name,
            scenario.renderer_name(),
            bool(trace.ground_truth[k]),
            _json_float(trace.gain[k]),
            {**metrics[k], **headline[k]},
        )
        for k, scenario in enumerate(trace.scenarios)
    ]


def trial_names(rows: Sequence[Row]) -> list[str]:
    """Each row's name: its estimator's, with its renderer's when the rows' renderers
    differ (``raw · proxy``): what the tables, the figure and the recording call it."""
    mixed = _mixed(rows)
    return [
        f"{row['estimator']} · {row['renderer']}" if mixed else str(row["estimator"])
        for row in rows
    ]


def _mixed(rows: Sequence[Row]) -> bool:
    return len({row.get("renderer") for row in rows}) > 1


def summary_measures(names: Iterable[str], field: str = "measures") -> tuple[str, ...]:
    """``names`` checked as measures a summary can add: registered, once each, none a key
    it already has (the metrics, ``felt_vibration_n``, ``lag_s``)."""
    return check_measures(names, (*METRIC_NAMES, *HEADLINE_KEYS), field=field)


def headline_measures(
    trace: Trace, annoyance_cfg: AnnoyanceCfg | None = None
) -> list[dict[str, float | None]]:
    """The leaderboard's two headline numbers per trial: ``felt_vibration_n`` (the
    detector of ``annoyance_cfg``, by default the Table-2 experiment's) [N] and ``lag_s``
    (:func:`estimate_lag`) [s]; None for a failed trial, or where the trace lacks the
    series a number needs (``force``; ``estimate`` and ``platform_true``)."""
    n, period_s = trace.nsim, trace.scenarios[0].timing.haptic_period_s
    felt, lag = np.full(n, np.nan), np.full(n, np.nan)
    if trace.force is not None:
        cfg = annoyance_cfg or AnnoyanceCfg()
        felt = felt_vibration(force_magnitude(trace.force), period_s, cfg)
    if trace.estimate is not None and trace.platform_true is not None:
        lag = estimate_lag(trace.estimate, trace.platform_true, period_s)
    return headline_rows(felt, lag, trace.failures)


def headline_rows(felt: np.ndarray, lag: np.ndarray, failures) -> list[dict[str, float | None]]:
    """:func:`headline_measures`'s rows from the felt vibration and the lag, (n,) each:
    None for a failed trial and where a number is not finite."""
    n = len(felt)
    failed = {f.trial for f in failures}
    return [
        {
            "felt_vibration_n": None if k in failed else _json_float(felt[k]),
            "lag_s": None if k in failed else _json_float(lag[k]),
        }
        for k in range(n)
    ]


def trial_metrics(
    trace: Trace, annoyance_cfg: AnnoyanceCfg | None = None, measures: Sequence[str] = ()
) -> list[TrialMetrics]:
    """Every trial's metrics, typed, as in ``summary.json``: the metrics
    (:func:`mhi_mujoco.loop.metrics.summarize`), the leaderboard's headline numbers
    ``felt_vibration_n`` and ``lag_s`` (:func:`headline_measures`), then each registered
    measure of ``measures`` (:func:`~mhi_mujoco.perception.measures.measure_trace`).

    Args:
      trace: the batch; the metrics need its ``ee_estimate``, ``ee_true``,
        ``platform_true``, ``depth_*`` and ``force`` (a headline number whose series is
        missing is None).
      annoyance_cfg: the detector of ``felt_vibration_n`` and of the measures (None: the
        Table-2 experiment's).
      measures: registered measures to add, by name, in this order.

    Returns:
      One :class:`~mhi_mujoco.analysis.results.TrialMetrics` per trial, in trial order;
      a failed trial's values are all None.

    Raises:
      ScenarioError: a measure that is not registered, given twice, or named as a metric.
    """
    from mhi_mujoco.perception.measures import measure_trace

    names = summary_measures(measures)
    extra = measure_trace(trace, names, annoyance_cfg)
    return [
        TrialMetrics.from_dict({**metrics, **headline, **more}, measures=names)
        for metrics, headline, more in zip(
            metric_rows(trace), headline_measures(trace, annoyance_cfg), extra, strict=True
        )
    ]


def summarize(
    trace: Trace, annoyance_cfg: AnnoyanceCfg | None = None, measures: Sequence[str] = ()
) -> list[dict[str, float | bool | str | None]]:
    """Every trial's metrics, as in ``summary.json``: :func:`trial_metrics` as dicts
    (:meth:`~mhi_mujoco.analysis.results.TrialMetrics.to_dict`), the metrics by name, the
    headline numbers, then each measure of ``measures`` under its own name: what
    ``mhi_mujoco.summarize`` returns.

    Raises:
      ScenarioError: a measure that is not registered, given twice, or named as a metric.
    """
    return [m.to_dict() for m in trial_metrics(trace, annoyance_cfg, measures)]


def format_leaderboard(rows: list[Row]) -> str:
    """The rows as a fixed-width console table, one line per estimator, in the given order.

    Values are shown in mN, mm and ms; an undefined one as ``–``; a lag at the edge of
    the search as ``≥`` (or ``≤``) that edge: an offset that the lag cannot explain (wheel
    slip, drift) dominates the alignment then, and the lag means little.
    """
    names = [
        _ORACLE_LABEL if row["oracle"] and not _mixed(rows) else name
        for row, name in zip(rows, trial_names(rows), strict=True)
    ]

    def cell(row: Row, key: str, scale: float, fmt: str) -> str:
        value = row.get(key)
        if value is None:
            return "–"
        number = float(value)
        text = fmt.format(number * scale)
        if key == "lag_s" and abs(number) >= MAX_LAG_S * (1 - 1e-9):
            return ("≥" if number > 0 else "≤") + text
        return text

    cells = [[cell(row, key, scale, fmt) for _, key, scale, fmt in _COLUMNS] for row in rows]
    name_width = max([len("estimator"), *map(len, names)])
    widths = [
        max([len(header), *(len(line[i]) for line in cells)])
        for i, (header, *_) in enumerate(_COLUMNS)
    ]
    header = "  ".join(
        ["estimator".ljust(name_width)]
        + [h.rjust(w) for (h, *_), w in zip(_COLUMNS, widths, strict=True)]
    )
    lines = [header, "-" * len(header)]
    for name, line in zip(names, cells, strict=True):
        lines.append(
            "  ".join(
                [name.ljust(name_width)] + [c.rjust(w) for c, w in zip(line, widths, strict=True)]
            )
        )
    if any(row.get("lag_s") is None and row.get("force_max_n") is not None for row in rows):
        lines.append(
            "lag –: no delay explains the estimate's error here (an offset along the motion, "
            "drift or slip, dominates it)"
        )
    return "\n".join(lines) + "\n"


def leaderboard_csv(rows: list[Row]) -> str:
    """The rows as CSV text: the row keys as header, the cells in the project's one
    dialect (:func:`~mhi_mujoco.core.tables.csv_cell`)."""
    if not rows:
        return ""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: csv_cell(v) for k, v in row.items()})
    return buffer.getvalue()


def pareto_front(
    rows: list[Row], x: str = "felt_vibration_n", y: str = "estimate_error_rms_m"
) -> list[int]:
    """Indices of the rows no other row dominates, lower being better on ``x`` and ``y``.

    A row dominates another when it is no worse on both keys and better on one. Oracle
    rows (a bound, not an estimator) and rows missing either value take no part.

    Returns:
      The indices into ``rows``, ascending.
    """
    candidates = [
        i
        for i, row in enumerate(rows)
        if not row["oracle"] and row.get(x) is not None and row.get(y) is not None
    ]
    if not candidates:
        return []
    points = np.array([[rows[i][x], rows[i][y]] for i in candidates], dtype=np.float64)  # (m, 2)
    no_worse = np.all(points[None, :, :] <= points[:, None, :], axis=2)  # [i, j]: j ≤ i on both
    better = np.any(points[None, :, :] < points[:, None, :], axis=2)  # [i, j]: j < i on one
    dominated = np.any(no_worse & better, axis=1)
    return [i for i, d in zip(candidates, dominated, strict=True) if not d]


def _json_float(value: float) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None
