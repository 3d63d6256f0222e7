"""Where the scenes of a batch run: a process pool, or a Dask cluster.

Both map a function over jobs and yield ``(index, result)`` as the jobs finish, or
``(index, exception)`` for a job whose worker died (the function itself is expected to turn
its own errors into results). Used by :func:`~symplane.annotate.annotate_many`.
"""

from __future__ import annotations

import importlib
import secrets
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from ._pool import imap_in_pool, limit_threads

__all__ = [
    "START_ATTEMPTS",
    "import_distributed",
    "run_dask",
    "run_processes",
    "start_local_cluster",
]

_T = TypeVar("_T")
_R = TypeVar("_R")

#: How many times a local Dask cluster is started before the batch gives up.
START_ATTEMPTS = 3
# The extra that provides the Dask engine (pyproject.toml).
_DASK_HINT = "install them with: pip install 'symplane[dask]'"


def run_processes(
    fn: Callable[[_T], _R], jobs: Sequence[_T], workers: int
) -> Generator[tuple[int, _R | BaseException], None, None]:
    """Each job in a worker of a process pool tied to this process (see ``_pool``)."""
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
