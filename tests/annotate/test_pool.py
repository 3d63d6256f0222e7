"""Worker threads of the process pools and Dask tasks: ``workers × threads <= cores``."""

from __future__ import annotations

import os
import threading

import pytest
from threadpoolctl import threadpool_info

from symplane.annotate import _engines, _pool


def _threads_here(_: int) -> tuple[int, str]:
    blas = [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]
    return max(blas), os.environ.get("OMP_NUM_THREADS", "")


@pytest.mark.parametrize(("cores", "workers", "threads"), [(16, 3, 5), (16, 1, 16), (2, 8, 1)])
def test_threads_per_worker_shares_the_cores(
    monkeypatch: pytest.MonkeyPatch, cores: int, workers: int, threads: int
) -> None:
    monkeypatch.setattr(_pool, "available_cores", lambda: cores)
    assert _pool.threads_per_worker(workers) == threads


@pytest.mark.parametrize("workers", [1, 2])
def test_pool_workers_cap_their_blas_and_openmp_threads(workers: int) -> None:
    found = list(_pool.map_in_pool(_threads_here, list(range(2 * workers)), workers))
    expected = _pool.threads_per_worker(workers)
    assert workers * expected <= max(_pool.available_cores(), workers)
    assert found == [(expected, str(expected))] * (2 * workers)


def test_dask_tasks_run_on_one_thread() -> None:
    # the wrapper that run_dask submits, run in a pool worker so this process keeps its threads
    task = _engines._OneThread(_threads_here)
    assert list(_pool.map_in_pool(task, [0], 1)) == [(1, "1")]


def _opencv_in_child(_: int) -> int:
    import cv2

    return int(cv2.getNumThreads())


def test_pool_workers_after_opencv_ran_in_the_parent() -> None:
    # cv2.setNumThreads in a forked child waits forever for the parent's pool threads: the
    # worker must start, and run OpenCV, after the parent used OpenCV's thread pool.
    cv2 = pytest.importorskip("cv2")
    import numpy as np

    image = np.zeros((3000, 3000), np.uint8)
    for _ in range(3):
        cv2.GaussianBlur(image, (15, 15), 0)
    done: list[int] = []
    run = threading.Thread(
        target=lambda: done.extend(_pool.map_in_pool(_opencv_in_child, [0, 1], 2)), daemon=True
    )
    run.start()
    run.join(60.0)
    assert len(done) == 2, "the pool's workers hung at start-up"
