"""mhi-mujoco: a MuJoCo testbed for mobile haptic interfaces.

The public API (a contract: these names and their signatures stay):

- :func:`load_scenario` reads a scenario (a TOML file or a bundled name, ``--set``-style
  overrides) into a frozen :class:`Scenario`;
- :func:`simulate` runs scenarios as the trials of one ``mujoco.batch`` batch and returns
  the :class:`Trace` (:func:`build_loop` composes that loop of registered components,
  to run it yourself); :func:`summarize` reduces a trace to each trial's metrics, the
  leaderboard's felt vibration and lag included (``Scenario.with_seed`` and
  ``Scenario.with_estimator`` vary a trial), as dicts; :func:`trial_metrics` gives the
  same as :class:`TrialMetrics` (a typed field per metric, ``to_dict()`` the dict), and
  :class:`RunSummary` is what ``summary.json`` holds (``RunSummary.load`` reads one);
- :func:`load_experiment` and :func:`run_experiment` run a perceptual experiment (the
  paper's Table 2), :func:`write_experiment` writes its files (``results.json``, …) as
  the ``experiment`` command does; :func:`fit_population` fits the population psychometric model to
  every report of one (a (subjects, conditions, stiffnesses) table: 1, 0, or −1 for none);
- :class:`Estimator` is the contract of an estimator of the platform pose, fed an
  :class:`EstimatorInput` every haptic tick; :func:`register_estimator` makes a class
  selectable by name, :func:`registered_estimators` lists them (built-ins and plug-ins);
- :func:`load_environment` reads a virtual environment's haptic primitives from MJCF,
  :class:`ProxyRenderer` renders them (the god-object), and :func:`tour_metrics` reduces
  the trace of a tour.

Names are imported on first use, so that ``import mhi_mujoco`` stays cheap.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from mhi_mujoco.core.versions import __version__

_EXPORTS = {
    "load_scenario": "mhi_mujoco.loop.scenario",
    "Scenario": "mhi_mujoco.loop.scenario",
    "simulate": "mhi_mujoco.loop.engine",
    "build_loop": "mhi_mujoco.loop.engine",
    "Trace": "mhi_mujoco.loop.trace",
    "summarize": "mhi_mujoco.analysis.leaderboard",
    "trial_metrics": "mhi_mujoco.analysis.leaderboard",
    "TrialMetrics": "mhi_mujoco.analysis.results",
    "RunSummary": "mhi_mujoco.analysis.results",
    "load_experiment": "mhi_mujoco.studies.experiment.protocol",
    "run_experiment": "mhi_mujoco.studies.experiment.protocol",
    "write_experiment": "mhi_mujoco.studies.experiment.report",
    "fit_population": "mhi_mujoco.perception.population",
    "Estimator": "mhi_mujoco.estimators",
    "EstimatorBase": "mhi_mujoco.estimators",
    "EstimatorContext": "mhi_mujoco.estimators",
    "EstimatorInput": "mhi_mujoco.estimators",
    "parse_params": "mhi_mujoco.estimators",
    "register_estimator": "mhi_mujoco.estimators",
    "registered_estimators": "mhi_mujoco.estimators",
    "load_environment": "mhi_mujoco.rendering.environment",
    "ProxyRenderer": "mhi_mujoco.rendering.proxy",
    "tour_metrics": "mhi_mujoco.analysis.tour_metrics",
    "MhiError": "mhi_mujoco.core.errors",
}

__all__ = [  # noqa: RUF022 - in the order of the docstring
    "__version__",
    "load_scenario",
    "Scenario",
    "simulate",
    "build_loop",
    "Trace",
    "summarize",
    "trial_metrics",
    "TrialMetrics",
    "RunSummary",
    "load_experiment",
    "run_experiment",
    "write_experiment",
    "fit_population",
    "Estimator",
    "EstimatorBase",
    "EstimatorContext",
    "EstimatorInput",
    "parse_params",
    "register_estimator",
    "registered_estimators",
    "load_environment",
    "ProxyRenderer",
    "tour_metrics",
    "MhiError",
]

if TYPE_CHECKING:
    from mhi_mujoco.analysis.leaderboard import summarize, trial_metrics
    from mhi_mujoco.analysis.results import RunSummary, TrialMetrics
    from mhi_mujoco.analysis.tour_metrics import tour_metrics
    from mhi_mujoco.core.errors import MhiError
    from mhi_mujoco.estimators import (
        Estimator,
        EstimatorBase,
        EstimatorContext,
        EstimatorInput,
        parse_params,
        register_estimator,
        registered_estimators,
    )
    from mhi_mujoco.loop.engine import build_loop, simulate
    from mhi_mujoco.loop.scenario import Scenario, load_scenario
    from mhi_mujoco.loop.trace import Trace
    from mhi_mujoco.perception.population import fit_population
    from mhi_mujoco.rendering.environment import load_environment
    from mhi_mujoco.rendering.proxy import ProxyRenderer
    from mhi_mujoco.studies.experiment.protocol import load_experiment, run_experiment
    from mhi_mujoco.studies.experiment.report import write_experiment


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'mhi_mujoco' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
