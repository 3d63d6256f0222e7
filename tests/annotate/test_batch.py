"""``read_index`` refuses what is not a batch index, naming the field; a bad index is ignored by
``--resume``; ``find_scenes`` never follows a link out of the root."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import pytest

from symplane.annotate import BatchRecord, annotate_many, find_scenes, read_index
from symplane.annotate.batch import INDEX_FORMAT, _previous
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


def names(err: pytest.ExceptionInfo[BaseException], arg: str) -> bool:
    return re.search(rf"`{re.escape(arg)}", str(err.value)) is not None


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
