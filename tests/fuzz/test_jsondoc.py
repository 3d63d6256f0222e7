"""A structural fault set for every JSON reader: the file is loaded, or refused with a
FileFormatError naming it; never another exception, a hang or a silent wrong document.

Readers: ``read_annotation_json`` (``planes.json``, also with its ``depth`` and ``diagnosis``
sections), ``read_index`` (``index.json``), ``load_scene`` (``scene.json``) and
``read_mirror_json`` (``symplane mirror``'s output). Structural faults (each reader): nesting
10**5 deep, integers of 4,301 and 10**5 digits, a repeated key at the top and deep inside,
``NaN``, ``Infinity`` and ``-Infinity`` literals, ``1e400``, a UTF-8 byte-order mark, UTF-16
(both orders) and UTF-32, a truncated file, an empty file, invalid UTF-8, a JSON list. Semantic
faults: every field (each leaf and each object member) of a valid document replaced by values of
the wrong type or range, or removed. CI runs a deterministic sample of the semantic faults
(``SAMPLE`` fields per reader); ``SYMPLANE_FUZZ_FULL=1`` runs them all.
"""

from __future__ import annotations

import json
import os
import random
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from symplane import Plane
from symplane.annotate import (
    BatchRecord,
    DepthMaps,
    DepthRecord,
    Diagnosis,
    Frame,
    PlaneAnnotation,
    SceneAnnotation,
    SceneImages,
    read_index,
)
from symplane.annotate.batch import INDEX_FORMAT
from symplane.annotate.export import read_annotation_json, write_annotation_json, write_json_atomic
from symplane.cli._mirror import FORMAT as MIRROR_FORMAT
from symplane.cli._mirror import read_mirror_json
from symplane.errors import FileFormatError

FULL = os.environ.get("SYMPLANE_FUZZ_FULL") == "1"
SAMPLE = 40
NAN = float("nan")
# What a field is replaced by: each of the wrong type, range or name for some field.
WRONG: tuple[Any, ...] = ("x", "../x", -1, 0, 10**400, 2.5, True, None, [], {}, [1, 2], NAN)


def structural(valid: bytes) -> Iterator[tuple[str, bytes]]:
    """``(fault, file content)`` of the structural faults, from a valid document's bytes."""
    doc = json.loads(valid)
    yield "depth-1e5", b"[" * 100_000 + b"]" * 100_000
    yield "depth-1e5-inside", valid[:-1] + b', "deep": ' + b"[" * 100_000 + b"]" * 100_000 + b"}"
    yield "int-4301-digits", valid[:-1] + b', "n": ' + b"9" * 4301 + b"}"
    yield "int-1e5-digits", valid[:-1] + b', "n": -' + b"9" * 100_000 + b"}"
    yield "duplicate-top", valid.replace(b'"version"', b'"version": 1, "version"', 1)
    inner = json.dumps({**doc, "extra": {"a": 1}}).encode().replace(b'"a": 1', b'"a": 1, "a": 2')
    yield "duplicate-inside", inner
    for literal in (b"NaN", b"Infinity", b"-Infinity", b"1e400"):
        yield f"literal-{literal.decode()}", valid[:-1] + b', "x": [' + literal + b"]}"
    text = valid.decode()
    yield "bom", b"\xef\xbb\xbf" + valid
    yield "utf-16-le", text.encode("utf-16-le")
    yield "utf-16-bom", text.encode("utf-16")
    yield "utf-32", text.encode("utf-32")
    yield "truncated", valid[: len(valid) // 2]
    yield "empty", b""
    yield "invalid-utf8", valid[:-1] + b', "s": "\xff\xfe"}'
    yield "list", json.dumps([doc]).encode()


def _paths(value: Any, at: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    if at:
        yield at
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _paths(v, (*at, k))
    elif isinstance(value, list):
        for i, v in enumerate(value[:3]):  # the first elements stand for the others
            yield from _paths(v, (*at, i))


def semantic(valid: bytes, seed: int) -> Iterator[tuple[str, bytes]]:
    """Every field (or a seeded sample) replaced by each value of ``WRONG``, or removed."""
    doc = json.loads(valid)
    paths = list(_paths(doc))
    if not FULL:
        paths = random.Random(seed).sample(paths, min(SAMPLE, len(paths)))
    for path in paths:
        for k, value in enumerate((*WRONG, "<removed>")):
            d = json.loads(valid)
            parent = d
            for key in path[:-1]:
                parent = parent[key]
            if value == "<removed>":
                if isinstance(parent, dict):
                    del parent[path[-1]]
                else:
                    parent.pop(path[-1])
            else:
                parent[path[-1]] = value
            yield f"{'.'.join(map(str, path))}={k}", json.dumps(d).encode()


def _check(load: Callable[[], Any], fault: str) -> str:
    try:
        load()
    except FileFormatError:
        return "refused"
    except Exception as err:  # the failure this suite exists to find
        return f"{fault}: {type(err).__name__}: {err}"[:300]
    return "ok"


# ---------------------------------------------------------------- the valid documents
def _annotation(path: Path, *, depth: bool = False) -> None:
    """A valid ``planes.json``; with ``depth``, its ``depth`` and ``diagnosis`` sections too."""
    planes = Plane(np.eye(3)[:2], [0.0, -1.5])
    none = np.zeros(0, np.int64)
    maps = DepthMaps(
        "folder",
        [np.full((50, 50), 2.0, np.float32)],
        [
            DepthRecord(
                "a",
                "file",
                (50, 50),
                1.0,
                neighbors=("b",),
                file="maps/a.npy",
                scale=2.0,
                n_aligned=12,
                align_error=0.01,
                note="n",
            )
        ],
        {"folder": "maps", "aligned": True},
    )
    why = Diagnosis("lifting", "3 of 3 pairs", "try x", "--depth stereo", "depth", {"pairs": 3})
    ann = SceneAnnotation(
        [PlaneAnnotation(planes[i], 10.0 - i, 3, none) for i in range(2)],
        [],
        none,
        2.0,
        ["a"],
        depth=maps if depth else None,
        diagnosis=why if depth else None,
    )
    k = np.array([[50.0, 0, 49.5], [0, 50.0, 49.5], [0, 0, 1]])
    frame = Frame("a", k, np.eye(4), 100, 100, depth=np.full((100, 100), 2.0))
    scene = SceneImages([frame], np.zeros((0, 3)))
    write_annotation_json(path, ann, scene, depth_folder="depth" if depth else None)


def _index(path: Path) -> None:
    records = [
        BatchRecord("a", "ok", None, 2, "synthetic", False, {"total": 1.0}),
        BatchRecord("b/c", "failed", "ValueError: x", timings={"total": 0.5}),
    ]
    doc = {
        "format": INDEX_FORMAT,
        "version": 1,
        "root": "/r",
        "settings": {"seed": 0},
        "counts": {"ok": 1, "failed": 1, "skipped": 0},
        "scenes": [r.to_dict() for r in records],
    }
    path.write_text(json.dumps(doc))


def _mirror(path: Path) -> None:
    doc = {
        "format": MIRROR_FORMAT,
        "version": 1,
        "input": "box.stl",
        "kind": "mesh",
        "units": {"length": "input units"},
        "scale": 2.9,
        "tolerance": 0.029,
        "sde_scale": 2.98,
        "revolution": False,
        "planes": [
            {
                "normal": [1.0, 0.0, 0.0],
                "offset": -0.5,
                "score": 0.98,
                "coverage": 1.0,
                "sde": 1e-9,
                "inlier_fraction": 1.0,
            }
        ],
        "rotation_axes": [
            {
                "direction": [0.0, 0.0, 1.0],
                "point": [0.5, 0.0, 0.0],
                "order": 2,
                "continuous": False,
                "score": 0.97,
            }
        ],
        "settings": {"max_planes": 16, "seed": 0},
        "timings": {"total": 0.3},
    }
    write_json_atomic(path, doc)


@pytest.fixture(scope="module")
def scene_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pytest.importorskip("trimesh")
    from symplane.synthetic import make_scene, render_views, save_scene

    scene = make_scene("tower", seed=1)
    root = tmp_path_factory.mktemp("fuzz-scene") / "s"
    save_scene(root, scene, render_views(scene, 1, size=16, seed=0))
    return root


READERS = (
    "read_annotation_json",
    "read_annotation_json+depth",
    "read_index",
    "load_scene",
    "read_mirror_json",
)


def _setup(reader: str, tmp_path: Path, scene_root: Path | None) -> tuple[Path, Callable[[], Any]]:
    """The file a reader reads (valid) and a call of the reader."""
    if reader.startswith("read_annotation_json"):
        path = tmp_path / "planes.json"
        _annotation(path, depth=reader.endswith("+depth"))
        return path, lambda: read_annotation_json(path)
    if reader == "read_index":
        path = tmp_path / "index.json"
        _index(path)
        return path, lambda: read_index(path)
    if reader == "read_mirror_json":
        path = tmp_path / "mirror.json"
        _mirror(path)
        return path, lambda: read_mirror_json(path)
    assert scene_root is not None
    from symplane.synthetic import load_scene

    return scene_root / "scene.json", lambda: load_scene(scene_root)


@pytest.fixture
def reader_file(
    request: pytest.FixtureRequest, tmp_path: Path
) -> Iterator[tuple[Path, Callable[[], Any]]]:
    reader = request.param
    root = request.getfixturevalue("scene_root") if reader == "load_scene" else None
    path, load = _setup(reader, tmp_path, root)
    valid = path.read_bytes()
    yield path, load
    path.write_bytes(valid)  # the module's scene stays valid for the next test


@pytest.mark.parametrize("reader_file", READERS, indirect=True)
def test_structural_faults(reader_file: tuple[Path, Callable[[], Any]]) -> None:
    path, load = reader_file
    valid = path.read_bytes()
    assert _check(load, "valid") == "ok"
    bad = []
    for fault, content in structural(valid):
        path.write_bytes(content)
        if (outcome := _check(load, fault)) != "refused":
            bad.append(f"{fault}: {outcome}")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("reader_file", READERS, indirect=True)
def test_semantic_faults_per_field(reader_file: tuple[Path, Callable[[], Any]]) -> None:
    path, load = reader_file
    valid = path.read_bytes()
    bad, refused = [], 0
    for fault, content in semantic(valid, seed=len(valid)):
        path.write_bytes(content)
        outcome = _check(load, fault)
        refused += outcome == "refused"
        if outcome not in ("ok", "refused"):
            bad.append(outcome)
    assert not bad, "\n".join(bad[:30])
    assert refused > 0
