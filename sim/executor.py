"""Where the tasks of a set run: a local process pool (the default) or a Dask cluster.

``generate-set``, ``check-grasps`` and ``study`` hand their independent tasks (one sequence
to generate, one trial to check, one sequence to track and score) to :func:`run_tasks`, which
yields ``(index, outcome)`` pairs as tasks finish, in completion order. What the callers
aggregate they order by the set, not by completion: ``study.csv`` and ``aggregate.csv`` are
the same bytes under both executors (tested), and so are the sequences. (``check-grasps``
appends its CSV rows as trials finish, and ``set.json`` records each sequence's time: those
differ in order and timing, not in content.)

``local``: ``jobs`` worker processes started by ``spawn``, so that no OpenGL state is
inherited; at most ``jobs`` tasks are handed to the pool at a time, so a worker's death
implicates only the tasks that were running; the same holds for Dask (at most one task per
worker thread in flight). ``dask``: ``scheduler=None`` starts a
``distributed.LocalCluster`` of ``jobs`` single-threaded worker processes on this machine;
``scheduler="tcp://host:8786"`` joins an existing cluster, whose workers must have the
testbed installed and see the output folder at the same path (a shared file system).

A worker that dies mid-task (killed, out of memory, a segfault in a native library) costs that
task, not the run. Dask reschedules the task on another worker by itself and gives up after
its ``distributed.scheduler.allowed-failures`` (default 3) with ``KilledWorker``. The local pool
is rebuilt when a worker dies and the tasks that were running go into the next round; a task
lost :data:`MAX_ATTEMPTS` times runs once more alone, in a pool of its own, where a death can
only be its own. Either way, a task that keeps killing its worker comes back as a
:class:`TaskFailed` outcome; the other tasks go on, and the caller reports the failures.
Because every task either resumes or skips finished work, a rerun is safe.

An exception raised by the task itself (a bug, a bad input: the same on every worker) stops the
run at once, as does Ctrl-C, or a SIGTERM to the command (``grasp-testbed`` treats it as Ctrl-C:
:mod:`sim.cli`): the local pool's queued tasks are cancelled and its workers
terminated, and the Dask futures are cancelled.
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
    itself stops the run at once and propagates (module docstring)."""
    items = list(items)
    check_executor(executor, scheduler)
    if not items:
        return
    if executor == "local":
        yield from _run_local(fn, items, jobs)
    else:
        yield from _run_dask(fn, items, jobs, scheduler)


def check_executor(executor: str, scheduler: str | None):
    """ExecutorError for an unknown executor or a scheduler without Dask."""
    if executor not in EXECUTORS:
        raise ExecutorError(f"--executor: {executor!r} is not one of {', '.join(EXECUTORS)}")
    if executor == "local" and scheduler is not None:
        raise ExecutorError("--scheduler needs --executor dask")


_LOST, _UNSTARTED = object(), object()


def _terminate(pool):
    """Stop a process pool now: cancel what is queued, kill the workers (a task may run long)."""
    procs = list(getattr(pool, "_processes", {}).values())  # CPython's pool keeps them there
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    for proc in procs:
        proc.join(timeout=5)


def _pool_round(fn, items, indices, workers):
    """One pool over ``indices``, at most ``workers`` tasks handed to it at a time: yields
    (index, result), or (index, _LOST) for each task that was running when a worker died.
    Tasks never handed to the pool before that come back as (index, _UNSTARTED), to run again
    uncharged."""
    pool = ProcessPoolExecutor(max_workers=max(1, min(workers, len(indices))), mp_context=mp.get_context("spawn"))
    waiting = list(indices)
    running: dict = {}
    try:
        while waiting or running:
            while waiting and len(running) < workers:
                i = waiting.pop(0)
                try:
                    running[pool.submit(fn, items[i])] = i
                except BrokenProcessPool:
                    waiting.insert(0, i)
                    break
            if not running:  # the pool broke before anything could be handed to it
                break
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in finished:
                i = running.pop(fut)
                try:
                    result = fut.result()
                except BrokenProcessPool:
                    result = _LOST
                yield i, result
        for i in waiting:  # never started: not their fault
            yield i, _UNSTARTED
    except BaseException:
        _terminate(pool)
        raise
    else:
        pool.shutdown(wait=True)


def _run_local(fn, items, jobs):
    """Rounds of a process pool (module docstring); a task that only shared a pool with the
    culprit finishes."""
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
            elif result is _UNSTARTED:
                todo.append(i)
            else:
                yield i, result
        for i in alone:
            for _, result in _pool_round(fn, items, [i], 1):
                failed = result is _LOST or result is _UNSTARTED
                yield i, (TaskFailed(f"its worker process died {lost[i] + 1} times") if failed else result)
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
            name = getattr(fn, "__name__", "task").strip("_")
            # at most one task per worker thread in flight: Dask counts a worker's death against
            # every task assigned to that worker, so a task queued behind one that kills its
            # worker would be blamed too (and, after allowed-failures deaths, fail unrun)
            limit = max(1, sum(client.nthreads().values()))
            todo = iter(enumerate(items))
            index, live = {}, set()
            done = as_completed()

            def submit_next():
                nxt = next(todo, None)
                if nxt is not None:
                    i, item = nxt
                    f = client.submit(fn, item, pure=False, key=f"{name}-{run}-{i}")
                    index[f.key] = i
                    live.add(f)
                    done.add(f)

            try:
                for _ in range(limit):
                    submit_next()
                for fut in done:
                    live.discard(fut)
                    i = index[fut.key]
                    try:
                        result = fut.result()
                    except KilledWorker as e:
                        result = TaskFailed(f"its worker died too often ({str(e).splitlines()[0][:200]})")
                    yield i, result
                    fut.release()
                    submit_next()
            except BaseException:
                client.cancel(list(live))
                raise
    finally:
        if cluster is not None:
            cluster.close()
