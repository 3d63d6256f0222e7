"""``load_scene`` refuses a non-rigid pose or a singular K, naming the file and the view, and
never reads outside the scene folder."""

from __future__ import annotations

import dataclasses
import json
import shutil
import struct
import time
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from support.errors import raises_naming

from symplane.errors import FileFormatError, SymplaneError

pytest.importorskip("trimesh")


import pytest

from symplane import Plane
from symplane.annotate import load_synthetic
from symplane.annotate.export import read_annotation_json, write_annotation_json
from symplane.errors import ArgumentTypeError, ShapeError
from symplane.synthetic import (
    FORMAT,
    SCENE_KINDS,
    ViewDataset,
    load_scene,
    make_scene,
    read_png,
    render_views,
    save_scene,
    write_png,
)


@pytest.fixture(scope="module")
def pristine(tmp_path_factory: pytest.TempPathFactory) -> Path:
    scene = make_scene("tower", seed=1)
    root = tmp_path_factory.mktemp("scene") / "s"
    save_scene(root, scene, render_views(scene, 2, size=16, seed=0))
    return root


@pytest.fixture
def root(pristine: Path, tmp_path: Path) -> Path:
    shutil.copytree(pristine, tmp_path / "s")
    return tmp_path / "s"


def _edit(root: Path, edit: Any) -> None:
    meta = json.loads((root / "scene.json").read_text())
    edit(meta)
    (root / "scene.json").write_text(json.dumps(meta))


@pytest.mark.parametrize(
    ("edit", "words"),
    [
        (lambda m: m["views"][1].__setitem__("cam_from_world", (2 * np.eye(4)).tolist()), "rigid"),
        (lambda m: m["views"][1]["cam_from_world"][3].__setitem__(0, 1.0), "rigid"),
        (lambda m: m["views"][1].__setitem__("K", np.zeros((3, 3)).tolist()), "`K`"),
        (lambda m: m["views"][1].__setitem__("K", np.diag([1.0, -1, 1]).tolist()), "positive"),
        (lambda m: m["views"][1].__setitem__("visible", [True]), "visible"),
        (lambda m: m["views"].append(dict(m["views"][0])), "twice"),
        (lambda m: m.__setitem__("scale", -1), "scale"),
        (lambda m: m.__setitem__("views", {"a": 1}), "views"),
    ],
)
def test_meaning_is_checked_naming_the_file_and_the_view(root: Path, edit: Any, words: str) -> None:
    _edit(root, edit)
    with pytest.raises(FileFormatError) as info:
        load_scene(root)
    msg = str(info.value)
    assert "scene.json" in msg
    assert words in msg
    if words in ("rigid", "`K`", "positive"):
        assert "`views[1]` ('view_0001')" in msg


def test_scene_json_as_a_list_or_too_deep(root: Path) -> None:
    (root / "scene.json").write_text("[1, 2]")
    with pytest.raises(FileFormatError, match="must be a JSON object"):
        load_scene(root)
    (root / "scene.json").write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(FileFormatError, match="levels deep"):
        load_scene(root)


def test_files_linked_from_outside_are_never_read(root: Path, tmp_path: Path) -> None:
    rgb = root / "rgb" / "view_0000.png"
    shutil.move(rgb, tmp_path / "elsewhere.png")
    rgb.symlink_to(tmp_path / "elsewhere.png")
    with pytest.raises(FileFormatError, match=r"view_0000\.png' leads outside"):
        load_scene(root)
    rgb.unlink()
    shutil.move(tmp_path / "elsewhere.png", root / "rgb" / "real.png")
    rgb.symlink_to(root / "rgb" / "real.png")  # a link inside the folder is fine
    assert len(load_scene(root).views) == 2


def test_scene_folders_must_be_paths() -> None:
    from symplane.synthetic import ViewDataset, load_scene

    raises_naming(ArgumentTypeError, "`path`", load_scene, 3)
    raises_naming(ArgumentTypeError, "`root`", ViewDataset, None)


# ----------------------------------------------------------------------------- synthetic
@pytest.fixture(scope="module")
def hall() -> Any:
    pytest.importorskip("trimesh")
    from symplane.synthetic import make_scene

    return make_scene("hall", seed=0)


def test_save_scene_bad_views_and_options(hall: Any, tmp_path: Path) -> None:
    from symplane.synthetic import render_views, save_scene

    views = render_views(hall, 1, size=8, seed=0)
    for bad in ["abc", {"items": views}, None]:
        raises_naming(ArgumentTypeError, "`views`", save_scene, tmp_path / "s", hall, bad)
    raises_naming(ArgumentTypeError, "`views[0]`", save_scene, tmp_path / "s", hall, [None])
    raises_naming(ArgumentTypeError, "`path`", save_scene, 3, hall, views)
    raises_naming(
        ArgumentTypeError, "`visibility`", save_scene, tmp_path / "s", hall, views, visibility="x"
    )
    raises_naming(
        ArgumentTypeError, "`overwrite`", save_scene, tmp_path / "s", hall, views, overwrite="x"
    )
    assert not list(tmp_path.iterdir())
    assert (save_scene(tmp_path / "s", hall, tuple(views)) / "scene.json").is_file()


@pytest.fixture(scope="module")
def saved_scene(tmp_path_factory: pytest.TempPathFactory) -> Path:
    scene = make_scene("tower", seed=1)
    root = tmp_path_factory.mktemp("good") / "scene"
    save_scene(root, scene, render_views(scene, 2, size=16, seed=0))
    return root


@pytest.fixture
def scene_dir(saved_scene: Path, tmp_path: Path) -> Path:
    root = tmp_path / "scene"
    shutil.copytree(saved_scene, root)
    return root


def _load_dataset(root: Path) -> Any:
    return list(ViewDataset(root))


LOADERS: dict[str, Callable[[Path], Any]] = {
    "load_scene": load_scene,
    "ViewDataset": _load_dataset,
    "load_synthetic": load_synthetic,
}


def _meta(root: Path) -> dict[str, Any]:
    out: dict[str, Any] = json.loads((root / "scene.json").read_text())
    return out


def _write_meta(root: Path, meta: Any) -> None:
    (root / "scene.json").write_text(json.dumps(meta))


def _expect(loader: Callable[[Path], Any], root: Path, *words: str) -> FileFormatError:
    t0 = time.perf_counter()
    with pytest.raises(FileFormatError) as info:
        loader(root)
    assert time.perf_counter() - t0 < 5.0
    msg = str(info.value)
    for word in words:
        assert word in msg, (word, msg)
    return info.value


# ---------------------------------------------------------------- names that escape the folder


@pytest.mark.parametrize("loader", LOADERS.values(), ids=LOADERS.keys())
@pytest.mark.parametrize("name", ["../../outside/secret", "/etc/passwd", "a/../../b", ""])
def test_view_names_must_stay_inside_the_folder(scene_dir: Path, loader: Any, name: str) -> None:
    outside = scene_dir.parent / "outside"
    outside.mkdir(exist_ok=True)
    for sub in ("rgb", "valid", "depth", "faces"):
        (outside / sub).mkdir(exist_ok=True)
    meta = _meta(scene_dir)
    meta["views"][0]["name"] = name
    _write_meta(scene_dir, meta)
    _expect(loader, scene_dir, "scene.json", "name")


# ---------------------------------------------------------------- unbounded allocations


def _npy_header_only(path: Path, shape: tuple[int, ...]) -> None:
    header = {"descr": "<f8", "fortran_order": False, "shape": shape}
    with open(path, "wb") as fh:
        np.lib.format.write_array_header_1_0(fh, header)  # type: ignore[no-untyped-call]
        fh.write(b"\0" * 64)


@pytest.mark.parametrize("loader", LOADERS.values(), ids=LOADERS.keys())
def test_npy_declaring_a_huge_array_is_rejected_before_allocating(
    scene_dir: Path, loader: Any
) -> None:
    target = scene_dir / "depth" / "view_0000.npy"
    _npy_header_only(target, (200_000, 200_000))
    assert target.stat().st_size < 300
    _expect(loader, scene_dir, "view_0000.npy")


@pytest.mark.parametrize("loader", LOADERS.values(), ids=LOADERS.keys())
def test_npy_of_the_wrong_size_or_dtype(scene_dir: Path, loader: Any) -> None:
    np.save(scene_dir / "faces" / "view_0001.npy", np.zeros((3, 5), np.int64))
    _expect(loader, scene_dir, "view_0001.npy", "16")
    np.save(scene_dir / "faces" / "view_0001.npy", np.array([["a"] * 16] * 16))
    _expect(loader, scene_dir, "view_0001.npy")


def _png_with_ihdr(path: Path, width: int, height: int, payload: bytes = b"") -> None:
    def chunk(tag: bytes, data: bytes) -> bytes:
        crc = zlib.crc32(tag + data) & 0xFFFFFFFF
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", crc)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    idat = zlib.compress(payload or b"\0" * 1024)
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat) + chunk(b"IEND", b"")
    )


@pytest.mark.parametrize("loader", LOADERS.values(), ids=LOADERS.keys())
def test_png_bomb_is_rejected_at_its_header(scene_dir: Path, loader: Any) -> None:
    _png_with_ihdr(scene_dir / "rgb" / "view_0000.png", 20_000, 20_000)
    _expect(loader, scene_dir, "view_0000.png")


# ---------------------------------------------------------------- truncation and corruption


@pytest.mark.parametrize("loader", LOADERS.values(), ids=LOADERS.keys())
@pytest.mark.parametrize("keep", [8, 20, 0.5])
def test_truncated_png(scene_dir: Path, loader: Any, keep: float) -> None:
    target = scene_dir / "valid" / "view_0001.png"
    data = target.read_bytes()
    n = int(len(data) * keep) if isinstance(keep, float) else int(keep)
    target.write_bytes(data[:n])
    _expect(loader, scene_dir, "view_0001.png")


@pytest.mark.parametrize("loader", LOADERS.values(), ids=LOADERS.keys())
def test_truncated_npy(scene_dir: Path, loader: Any) -> None:
    target = scene_dir / "depth" / "view_0001.npy"
    target.write_bytes(target.read_bytes()[:150])
    _expect(loader, scene_dir, "view_0001.npy")


@pytest.mark.parametrize("loader", LOADERS.values(), ids=LOADERS.keys())
@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda m: [m], "scene.json"),
        (lambda m: {**m, "views": 5}, "views"),
        (lambda m: {**m, "views": [5]}, "views"),
        (lambda m: {k: v for k, v in m.items() if k != "planes_world"}, "planes_world"),
        (lambda m: {**m, "planes_world": "x"}, "planes_world"),
        (lambda m: {**m, "planes_world": [[0, 0, float("nan"), 1]]}, "planes_world"),
        (lambda m: {**m, "n_building_faces": "many"}, "n_building_faces"),
        (lambda m: {**m, "seed": [1]}, "seed"),
        (lambda m: {**m, "version": "two"}, "version"),
    ],
)
def test_malformed_scene_json(scene_dir: Path, loader: Any, edit: Any, field: str) -> None:
    _write_meta(scene_dir, edit(_meta(scene_dir)))
    _expect(loader, scene_dir, "scene.json", field)


@pytest.mark.parametrize("loader", LOADERS.values(), ids=LOADERS.keys())
@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("K", "x"),
        ("K", [[1, 0], [0, 1]]),
        ("cam_from_world", [[float("inf")] * 4] * 4),
        ("planes_cam", [[0, 0, 0, 1]]),
        ("visible", "yes"),
        ("height", -16),
        ("width", "16"),
        ("name", 7),
    ],
)
def test_malformed_view_record(scene_dir: Path, loader: Any, key: str, value: Any) -> None:
    meta = _meta(scene_dir)
    meta["views"][1][key] = value
    _write_meta(scene_dir, meta)
    _expect(loader, scene_dir, "scene.json", key)


@pytest.mark.parametrize("loader", LOADERS.values(), ids=LOADERS.keys())
def test_scene_json_that_is_not_json(scene_dir: Path, loader: Any) -> None:
    (scene_dir / "scene.json").write_bytes(b'{"format": "symplane-synthetic", \xff\xfe')
    _expect(loader, scene_dir, "scene.json")


# ---------------------------------------------------------------- annotation JSON


@pytest.fixture
def annotation_file(tmp_path: Path) -> Path:
    from symplane.annotate import PlaneAnnotation, SceneAnnotation

    planes = Plane(np.eye(3)[:2], [0.5, -1.0])
    none = np.zeros(0, np.int64)
    ann = SceneAnnotation(
        annotations=[PlaneAnnotation(planes[i], 10.0 - i, 3, none) for i in range(2)],
        candidates=[],
        labels=none,
        scale=2.0,
        names=[],
    )
    path = tmp_path / "planes.json"
    write_annotation_json(path, ann)
    return path


def test_good_files_still_load(saved_scene: Path, annotation_file: Path) -> None:
    assert len(load_scene(saved_scene).views) == 2
    assert len(ViewDataset(saved_scene)) == 2
    assert len(load_synthetic(saved_scene).frames) == 2
    assert len(read_annotation_json(annotation_file)["planes"]) == 2
    assert isinstance(FileFormatError("x"), SymplaneError)


KINDS = list(SCENE_KINDS)


@pytest.fixture(scope="module")
def scenes() -> dict[str, object]:
    return {kind: make_scene(kind, seed=11) for kind in KINDS}


# --------------------------------------------------------------------------- rendering
@pytest.fixture(scope="module")
def views(scenes) -> dict[str, list]:
    return {kind: render_views(scenes[kind], 2, size=(72, 96), seed=3) for kind in KINDS}


# --------------------------------------------------------------------------- input and output
def test_png_codec_roundtrip(tmp_path):
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, size=(7, 5, 3), dtype=np.uint8)
    gray = rng.integers(0, 256, size=(3, 9), dtype=np.uint8)
    write_png(tmp_path / "a.png", rgb)
    write_png(tmp_path / "b.png", gray)
    np.testing.assert_array_equal(read_png(tmp_path / "a.png"), rgb)
    np.testing.assert_array_equal(read_png(tmp_path / "b.png"), gray)
    with pytest.raises(TypeError):
        write_png(tmp_path / "c.png", rgb.astype(np.float32))
    with pytest.raises(ShapeError):
        write_png(tmp_path / "c.png", rgb[..., :2])
    (tmp_path / "bad.png").write_bytes(b"not a png")
    with pytest.raises(ValueError, match="not a PNG"):
        read_png(tmp_path / "bad.png")


def test_png_reader_handles_all_filters(tmp_path):
    image_mod = pytest.importorskip("PIL.Image")
    rng = np.random.default_rng(1)
    smooth = np.cumsum(rng.integers(0, 3, size=(40, 30, 3)), axis=1).astype(np.uint8)
    img = np.concatenate([smooth, rng.integers(0, 256, size=(40, 30, 3), dtype=np.uint8)], 1)
    image_mod.fromarray(img).save(tmp_path / "pil.png", optimize=True)
    image_mod.fromarray(img).convert("RGBA").save(tmp_path / "pil4.png")
    np.testing.assert_array_equal(read_png(tmp_path / "pil.png"), img)
    np.testing.assert_array_equal(read_png(tmp_path / "pil4.png"), img)


def test_save_load_roundtrip(tmp_path, scenes, views):
    scene = scenes["hall"]
    vs = views["hall"]
    root = save_scene(tmp_path / "hall", scene, vs)
    meta = json.loads((root / "scene.json").read_text())
    assert meta["format"] == FORMAT
    assert meta["version"] == 1
    assert meta["params"] == json.loads(json.dumps(scene.params))
    assert meta["params"]["storeys"] == scene.params["storeys"]
    for sub, ext in (("rgb", "png"), ("depth", "npy"), ("valid", "png"), ("faces", "npy")):
        assert sorted(p.name for p in (root / sub).iterdir()) == [f"{v.name}.{ext}" for v in vs]
    loaded = load_scene(root)
    assert loaded.kind == "hall"
    assert loaded.seed == scene.seed
    assert loaded.planes.isclose(scene.planes).all()
    for a, b in zip(vs, loaded.views, strict=True):
        assert a.name == b.name
        np.testing.assert_array_equal(a.rgb, b.rgb)
        np.testing.assert_array_equal(a.valid, b.valid)
        np.testing.assert_array_equal(a.face_index, b.face_index)
        np.testing.assert_array_equal(a.building, b.building)
        np.testing.assert_array_equal(a.visible, b.visible)
        np.testing.assert_array_equal(a.K, b.K)
        np.testing.assert_array_equal(a.cam_from_world, b.cam_from_world)
        np.testing.assert_allclose(a.depth, b.depth, rtol=1e-6)
        assert a.planes_cam.isclose(b.planes_cam).all()
    # the saved seed rebuilds the mesh
    rebuilt = make_scene(loaded.kind, seed=loaded.seed)
    np.testing.assert_array_equal(rebuilt.mesh.vertices, scene.mesh.vertices)
    with pytest.raises(FileExistsError):
        save_scene(root, scene, vs)
    save_scene(root, scene, vs[:1], overwrite=True)
    assert len(load_scene(root).views) == 1


def test_dataset_iterates_all_scenes(tmp_path, scenes, views):
    for kind in ("tower", "facade"):
        save_scene(tmp_path / "data" / kind, scenes[kind], views[kind])
    data = ViewDataset(tmp_path / "data")
    assert len(data) == 4
    assert [s.name for s in data.scenes] == ["facade", "tower"]
    items = list(data)
    assert [it.kind for it in items] == ["facade", "facade", "tower", "tower"]
    assert items[2].planes_world.shape == (4,)
    np.testing.assert_array_equal(items[3].view.rgb, views["tower"][1].rgb)
    np.testing.assert_array_equal(data[-1].view.rgb, items[3].view.rgb)
    assert len(data[1:3]) == 2
    with pytest.raises(IndexError):
        data[4]
    with pytest.raises(FileNotFoundError):
        ViewDataset(tmp_path / "empty")


def test_load_rejects_other_formats(tmp_path):
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "scene.json").write_text(json.dumps({"format": "other", "version": 1}))
    with pytest.raises(ValueError, match="format"):
        load_scene(tmp_path / "x")
    (tmp_path / "x" / "scene.json").write_text(json.dumps({"format": FORMAT, "version": 99}))
    with pytest.raises(ValueError, match="version"):
        load_scene(tmp_path / "x")
    with pytest.raises(FileNotFoundError):
        load_scene(tmp_path / "missing")


def test_save_rejects_bad_views(tmp_path, scenes, views):
    with pytest.raises(ValueError, match="at least one"):
        save_scene(tmp_path / "a", scenes["hall"], [])
    v = views["hall"][0]
    with pytest.raises(ValueError, match="unique"):
        save_scene(tmp_path / "a", scenes["hall"], [v, v])
    with pytest.raises(ValueError, match="plain file names"):
        save_scene(tmp_path / "a", scenes["hall"], [dataclasses.replace(v, name="../evil")])
