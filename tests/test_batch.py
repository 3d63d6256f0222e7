"""Many scenes: ``annotate_many`` / ``symplane annotate-batch`` under both engines, the index,
one failing scene, ``--resume`` after a batch killed mid-way."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from symplane.annotate import (
    AnnotationInputError,
    BatchRecord,
    annotate_many,
    find_scenes,
    read_index,
)
from symplane.cli import main
from symplane.errors import FileFormatError, InvalidArgumentError

cv2 = pytest.importorskip("cv2")
pytest.importorskip("trimesh")

KINDS = ("facade", "hall", "tower")
PLANES = {"facade": 1, "hall": 1, "tower": 2}  # found in these tiny scenes


@pytest.fixture(scope="module")
def root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from symplane.synthetic import make_scene, render_views, save_scene

    base = tmp_path_factory.mktemp("scenes")
    for kind in KINDS:
        sc = make_scene(kind, seed=0)
        save_scene(base / kind, sc, render_views(sc, 4, size=(180, 240), seed=0))
    return base


def _planes(path: Path) -> bytes:
    doc = json.loads(path.read_bytes())
    doc.pop("timings", None)
    return json.dumps(doc).encode()


def _index(path: Path) -> bytes:
    doc = json.loads(path.read_bytes())
    for rec in doc["scenes"]:
        rec.pop("timings")
    return json.dumps(doc).encode()


def _leftovers(folder: Path) -> list[Path]:
    return [p for p in folder.rglob(".*") if p.name.endswith(".tmp")]


@pytest.fixture(scope="module")
def processes_out(root: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("out") / "processes"
    records = annotate_many(root, out, engine="processes", workers=2, progress=False)
    assert [(r.name, r.status, r.n_planes) for r in records] == [
        (k, "ok", PLANES[k]) for k in KINDS
    ]
    return out


@pytest.fixture(scope="module")
def dask_address() -> Iterator[str]:
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=":0"
    )
    yield cluster.scheduler_address
    cluster.close()


def test_processes_and_dask_write_the_same_outputs(
    root: Path, processes_out: Path, dask_address: str, tmp_path: Path
) -> None:
    out = tmp_path / "dask"
    records = annotate_many(root, out, engine="dask", dask_address=dask_address, progress=False)
    assert all(r.status == "ok" and not r.resumed for r in records)
    for kind in KINDS:
        assert _planes(out / kind / "planes.json") == _planes(processes_out / kind / "planes.json")
    assert _index(out / "index.json") == _index(processes_out / "index.json")
    index = json.loads((out / "index.json").read_text())
    assert index["format"] == "symplane-batch-index"
    assert index["counts"] == {"ok": 3, "failed": 0, "skipped": 0}
    rec = index["scenes"][0]
    assert rec["planes_json"] == "facade/planes.json"
    assert rec["source"] == "synthetic"
    assert set(rec["timings"]) == {"load", "annotate", "write", "total"}
    assert read_index(out) == records


def test_cli_with_a_local_dask_cluster(
    root: Path, processes_out: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("distributed")
    out = tmp_path / "out"
    argv = ["annotate-batch", str(root), "--out", str(out), "--engine", "dask", "--workers", "1"]
    assert main(argv) == 0, capsys.readouterr().err
    for kind in KINDS:
        assert _planes(out / kind / "planes.json") == _planes(processes_out / kind / "planes.json")
    assert "3 scene(s)" in capsys.readouterr().err


def test_one_failing_scene_does_not_stop_the_batch(
    root: Path, processes_out: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scenes = tmp_path / "scenes"
    shutil.copytree(root / "facade", scenes / "a_facade")
    shutil.copytree(root / "tower", scenes / "c_tower")
    shutil.copytree(root / "hall", scenes / "b_broken")
    (scenes / "b_broken" / "scene.json").write_text('{"format": "symplane-synthetic-scene"')
    out = tmp_path / "out"
    code = main(["annotate-batch", str(scenes), "--out", str(out), "--quiet"])
    assert code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("symplane: failed: b_broken: FileFormatError")
    records = read_index(out)
    assert [(r.name, r.status) for r in records] == [
        ("a_facade", "ok"),
        ("b_broken", "failed"),
        ("c_tower", "ok"),
    ]
    assert records[1].reason is not None
    assert "\n" not in records[1].reason
    assert not (out / "b_broken" / "planes.json").exists()
    tower = processes_out / "tower" / "planes.json"
    assert _planes(out / "c_tower" / "planes.json") == _planes(tower)
    # Resumed: the good scenes are kept, the failed one is tried again (and fails again).
    again = annotate_many(scenes, out, resume=True, progress=False)
    assert [(r.status, r.resumed) for r in again] == [("ok", True), ("failed", False), ("ok", True)]


_BATCH = "import sys; from symplane.cli import main; sys.exit(main(sys.argv[1:]))"


@pytest.mark.skipif(sys.platform == "win32", reason="kill -9 is POSIX")
def test_resume_after_a_killed_batch(root: Path, processes_out: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    argv = [sys.executable, "-c", _BATCH, "annotate-batch", str(root), "--out", str(out)]
    proc = subprocess.Popen([*argv, "--workers", "1", "--quiet"], stderr=subprocess.PIPE)
    first = out / KINDS[0] / "planes.json"
    t0 = time.monotonic()
    while not first.exists() and proc.poll() is None and time.monotonic() - t0 < 120:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)  # no clean-up of any kind
    proc.wait()
    assert proc.stderr is not None
    proc.stderr.close()
    assert first.exists(), "the batch ended before its first scene was written"
    assert len(read_index(out)) == 3  # rewritten after every scene; the rest "skipped"
    # What a batch killed while writing leaves: a staging folder and a temporary file.
    stale = out / KINDS[1] / ".symplane-planes.json-0123abcd.tmp"
    stale.mkdir(parents=True, exist_ok=True)
    (stale / "planes.json").write_text('{"planes": [')
    (out / ".index.json.89abcdef.tmp").write_text("{")
    res = subprocess.run([*argv, "--resume", "--quiet"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    records = read_index(out)
    assert [(r.name, r.status) for r in records] == [(k, "ok") for k in KINDS]
    assert records[0].resumed
    assert _leftovers(out) == []
    for kind in KINDS:
        assert _planes(out / kind / "planes.json") == _planes(processes_out / kind / "planes.json")


def test_resume_redoes_a_scene_without_its_viz(root: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    (first,) = annotate_many([root / "facade"], out, progress=False)
    assert first.status == "ok"
    assert not (out / "facade" / "viz").exists()
    (again,) = annotate_many([root / "facade"], out, resume=True, viz=True, progress=False)
    assert again.status == "ok"
    assert not again.resumed
    assert (out / "facade" / "viz" / "scene.ply").is_file()
    assert len(list((out / "facade" / "viz").glob("*.png"))) == 4
    (kept,) = annotate_many([root / "facade"], out, resume=True, viz=True, progress=False)
    assert kept.resumed


@pytest.mark.skipif(sys.platform != "linux", reason="process-tree inspection uses /proc")
def test_sigterm_stops_the_batch_and_marks_the_rest_skipped(root: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    argv = [sys.executable, "-c", _BATCH, "annotate-batch", str(root), "--out", str(out)]
    proc = subprocess.Popen([*argv, "--workers", "1", "--quiet"], stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while not (out / "index.json").exists() and time.monotonic() - t0 < 60:
        time.sleep(0.02)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    if proc.returncode == 0:
        pytest.skip("the batch finished before it could be stopped")
    assert proc.returncode == 128 + signal.SIGTERM
    assert "interrupted" in err
    assert "Traceback" not in err
    statuses = {r.status for r in read_index(out)}
    assert "skipped" in statuses
    assert "failed" not in statuses
    assert _leftovers(out) == []


def test_find_scenes(tmp_path: Path, root: Path) -> None:
    shutil.copytree(root / "facade", tmp_path / "synthetic" / "facade")
    for name in ("photos/b/x.jpg", "photos/a/y.PNG", "photos/a/sparse/0/images.txt"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).touch()
    (tmp_path / ".hidden" / "z.jpg").parent.mkdir()
    (tmp_path / ".hidden" / "z.jpg").touch()
    (tmp_path / "notes").mkdir()
    scenes = find_scenes(tmp_path)
    assert [(s.name, s.kind) for s in scenes] == [
        ("photos/a", "photos"),
        ("photos/b", "photos"),
        ("synthetic/facade", "synthetic"),  # its rgb/ folder is not a scene of its own
    ]
    assert scenes[0].reconstruction == tmp_path / "photos" / "a" / "sparse" / "0"
    assert scenes[1].reconstruction is None
    assert [s.name for s in find_scenes(tmp_path / "photos" / "b")] == ["b"]  # root is a scene
    with pytest.raises(AnnotationInputError, match="not a directory"):
        find_scenes(tmp_path / "nope")


def test_bad_arguments_fail_before_anything_is_written(
    root: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    with pytest.raises(InvalidArgumentError, match="decided by the batch"):
        annotate_many(root, out, executor="serial")
    with pytest.raises(InvalidArgumentError, match="unknown option 'bogus'"):
        annotate_many(root, out, bogus=1)
    with pytest.raises(InvalidArgumentError, match="engine"):
        annotate_many(root, out, engine="ray")  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentError, match="dask_address"):
        annotate_many(root, out, dask_address="tcp://x:1")
    with pytest.raises(AnnotationInputError, match="not a scene folder"):
        annotate_many([tmp_path], out)
    assert not out.exists()
    (tmp_path / "empty").mkdir()
    a_file = tmp_path / "file"
    a_file.write_text("x")
    for argv in (
        ["annotate-batch", str(root), "--out", str(out), "--dask-address", "tcp://x:1"],
        ["annotate-batch", str(tmp_path / "empty"), "--out", str(out)],
        ["annotate-batch", str(root), "--out", str(a_file)],
        ["annotate-batch", str(root), "--out", str(out), "--workers", "0"],
        ["annotate-batch", str(root), "--out", str(out), "--engine", "ray"],
    ):
        assert main(argv) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 5
    assert all(line.startswith("symplane: error: ") for line in lines)
    assert not out.exists()


def test_missing_dask_is_named_before_anything_runs(
    root: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: Any
) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)
    out = tmp_path / "out"
    code = main(["annotate-batch", str(root), "--out", str(out), "--engine", "dask", "--quiet"])
    assert code == 2
    assert "pip install 'symplane[dask]'" in capsys.readouterr().err
    with pytest.raises(ImportError, match=r"symplane\[dask\]"):
        annotate_many(root, out, engine="dask")
    assert not out.exists()


def test_read_index_rejects_other_files(tmp_path: Path) -> None:
    (tmp_path / "index.json").write_text(json.dumps({"format": "other", "version": 1}))
    with pytest.raises(FileFormatError, match="format"):
        read_index(tmp_path)
    doc = {"format": "symplane-batch-index", "version": 1, "scenes": [{"name": "a"}]}
    (tmp_path / "index.json").write_text(json.dumps(doc))
    with pytest.raises(FileFormatError, match="status"):
        read_index(tmp_path / "index.json")
    rec = BatchRecord("a", "ok", n_planes=2, timings={"total": 1.0})
    assert BatchRecord.from_dict(rec.to_dict()) == rec
