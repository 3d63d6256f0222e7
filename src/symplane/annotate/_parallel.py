"""Where the work of a run runs: process pools tied to this process, or a Dask cluster.

Shared by the pairs of one scene (:func:`~symplane.annotate.candidate_planes`, documented in
its Notes) and the scenes of a batch (:func:`~symplane.annotate.annotate_many`). Both engines of
a batch (:func:`run_processes`, :func:`run_dask`) map a function over jobs and yield
``(index, result)`` as the jobs finish, or ``(index, exception)`` for a job whose worker died
(the function itself is expected to turn its own errors into results).

The process pools:

- On Linux each worker asks the kernel to ``SIGKILL`` it when its parent dies
  (``prctl(PR_SET_PDEATHSIG)``), even by ``kill -9``, and then checks that the parent has not
  already gone. On other POSIX systems a daemon thread polls ``os.getppid()``.
- Workers ignore ``SIGINT`` (Ctrl-C reaches the whole process group; the parent stops the
  pool) and end on ``SIGTERM``. While the workers are forked, the parent holds both signals
  back, so that one arriving then is not lost.
- :func:`stop_pool` cancels what has not started and kills the workers, for an interrupted
  or failed run.
- Each worker may use ``cores // workers`` threads in its numeric libraries (BLAS, OpenMP,
  OpenCV, torch; :func:`limit_threads`), so that ``workers × threads ≤ cores``: without the cap,
  every worker's BLAS starts a thread per core, and oversubscribed threads wait on each other
  (a 50× slowdown of the fits was measured with the test suite running beside them).
"""

from __future__ import annotations

import ctypes
import importlib
import multiprocessing
import os
import secrets
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Generator, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from threadpoolctl import threadpool_limits

__all__ = [
    "START_ATTEMPTS",
    "available_cores",
    "imap_in_pool",
    "import_distributed",
    "kill_me_with_parent",
    "limit_threads",
    "map_in_pool",
    "open_pool",
    "run_dask",
    "run_processes",
    "start_local_cluster",
    "stop_pool",
    "threads_per_worker",
]

_T = TypeVar("_T")
_R = TypeVar("_R")

# prctl(2) option that asks the kernel to send a signal to this process when its parent dies.
_PR_SET_PDEATHSIG = 1
# How often a worker without prctl checks that its parent is still there: a dead parent's
# workers (hundreds of MB each) should go within a second, and the check costs nothing.
_PARENT_POLL_S = 0.5
# How long to wait for a killed worker to be reaped (SIGKILL takes effect at once).
_REAP_TIMEOUT_S = 5.0
# The signals that stop a run (Ctrl-C, and SIGTERM, which the command line treats alike).
_HELD = {signal.SIGINT, signal.SIGTERM}
#: How many times a local Dask cluster is started before the batch gives up.
START_ATTEMPTS = 3
# The extra that provides the Dask engine (pyproject.toml).
_DASK_HINT = "install them with: pip install 'symplane[dask]'"


# What libraries loaded after the cap read for their thread count (those already loaded are
# capped through threadpoolctl).
_THREAD_VARS = (
    "OMP_NUM_THREADS",
    "OPENCV_FOR_THREADS_NUM",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
    "NUMEXPR_NUM_THREADS",
)


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity where the OS tells it)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def threads_per_worker(workers: int) -> int:
    """Threads each of ``workers`` processes may use: ``workers × threads ≤ cores``, at least 1."""
    return max(1, available_cores() // max(1, workers))


def limit_threads(threads: int, *, forked: bool = False) -> None:
    """Cap this process's numeric libraries at ``threads`` threads (run in a worker).

    BLAS and OpenMP runtimes already loaded are capped through ``threadpoolctl``; those loaded
    later read the environment variables set here; torch, when imported, gets its own setting
    (in a forked child this also keeps its OpenMP pool, not fork-safe, out of the first
    operation). OpenCV, when imported, is capped too, except in a ``forked`` child: there,
    ``cv2.setNumThreads`` waits forever for the parent's pool threads, which the child does not
    have, so OpenCV keeps its setting (``OPENCV_FOR_THREADS_NUM`` caps an OpenCV imported later).
    """
    for var in _THREAD_VARS:
        os.environ[var] = str(threads)
    threadpool_limits(limits=threads)
    cv2 = sys.modules.get("cv2")
    if cv2 is not None and not forked:
        cv2.setNumThreads(threads)
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(threads)


def kill_me_with_parent() -> bool:
    """Linux: have the kernel SIGKILL this process when its parent dies; False elsewhere."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        done = libc.prctl(
            ctypes.c_int(_PR_SET_PDEATHSIG),
            ctypes.c_ulong(signal.SIGKILL),
            ctypes.c_ulong(0),
            ctypes.c_ulong(0),
            ctypes.c_ulong(0),
        )
    except (OSError, AttributeError):  # no C library to load, or no prctl in it
        return False
    return int(done) == 0


def _watch_parent(parent: int) -> None:
    """Portable fallback: a daemon thread that ends the process once ``parent`` is gone."""

    def watch() -> None:
        # An orphan is re-parented (to init or a subreaper), so its parent id changes.
        while os.getppid() == parent:
            time.sleep(_PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="symplane-parent-watch", daemon=True).start()


@contextmanager
def _signals_held() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back while this block runs (it starts the workers).

    Python runs fork hooks (logging's, for one) in the parent after each fork, and a
    ``KeyboardInterrupt`` raised by a signal handler inside such a hook is printed and ignored,
    so a Ctrl-C or SIGTERM that arrived during a fork was lost. Held back, it is delivered when
    the block ends, in this code. The forked workers inherit the mask; ``_init_worker`` lifts
    it.
    """
    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not (
        threading.main_thread()
    ):
        yield  # no masks (Windows), or not the thread Python delivers signals to
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _HELD)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _init_worker(
    parent: int, die_with_parent: Callable[[], bool], threads: int, forked: bool
) -> None:
    """Initializer of the pool's workers: die with the parent, leave the signals to it."""
    limit_threads(threads, forked=forked)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _HELD)  # inherited from _signals_held
    # Ctrl-C reaches the whole process group; the parent stops the pool itself, and workers
    # that raised KeyboardInterrupt too would each print a traceback.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # A fork inherits the parent's Python handlers (the CLI turns SIGTERM into
    # KeyboardInterrupt); a worker asked to terminate should just terminate.
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if die_with_parent():
        if os.getppid() != parent:  # the parent died before prctl: no signal will come
            os._exit(1)
    elif os.name == "posix":  # Windows does not re-parent orphans; getppid cannot tell there
        _watch_parent(parent)


def open_pool(
    workers: int, die_with_parent: Callable[[], bool] = kill_me_with_parent
) -> ProcessPoolExecutor:
    """A new pool of ``workers`` forked (spawned on Windows) processes tied to this one.

    ``die_with_parent`` arms the kernel's death signal in a worker (False: not available, the
    worker then watches its parent itself). Each worker's numeric libraries are capped at
    :func:`threads_per_worker` threads.
    """
    method = "fork" if os.name == "posix" else "spawn"
    return ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context(method),
        initializer=_init_worker,
        initargs=(os.getpid(), die_with_parent, threads_per_worker(workers), method == "fork"),
    )


def stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel what has not started and kill the workers (their work is no longer wanted)."""
    # Python has no public handle on the workers before 3.14 (``kill_workers``); ``_processes``
    # (pid -> Process) has been there since 3.2. Taken before shutdown(), which drops it.
    workers = list((getattr(pool, "_processes", None) or {}).values())
    kill = getattr(pool, "kill_workers", None)
    if not workers and callable(kill):
        kill()
    # A queue's feeder thread may be blocked writing to a killed worker's pipe; without this,
    # the interpreter would wait for it at exit and an interrupted run could hang there.
    for queue in (getattr(pool, "_call_queue", None), getattr(pool, "_result_queue", None)):
        cancel = getattr(queue, "cancel_join_thread", None)
        if callable(cancel):
            cancel()
    pool.shutdown(wait=False, cancel_futures=True)
    for w in workers:
        w.kill()
    for w in workers:
        w.join(_REAP_TIMEOUT_S)


def map_in_pool(
    fn: Callable[[_T], _R],
    items: Sequence[_T],
    workers: int,
    die_with_parent: Callable[[], bool] = kill_me_with_parent,
) -> Generator[_R, None, None]:
    """``fn`` over ``items`` in a new pool, results in the order of ``items``.

    The pool is stopped (:func:`stop_pool`) if a job raises or the caller is interrupted, and
    shut down normally once every result has been taken.
    """
    pool = open_pool(workers, die_with_parent)
    try:
        with _signals_held():  # map() submits every job, and the first submit forks
            results = pool.map(fn, items)
        yield from results
    except BaseException:
        # Interrupted (KeyboardInterrupt, or SIGTERM turned into one) or a job failed: a plain
        # shutdown() would first wait for every queued job to finish.
        stop_pool(pool)
        raise
    pool.shutdown(wait=True)


def imap_in_pool(
    fn: Callable[[_T], _R],
    items: Sequence[_T],
    workers: int,
    die_with_parent: Callable[[], bool] = kill_me_with_parent,
) -> Generator[tuple[int, _R | BaseException], None, None]:
    """``(index, result or the exception it raised)`` of ``fn`` over ``items``, as jobs finish.

    At most ``workers`` jobs are submitted at a time, so that a worker that dies (killed, or
    crashed in native code) takes down only the jobs that were running: they come back as
    :class:`~concurrent.futures.process.BrokenProcessPool`, and the jobs not yet started go to
    a new pool. The pool is stopped if the caller is interrupted or stops iterating.
    """
    todo = deque(range(len(items)))
    while todo:
        pool = open_pool(min(workers, len(todo)), die_with_parent)
        running: dict[Future[_R], int] = {}
        broken = False
        try:
            while running or (todo and not broken):
                while todo and not broken and len(running) < workers:
                    i = todo.popleft()
                    try:
                        with _signals_held():  # the first submit forks the workers
                            running[pool.submit(fn, items[i])] = i
                    except BrokenProcessPool:  # a worker died since the last check
                        todo.appendleft(i)
                        broken = True
                if not running:
                    break
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for fut in sorted(done, key=running.__getitem__):
                    i = running.pop(fut)
                    err = fut.exception()
                    broken |= isinstance(err, BrokenProcessPool)
                    yield i, (err if err is not None else fut.result())
        except BaseException:  # KeyboardInterrupt, or the caller closed the generator
            stop_pool(pool)
            raise
        if broken:
            stop_pool(pool)
        else:
            pool.shutdown(wait=True)


# ---------------------------------------------------------------- the engines of a batch
def run_processes(
    fn: Callable[[_T], _R], jobs: Sequence[_T], workers: int
) -> Generator[tuple[int, _R | BaseException], None, None]:
    """Each job in a worker of a process pool tied to this process (see :func:`imap_in_pool`)."""
    results = imap_in_pool(fn, jobs, workers)
    try:
        yield from results
    finally:
        results.close()  # interrupted: the pool is stopped, its workers killed


@dataclass(frozen=True)
class _OneThread(Generic[_T, _R]):
    """``fn`` run with its numeric libraries capped at one thread (a Dask task).

    A Dask worker runs one scene per thread (a local cluster: one thread per worker process),
    so its BLAS, OpenMP, OpenCV and torch get one thread each, as a pool worker's share would
    be on a machine with as many workers as cores. The cap is set in the task because a remote
    cluster's workers were started elsewhere.
    """

    fn: Callable[[_T], _R]

    def __call__(self, job: _T) -> _R:
        limit_threads(1)
        return self.fn(job)


def import_distributed(func: str) -> Any:
    """The ``distributed`` module, or an ImportError naming the ``dask`` extra."""
    try:
        importlib.import_module("dask")
        return importlib.import_module("distributed")
    except ImportError as err:
        raise ImportError(
            f"{func}(engine='dask') needs the optional dependencies `dask` and `distributed`, "
            f"which are not installed; {_DASK_HINT}"
        ) from err


def start_local_cluster(distributed: Any, workers: int, attempts: int = START_ATTEMPTS) -> Any:
    """A ``LocalCluster`` of ``workers`` one-thread processes, its start retried.

    A worker that dies while the cluster starts (killed, or out of memory) makes
    ``LocalCluster`` raise ``RuntimeError: Nanny failed to start``; the start is tried
    ``attempts`` times in all, then an :class:`OSError` says so on one line.
    """
    last: BaseException | None = None
    for _ in range(attempts):
        try:
            # One thread per worker process: a scene is annotated serially, like a pool worker.
            # The scheduler's HTTP server on any free port (the default 8787 may be taken).
            return distributed.LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0"
            )
        except (RuntimeError, OSError, TimeoutError) as err:  # a worker died while starting
            last = err
    raise OSError(
        f"annotate_many: the local Dask cluster did not start in {attempts} attempts "
        f"({type(last).__name__}: {' '.join(str(last).split())}); nothing was annotated"
    )


def run_dask(
    fn: Callable[[_T], _R], jobs: Sequence[_T], workers: int, address: str | None
) -> Generator[tuple[int, _R | BaseException], None, None]:
    """Each job a task of a Dask cluster: the one at ``address``, or a new local one."""
    distributed = import_distributed("annotate_many")
    cluster = None if address is not None else start_local_cluster(distributed, workers)
    try:
        client = distributed.Client(address if address is not None else cluster)
    except BaseException:
        if cluster is not None:
            cluster.close()
        raise
    futures: list[Any] = []
    try:
        run = secrets.token_hex(4)  # task keys unique to this run on a shared scheduler
        futures = [
            client.submit(_OneThread(fn), job, key=f"symplane-{run}-{i}", pure=False)
            for i, job in enumerate(jobs)
        ]
        index = {f.key: i for i, f in enumerate(futures)}
        for fut in distributed.as_completed(futures):
            try:
                res: _R | BaseException = fut.result()
            except Exception as err:  # the worker died (KilledWorker) or the task was lost
                res = err
            yield index[fut.key], res
    finally:
        if futures:
            client.cancel(futures)  # what is still queued or running (after an interrupt)
        client.close()
        if cluster is not None:
            cluster.close()
