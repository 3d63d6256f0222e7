"""Worker threads of the process pools and Dask tasks: ``workers × threads <= cores``."""

from __future__ import annotations

import os
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from threadpoolctl import threadpool_info

from symplane.annotate import (
    AnnotationInputError,
    Frame,
    ImagePair,
    Matches,
    SceneImages,
    _engines,
    _pool,
    candidate_planes,
)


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


class _SlowMatcher:
    """Sleeps per pair; raises on the frame whose image is all ones (picklable for the pool)."""

    def __init__(self, seconds: float) -> None:
        self.seconds = seconds

    def match(self, image_a: np.ndarray, image_b: np.ndarray) -> Matches:
        if int(image_a[0, 0, 0]) == 1:
            raise AnnotationInputError("a failing pair")
        time.sleep(self.seconds)
        return Matches.empty()


def _tiny_scene(m: int, failing: int | None = None) -> SceneImages:
    frames = []
    for i in range(m):
        img = np.full((8, 8, 3), 1 if i == failing else 0, np.uint8)
        frames.append(Frame(f"f{i}", np.eye(3), np.eye(4), 8, 8, image=img, depth=np.ones((8, 8))))
    return SceneImages(frames, np.zeros((0, 3)))


def test_pool_stops_at_the_first_failed_job() -> None:
    import multiprocessing

    s = _tiny_scene(40, failing=0)
    pairs = [ImagePair(i, i) for i in range(40)]
    t0 = time.monotonic()
    with pytest.raises(AnnotationInputError, match="a failing pair"):
        candidate_planes(
            s, pairs, matcher=_SlowMatcher(0.25), scale=1.0, executor="process", n_workers=2
        )
    # The 39 queued pairs (about 5 s on two workers) are cancelled, the workers killed.
    assert time.monotonic() - t0 < 4.0
    # SIGKILL is asynchronous: give the killed workers a moment to be reaped on a busy machine.
    deadline = time.monotonic() + 5.0
    while multiprocessing.active_children() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert multiprocessing.active_children() == []


_ORPHAN_SCRIPT = """
import sys, time
import numpy as np
import symplane.annotate.candidates as c
from symplane.annotate import Frame, ImagePair, Matches, SceneImages, candidate_planes

c._kill_me_with_parent = lambda: False  # as on a POSIX system without prctl


class Slow:
    def match(self, a, b):
        time.sleep(60)
        return Matches.empty()


img = np.zeros((8, 8, 3), np.uint8)
frames = [Frame(f"f{i}", np.eye(3), np.eye(4), 8, 8, image=img, depth=np.ones((8, 8)))
          for i in range(4)]
pairs = [ImagePair(i, i) for i in range(4)]
candidate_planes(SceneImages(frames, np.zeros((0, 3))), pairs, matcher=Slow(), scale=1.0,
                 executor="process", n_workers=2)
"""


@pytest.mark.skipif(sys.platform != "linux", reason="process-tree inspection uses /proc")
def test_pool_workers_without_prctl_still_die_with_their_parent() -> None:
    import signal
    import subprocess

    proc = subprocess.Popen([sys.executable, "-c", _ORPHAN_SCRIPT], stderr=subprocess.PIPE)
    assert proc.stderr is not None
    try:
        kids: list[int] = []
        t0 = time.monotonic()
        while len(kids) < 2 and time.monotonic() - t0 < 60 and proc.poll() is None:
            try:
                out = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True)
            except FileNotFoundError:
                pytest.skip("pgrep is not available")
            kids = [int(x) for x in out.stdout.split()]
            time.sleep(0.05)
        assert len(kids) >= 2, proc.stderr.read() if proc.poll() is not None else "no pool"
        time.sleep(0.5)  # the initializers have run: each worker polls its parent
    finally:
        proc.kill()
        proc.wait()
        proc.stderr.close()

    def alive(pid: int) -> bool:
        stat = Path(f"/proc/{pid}/stat")
        try:
            return stat.read_text().split()[2] != "Z"
        except (FileNotFoundError, ProcessLookupError):
            return False

    t0 = time.monotonic()
    while any(alive(k) for k in kids) and time.monotonic() - t0 < 5.0:
        time.sleep(0.05)
    left = [k for k in kids if alive(k)]
    for k in left:
        os.kill(k, signal.SIGKILL)
    assert left == [], "pool workers outlived their killed parent"
