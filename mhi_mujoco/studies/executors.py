"""Where chunks of trials run: here, one after the other, or as tasks on a Ray cluster.

A sweep or an experiment cuts its trials into chunks (each one ``mujoco.batch`` batch)
and hands them to an executor with a *chunk function*: a module-level function
``work(payload, nthread) -> result`` that builds and runs its own batch with ``nthread``
threads and returns its reduced results (metrics only: no per-tick series). With
``shared`` (what every chunk needs, such as the compiled models) it is called as
``work(payload, nthread, shared)``; Ray sends ``shared`` to the object store once. The
executor calls ``on_done(index, result)`` on the driver as each chunk finishes, in the
order they finish, so that the caller can checkpoint every chunk as it arrives.

- ``local``: the chunks in order, in this process, each with the caller's thread count
  (0: every core).
- ``ray``: one Ray task per chunk, each reserving ``cpus_per_task`` CPUs and running its
  batch with exactly that many threads (never 0, which would mean every core of the node
  and oversubscribe it). A task whose worker dies is retried (``max_retries``); an error
  raised by the chunk function itself is not retried: it ends the run with that error.
  Without an address a local Ray instance is started; ``auto`` or ``HOST:PORT`` joins a
  running cluster.
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import os
import socket
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Protocol

from mhi_mujoco.core.errors import MhiError, ScenarioError
from mhi_mujoco.core.registry import Registry

# Retries of a chunk whose worker process died (a crash, an OOM kill, a lost node).
MAX_RETRIES = 3

ChunkFunction = Callable[..., Any]  # work(payload, nthread[, shared]) -> result
OnDone = Callable[[int, Any], None]


class ExecutorError(MhiError):
    """An executor cannot be set up (Ray missing, no cluster at the address)."""


class Executor(Protocol):
    """Runs chunk functions; see the module doc.

    Attributes:
      name: ``local`` or ``ray``.
      workers: how many chunks can run at once.
    """

    name: str

    @property
    def workers(self) -> int: ...  # read-only: the executors compute it

    def run(
        self, work: ChunkFunction, payloads: Sequence[Any], on_done: OnDone, shared: Any = None
    ) -> None:
        """Run ``work(payload, nthread[, shared])`` for every payload; ``on_done(i, result)``
        on each as it finishes."""

    def describe(self) -> dict[str, Any]:
        """What ran where, for a report (``sweep.json``)."""

    def shutdown(self) -> None:
        """Release what the executor started."""


@dataclasses.dataclass
class LocalExecutor:
    """The chunks one after the other, in this process.

    Args:
      nthread: threads of each batch (0: every core).
    """

    nthread: int = 0
    name: str = "local"

    @classmethod
    def from_options(cls, *, nthread: int = 0, address: str | None = None, **_) -> LocalExecutor:
        """The executor ``--executor local`` makes, from the command's options."""
        if address is not None:
            raise ScenarioError("--address is for --executor ray; the local executor has none")
        return cls(nthread=nthread)

    @property
    def workers(self) -> int:
        return 1

    def run(
        self, work: ChunkFunction, payloads: Sequence[Any], on_done: OnDone, shared: Any = None
    ) -> None:
        extra = () if shared is None else (shared,)
        for index, payload in enumerate(payloads):
            on_done(index, work(payload, self.nthread, *extra))

    def describe(self) -> dict[str, Any]:
        return {
            "executor": "local",
            "workers": 1,
            "nthread": self.nthread,
            "cpus": os.cpu_count(),
        }

    def shutdown(self) -> None:
        pass


class RayExecutor:
    """One Ray task per chunk.

    Args:
      address: None to start a local Ray instance, ``auto`` or ``HOST:PORT`` to join a
        running cluster.
      cpus_per_task: CPUs each task reserves, and the threads of its batch (>= 1).
      num_cpus: CPUs of a local instance started here (None: every core).
      node_ip_address: the address this node uses for Ray's traffic (None: Ray's own
        choice, the machine's primary interface). A loopback address such as
        ``127.0.0.2`` keeps a local instance's traffic on this machine (Ray replaces
        ``127.0.0.1`` itself by the primary interface's address).

    Raises:
      ExecutorError: Ray is not installed, or the cluster cannot be joined.
    """

    name = "ray"

    @classmethod
    def from_options(
        cls,
        *,
        address: str | None = None,
        cpus_per_task: int = 1,
        node_ip_address: str | None = None,
        **_,
    ) -> RayExecutor:
        """The executor ``--executor ray`` makes, from the command's options."""
        return cls(address=address, cpus_per_task=cpus_per_task, node_ip_address=node_ip_address)

    def __init__(
        self,
        address: str | None = None,
        cpus_per_task: int = 1,
        num_cpus: int | None = None,
        node_ip_address: str | None = None,
    ):
        if cpus_per_task < 1:
            raise ScenarioError(
                f"--cpus-per-task = {cpus_per_task}: a Ray task needs at least 1 CPU "
                "(its batch runs with exactly that many threads)"
            )
        ray = import_ray()
        self._ray = ray
        self.cpus_per_task = cpus_per_task
        self._started = False
        if not ray.is_initialized():
            if address not in (None, "auto"):
                _probe(address)  # Ray itself waits minutes for a cluster that is not there
            where = {} if node_ip_address is None else {"_node_ip_address": node_ip_address}
            try:
                if address is None:
                    ray.init(
                        num_cpus=num_cpus, include_dashboard=False, log_to_driver=False, **where
                    )
                else:
                    ray.init(address=address, log_to_driver=False, **where)
            except Exception as error:  # Ray's own errors: no cluster, refused token, ...
                message = " ".join(str(error).split())[:300]
                raise ExecutorError(
                    "--executor ray: cannot "
                    + ("start a local Ray instance" if address is None else f"join {address!r}")
                    + f": {type(error).__name__}: {message}"
                ) from None
            self._started = True
        self._remote = ray.remote(_run_task).options(
            num_cpus=cpus_per_task, max_retries=MAX_RETRIES, retry_exceptions=False
        )

    @property
    def workers(self) -> int:
        cpus = int(self._ray.cluster_resources().get("CPU", 1))
        return max(1, cpus // self.cpus_per_task)

    def run(
        self, work: ChunkFunction, payloads: Sequence[Any], on_done: OnDone, shared: Any = None
    ) -> None:
        ray = self._ray
        work_ref = ray.put(work)
        shared_ref = None if shared is None else ray.put(shared)  # once, for every task
        # A bounded window of tasks in flight, the next submitted as one finishes: the
        # driver builds (and the object store holds) only that many chunks at a time.
        window = max(2, 2 * self.workers)
        upcoming = iter(range(len(payloads)))
        pending: dict[Any, int] = {}

        def submit(count: int) -> None:
            for index in itertools.islice(upcoming, count):
                ref = self._remote.remote(work_ref, payloads[index], self.cpus_per_task, shared_ref)
                pending[ref] = index

        submit(window)
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    index = pending.pop(ref)
                    on_done(index, _get(ray, ref))
                submit(len(done))
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise

    def describe(self) -> dict[str, Any]:
        resources = self._ray.cluster_resources()
        nodes = [n for n in self._ray.nodes() if n.get("Alive")]
        return {
            "executor": "ray",
            "workers": self.workers,
            "cpus_per_task": self.cpus_per_task,
            "nthread": self.cpus_per_task,
            "cluster_cpus": resources.get("CPU"),
            "nodes": len(nodes),
            "ray": self._ray.__version__,
        }

    def shutdown(self) -> None:
        if self._started:
            self._ray.shutdown()
            self._started = False


def _run_task(work: ChunkFunction, payload: Any, nthread: int, shared: Any) -> Any:
    """The body of a Ray task: the chunk function with the task's thread count (Ray has
    already fetched ``work`` and ``shared`` from the object store)."""
    return work(payload, nthread) if shared is None else work(payload, nthread, shared)


def _get(ray, ref) -> Any:
    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as error:
        # The chunk function raised: the same error, as the local executor would give.
        cause = getattr(error, "cause", None)
        if isinstance(cause, MhiError):
            raise type(cause)(*cause.args) from None
        raise ExecutorError("a Ray task failed: " + " ".join(str(error).split())[:300]) from None
    except ray.exceptions.WorkerCrashedError:
        raise ExecutorError(
            f"a Ray task's worker died {MAX_RETRIES + 1} times; the chunk was given up"
        ) from None


# How long a cluster's address may take to answer [s].
_PROBE_TIMEOUT_S = 10.0


def _probe(address: str) -> None:
    """Raise ExecutorError unless something listens at ``HOST:PORT``."""
    host, sep, port = address.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ScenarioError(f"--address {address!r}: expected auto or HOST:PORT")
    try:
        socket.create_connection((host.strip("[]"), int(port)), _PROBE_TIMEOUT_S).close()
    except OSError as error:
        raise ExecutorError(
            f"--address {address}: no Ray cluster answers there ({error.strerror or error}); "
            "start one with ray start --head, or leave --address out for a local instance"
        ) from None


def import_ray():
    """The ``ray`` module, or a one-line error saying how to install it."""
    try:
        import ray
    except ImportError:
        raise ExecutorError(
            "--executor ray needs Ray: install the extra with pip install -e '.[ray]' "
            "(or pip install 'mhi-mujoco[ray]')"
        ) from None
    return ray


def _check_executor(name: str, cls: object, where: str) -> None:
    if not callable(getattr(cls, "from_options", None)):
        raise ExecutorError(
            f"executor {name!r}{where}: {cls!r} has no from_options(**options) classmethod"
        )


class ExecutorClass(Protocol):
    """What the registry holds: a class whose ``from_options`` classmethod makes its
    executor from all of a command's options, as keywords (ignoring those it has no use for)."""

    def from_options(self, **options: Any) -> Executor: ...


# Where chunks can run; a cluster of another kind joins through the entry-point group.
EXECUTORS: Registry[ExecutorClass] = Registry(
    "executor",
    "mhi_mujoco.executors",
    check=_check_executor,
    builtins={
        "local": "mhi_mujoco.studies.executors:LocalExecutor",
        "ray": "mhi_mujoco.studies.executors:RayExecutor",
    },
    error=ExecutorError,
)


def make_executor(
    name: str,
    *,
    nthread: int = 0,
    address: str | None = None,
    cpus_per_task: int = 1,
    node_ip_address: str | None = None,
) -> Executor:
    """The executor registered as ``name`` (``local`` or ``ray``); see the classes for
    the rest."""
    if name not in EXECUTORS:
        raise ScenarioError(EXECUTORS.unknown("--executor", name))
    return EXECUTORS.get(name).from_options(
        nthread=nthread,
        address=address,
        cpus_per_task=cpus_per_task,
        node_ip_address=node_ip_address,
    )


@contextlib.contextmanager
def started(start_executor: Callable[[], Executor] | None) -> Iterator[Executor | None]:
    """The executor ``start_executor`` makes (None without one: the study runs here),
    shut down when the body ends or fails."""
    executor = None if start_executor is None else start_executor()
    try:
        yield executor
    finally:
        if executor is not None:
            executor.shutdown()
