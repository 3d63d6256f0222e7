"""``symplane.annotate.batch``. Many scenes: ``annotate_many`` / ``symplane annotate-batch`` under
both engines, the index, one failing scene, ``--resume`` after a batch killed mid-way.
``read_index`` refuses what is not a batch index, naming the field; a bad index is ignored by
``--resume``; ``find_scenes`` never follows a link out of the root."""

from __future__ import annotations

import json
import math
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from support.errors import names

from symplane.annotate import (
    AnnotationInputError,
    BatchRecord,
    annotate_many,
    find_scenes,
    read_index,
)
from symplane.annotate.batch import INDEX_FORMAT, _previous
from symplane.cli import main
from symplane.errors import ArgumentTypeError, FileFormatError, InvalidArgumentError


def _index(tmp_path: Path, *records: dict[str, Any], **top: Any) -> Path:
    doc = {"format": INDEX_FORMAT, "version": 1, "scenes": list(records), **top}
    path = tmp_path / "index.json"
    path.write_text(json.dumps(doc))
    return path


OK = BatchRecord("a", "ok", None, 2, "synthetic", False, {"total": 1.5}).to_dict()
FAILED = BatchRecord("b", "failed", "ValueError: x").to_dict()


def test_good_index_reads_back(tmp_path: Path) -> None:
    counts = {"ok": 1, "failed": 1, "skipped": 0}
    assert [r.name for r in read_index(_index(tmp_path, OK, FAILED, counts=counts))] == ["a", "b"]


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        ({"n_planes": -5}, "scenes[0].n_planes"),
        ({"n_planes": 10**400}, "scenes[0].n_planes"),
        ({"n_planes": 1e400}, "scenes[0].n_planes"),
        ({"n_planes": None}, "scenes[0].n_planes"),
        ({"n_planes": 2.0}, "scenes[0].n_planes"),
        ({"timings": {"total": float("nan")}}, "scenes[0].timings.total"),
        ({"timings": {"total": -1.0}}, "scenes[0].timings.total"),
        ({"resumed": "yes"}, "scenes[0].resumed"),
        ({"reason": 7}, "scenes[0].reason"),
        ({"name": "../../x"}, "scenes[0].name"),
        ({"name": "/abs"}, "scenes[0].name"),
        ({"name": ""}, "scenes[0].name"),
        ({"status": "done"}, "scenes[0].status"),
        ({"source": "lidar"}, "scenes[0].source"),
        ({"planes_json": "../other/planes.json"}, "scenes[0].planes_json"),
    ],
)
def test_bad_records_are_refused_naming_the_field(
    tmp_path: Path, edit: dict[str, Any], field: str
) -> None:
    with pytest.raises(FileFormatError) as info:
        read_index(_index(tmp_path, {**OK, **edit}))
    assert "index.json" in str(info.value)
    assert f"`{field}`" in str(info.value)


def test_duplicate_scenes_counts_and_keys(tmp_path: Path) -> None:
    with pytest.raises(FileFormatError, match="lists the scene 'a' twice"):
        read_index(_index(tmp_path, OK, OK))
    with pytest.raises(FileFormatError, match="must tally the scenes"):
        read_index(_index(tmp_path, OK, counts={"ok": 5, "failed": 0, "skipped": 0}))
    path = _index(tmp_path, OK)
    path.write_text(path.read_text().replace('"version": 1', '"version": 1, "version": 1'))
    with pytest.raises(FileFormatError, match="repeats the key 'version'"):
        read_index(path)


@pytest.mark.parametrize(
    "content",
    [
        b"[" * 100_000 + b"]" * 100_000,
        b'{"format": "symplane-batch-index", "version": 1, "scenes": [], "x": '
        + b"9" * 5000
        + b"}",
        b"\xef\xbb\xbf{}",
        '{"a": 1}'.encode("utf-16"),
        b"",
    ],
)
def test_a_bad_index_is_ignored_by_resume(tmp_path: Path, content: bytes) -> None:
    (tmp_path / "index.json").write_bytes(content)
    with pytest.raises(FileFormatError):
        read_index(tmp_path)
    assert _previous(tmp_path) == {}


def test_find_scenes_never_follows_a_link_out_of_the_root(tmp_path: Path) -> None:
    root, outside = tmp_path / "root", tmp_path / "outside"
    for folder in (root / "a", outside / "b"):
        folder.mkdir(parents=True)
        (folder / "x.jpg").touch()
    (root / "linked").symlink_to(outside)  # out of the root: never followed
    (root / "again").symlink_to(root / "a")  # inside: a second name for scene a
    (root / "loop").symlink_to(root)  # a loop: visited once
    assert [s.name for s in find_scenes(root)] == ["a", "again"]


def test_batch_record_from_dict() -> None:
    for bad in (None, [], "abc"):
        with pytest.raises(ArgumentTypeError, match="`d`"):
            BatchRecord.from_dict(bad)  # type: ignore[arg-type]
    with pytest.raises(KeyError, match="`d`"):
        BatchRecord.from_dict({})


def test_annotate_many_options(tmp_path: Path) -> None:
    for kwargs, arg in [
        ({"workers": 0}, "workers"),
        ({"workers": "x"}, "workers"),
        ({"viz": math.nan}, "viz"),
        ({"resume": None}, "resume"),
        ({"dask_address": 3, "engine": "dask"}, "dask_address"),
    ]:
        with pytest.raises(InvalidArgumentError) as err:
            annotate_many(tmp_path, tmp_path / "out", **{"progress": False, **kwargs})
        assert names(err, arg)
    assert not (tmp_path / "out").exists()  # nothing written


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


def _index_bytes(path: Path) -> bytes:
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
    assert _index_bytes(out / "index.json") == _index_bytes(processes_out / "index.json")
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


def test_a_resumed_scene_without_planes_keeps_its_reason(tmp_path: Path) -> None:
    """``--resume`` keeps a complete scene; its record reads the reason planes.json recorded."""
    pytest.importorskip("trimesh")
    from symplane.synthetic import make_scene, render_views, save_scene

    sc = make_scene("facade", seed=0)
    save_scene(tmp_path / "in" / "facade", sc, render_views(sc, 4, size=(120, 160), seed=0))
    first = annotate_many(tmp_path / "in", tmp_path / "out", workers=1, progress=False)
    assert first[0].n_planes == 0  # four small views: too few agreeing pairs
    assert first[0].reason is not None
    assert "pairs" in first[0].reason
    again = annotate_many(tmp_path / "in", tmp_path / "out", workers=1, progress=False, resume=True)
    assert again[0].resumed
    assert again[0].reason == first[0].reason
