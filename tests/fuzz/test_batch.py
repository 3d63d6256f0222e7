"""Fault injection: signals at random times (during the imports of start-up too), a Dask worker
killed while the cluster starts and while it annotates, a full disk. After each, the batch is
run again with ``--resume`` and its outputs must equal those of an undisturbed run, timings
stripped.

Random times are drawn from a seeded generator; CI runs ``RUNS`` of each, and
``SYMPLANE_FUZZ_FULL=1`` four times as many.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("trimesh")
pytest.importorskip("cv2")
if sys.platform == "win32":
    pytest.skip("POSIX signals and /proc", allow_module_level=True)

from symplane._internal import io as internal_io
from symplane.annotate import annotate_many

ROOT = Path(__file__).resolve().parents[2]
FULL = os.environ.get("SYMPLANE_FUZZ_FULL") == "1"
RUNS = 8 if FULL else 2
RNG = np.random.default_rng(23)
ENV = {
    **os.environ,
    "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]),
}
# The console script (the launcher, as [project.scripts] runs it).
_SCRIPT = (
    "import sys, _symplane_launcher\n"
    "sys.argv[0] = 'symplane'\n"
    "raise SystemExit(_symplane_launcher.main())\n"
)


@pytest.fixture(scope="module")
def scenes(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from symplane.synthetic import make_scene, render_views, save_scene

    base = tmp_path_factory.mktemp("fault-scenes")
    for kind in ("facade", "tower"):
        sc = make_scene(kind, seed=0)
        save_scene(base / kind, sc, render_views(sc, 4, size=(120, 160), seed=0))
    return base


def stripped(out: Path) -> dict[str, object]:
    """Every output of a batch, timings (and the resumed flags) removed."""
    docs: dict[str, object] = {}
    for path in sorted(out.rglob("*.json")):
        doc = json.loads(path.read_text())
        doc.pop("timings", None)
        for rec in doc.get("scenes", []) if isinstance(doc, dict) else []:
            rec.pop("timings", None)
            rec.pop("resumed", None)
        docs[str(path.relative_to(out))] = doc
    assert not [p for p in out.rglob(".*") if p.name.endswith(".tmp")]  # no leftovers
    return docs


@pytest.fixture(scope="module")
def reference(scenes: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    out = tmp_path_factory.mktemp("fault-ref") / "out"
    records = annotate_many(scenes, out, workers=1, progress=False)
    assert all(r.status == "ok" for r in records)
    return stripped(out)


def _cli(*args: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-c", _SCRIPT, *args],
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        env=ENV,
    )


def _argv(scenes: Path, out: Path) -> tuple[str, ...]:
    return ("annotate-batch", str(scenes), "--out", str(out), "--workers", "1", "--quiet")


@pytest.fixture(scope="module")
def cli_reference(scenes: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    out = tmp_path_factory.mktemp("fault-cli-ref") / "out"
    proc = _cli(*_argv(scenes, out))
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err.decode()
    return stripped(out)


@pytest.mark.parametrize("run", range(RUNS))
def test_sigint_at_a_random_time_then_resume(
    run: int, scenes: Path, cli_reference: dict[str, object], tmp_path: Path
) -> None:
    out = tmp_path / "out"
    argv = _argv(scenes, out)
    delay = float(RNG.uniform(0.05, 1.0) if run % 2 == 0 else RNG.uniform(1.0, 8.0))
    proc = _cli(*argv)
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    text = err.decode()
    assert "Traceback" not in text, text
    assert proc.returncode in (0, 130), (delay, proc.returncode, text)
    if proc.returncode == 130:
        assert text.strip().splitlines()[-1] == "symplane: interrupted"
    resumed = _cli(*argv, "--resume")
    _, err = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, err.decode()
    assert stripped(out) == cli_reference


def test_full_disk_then_resume(
    scenes: Path, reference: dict[str, object], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """ENOSPC from the third fsync on: the batch fails with an OSError, then resumes."""
    out = tmp_path / "out"
    real = os.fsync
    calls = [0]

    def full(fd: int) -> None:
        calls[0] += 1
        if calls[0] > 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        real(fd)

    monkeypatch.setattr(internal_io.os, "fsync", full)
    with pytest.raises(OSError, match="No space left"):
        annotate_many(scenes, out, workers=1, progress=False)
    monkeypatch.undo()
    assert not [p for p in out.rglob(".*") if p.name.endswith(".tmp")]
    records = annotate_many(scenes, out, workers=1, progress=False, resume=True)
    assert all(r.status == "ok" for r in records)
    assert stripped(out) == reference


def _worker_pids() -> list[int]:
    """This process's children that run a Dask worker (spawned multiprocessing processes)."""
    me = str(os.getpid())
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            cmd = (entry / "cmdline").read_bytes()
        except OSError:
            continue
        if stat[1] == me and b"multiprocessing" in cmd:
            pids.append(int(entry.name))
    return pids


def _kill_first_worker(ready: Callable[[], bool], stop: threading.Event) -> Iterator[int]:
    """Yield the pid of the first worker seen once ``ready()`` holds, once killed."""
    while not stop.is_set():
        pids = _worker_pids() if ready() else []
        if pids:
            os.kill(pids[0], signal.SIGKILL)
            yield pids[0]
            return
        time.sleep(0.01)


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc")
@pytest.mark.parametrize("when", ["start-up", "mid-scene"])
def test_dask_worker_killed_then_resume(
    when: str, scenes: Path, reference: dict[str, object], tmp_path: Path
) -> None:
    pytest.importorskip("distributed")
    out = tmp_path / "out"
    stop = threading.Event()
    killed: list[int] = []

    # Mid-scene: the worker writes each scene's outputs itself, so once the first planes.json
    # is there it has taken the next scene (a trigger on the run, not on the clock, which a
    # fast machine beat: the whole batch once finished inside a 4 s delay).
    def ready() -> bool:
        return when == "start-up" or any(out.glob("*/planes.json"))

    killer = threading.Thread(target=lambda: killed.extend(_kill_first_worker(ready, stop)))
    killer.start()
    failed: list[str] = []
    try:
        records = annotate_many(scenes, out, engine="dask", workers=1, progress=False)
    except OSError as err:  # the start failed three times: one clear line, then resume
        failed.append(str(err))
        records = []
    finally:
        stop.set()
        killer.join()
    assert killed  # the fault was injected
    assert all("did not start" in msg for msg in failed)
    assert all(r.status in ("ok", "failed") for r in records)
    records = annotate_many(scenes, out, engine="dask", workers=1, progress=False, resume=True)
    assert all(r.status == "ok" for r in records)
    assert stripped(out) == reference
