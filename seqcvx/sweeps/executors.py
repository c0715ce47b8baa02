"""Where the tasks of a :func:`~seqcvx.sweep` run: this process, local worker processes or a Dask cluster.

A *task* is a module-level function and its arguments; the function returns an iterable
of picklable items (a generator, typically).  :meth:`Executor.run` yields
``(task index, item)`` pairs as the items arrive, each item of each task exactly once
and the items of one task in their order, and ``(task index, TaskLost(reason))`` for a
task that could not be finished: nothing is dropped silently.

- :class:`Serial` runs the tasks one after the other in this process.
- :class:`LocalProcesses` keeps a few worker processes of its own, each running one task
  at a time and sending each item back as soon as it is made.  A worker that dies (killed,
  out of memory, a crash in compiled code) is replaced, and its task is run again from the
  start in the new worker; the items already received are not repeated.  A task whose
  worker dies on every one of ``attempts`` tries is reported lost.
- :class:`DaskExecutor` submits one Dask task per task to a ``dask.distributed`` cluster.
  Dask reruns the task of a worker that dies on another worker (up to the scheduler's
  ``distributed.scheduler.allowed-failures``) and then reports ``KilledWorker``, which
  becomes a :class:`TaskLost`.

:func:`make_executor` turns the ``executor`` argument of :func:`~seqcvx.sweep` into one of these.
"""

from __future__ import annotations

import abc
import multiprocessing
import os
import signal
import sys
import threading
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from multiprocessing.connection import wait
from typing import Any

from threadpoolctl import threadpool_limits

__all__ = ["TaskLost", "Executor", "Serial", "LocalProcesses", "DaskExecutor", "make_executor", "local_cores",
           "WORKER_THREADS"]

#: A task: a module-level function returning an iterable of picklable items, and its positional arguments.
Task = tuple[Callable[..., Iterable[Any]], tuple[Any, ...]]


@dataclass(frozen=True)
class TaskLost:
    """What an executor yields in place of the remaining items of a task it could not finish.

    Attributes
    ----------
    reason : str
        Why: the worker died on every attempt, or the task raised (type and message).
    """

    reason: str


def _failure(exc: BaseException) -> str:
    """One line naming an exception: its type and message."""
    return f"{type(exc).__name__}: {exc}"


def local_cores() -> int:
    """The number of cores this process may run on.

    Returns
    -------
    int
        ``len(os.sched_getaffinity(0))`` where the platform has it, else ``os.cpu_count()`` (at least 1).
    """
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


class Executor(abc.ABC):
    """Runs tasks and yields their items; see the module docstring for the guarantees."""

    #: A short description for reports ("serial", "2 local processes", ...).
    description: str = ""

    @abc.abstractmethod
    def run(self, tasks: Sequence[Task]) -> Iterator[tuple[int, Any]]:
        """Run ``tasks``; their items as they arrive.

        Parameters
        ----------
        tasks : sequence of (function, args)
            ``function(*args)`` returns an iterable of picklable items.

        Returns
        -------
        iterator of (int, object)
            The index of the task in ``tasks`` and one of its items, or a :class:`TaskLost`
            once, after which that task yields nothing more.
        """


class Serial(Executor):
    """Every task in this process, one after the other (nothing needs to be picklable)."""

    description = "serial"

    def run(self, tasks: Sequence[Task]) -> Iterator[tuple[int, Any]]:
        """Run ``tasks`` in order in this process.

        Parameters
        ----------
        tasks : sequence of (function, args)
            Nothing in them needs to pickle.

        Yields
        ------
        (int, object)
            Task index and item as the task makes it, or :class:`TaskLost` if the task raised.
        """
        for index, (function, args) in enumerate(tasks):
            try:
                for item in function(*args):
                    yield index, item
            except Exception as exc:  # noqa: BLE001 - reported as the task's loss, as the other executors do
                yield index, TaskLost(_failure(exc))


#: Threads a worker's numerical libraries (OpenBLAS, OpenMP) may use: the workers are the parallelism, and two
#: processes each running OpenBLAS on both cores of a 2-core machine made the car's solves 1.3 times slower.
WORKER_THREADS = 1

# Messages from a worker process to the parent.
_ITEM, _DONE, _FAILED = "item", "done", "failed"


def _worker_loop(connection: Any) -> None:
    """Body of a worker process: run the tasks received on ``connection`` until it sends None."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle: it stops the workers
    threadpool_limits(WORKER_THREADS)  # for the process's life
    while (task := connection.recv()) is not None:
        function, args = task
        try:
            for item in function(*args):
                connection.send((_ITEM, item))
        except Exception as exc:  # noqa: BLE001 - the parent reports it as the task's loss
            connection.send((_FAILED, _failure(exc)))
        else:
            connection.send((_DONE, None))


def _start_context() -> multiprocessing.context.BaseContext:
    """On Linux, ``fork`` while this process has a single thread (workers start in milliseconds, seqcvx
    already imported); otherwise ``forkserver`` with seqcvx preloaded (forking a threaded process, or on
    macOS any process, is unsafe), or ``spawn`` where neither exists (Windows)."""
    methods = multiprocessing.get_all_start_methods()
    if sys.platform.startswith("linux") and "fork" in methods and threading.active_count() == 1:
        return multiprocessing.get_context("fork")
    if "forkserver" in methods:
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(["seqcvx"])
        return context
    return multiprocessing.get_context("spawn")


class _Worker:
    """One worker process, the parent's end of its pipe, and the task it runs."""

    def __init__(self, context: multiprocessing.context.BaseContext) -> None:
        self.connection, child = context.Pipe()
        self.process = context.Process(target=_worker_loop, args=(child,), daemon=True)
        self.process.start()
        child.close()
        self.task: int | None = None
        self.sent = 0  # items of the current attempt received so far

    def give(self, index: int, task: Task) -> None:
        self.task, self.sent = index, 0
        self.connection.send(task)

    def messages(self) -> tuple[list[tuple[str, Any]], bool]:
        """The messages waiting in the pipe, and whether the worker has gone (its pipe closed)."""
        received = []
        try:
            while self.connection.poll():
                received.append(self.connection.recv())
        except (EOFError, OSError):
            return received, True
        return received, not self.process.is_alive()

    def death(self) -> str:
        self.process.join(timeout=5.0)
        code = self.process.exitcode
        if code is not None and code < 0:
            try:
                return f"killed by signal {signal.Signals(-code).name}"
            except ValueError:
                return f"killed by signal {-code}"
        return f"exit code {code}"

    def stop(self) -> None:
        if self.process.is_alive() and self.task is None:
            try:
                self.connection.send(None)
            except OSError:
                pass
            self.process.join(timeout=5.0)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(timeout=5.0)
        self.connection.close()


class LocalProcesses(Executor):
    """Tasks on ``workers`` local processes; a task whose worker dies is rerun in a fresh one.

    Parameters
    ----------
    workers : int
        Number of worker processes (at most one per task is started).
    attempts : int
        Tries per task: a task whose worker dies this many times is reported lost.
    """

    def __init__(self, workers: int, *, attempts: int = 2) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"'workers' must be an integer >= 1, got {workers!r}.")
        if isinstance(attempts, bool) or not isinstance(attempts, int) or attempts < 1:
            raise ValueError(f"'attempts' must be an integer >= 1, got {attempts!r}.")
        self.workers, self.attempts = workers, attempts
        self.description = f"{workers} local process{'es' if workers > 1 else ''}"

    def run(self, tasks: Sequence[Task]) -> Iterator[tuple[int, Any]]:
        """Run ``tasks`` on the worker processes, in order of submission as workers become free.

        Parameters
        ----------
        tasks : sequence of (function, args)
            Picklable: they are sent to the workers.

        Yields
        ------
        (int, object)
            Task index and item as soon as the worker sends it, or :class:`TaskLost` when the task
            raised or its worker died on every attempt.
        """
        context = _start_context()
        pending = deque(range(len(tasks)))
        delivered = [0] * len(tasks)  # items yielded per task, over all its attempts
        tries = [0] * len(tasks)
        idle: list[_Worker] = []
        busy: list[_Worker] = []
        try:
            while pending or busy:
                while pending and (idle or len(busy) < self.workers):
                    worker = idle.pop() if idle else _Worker(context)
                    index = pending.popleft()
                    try:
                        worker.give(index, tasks[index])
                    except OSError:  # it died while idle: not the task's fault, give it to another
                        worker.task = None
                        worker.stop()
                        pending.appendleft(index)
                        continue
                    tries[index] += 1
                    busy.append(worker)
                ready = set(wait([w.connection for w in busy] + [w.process.sentinel for w in busy]))
                for worker in [w for w in busy if {w.connection, w.process.sentinel} & ready]:
                    received, gone = worker.messages()
                    index = worker.task
                    for kind, payload in received:
                        if kind == _ITEM:
                            worker.sent += 1
                            if worker.sent > delivered[index]:  # a rerun repeats the items already given
                                delivered[index] += 1
                                yield index, payload
                        else:
                            if kind == _FAILED:
                                yield index, TaskLost(payload)
                            worker.task = None
                            break
                    if worker.task is None:  # finished: free for the next task, unless it has gone since
                        busy.remove(worker)
                        if gone:
                            worker.stop()
                        else:
                            idle.append(worker)
                    elif gone:
                        busy.remove(worker)
                        reason = worker.death()
                        worker.stop()
                        if tries[index] < self.attempts:
                            pending.appendleft(index)
                        else:
                            yield index, TaskLost(f"the worker process died ({reason}) on each of "
                                                  f"{tries[index]} attempts")
        finally:
            for worker in idle + busy:
                worker.stop()


def _collect(function: Callable[..., Iterable[Any]], args: tuple[Any, ...]) -> list[Any]:
    """A task's items as one list: what a Dask task returns (its numerical libraries on ``WORKER_THREADS``)."""
    with threadpool_limits(WORKER_THREADS):
        return list(function(*args))


class DaskExecutor(Executor):
    """Tasks on a ``dask.distributed`` cluster, one Dask task per task.

    Parameters
    ----------
    client : distributed.Client or str
        A connected client, or the address of a scheduler (``"tcp://host:8786"``) to
        connect to for the duration of :meth:`run`.
    """

    def __init__(self, client: Any) -> None:
        self.client = client
        self.description = f"Dask at {client}" if isinstance(client, str) else f"Dask ({_dask_workers(client)} workers)"

    def run(self, tasks: Sequence[Task]) -> Iterator[tuple[int, Any]]:
        """Submit every task at once and yield each one's items when it has finished.

        Parameters
        ----------
        tasks : sequence of (function, args)
            Pickled by Dask (cloudpickle) and sent to its workers.

        Yields
        ------
        (int, object)
            Task index and item, or :class:`TaskLost` for a task that raised or whose workers
            kept dying (``KilledWorker``).
        """
        from distributed import Client, as_completed

        client = Client(self.client, set_as_default=False) if isinstance(self.client, str) else self.client
        futures = {}
        try:
            for index, (function, args) in enumerate(tasks):
                futures[client.submit(_collect, function, args, pure=False)] = index
            for future in as_completed(futures):
                index = futures[future]
                try:
                    items = future.result()
                except Exception as exc:  # noqa: BLE001 - KilledWorker or the task's own error: reported
                    yield index, TaskLost(_failure(exc))
                    continue
                for item in items:
                    yield index, item
        finally:
            client.cancel([future for future in futures if not future.done()])
            if client is not self.client:
                client.close()


def _dask_workers(client: Any) -> int:
    return len(client.scheduler_info().get("workers", {}))


def _is_dask_client(value: Any) -> bool:
    return any(cls.__module__.startswith("distributed") and cls.__name__ == "Client" for cls in type(value).__mro__)


def make_executor(executor: Any) -> Executor:
    """The :class:`Executor` that the ``executor`` argument of :func:`~seqcvx.sweep` names.

    Parameters
    ----------
    executor : None, "serial", int, Executor, distributed.Client or str
        None: one local process per core (:func:`local_cores`); ``"serial"``: this process;
        an integer: that many local processes; an :class:`Executor` as it is; a Dask client,
        or a scheduler address such as ``"tcp://127.0.0.1:8786"`` (needs ``seqcvx[dask]``).

    Returns
    -------
    Executor

    Raises
    ------
    ValueError
        For anything else, or a string that is neither ``"serial"`` nor an address.
    ImportError
        For a scheduler address when ``distributed`` is not installed.
    """
    if executor is None:
        return LocalProcesses(local_cores())
    if isinstance(executor, Executor):
        return executor
    if executor == "serial":
        return Serial()
    if isinstance(executor, int) and not isinstance(executor, bool):
        return LocalProcesses(executor)
    if isinstance(executor, str) and "://" in executor:
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise ImportError(f"executor={executor!r} needs Dask: pip install 'seqcvx[dask]'.") from None
        return DaskExecutor(executor)
    if _is_dask_client(executor):
        return DaskExecutor(executor)
    raise ValueError(
        "'executor' must be None (local processes on all cores), 'serial', a number of local processes, "
        f"a dask.distributed Client or a scheduler address like 'tcp://host:8786'; got {executor!r}.")
