"""symplane.annotate._parallel: worker threads of the process pools and Dask tasks
(``workers × threads <= cores``); the Dask engine: a cluster whose worker dies while starting is
started again (or the batch fails with one line), and a worker killed mid-scene has its scene
retried, nothing lost."""

from __future__ import annotations

import importlib.util
import os
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from threadpoolctl import threadpool_info

from symplane.annotate import (
    AnnotationInputError,
    Frame,
    ImagePair,
    Matches,
    SceneImages,
    _parallel,
    candidate_planes,
)


def _threads_here(_: int) -> tuple[int, str]:
    blas = [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]
    return max(blas), os.environ.get("OMP_NUM_THREADS", "")


@pytest.mark.parametrize(("cores", "workers", "threads"), [(16, 3, 5), (16, 1, 16), (2, 8, 1)])
def test_threads_per_worker_shares_the_cores(
    monkeypatch: pytest.MonkeyPatch, cores: int, workers: int, threads: int
) -> None:
    monkeypatch.setattr(_parallel, "available_cores", lambda: cores)
    assert _parallel.threads_per_worker(workers) == threads


@pytest.mark.parametrize("workers", [1, 2])
def test_pool_workers_cap_their_blas_and_openmp_threads(workers: int) -> None:
    found = list(_parallel.map_in_pool(_threads_here, list(range(2 * workers)), workers))
    expected = _parallel.threads_per_worker(workers)
    assert workers * expected <= max(_parallel.available_cores(), workers)
    assert found == [(expected, str(expected))] * (2 * workers)


def test_dask_tasks_run_on_one_thread() -> None:
    # the wrapper that run_dask submits, run in a pool worker so this process keeps its threads
    task = _parallel._OneThread(_threads_here)
    assert list(_parallel.map_in_pool(task, [0], 1)) == [(1, "1")]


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
        target=lambda: done.extend(_parallel.map_in_pool(_opencv_in_child, [0, 1], 2)), daemon=True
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


needs_distributed = pytest.mark.skipif(
    importlib.util.find_spec("distributed") is None, reason="needs dask.distributed"
)

# --------------------------------------------------------------------------- the Dask engine


@needs_distributed
def test_a_cluster_that_fails_to_start_is_started_again(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[int] = []

    class Flaky:
        def __init__(self, **kwargs: Any) -> None:
            calls.append(1)
            if len(calls) < 3:
                raise RuntimeError("Nanny failed to start.")

    fake = type("fake", (), {"LocalCluster": Flaky})
    assert isinstance(_parallel.start_local_cluster(fake, 2), Flaky)
    assert len(calls) == 3
    calls.clear()
    with pytest.raises(OSError, match=r"did not start in 2 attempts \(RuntimeError: Nanny"):
        _parallel.start_local_cluster(fake, 2, attempts=2)


@needs_distributed
def test_cli_says_one_line_when_the_cluster_never_starts(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from symplane.cli import main

    def broken(**kwargs: Any) -> Any:
        raise RuntimeError("Nanny failed to start.")

    monkeypatch.setattr(pytest.importorskip("distributed"), "LocalCluster", broken)
    (tmp_path / "root" / "a").mkdir(parents=True)
    (tmp_path / "root" / "a" / "x.jpg").write_bytes(b"")
    code = main(
        [
            "annotate-batch",
            str(tmp_path / "root"),
            "--out",
            str(tmp_path / "out"),
            "--engine",
            "dask",
            "--quiet",
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1
    assert err == [err[0]]
    assert "did not start in 3 attempts" in err[0]
    assert "Traceback" not in err[0]


def _die_once(job: tuple[str, int]) -> int:
    """Kill the worker process the first time it runs (mid-task), then answer."""
    marker, value = job
    if not os.path.exists(marker):
        Path(marker).touch()
        os._exit(1)
    return value * 2


@needs_distributed
@pytest.mark.skipif(sys.platform == "win32", reason="kills a worker process")
def test_a_worker_killed_mid_scene_has_its_scene_retried(tmp_path: Path) -> None:
    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import us
    try:
        jobs = [(str(tmp_path / "died"), 1), (str(tmp_path / "died"), 2)]
        results = dict(_parallel.run_dask(_die_once, jobs, 1, None))
    finally:
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    assert results == {0: 2, 1: 4}  # nothing lost: Dask ran the task again on a new worker
    assert (tmp_path / "died").exists()
