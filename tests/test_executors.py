"""Executors: the local one, and Ray on a small real cluster (one per test session)."""

import json
import os
import sys
from pathlib import Path

import pytest

from mhi_mujoco.core.errors import MhiError, ScenarioError
from mhi_mujoco.core.resources import find
from mhi_mujoco.loop.engine import ClosedLoop
from mhi_mujoco.loop.scenario import load_scenario
from mhi_mujoco.studies.executors import ExecutorError, LocalExecutor, RayExecutor, make_executor

ray = pytest.importorskip("ray")
LOOPBACK = "127.0.0.2"  # Ray replaces 127.0.0.1 by the primary interface's address
# The chunk functions below live in this test module, which Ray's workers cannot import:
# they travel by value.
ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])


def simulate_chunk(payload, nthread, shared=None):
    """A chunk function as a sweep's: its own batch, metrics only."""
    scenarios = payload
    model = None if shared is None else shared["model"]
    trace = ClosedLoop(scenarios, nthread=nthread, model=model).run(metrics=True, keep=())
    return {"metrics": trace.metrics, "nthread": nthread}


def kill_once(payload, nthread):
    """Kills its worker process the first time it runs (a marker file remembers)."""
    marker, value = payload
    if not Path(marker).exists():
        Path(marker).write_text("died once")
        os._exit(1)
    return value * 2


def raise_project_error(payload, nthread):
    raise ScenarioError(f"chunk {payload}: a bad value, as a chunk would say it")


@pytest.fixture(scope="module")
def cluster():
    """A real two-CPU Ray instance, shared by this module's tests (it takes seconds)."""
    # On a loopback address: the tests' traffic stays on this machine.
    executor = RayExecutor(cpus_per_task=1, num_cpus=2, node_ip_address=LOOPBACK)
    yield executor
    executor.shutdown()


@pytest.mark.slow
def test_ray_writes_its_auth_token_into_the_suites_home_not_the_users(cluster):
    """A started Ray instance keeps a token in ``~/.ray``: the suite's own home, which
    goes when the session ends (the conftest sets HOME before anything reads it)."""
    from conftest import SUITE_HOME, USER_HOME

    assert Path.home() == SUITE_HOME != USER_HOME
    assert os.environ["HOME"] == str(SUITE_HOME)
    assert (SUITE_HOME / ".ray" / "auth_token").is_file()


def _chunks():
    base = load_scenario("wall_press", ["duration_s=0.2"])
    return [
        [base.with_estimator("raw"), base.with_estimator("smoother")],
        [base.with_estimator("kalman")],
        [base.with_estimator("oracle"), base.with_estimator("predict")],
    ]


def test_the_local_executor_runs_the_chunks_in_order_with_its_thread_count():
    seen = []
    LocalExecutor(nthread=1).run(simulate_chunk, _chunks(), lambda i, r: seen.append((i, r)))
    assert [i for i, _ in seen] == [0, 1, 2]
    assert {r["nthread"] for _, r in seen} == {1}


@pytest.mark.slow
def test_ray_gives_the_same_numbers_as_local(cluster):
    chunks = _chunks()
    local, remote = {}, {}
    LocalExecutor(nthread=1).run(simulate_chunk, chunks, local.__setitem__)
    cluster.run(simulate_chunk, chunks, remote.__setitem__)
    assert sorted(remote) == [0, 1, 2]
    for i in local:
        assert remote[i]["metrics"] == local[i]["metrics"]  # bit for bit
        assert remote[i]["nthread"] == 1  # the task's CPUs, never 0 (every core)


@pytest.mark.slow
def test_a_compiled_model_travels_once_through_the_object_store(cluster):
    from mhi_mujoco.physics.model import load_model

    model = load_model(find("model", "mhi.xml"))
    chunks = _chunks()
    with_model, without = {}, {}
    cluster.run(simulate_chunk, chunks, with_model.__setitem__, shared={"model": model})
    LocalExecutor(nthread=1).run(simulate_chunk, chunks, without.__setitem__)
    assert [with_model[i]["metrics"] for i in range(3)] == [without[i]["metrics"] for i in range(3)]


@pytest.mark.slow
def test_a_chunk_whose_worker_dies_is_retried_and_nothing_is_lost(cluster, tmp_path):
    payloads = [(str(tmp_path / f"marker_{i}"), i) for i in range(4)]
    results = {}
    cluster.run(kill_once, payloads, results.__setitem__)
    # Every chunk's worker died once (a fresh marker each) and its retry finished.
    assert results == {0: 0, 1: 2, 2: 4, 3: 6}
    assert all((tmp_path / f"marker_{i}").read_text() == "died once" for i in range(4))


@pytest.mark.slow
def test_an_error_of_the_chunk_itself_is_the_same_one_line_error(cluster):
    with pytest.raises(ScenarioError, match=r"^chunk 7: a bad value, as a chunk would say it$"):
        cluster.run(raise_project_error, [7], lambda i, r: None)


@pytest.mark.slow
def test_the_ray_executor_describes_its_workers(cluster):
    assert {n["NodeManagerAddress"] for n in ray.nodes()} == {LOOPBACK}
    described = cluster.describe()
    assert described["executor"] == "ray" and described["nthread"] == 1
    assert described["workers"] == 2 and described["cluster_cpus"] == 2.0


def test_a_task_needs_at_least_one_cpu():
    with pytest.raises(ScenarioError, match="at least 1 CPU"):
        RayExecutor(cpus_per_task=0)


def test_without_ray_the_error_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    with pytest.raises(ExecutorError, match=r"pip install -e '\.\[ray\]'"):
        make_executor("ray")


def test_unknown_executors_and_misplaced_addresses_are_one_line_errors():
    with pytest.raises(ScenarioError, match="registered: local, ray"):
        make_executor("dask")
    with pytest.raises(ScenarioError, match="--address is for --executor ray"):
        make_executor("local", address="auto")
    assert isinstance(make_executor("local", nthread=2), LocalExecutor)
    assert issubclass(ExecutorError, MhiError)


@pytest.mark.slow
def test_the_experiment_on_ray_gives_the_local_numbers(cluster):
    from mhi_mujoco.studies.experiment.protocol import load_experiment, run_experiment

    cfg = load_experiment(
        "paper_table2",
        [
            "protocol.subjects=2",
            "protocol.stiffness_count=4",
            "protocol.trial_s=0.6",
            "protocol.recorded_subjects=1",
            "protocol.chunk_trials=5",
        ],
    )
    local = run_experiment(cfg, nthread=1)
    remote = run_experiment(cfg, executor=cluster)
    for name in ("felt_vibration_n", "vibration_rms_n", "force_jump_max_n", "force_max_n"):
        a, b = getattr(local.measures, name), getattr(remote.measures, name)
        assert a.tobytes() == b.tobytes(), name  # bit for bit, chunk by chunk
    assert local.level_n == remote.level_n
    assert local.measures.force_n.keys() == remote.measures.force_n.keys()


TINY_SWEEP = """
base = "wall_press"
seeds = 2
[set]
duration_s = 0.3
[grid]
"wall.stiffness_n_per_mm" = [0.4, 0.8]
"estimator.name" = ["raw", "smoother", "kalman"]
"""


class KillingOnce(RayExecutor):
    """Ray, but every chunk's first worker dies mid-chunk (a marker file per chunk)."""

    def __init__(self, markers: Path):
        self._markers = markers  # the cluster is running: RayExecutor joins it
        super().__init__(cpus_per_task=1)

    def run(self, work, payloads, on_done, shared=None):
        markers = self._markers

        def dying_work(payload, nthread, shared=None):
            marker = markers / f"chunk_{payload.index}"
            if not marker.exists():
                marker.write_text("died once")
                os._exit(1)
            return work(payload, nthread, shared)

        super().run(dying_work, payloads, on_done, shared)

    def shutdown(self):
        pass  # the module's cluster outlives this executor


def _tiny_plan(tmp_path):
    from mhi_mujoco.studies.sweep.grid import load_sweep, plan_sweep

    path = tmp_path / "tiny.toml"
    path.write_text(TINY_SWEEP)
    return plan_sweep(load_sweep(str(path)), chunk_trials=5)


@pytest.mark.slow
def test_a_sweep_on_ray_writes_the_local_results_bit_for_bit(cluster, tmp_path):
    from mhi_mujoco.cli import main

    path = tmp_path / "tiny.toml"
    path.write_text(TINY_SWEEP)
    common = ["sweep", str(path), "--chunk-trials", "5"]
    assert main([*common, "--out", str(tmp_path / "local"), "--nthread", "1"]) == 0
    assert main([*common, "--out", str(tmp_path / "ray"), "--executor", "ray"]) == 0
    local, remote = tmp_path / "local", tmp_path / "ray"
    for name in ("results.csv", "results.parquet", "sweep.png"):
        assert (local / name).read_bytes() == (remote / name).read_bytes(), name
    assert len((local / "results.csv").read_text().splitlines()) == 1 + 12  # every trial once
    # sweep.json differs only where it describes the run: executor, workers, timing.
    a, b = (json.loads((d / "sweep.json").read_text()) for d in (local, remote))
    timing = {"executor", "workers", "wall_time_s", "chunk_wall_time_s"}
    timing.add("trial_seconds_per_wall_second")
    assert {k for k in a if a[k] != b[k]} <= timing and a["executor"]["executor"] == "local"


@pytest.mark.slow
def test_a_sweep_whose_workers_die_finishes_with_every_row_once(cluster, tmp_path):
    from mhi_mujoco.studies.sweep.report import run_sweep_files

    plan = _tiny_plan(tmp_path)
    (tmp_path / "markers").mkdir()
    run_sweep_files(plan, tmp_path / "clean", lambda: LocalExecutor(nthread=1))
    run_sweep_files(plan, tmp_path / "killed", lambda: KillingOnce(tmp_path / "markers"))
    died = sorted(p.name for p in (tmp_path / "markers").iterdir())
    assert died == [f"chunk_{i}" for i in range(len(plan.chunks))]  # every chunk died once
    clean = (tmp_path / "clean" / "results.csv").read_bytes()
    assert (tmp_path / "killed" / "results.csv").read_bytes() == clean


@pytest.mark.slow
def test_the_experiment_command_takes_the_ray_executor(cluster, tmp_path):
    import json

    from mhi_mujoco.cli import main

    small = [
        "--set", "protocol.subjects=2", "--set", "protocol.stiffness_count=3",
        "--set", "protocol.trial_s=0.5", "--set", "protocol.chunk_trials=4",
        "--set", "protocol.panels=20",
    ]  # fmt: skip
    assert main(["experiment", "paper_table2", "--out", str(tmp_path / "l"), *small]) == 0
    ray_run = ["--executor", "ray", "--cpus-per-task", "1"]
    assert main(["experiment", "paper_table2", "--out", str(tmp_path / "r"), *small, *ray_run]) == 0
    local = json.loads((tmp_path / "l" / "results.json").read_text())
    remote = json.loads((tmp_path / "r" / "results.json").read_text())
    assert remote["thresholds_n_per_mm"] == local["thresholds_n_per_mm"]
    assert (tmp_path / "r" / "trials.csv").read_bytes() == (
        tmp_path / "l" / "trials.csv"
    ).read_bytes()


@pytest.mark.parametrize(
    ("address", "error", "message"),
    [
        ("127.0.0.9:6399", ExecutorError, r"no Ray cluster answers there"),  # refused at once
        ("nonsense", ScenarioError, r"expected auto or HOST:PORT"),
    ],
)
@pytest.mark.slow
def test_an_address_where_no_cluster_answers_fails_at_once(address, error, message):
    # Ray itself would wait minutes for the cluster; the executor asks first.
    from mhi_mujoco.studies.executors import _probe

    with pytest.raises(error, match=message):
        _probe(address)


@pytest.mark.slow
def test_a_prior_study_on_ray_writes_the_local_draws_bit_for_bit(cluster, tmp_path):
    from mhi_mujoco.cli import main

    small = [
        "--set", "draws=4", "--set", "simulations=2", "--set", "protocol.subjects=2",
        "--set", "protocol.stiffness_count=3", "--set", "protocol.trial_s=0.5",
        "--set", "protocol.chunk_trials=6",
    ]  # fmt: skip
    assert main(["sweep", "prior", "--out", str(tmp_path / "l"), "--nthread", "1", *small]) == 0
    ray_run = ["--executor", "ray", "--cpus-per-task", "1"]
    assert main(["sweep", "prior", "--out", str(tmp_path / "r"), *small, *ray_run]) == 0
    local, remote = tmp_path / "l", tmp_path / "r"
    assert (local / "prior.csv").read_bytes() == (remote / "prior.csv").read_bytes()
    a, b = (json.loads((d / "prior.json").read_text()) for d in (local, remote))
    assert a["predictive"] == b["predictive"] and a["inverse"] == b["inverse"]
