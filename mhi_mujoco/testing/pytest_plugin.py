"""The pytest plug-in of mhi-mujoco (entry point ``pytest11``): a lab's CI checks its
components against the testbed with three fixtures.

- ``mhi_baseline(path)``: run what the baseline file pins (a scenario, overrides,
  estimators, measures, seeds; :mod:`mhi_mujoco.studies.baseline`) and fail the test,
  with the table of what moved, when a headline number's mean over the seeds moved
  beyond its tolerance (k standard errors of the seed-to-seed spread). ``path`` is
  relative to the test's file. ``pytest --mhi-update-baselines`` re-pins every baseline
  a test checks instead (after a change you meant).
- ``mhi_pin(scenario, path, ...)``: write a baseline (what ``mhi-mujoco check --pin``
  does).
- ``mhi_run(scenario, overrides=(), estimators=(), measures=())``: one batch of the
  scenario's trials (one per estimator), each trial's metrics as ``mhi_mujoco.summarize``
  gives them.
- ``mhi_trace(scenario, overrides=(), estimators=())``: the same batch's
  :class:`~mhi_mujoco.loop.trace.Trace` (every series), for a test of one's own.
- ``mhi_compiled_tick(scenario, overrides=(), estimators=())``: the same batch on the
  compiled tick and on the Python tick (:mod:`mhi_mujoco.testing.ticks`); fails the test
  when the batch does not take the compiled tick, or when any series, frame, metric or
  failure differs by a bit. A component with a compiled law checks its promise with it.

A lab's test is then one line::

    def test_our_estimator_keeps_its_numbers(mhi_baseline):
        mhi_baseline("baseline.json")

Nothing of the simulation is imported until a fixture is used: the plug-in costs other
test sessions nothing.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import pytest


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("mhi-mujoco")
    group.addoption(
        "--mhi-update-baselines",
        action="store_true",
        default=False,
        help="re-pin every baseline that mhi_baseline checks, from its own configuration",
    )


def _resolve(request: pytest.FixtureRequest, path: str | Path) -> Path:
    path = Path(path)
    return path if path.is_absolute() else Path(request.path).parent / path


@pytest.fixture
def mhi_baseline(request: pytest.FixtureRequest) -> Callable[..., list[Any]]:
    """Check a pinned baseline against a fresh run (see the module's docstring)."""

    def check(path: str | Path, nthread: int = 1) -> list[Any]:
        from mhi_mujoco.outputs.files import json_writer, write_all
        from mhi_mujoco.studies.baseline import check as check_baseline
        from mhi_mujoco.studies.baseline import load, pin

        where = _resolve(request, path)
        if request.config.getoption("mhi_update_baselines"):
            cfg, _ = load(where)
            write_all({where: json_writer(pin(cfg, nthread))})
            return []
        changes, table = check_baseline(where, nthread)
        moved = [c for c in changes if c.moved]
        if moved:
            pytest.fail(
                f"{len(moved)} of {len(changes)} headline numbers of {where.name} moved beyond "
                f"their tolerance (re-pin with --mhi-update-baselines if you meant it):\n{table}",
                pytrace=False,
            )
        return changes

    return check


@pytest.fixture
def mhi_pin(request: pytest.FixtureRequest) -> Callable[..., Path]:
    """Write a baseline: ``mhi_pin(scenario, path, overrides=(), estimators=(),
    measures=(), metrics=None, seeds=5)``; returns its path."""

    def write(
        scenario: str,
        path: str | Path,
        overrides: Sequence[str] = (),
        estimators: Sequence[str] = (),
        measures: Sequence[str] = (),
        metrics: Sequence[str] | None = None,
        seeds: int = 5,
        nthread: int = 1,
    ) -> Path:
        from mhi_mujoco.outputs.files import json_writer, write_all
        from mhi_mujoco.studies.baseline import DEFAULT_METRICS, BaselineCfg, pin

        cfg = BaselineCfg(
            scenario=scenario,
            overrides=tuple(overrides),
            estimators=tuple(estimators),
            measures=tuple(measures),
            metrics=tuple(metrics) if metrics else (*DEFAULT_METRICS, *measures),
            seeds=tuple(range(seeds)),
        )
        where = _resolve(request, path)
        write_all({where: json_writer(pin(cfg, nthread))})
        return where

    return write


@pytest.fixture
def mhi_run() -> Callable[..., list[dict[str, Any]]]:
    """Run a scenario's trials as one batch and return their metrics (see the module's
    docstring)."""

    def run(
        scenario: str,
        overrides: Sequence[str] = (),
        estimators: Sequence[str] = (),
        measures: Sequence[str] = (),
        nthread: int = 1,
    ) -> list[dict[str, Any]]:
        from mhi_mujoco.analysis.leaderboard import summarize
        from mhi_mujoco.loop.engine import simulate
        from mhi_mujoco.studies.baseline import batch_trials

        trials = batch_trials(scenario, overrides, estimators)
        return summarize(simulate(trials, nthread=nthread), measures=measures)

    return run


@pytest.fixture
def mhi_trace() -> Callable[..., Any]:
    """Run a scenario's trials as one batch and return the trace (see the module's
    docstring)."""

    def run(
        scenario: str,
        overrides: Sequence[str] = (),
        estimators: Sequence[str] = (),
        nthread: int = 1,
    ) -> Any:
        from mhi_mujoco.loop.engine import simulate
        from mhi_mujoco.studies.baseline import batch_trials

        return simulate(batch_trials(scenario, overrides, estimators), nthread=nthread)

    return run


@pytest.fixture
def mhi_compiled_tick() -> Callable[..., Any]:
    """Check a batch's compiled tick against its Python tick (see the module's
    docstring); returns the compiled run's trace."""

    def check(
        scenario: str,
        overrides: Sequence[str] = (),
        estimators: Sequence[str] = (),
        nthread: int = 1,
    ) -> Any:
        from mhi_mujoco.studies.baseline import batch_trials
        from mhi_mujoco.testing.ticks import tick_differences

        used, differ, trace = tick_differences(
            batch_trials(scenario, overrides, estimators), nthread=nthread
        )
        if used != "compiled":
            pytest.fail(f"{scenario}: the batch kept the Python tick: {used}")
        if differ:
            pytest.fail(
                f"{scenario}: the compiled tick is not the Python tick's: " + "; ".join(differ)
            )
        return trace

    return check
