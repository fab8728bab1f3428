"""Where the per-agent work runs: in this process, or on a Dask cluster.

The stages hand an :class:`Executor` a module-level function, one shared object (the network,
a certificate) and a list of tasks (plain, picklable data) and get the results back in task
order. How the work is cut into tasks never depends on the executor (the stages cut it by a
fixed size), and a task's result depends only on its data, so a certificate is the same
wherever it was computed.

- :class:`InProcess` (``--workers 1``, the default): a plain loop; Dask is not imported.
- :class:`DaskExecutor`: a ``dask.distributed`` client, either of a ``LocalCluster`` of K
  single-threaded worker processes on the loopback interface started for the command, or of
  an existing scheduler (``--scheduler ADDRESS`` or the environment variable
  ``CERTIFY_SCHEDULER``). The shared object is scattered to every worker once; a worker
  compiles what it needs from it (interval programs, arb programs) on its first task and
  keeps it for the others. A task whose worker dies is rescheduled on another worker by the
  scheduler, and a task that fails is retried (``RETRIES``); when the cluster itself goes
  away, :class:`ClusterLostError` names the scheduler.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager, suppress
from typing import Any, Protocol, TypeVar

from certify.errors import ClusterLostError, UsageError

__all__ = [
    "SCHEDULER_VARIABLE",
    "DaskExecutor",
    "Executor",
    "InProcess",
    "SharedNetwork",
    "local_cores",
    "max_local_workers",
    "open_executor",
    "tune_worker_memory",
]

#: The environment variable naming a scheduler to use when --scheduler is not given.
SCHEDULER_VARIABLE = "CERTIFY_SCHEDULER"

#: How often the scheduler re-runs a task that raised (on top of rescheduling the tasks of
#: a worker that died, which Dask does by itself).
RETRIES = 2

#: Shared objects kept on the workers at once (a command shares the network, the
#: certificate's network for the check, an abstraction; online runs one network a horizon).
KEEP_SHARED = 4

#: Seconds to wait for a scheduler to answer before refusing the address.
CONNECT_TIMEOUT = 3

S = TypeVar("S")
T = TypeVar("T")
R = TypeVar("R")


class Executor(Protocol):
    """Runs ``fn(shared, task)`` for every task; results in task order."""

    #: Worker processes (1 for the in-process executor).
    workers: int
    #: One line saying where the work runs (printed by the command line).
    description: str

    def map(
        self,
        fn: Callable[[S, T], R],
        shared: S,
        tasks: Sequence[T],
        weights: Sequence[int] | None = None,
        done: Callable[[int], None] | None = None,
    ) -> list[R]:
        """``[fn(shared, t) for t in tasks]``; ``done(weight)`` as each task finishes."""
        ...


class InProcess:
    """Every task in this process, in order."""

    workers = 1
    description = "in this process"

    def map(
        self,
        fn: Callable[[S, T], R],
        shared: S,
        tasks: Sequence[T],
        weights: Sequence[int] | None = None,
        done: Callable[[int], None] | None = None,
    ) -> list[R]:
        """``[fn(shared, t) for t in tasks]``, calling ``done`` after each."""
        out = []
        for k, task in enumerate(tasks):
            out.append(fn(shared, task))
            if done is not None:
                done(weights[k] if weights is not None else 1)
        return out


class DaskExecutor:
    """Tasks on a ``dask.distributed`` cluster (see the module docstring).

    Parameters
    ----------
    client
        A connected ``distributed.Client``.
    address
        The scheduler's address, for messages.
    cluster
        The LocalCluster this executor started (closed with it), or None.
    """

    def __init__(self, client: Any, address: str, cluster: Any = None) -> None:
        self.client = client
        self.address = address
        self.cluster = cluster
        self._shared: dict[int, tuple[object, Any]] = {}
        self.workers = max(1, len(client.scheduler_info().get("workers", {})))
        where = "started on this machine" if cluster is not None else f"at {address}"
        self.description = f"Dask cluster {where}, {self.workers} worker(s)"

    @property
    def dashboard(self) -> str | None:
        """The dashboard's address, when the scheduler serves one."""
        try:
            services = self.client.scheduler_info().get("services", {})
        except Exception:  # only a courtesy line depends on it
            return None
        if "dashboard" not in services:
            return None
        link = getattr(self.client, "dashboard_link", None)
        return str(link) if link else None

    def _scatter(self, shared: object) -> Any:
        # One scatter per shared object and run: every later map reuses it.
        key = id(shared)
        if key not in self._shared or self._shared[key][0] is not shared:
            future = self.client.scatter(shared, broadcast=True, hash=False)
            self._shared[key] = (shared, future)
            while len(self._shared) > KEEP_SHARED:  # the oldest is released on the workers
                oldest = next(iter(self._shared))
                self._shared.pop(oldest)[1].release()
        return self._shared[key][1]

    def map(
        self,
        fn: Callable[[S, T], R],
        shared: S,
        tasks: Sequence[T],
        weights: Sequence[int] | None = None,
        done: Callable[[int], None] | None = None,
    ) -> list[R]:
        """Submit every task, report them as they finish, gather in task order."""
        if not tasks:
            return []
        from distributed import as_completed

        try:
            handle = self._scatter(shared)
            futures = [
                self.client.submit(fn, handle, task, pure=False, retries=RETRIES) for task in tasks
            ]
            position = {f.key: k for k, f in enumerate(futures)}
            for future in as_completed(futures, loop=self.client.loop):
                if future.status == "error":
                    future.result()  # re-raises the task's own exception
                if done is not None:
                    k = position[future.key]
                    done(weights[k] if weights is not None else 1)
            return list(self.client.gather(futures))
        except Exception as exc:
            if type(exc).__name__ == "KilledWorker":
                raise ClusterLostError(
                    f"A task on the Dask cluster at {self.address} ended the worker that ran it "
                    f"more than 3 times (out of memory?): {exc}; nothing was written."
                ) from None
            if _is_lost(exc):
                reason = getattr(exc, "reason", None) or " ".join(str(exc).split())[:120]
                raise ClusterLostError(
                    f"The Dask cluster at {self.address} went away during the run "
                    f"({type(exc).__name__}: {reason or 'connection lost'}); nothing was written."
                ) from None
            raise

    def close(self) -> None:
        """Disconnect, and stop the cluster if this executor started it."""
        # A cluster that is gone needs no closing.
        with suppress(Exception):
            self.client.close(timeout=CONNECT_TIMEOUT)
        if self.cluster is not None:
            with suppress(Exception):
                self.cluster.close(timeout=CONNECT_TIMEOUT)


class SharedNetwork:
    """A shared object that travels as its network alone.

    Subclasses compile what their tasks need from ``network`` lazily (interval programs, arb
    programs); unpickled on a worker, the object starts afresh from the network, so each
    worker compiles once and nothing compiled is ever pickled.
    """

    def __init__(self, network: Any) -> None:
        self.network = network

    def __getstate__(self) -> dict[str, object]:
        return {"network": self.network}

    def __setstate__(self, state: dict[str, Any]) -> None:
        tune_worker_memory()
        self.__init__(state["network"])  # type: ignore[misc]


def _is_lost(exc: BaseException) -> bool:
    """Whether ``exc`` says the scheduler or every worker is gone (not a task's own error)."""
    from asyncio import CancelledError
    from asyncio import TimeoutError as AsyncTimeout

    from distributed.comm.core import CommClosedError

    lost: tuple[type[BaseException], ...] = (
        CancelledError,
        CommClosedError,
        AsyncTimeout,
        TimeoutError,
        ConnectionError,
    )
    try:
        from distributed.client import FutureCancelledError

        lost = (*lost, FutureCancelledError)
    except ImportError:  # pragma: no cover - older distributed
        pass
    return isinstance(exc, lost)


def _quiet() -> None:
    """Keep Dask's own log lines off the terminal: the commands report what matters."""
    import logging

    import distributed  # noqa: F401 - configures the loggers first

    for name in list(logging.root.manager.loggerDict):
        if name == "distributed" or name.startswith("distributed."):
            logging.getLogger(name).setLevel(logging.CRITICAL)


def _connect(address: str, source: str) -> Any:
    from distributed import Client
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        _, location = parse_address(address, strict=False)
        parse_host_port(location)
    except ValueError as exc:
        raise UsageError(
            f"{source}{address}: not a scheduler address ({exc}); expected tcp://host:port."
        ) from None
    try:
        return Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise UsageError(
            f"{source}{address}: no Dask scheduler answered there within "
            f"{CONNECT_TIMEOUT} s ({reason})."
        ) from None


#: Dask settings of the clusters --workers starts: no fixed glibc trim threshold in the
#: workers (see :func:`tune_worker_memory`), and neither the statistical profiler nor the
#: 20 ms event-loop tick interrupting a single-threaded worker's computation.
LOCAL_CLUSTER_CONFIG: dict[str, object] = {
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
}


def _local_cluster(workers: int) -> tuple[Any, Any]:
    import logging

    import dask
    from distributed import Client, LocalCluster

    with dask.config.set(LOCAL_CLUSTER_CONFIG):
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0",
            silence_logs=logging.ERROR,
        )
    return cluster, Client(cluster, set_as_default=False)


_TUNED = [False]

#: glibc's mallopt parameters.
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3


def tune_worker_memory() -> None:
    """Give a worker process glibc's large-allocation behaviour back, once.

    Dask's nanny starts workers with ``MALLOC_TRIM_THRESHOLD_=65536``; any fixed trim
    threshold also pins glibc's mmap threshold at 128 KiB, so every large NumPy temporary of
    the search is mapped, faulted in and unmapped again (measured: the bounds search 1.3x
    slower). Clusters that ``--workers`` starts do not set it; on an external cluster the
    tasks' shared objects call this where they are unpickled, and it raises both thresholds.
    Written by hand with ctypes: no library exposes ``mallopt``. Elsewhere than glibc it does
    nothing.
    """
    if _TUNED[0] or "MALLOC_TRIM_THRESHOLD_" not in os.environ:
        return
    _TUNED[0] = True
    import ctypes
    import ctypes.util

    with suppress(OSError, AttributeError, TypeError):
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        libc.mallopt(_M_MMAP_THRESHOLD, 64 << 20)
        libc.mallopt(_M_TRIM_THRESHOLD, 256 << 20)


def local_cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on every platform
        return os.cpu_count() or 1


def max_local_workers() -> int:
    """Most worker processes ``--workers`` starts here: four per core (each worker holds its
    own compiled programs; beyond that a local cluster only thrashes, or never starts)."""
    return 4 * local_cores()


def _require_dask(option: str) -> None:
    """Refuse ``option`` in one line when the cluster extra is not installed.

    Raises
    ------
    UsageError
        When ``dask.distributed`` cannot be imported (the message names the extra).
    """
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise UsageError(
            f"{option}: work beyond one process needs Dask, which is not installed; install "
            "the cluster extra (pip install 'certify[cluster]', or pip install '.[cluster]' "
            "from a checkout)."
        ) from None


@contextmanager
def open_executor(workers: int | None = None, scheduler: str | None = None) -> Iterator[Executor]:
    """The executor a command asked for, closed (and its cluster stopped) on exit.

    ``scheduler`` (or, when neither it nor ``workers`` is given, the environment variable
    ``CERTIFY_SCHEDULER``) connects to an existing cluster; ``workers`` > 1 starts a
    LocalCluster of that many processes; otherwise the work stays in this process.

    Raises
    ------
    UsageError
        For both ``workers`` and ``scheduler``, a worker count below 1 or above
        :func:`max_local_workers`, or a scheduler that
        does not answer within CONNECT_TIMEOUT seconds.
    """
    if workers is not None and workers < 1:
        raise UsageError(f"--workers: expected a positive number of workers, got {workers}.")
    if workers is not None and workers > max_local_workers():
        raise UsageError(
            f"--workers {workers}: this machine has {local_cores()} core(s), and a local "
            f"cluster takes at most {max_local_workers()} worker processes; for more, start "
            "a Dask cluster on other machines and pass --scheduler ADDRESS."
        )
    if workers is not None and scheduler is not None:
        raise UsageError(
            "--workers and --scheduler: give one of them (a local cluster of K workers, or an "
            "existing scheduler), not both."
        )
    source = "--scheduler "
    if scheduler is None and workers is None:
        scheduler = os.environ.get(SCHEDULER_VARIABLE) or None
        source = SCHEDULER_VARIABLE + "="
    if scheduler is None and (workers or 1) == 1:
        yield InProcess()
        return
    _require_dask(f"{source}{scheduler}" if scheduler is not None else f"--workers {workers}")
    _quiet()
    if scheduler is not None:
        client, cluster, address = _connect(scheduler, source), None, scheduler
    else:
        cluster, client = _local_cluster(int(workers or 1))
        address = str(cluster.scheduler_address)
    executor = DaskExecutor(client, address, cluster)
    try:
        yield executor
    finally:
        executor.close()
