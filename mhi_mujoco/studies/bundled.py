"""The bundled studies as components of the studies registry (``core.kinds.STUDIES``).

Each is a small object that declares its kind of file (what it is, its folder, its
command, the marks a file of its kind is recognised by, how ``mhi-mujoco list`` labels
it) and implements the runner's two steps (``studies.study``): ``plan`` loads its file
through the one config path, says what it will run and makes every check it makes
before the first trial; ``execute`` runs it into the output folder, written all or none
(``outputs.checkpoint.all_or_none``), and returns what the command says. A study's
machinery is imported when it plans, so that declaring the kinds (``mhi-mujoco list``,
a file's kind) costs nothing.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # annotations only: the machinery is imported when a study plans
    from mhi_mujoco.studies.study import StudyOutcome, StudyPlan, StudyRequest


def _wrote(out: Path, names: tuple[str, ...] | list[str], wall_s: float | None = None) -> str:
    from mhi_mujoco.studies.study import wrote_line

    return wrote_line(out, names, wall_s)


def _closing(out: Path, names: tuple[str, ...], times: Any, started: float) -> list[str]:
    """A checkpointed study's last lines: what it wrote, then where its time went
    (``times``: its ``outputs.progress.SessionTimes``; ``started``: its perf_counter)."""
    return [_wrote(out, names), f"  {times.line(time.perf_counter() - started)}"]


def _runs_whole(option: str, whole: bool) -> None:
    """Refuse an experiment's companion study (``option``) with ``--resume`` or
    ``--measure-floor`` (``whole``): the companion runs whole."""
    if whole:
        from mhi_mujoco.core.errors import ScenarioError

        raise ScenarioError(
            f"{option}: a study runs whole; it takes neither --resume nor --measure-floor"
        )


def _out(request: StudyRequest) -> Path:
    assert request.out is not None  # the command names it from the plan
    return request.out


class SweepStudy:
    """A sweep (``[grid]``, ``[zip]`` or ``[sample]`` around a ``base`` scenario), its
    add-ons' studies (a Z-width map, the quantization boundary) with it."""

    what = "a sweep"
    folder = "sweep"
    command = "sweep"
    marks = ("base", "grid", "zip", "sample")
    listed = None

    def plan(self, request: StudyRequest) -> StudyPlan:
        from mhi_mujoco.studies.study import StudyPlan
        from mhi_mujoco.studies.sweep.grid import load_sweep, plan_sweep
        from mhi_mujoco.studies.sweep.report import format_count, format_plan, sweep_files

        cfg = load_sweep(request.file, request.overrides)
        request.say(format_count(cfg))
        request.guard(cfg.max_trials, "sweep")
        request.check_executor()
        plan = plan_sweep(cfg, request.chunk_trials)
        request.say(format_plan(plan, request.executor))
        most = "at most " if cfg.max_trials != cfg.ntrials else ""
        what = f"{cfg.name}: {most}{cfg.max_trials} trials"
        return StudyPlan(cfg.name, what, sweep_files(plan), plan, checkpointed=True, compiles=True)

    def execute(self, plan: StudyPlan, request: StudyRequest) -> StudyOutcome:
        from mhi_mujoco.outputs.progress import SessionTimes
        from mhi_mujoco.studies.study import StudyOutcome
        from mhi_mujoco.studies.sweep.addons import enabled_addons
        from mhi_mujoco.studies.sweep.report import format_sweep, run_sweep_files

        started, times, out = time.perf_counter(), SessionTimes(), _out(request)
        assert request.start_executor is not None
        summary = run_sweep_files(
            plan.work,
            out,
            request.start_executor,
            force=request.force,
            resume=request.resume,
            times=times,
        )
        lines = [format_sweep(summary)]
        for name, addon in enabled_addons(plan.work):
            table = addon.format(summary[name])
            if table is not None:
                lines.append(table)
        lines += _closing(out, plan.files, times, started)
        failed = summary["failed_trials"]
        warnings: tuple[str, ...] = ()
        if failed:
            first = summary["first_failures"][0]
            warnings = (
                f"{failed} of {summary['trials']} trials failed (failed and failure_cause in "
                f"results.csv); the first, trial {first['trial']}: {first['cause']}",
            )
        return StudyOutcome("\n".join(lines), warnings, failed=bool(failed), summary=summary)


class ExperimentStudy:
    """A perceptual experiment (the paper's Table 2), with its companion studies
    (``options``: ``sensitivity`` and ``prior`` files, ``measure_floor``)."""

    what = "an experiment protocol"
    folder = "scenario"
    command = "experiment"
    marks = ("protocol",)
    listed = "experiment"

    def plan(self, request: StudyRequest) -> StudyPlan:
        from mhi_mujoco.studies.experiment.plan import plan_trials
        from mhi_mujoco.studies.experiment.protocol import load_experiment
        from mhi_mujoco.studies.experiment.report import EXPERIMENT_FILES
        from mhi_mujoco.studies.study import StudyPlan

        cfg = load_experiment(request.file, request.overrides)
        companions: list[Any] = []
        whole = request.resume or request.options.get("measure_floor", False)
        sensitivity = request.options.get("sensitivity")
        if sensitivity is not None:
            from mhi_mujoco.studies.sensitivity.report import SensitivityCompanion
            from mhi_mujoco.studies.sensitivity.study import load_study

            _runs_whole("--sensitivity", whole)
            companions.append(SensitivityCompanion(load_study(sensitivity), request.overrides))
        if request.options.get("prior") is not None:
            from mhi_mujoco.studies.prior.report import PriorCompanion
            from mhi_mujoco.studies.prior.study import load_prior_study, plan_prior_study

            prior = load_prior_study(request.options["prior"])
            _runs_whole("--prior", whole)
            plan_prior_study(prior, request.overrides)  # every draw checked before anything runs
            companions.append(PriorCompanion(prior, request.overrides))
        request.check_executor()
        subjects, trials = plan_trials(cfg)
        files = (*EXPERIMENT_FILES, *(n for c in companions for n in c.files))
        what = f"{cfg.name}: {len(trials)} trials of {len(subjects)} subjects"
        work = (cfg, tuple(companions))
        return StudyPlan(cfg.name, what, files, work, checkpointed=True, compiles=True)

    def execute(self, plan: StudyPlan, request: StudyRequest) -> StudyOutcome:
        from mhi_mujoco.outputs.progress import SessionTimes
        from mhi_mujoco.studies.experiment.report import format_experiment, run_experiment_files
        from mhi_mujoco.studies.study import StudyOutcome

        started, times, out = time.perf_counter(), SessionTimes(), _out(request)
        cfg, companions = plan.work
        summary = run_experiment_files(
            cfg,
            out,
            request.force,
            request.nthread,
            request.options.get("measure_floor", False),
            request.resume,
            start_executor=request.start_executor,
            companions=companions,
            times=times,
        )
        lines, warnings = [format_experiment(summary)], []
        if "prior" in summary:
            from mhi_mujoco.studies.prior.report import format_prior

            lines.append(format_prior(summary["prior"]))
        if "sensitivity" in summary:
            from mhi_mujoco.studies.sensitivity.report import format_study

            lines.append(format_study(summary["sensitivity"]))
            lost = sum(r["failed_trials"] for r in summary["sensitivity"]["variants"][1:])
            if lost:
                warnings.append(
                    f"{lost} trials of the study's variants failed (failed_trials in "
                    "sensitivity.csv)"
                )
        lines += _closing(out, plan.files, times, started)
        return StudyOutcome(
            "\n".join(lines),
            tuple(warnings),
            failures=tuple(summary["failed_trials"]),
            trials=summary["trials"],
            summary=summary,
        )


class SensitivityStudy:
    """A sensitivity study: its experiments, the tornado and the interval; ``--set``
    overrides apply to every experiment of it."""

    what = "a sensitivity study"
    folder = "sweep"
    command = "sweep"
    marks = ("experiment",)
    listed = "sensitivity study"

    def plan(self, request: StudyRequest) -> StudyPlan:
        from mhi_mujoco.studies.sensitivity.report import SENSITIVITY_FILES
        from mhi_mujoco.studies.sensitivity.study import load_study, simulated_trials
        from mhi_mujoco.studies.sensitivity.study import plan_study as plan_variants
        from mhi_mujoco.studies.study import StudyPlan, runs_whole

        study = load_study(request.file)
        runs_whole(request, self.what)
        request.check_executor()
        planned = plan_variants(study, request.overrides)
        trials = simulated_trials(planned)
        request.say(
            f"{study.name}: {len(planned)} experiments around {planned[0].cfg.name}, "
            f"{trials} trials (variants that change only the analysis share a simulation)"
        )
        request.guard(trials, "study")
        return StudyPlan(study.name, f"{study.name}: {trials} trials", SENSITIVITY_FILES, study)

    def execute(self, plan: StudyPlan, request: StudyRequest) -> StudyOutcome:
        from mhi_mujoco.studies.sensitivity.report import format_study, run_study_files
        from mhi_mujoco.studies.study import StudyOutcome

        started, out = time.perf_counter(), _out(request)
        summary = run_study_files(
            plan.work,
            out,
            request.overrides,
            force=request.force,
            nthread=request.nthread,
            start_executor=request.start_executor,
        )
        wrote = _wrote(out, plan.files, time.perf_counter() - started)
        failed = sum(r["failed_trials"] for r in summary["variants"])
        warnings = (
            (
                f"{failed} trials of the study failed (failed_trials in sensitivity.csv); "
                "their subjects have no threshold in that condition",
            )
            if failed
            else ()
        )
        report = f"{format_study(summary)}\n{wrote}"
        return StudyOutcome(report, warnings, failed=bool(failed), summary=summary)


class PriorStudy:
    """A prior study: its draws, the predictive distribution and the inverse question.
    ``--set`` of a study key (``draws=20``) sets the study; any other key applies to
    every experiment of it."""

    what = "a prior study"
    folder = "sweep"
    command = "sweep"
    marks = ("prior",)
    listed = "prior study"

    def plan(self, request: StudyRequest) -> StudyPlan:
        from mhi_mujoco.studies.prior.report import PRIOR_FILES
        from mhi_mujoco.studies.prior.study import (
            load_prior_study,
            plan_prior_study,
            simulated_trials,
            split_overrides,
        )
        from mhi_mujoco.studies.study import StudyPlan, runs_whole

        own, rest = split_overrides(request.overrides)
        study = load_prior_study(request.file, own)
        runs_whole(request, self.what)
        request.check_executor()
        sims, draws = plan_prior_study(study, rest)  # every draw checked before anything runs
        trials = simulated_trials(sims)
        request.say(
            f"{study.name}: {len(draws)} draws of {len(study.priors)} unknowns sharing "
            f"{len(sims)} simulations, {trials} trials"
        )
        request.guard(trials, "study")
        return StudyPlan(study.name, f"{study.name}: {trials} trials", PRIOR_FILES, (study, rest))

    def execute(self, plan: StudyPlan, request: StudyRequest) -> StudyOutcome:
        from mhi_mujoco.studies.prior.report import format_prior, run_prior_files
        from mhi_mujoco.studies.study import StudyOutcome

        started, out = time.perf_counter(), _out(request)
        study, rest = plan.work
        summary = run_prior_files(
            study,
            out,
            rest,
            force=request.force,
            nthread=request.nthread,
            start_executor=request.start_executor,
        )
        wrote = _wrote(out, plan.files, time.perf_counter() - started)
        report = f"{format_prior(summary)}\n{wrote}"
        failed = summary["failed_trials"]
        warnings = (
            (f"{failed} trials of the study's draws failed (failed_trials in prior.csv)",)
            if failed
            else ()
        )
        return StudyOutcome(report, warnings, failed=bool(failed), summary=summary)


class CoverageStudy:
    """A coverage study: simulated panels fitted by the population model, and how often
    its 95 % intervals hold the truth."""

    what = "a coverage study"
    folder = "sweep"
    command = "sweep"
    marks = ("coverage",)
    listed = "coverage study"

    def plan(self, request: StudyRequest) -> StudyPlan:
        from mhi_mujoco.studies.coverage import COVERAGE_FILES, load_coverage_file
        from mhi_mujoco.studies.study import StudyPlan, runs_whole

        name, cfg = load_coverage_file(request.file, request.overrides)
        runs_whole(request, self.what)
        request.say(
            f"{name}: {len(cfg.cases)} cases x {cfg.panels} panels of {cfg.subjects} subjects"
        )
        return StudyPlan(name, f"{name}: {cfg.panels * len(cfg.cases)} panels", COVERAGE_FILES, cfg)

    def execute(self, plan: StudyPlan, request: StudyRequest) -> StudyOutcome:
        from mhi_mujoco.outputs.progress import overall
        from mhi_mujoco.studies.coverage import format_coverage, run_coverage_files
        from mhi_mujoco.studies.study import StudyOutcome

        cfg, out = plan.work, _out(request)
        total = cfg.panels * len(cfg.cases)
        with overall(total, plan.name, unit="panel", verb="fitted") as bar:
            summary = run_coverage_files(cfg, out, request.force, bar.counter())
        wrote = _wrote(out, plan.files, summary["wall_time_s"])
        return StudyOutcome(f"{format_coverage(summary)}\n{wrote}", summary=summary)


class ReplicationStudy:
    """A replication study: the base experiment once, then each design's simulated
    experiments. ``--set`` sets the study's own keys (the base experiment's through
    ``experiment_set``)."""

    what = "a replication study"
    folder = "sweep"
    command = "sweep"
    marks = ()  # none of its own: its file names its kind
    listed = "replication study"

    def plan(self, request: StudyRequest) -> StudyPlan:
        from mhi_mujoco.core.errors import ScenarioError
        from mhi_mujoco.studies.replication.report import REPLICATION_FILES
        from mhi_mujoco.studies.replication.study import (
            base_experiment,
            base_trials,
            load_replication,
        )
        from mhi_mujoco.studies.study import StudyPlan, runs_whole

        cfg = load_replication(request.file, request.overrides)
        runs_whole(request, self.what)
        if request.executor != "local":
            raise ScenarioError(
                f"--executor {request.executor}: a replication study runs its base experiment "
                "here; use --executor local"
            )
        request.check_executor()
        base = base_experiment(cfg)  # checked before anything runs
        trials = base_trials(base, cfg)
        request.say(
            f"{cfg.name}: base experiment {base.name} ({trials} trials), then "
            f"{len(cfg.designs)} designs x {len(cfg.trials_per_subject)} budgets x "
            f"{cfg.experiments} experiments of {max(cfg.subjects)} subjects"
        )
        request.guard(trials, "study")
        what = f"{cfg.name}: {trials} trials"
        return StudyPlan(cfg.name, what, REPLICATION_FILES, cfg, compiles=True)

    def execute(self, plan: StudyPlan, request: StudyRequest) -> StudyOutcome:
        from mhi_mujoco.studies.replication.report import (
            format_replication,
            run_replication_files,
        )
        from mhi_mujoco.studies.study import StudyOutcome

        out = _out(request)
        summary = run_replication_files(
            plan.work, out, force=request.force, nthread=request.nthread, progress=request.say
        )
        wrote = _wrote(out, plan.files, summary["wall_time_s"])
        return StudyOutcome(f"{format_replication(summary)}\n{wrote}", summary=summary)


# The registry's entries (``core.kinds.STUDIES``), by kind.
SWEEP = SweepStudy()
EXPERIMENT = ExperimentStudy()
SENSITIVITY = SensitivityStudy()
PRIOR = PriorStudy()
COVERAGE = CoverageStudy()
REPLICATION = ReplicationStudy()
