"""What a chunked run reduces as it goes (``ClosedLoop.run(chunk_ticks=..., on_chunk=...)``).

A long run's trace would not fit in memory at the haptic rate; the loop hands it over a
chunk at a time instead, and :class:`RunReduction` keeps of each chunk only what the
summary and the recording's events need whole: per trial and tick, |F| (the felt
vibration's detector filters each contact whole), the phase and the safety's fade, and
the estimate error where it exceeds VM·TM (its episodes above the bound, VM·TM plus
quantization terms known only at the end, lie there). The lag
(:func:`~mhi_mujoco.analysis.leaderboard.estimate_lag`) is reduced by
:class:`StreamingLag`, with the last ticks of the poses alone. The metrics come from the
loop's own ``metrics=True`` (``loop.metrics.StreamingMetrics``).
"""

from __future__ import annotations

import numpy as np

from mhi_mujoco.analysis.events import Event, series_events
from mhi_mujoco.analysis.leaderboard import (
    MAX_LAG_S,
    headline_rows,
    lag_of_cost,
    lag_ticks,
)
from mhi_mujoco.core.errors import MhiError
from mhi_mujoco.loop.metrics import estimate_error, quantization_terms, vm_tm
from mhi_mujoco.loop.trace import Trace
from mhi_mujoco.perception.annoyance import AnnoyanceCfg, felt_vibration
from mhi_mujoco.signals.contact import force_magnitude


class StreamingLag:
    """:func:`~mhi_mujoco.analysis.leaderboard.estimate_lag`, reduced chunk by chunk.

    The cost of every lag L is a sum over the ticks t of |p̂(t) − p(t − L)|²: each chunk
    adds its ticks' terms, pairing them with the last ``max_lag`` ticks before it.

    Args:
      nsim: trials.
      nticks: ticks the run will have.
      period_s: tick period [s].
      max_lag_s: largest delay searched, either way [s].

    Raises:
      MhiError: the search spans less than a tick, or the run less than 4 ticks.
    """

    def __init__(self, nsim: int, nticks: int, period_s: float, max_lag_s: float = MAX_LAG_S):
        if max_lag_s < period_s or nticks < 4:
            raise MhiError(
                f"estimate_lag: max_lag_s = {max_lag_s} s over {nticks} ticks of "
                f"{period_s} s; search at least one tick over at least 4 ticks"
            )
        self.period_s = period_s
        self.max_lag = lag_ticks(nticks, period_s, max_lag_s)
        self.lags = np.arange(-self.max_lag, self.max_lag + 1)
        self.sums = np.zeros((nsim, self.lags.size))
        self.counts = np.zeros(self.lags.size)
        self._est = np.zeros((nsim, 0, 2))  # the last max_lag ticks before the next chunk
        self._true = np.zeros((nsim, 0, 2))
        self.broken = np.zeros(nsim, dtype=bool)
        self._low, self._high = np.full((nsim, 2), np.inf), np.full((nsim, 2), -np.inf)

    def update(self, estimate: np.ndarray, truth: np.ndarray) -> None:
        """Fold in a chunk of the estimated and the true platform poses, (n, c, 3) each."""
        est, true = (np.asarray(a, dtype=np.float64)[..., :2] for a in (estimate, truth))
        finite_est, finite_true = np.isfinite(est), np.isfinite(true)
        self.broken |= ~(finite_est.all(axis=(1, 2)) & finite_true.all(axis=(1, 2)))
        est = np.where(finite_est, est, 0.0)  # a broken trial's lag is NaN anyway
        true = np.where(finite_true, true, 0.0)
        np.minimum(self._low, true.min(axis=1, initial=np.inf), out=self._low)
        np.maximum(self._high, true.max(axis=1, initial=-np.inf), out=self._high)
        held, size = self._est.shape[1], est.shape[1]
        # Joined time-major, as the loop records them: a run of one chunk then sums
        # exactly the terms, in the order, that estimate_lag sums for the whole trace.
        est_all = np.concatenate([self._est.swapaxes(0, 1), est.swapaxes(0, 1)]).swapaxes(0, 1)
        true_all = np.concatenate([self._true.swapaxes(0, 1), true.swapaxes(0, 1)]).swapaxes(0, 1)
        for j, lag in enumerate(range(-self.max_lag, self.max_lag + 1)):  # p̂(t), p(t − lag)
            first = max(0, abs(lag) - held)  # the chunk's first tick with a partner
            if first >= size:
                continue
            if lag >= 0:
                diff = (
                    est_all[:, held + first :] - true_all[:, held + first - lag : held + size - lag]
                )
            else:
                diff = (
                    est_all[:, held + first + lag : held + size + lag] - true_all[:, held + first :]
                )
            self.sums[:, j] += np.einsum("ntk,ntk->n", diff, diff)
            self.counts[j] += diff.shape[1]
        keep = min(self.max_lag, est_all.shape[1])
        self._est = est_all[:, est_all.shape[1] - keep :].copy()
        self._true = true_all[:, true_all.shape[1] - keep :].copy()

    def finish(self) -> np.ndarray:
        """The lag per trial, (n,) [s], as :func:`estimate_lag` gives it."""
        undefined = self.broken | ((self._high - self._low).max(axis=1) == 0.0)
        return lag_of_cost(self.sums / self.counts, undefined, self.period_s)


class RunReduction:
    """The per-tick series of a chunked run kept whole, scalars per trial, and what its
    summary's headline numbers and its recording's events are computed from.

    Args:
      nsim: trials.
      nticks: ticks the run will have.
      period_s: tick period [s].

    Attributes:
      force_n: |F| per tick, (n, T) [N].
      above: per trial, the ticks where the estimate error |x̂E − xE| exceeds VM·TM
        and the error there [m] (lists of arrays, one pair a chunk).
      phase: the operator's phase index per tick, (n, T) int8.
      faded: where the safety faded the force, (n, T) bool (None: not recorded).
      lever_m: the largest horizontal distance from platform to end-effector, (n,) [m].
      lag: the lag's reduction.
    """

    def __init__(self, nsim: int, nticks: int, period_s: float):
        self.period_s = period_s
        self.force_n = np.zeros((nsim, nticks))
        self.above: list[list[tuple[np.ndarray, np.ndarray]]] = [[] for _ in range(nsim)]
        self.phase = np.zeros((nsim, nticks), dtype=np.int8)
        self.faded: np.ndarray | None = None
        self.lever_m = np.zeros(nsim)
        self.lag = StreamingLag(nsim, nticks, period_s)

    def update(self, start: int, chunk: Trace) -> None:
        """Fold in the chunk of ticks ``start`` on (it holds ``force``, ``estimate``,
        ``platform_true``, ``ee_estimate``, ``ee_true`` and ``phase``)."""
        assert chunk.force is not None and chunk.phase is not None
        assert chunk.estimate is not None and chunk.platform_true is not None
        assert chunk.ee_true is not None
        ticks = slice(start, start + len(chunk.time_s))
        self.force_n[:, ticks] = force_magnitude(chunk.force)
        error, floor = estimate_error(chunk), vm_tm(chunk.scenarios)
        for k, above in enumerate(self.above):
            where = np.flatnonzero(error[k] > floor[k])
            if len(where):
                above.append((where + start, error[k, where]))
        self.phase[:, ticks] = chunk.phase
        if chunk.safety_gain is not None:
            if self.faded is None:
                self.faded = np.zeros(self.force_n.shape, dtype=bool)
            self.faded[:, ticks] = chunk.safety_gain < 1.0
        lever = np.linalg.norm(chunk.ee_true[..., :2] - chunk.platform_true[..., :2], axis=2)
        np.maximum(self.lever_m, lever.max(axis=1), out=self.lever_m)  # NaN stays NaN
        self.lag.update(chunk.estimate, chunk.platform_true)

    def headline(
        self, trace: Trace, annoyance_cfg: AnnoyanceCfg | None = None
    ) -> list[dict[str, float | None]]:
        """:func:`~mhi_mujoco.analysis.leaderboard.headline_measures` of the run (its
        ``trace`` gives the failures)."""
        felt = felt_vibration(self.force_n, self.period_s, annoyance_cfg or AnnoyanceCfg())
        return headline_rows(felt, self.lag.finish(), trace.failures)

    def bounds(self, trace: Trace) -> tuple[np.ndarray, np.ndarray]:
        """The paper's bound VM·TM and its quantization terms per trial, (n,) each [m]."""
        return vm_tm(trace.scenarios), quantization_terms(trace.scenarios, self.lever_m)

    def events(self, trace: Trace, trial: int) -> list[Event]:
        """:func:`~mhi_mujoco.analysis.events.trial_events` of one trial."""
        vm, quantization = self.bounds(trace)
        return series_events(
            trace,
            trial,
            self.phase[trial],
            self.force_n[trial],
            self._error(trial),
            vm[trial] + quantization[trial],
            None if self.faded is None else self.faded[trial],
        )

    def _error(self, trial: int) -> np.ndarray:
        """The trial's estimate error at every tick as far as its events read it, (T,):
        where it exceeds VM·TM, and 0 elsewhere (below every bound) [m]."""
        error = np.zeros(self.force_n.shape[1])
        for ticks, values in self.above[trial]:
            error[ticks] = values
        return error
