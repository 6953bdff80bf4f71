"""Where the tasks of a set run: a local process pool (the default) or a Dask cluster.

``generate-set``, ``check-grasps`` and ``study`` hand their independent tasks (one sequence
to generate, one trial to check, one sequence to track and score) to :func:`run_tasks`, which
yields ``(index, outcome)`` pairs as tasks finish, in completion order. The callers sort what
they aggregate by the task's name, so the files they write do not depend on the executor or on
the order in which workers finish (tested: byte-identical study CSVs under both).

``local`` (:class:`LocalExecutor`): ``jobs`` worker processes started by ``spawn``, so that
no OpenGL state is inherited. ``dask`` (:class:`DaskExecutor`): ``scheduler=None`` starts a
``distributed.LocalCluster`` of ``jobs`` single-threaded worker processes on this machine;
``scheduler="tcp://host:8786"`` joins an existing cluster, whose workers must have the
testbed installed and see the output folder at the same path (a shared file system).

A worker that dies mid-task (killed, out of memory, a segfault in a native library) costs that
task, not the run. Dask reschedules the task on another worker by itself and gives up after
its ``distributed.scheduler.allowed-failures`` (default 3) with ``KilledWorker``. The local pool
is rebuilt when a worker dies: the tasks that were running are run again, up to
:data:`MAX_ATTEMPTS` times each. Either way, a task that keeps killing its worker comes back as
a :class:`TaskFailed` outcome; the other tasks go on, and the caller reports the failures.
Because every task either resumes or skips finished work, a rerun is safe.
"""

from __future__ import annotations

import multiprocessing as mp
import uuid
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

#: How often the local pool runs a task whose worker died before giving up on it.
MAX_ATTEMPTS = 3
EXECUTORS = ("local", "dask")


class TaskFailed:
    """The outcome of a task that did not finish: why, in one line."""

    def __init__(self, message: str):
        self.message = message

    def __repr__(self):
        return f"TaskFailed({self.message!r})"


class ExecutorError(ValueError):
    """A bad executor choice or an unreachable scheduler (one line)."""


def run_tasks(fn, items, *, executor: str = "local", jobs: int = 1, scheduler: str | None = None):
    """Run ``fn(item)`` for every item; yield ``(index, result)`` as each finishes. ``result``
    is a :class:`TaskFailed` where the worker died too often; an exception raised by ``fn``
    itself propagates (it is a bug or a bad input, the same on every worker)."""
    items = list(items)
    if not items:
        return
    if executor == "local":
        if scheduler is not None:
            raise ExecutorError("--scheduler needs --executor dask")
        yield from _run_local(fn, items, jobs)
    elif executor == "dask":
        yield from _run_dask(fn, items, jobs, scheduler)
    else:
        raise ExecutorError(f"--executor: {executor!r} is not one of {', '.join(EXECUTORS)}")


_LOST = object()


def _pool_round(fn, items, indices, workers):
    """One pool over ``indices``: yields (index, result), or (index, _LOST) for every task the
    pool lost when a worker died (running or still queued: the pool cannot tell them apart)."""
    with ProcessPoolExecutor(max_workers=max(1, min(workers, len(indices))), mp_context=mp.get_context("spawn")) as pool:
        running = {pool.submit(fn, items[i]): i for i in indices}
        while running:
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in finished:
                i = running.pop(fut)
                try:
                    yield i, fut.result()
                except BrokenProcessPool:
                    yield i, _LOST


def _run_local(fn, items, jobs):
    """Rounds of a process pool. A task lost with a dead worker goes into the next round; one
    lost :data:`MAX_ATTEMPTS` times runs alone in a pool of its own, where a death is its own:
    then it is a :class:`TaskFailed`. A task that only shared a pool with the culprit finishes."""
    lost = [0] * len(items)
    todo = list(range(len(items)))
    while todo:
        shared = [i for i in todo if lost[i] < MAX_ATTEMPTS]
        alone = [i for i in todo if lost[i] >= MAX_ATTEMPTS]
        todo = []
        for i, result in _pool_round(fn, items, shared, jobs) if shared else ():
            if result is _LOST:
                lost[i] += 1
                todo.append(i)
            else:
                yield i, result
        for i in alone:
            for _, result in _pool_round(fn, items, [i], 1):
                yield i, (TaskFailed(f"its worker process died {lost[i] + 1} times") if result is _LOST else result)
        todo.sort()


def _run_dask(fn, items, jobs, scheduler):
    try:
        from distributed import Client, LocalCluster, as_completed
        from distributed.scheduler import KilledWorker
    except ImportError:  # pragma: no cover - distributed is a dependency
        raise ExecutorError("--executor dask needs the 'distributed' package (pip install distributed)") from None
    cluster = None
    try:
        if scheduler is None:
            cluster = LocalCluster(n_workers=max(1, jobs), threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=40)
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout=10)
            except (OSError, TimeoutError) as e:
                raise ExecutorError(f"--scheduler {scheduler}: cannot reach a Dask scheduler ({e.__class__.__name__})") from None
        with client:
            # keys unique to this run (a shared cluster must not merge two users' tasks), in item order
            run = uuid.uuid4().hex[:12]
            futures = [client.submit(fn, item, pure=False, key=f"grasp-{run}-{i}") for i, item in enumerate(items)]
            index = {f.key: i for i, f in enumerate(futures)}
            for fut in as_completed(futures):
                i = index[fut.key]
                try:
                    result = fut.result()
                except KilledWorker as e:
                    result = TaskFailed(f"its worker died too often ({str(e).splitlines()[0][:200]})")
                yield i, result
                fut.release()
    finally:
        if cluster is not None:
            cluster.close()
