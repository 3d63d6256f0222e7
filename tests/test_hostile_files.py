"""Hostile saved files: every loader rejects them with one typed error naming the file and field.

Covered loaders: scene folders (``load_scene``, ``ViewDataset``, ``annotate.load_synthetic``),
annotation JSON (``read_annotation_json``), images (``annotate.read_image``, ``read_png``) and
COLMAP models (``annotate.colmap.read_colmap``). The cases are the ones a fuzz campaign of
saved files found: names that escape their folder, arrays and images whose headers declare
billions of elements (decompression bombs), truncation and corruption, and JSON of the wrong
shape.
"""

from __future__ import annotations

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

from symplane.errors import FileFormatError, SymplaneError

trimesh = pytest.importorskip("trimesh")

from symplane.annotate import load_synthetic, read_image  # noqa: E402
from symplane.annotate.export import read_annotation_json, write_annotation_json  # noqa: E402
from symplane.synthetic import (  # noqa: E402
    ViewDataset,
    load_scene,
    make_scene,
    read_png,
    render_views,
    save_scene,
    write_png,
)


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


def test_read_image_and_colmap_names_outside_the_folder(tmp_path: Path) -> None:
    pycolmap = pytest.importorskip("pycolmap")
    from symplane.annotate.colmap import read_colmap

    images = tmp_path / "images"
    images.mkdir()
    secret = tmp_path / "outside"
    secret.mkdir()
    write_png(secret / "secret.png", np.zeros((8, 8, 3), np.uint8))
    model = tmp_path / "sparse"
    model.mkdir()
    (model / "cameras.txt").write_text("1 PINHOLE 8 8 10 10 4 4\n")
    (model / "images.txt").write_text(
        "1 1 0 0 0 0 0 0 1 ../outside/secret.png\n\n2 1 0 0 0 0.1 0 0 1 ok.png\n\n"
    )
    (model / "points3D.txt").write_text("")
    assert pycolmap is not None
    with pytest.raises(FileFormatError, match=r"secret\.png.*outside"):
        read_colmap(model, images)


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


def test_read_png_and_read_image_refuse_images_over_the_pixel_limit(tmp_path: Path) -> None:
    bomb = tmp_path / "bomb.png"
    _png_with_ihdr(bomb, 20_000, 20_000)
    for reader in (read_png, read_image):
        with pytest.raises(FileFormatError, match=r"bomb\.png.*20000"):
            reader(bomb)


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
    from symplane import Plane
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


def _planes_doc(path: Path) -> dict[str, Any]:
    doc: dict[str, Any] = json.loads(path.read_text())
    return doc


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda d: d["planes"][0].__setitem__("normal", [float("nan"), 0, 1]), "normal"),
        (lambda d: d["planes"][0].__setitem__("normal", [0, 0, 0]), "normal"),
        (lambda d: d["planes"][0].__setitem__("normal", [0, 1]), "normal"),
        (lambda d: d["planes"][0].__setitem__("normal", "up"), "normal"),
        (lambda d: d["planes"][1].__setitem__("offset", "far"), "offset"),
        (lambda d: d["planes"][1].__setitem__("offset", float("inf")), "offset"),
        (lambda d: d["planes"][1].pop("offset"), "offset"),
        (lambda d: d.__setitem__("planes", {"a": 1}), "planes"),
        (lambda d: d.__setitem__("planes", [3]), "planes"),
        (lambda d: d.pop("planes"), "planes"),
    ],
)
def test_malformed_annotation_json(annotation_file: Path, edit: Any, field: str) -> None:
    doc = _planes_doc(annotation_file)
    edit(doc)
    annotation_file.write_text(json.dumps(doc))
    with pytest.raises(FileFormatError) as info:
        read_annotation_json(annotation_file)
    assert "planes.json" in str(info.value)
    assert field in str(info.value)


@pytest.mark.parametrize("content", [b"", b"[1, 2]", b"{not json", b"\xff\xfe\x00"])
def test_annotation_json_that_is_not_an_object(annotation_file: Path, content: bytes) -> None:
    annotation_file.write_bytes(content)
    with pytest.raises(FileFormatError, match=r"planes\.json"):
        read_annotation_json(annotation_file)


def test_good_files_still_load(saved_scene: Path, annotation_file: Path) -> None:
    assert len(load_scene(saved_scene).views) == 2
    assert len(ViewDataset(saved_scene)) == 2
    assert len(load_synthetic(saved_scene).frames) == 2
    assert len(read_annotation_json(annotation_file)["planes"]) == 2
    assert isinstance(FileFormatError("x"), SymplaneError)


# ---------------------------------------------------------------- per-image labels
@pytest.fixture
def labelled_annotation_file(tmp_path: Path) -> Path:
    """An annotation with two planes and one image carrying its labels (from a depth map)."""
    from symplane import Plane
    from symplane.annotate import Frame, PlaneAnnotation, SceneAnnotation, SceneImages

    planes = Plane(np.eye(3)[:2], [0.0, -1.5])  # x = 0 is visible, y = 1.5 is not
    none = np.zeros(0, np.int64)
    ann = SceneAnnotation(
        annotations=[PlaneAnnotation(planes[i], 10.0 - i, 3, none) for i in range(2)],
        candidates=[],
        labels=none,
        scale=2.0,
        names=["a"],
    )
    k = np.array([[50.0, 0, 49.5], [0, 50.0, 49.5], [0, 0, 1]])
    frame = Frame("a", k, np.eye(4), 100, 100, depth=np.full((100, 100), 2.0))
    path = tmp_path / "planes.json"
    write_annotation_json(path, ann, SceneImages([frame], np.zeros((0, 3))))
    return path


def _image(doc: dict[str, Any]) -> dict[str, Any]:
    rec: dict[str, Any] = doc["images"][0]
    return rec


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda d: _image(d).__setitem__("planes_cam", [[1, 0, 0, 0]]), "images[0].planes_cam"),
        (lambda d: _image(d).__setitem__("planes_cam", [[1, 0, 0]] * 2), "images[0].planes_cam"),
        (lambda d: _image(d)["planes_cam"][1].__setitem__(3, float("nan")), "planes_cam"),
        (lambda d: _image(d)["planes_cam"][1].__setitem__(3, True), "planes_cam"),
        (lambda d: _image(d).__setitem__("planes_cam", [[0, 0, 0, 1]] * 2), "planes_cam[0]"),
        (lambda d: _image(d).__setitem__("planes_cam", "up"), "images[0].planes_cam"),
        (lambda d: _image(d).pop("planes_cam"), "images[0].planes_cam"),
        (lambda d: _image(d).__setitem__("visible", [True]), "images[0].visible"),
        (lambda d: _image(d).__setitem__("visible", [1, 0]), "images[0].visible"),
        (lambda d: _image(d).__setitem__("visible", "yes"), "images[0].visible"),
        (lambda d: _image(d).pop("visible"), "images[0].visible"),
        (lambda d: _image(d).__setitem__("visibility_source", "lidar"), "visibility_source"),
        (lambda d: _image(d).__setitem__("visibility_source", 1), "visibility_source"),
        (lambda d: _image(d).pop("visibility_source"), "images[0].visibility_source"),
        (lambda d: _image(d).__setitem__("visibility_source", "none"), "images[0].visible"),
        (lambda d: d["planes"].pop(), "images[0].planes_cam"),
    ],
)
def test_malformed_image_labels(labelled_annotation_file: Path, edit: Any, field: str) -> None:
    doc = _planes_doc(labelled_annotation_file)
    assert _image(doc)["visible"] == [True, False]  # the fixture has something to corrupt
    edit(doc)
    labelled_annotation_file.write_text(json.dumps(doc))
    with pytest.raises(FileFormatError) as info:
        read_annotation_json(labelled_annotation_file)
    assert "planes.json" in str(info.value)
    assert field in str(info.value)


def test_image_labels_are_optional(labelled_annotation_file: Path) -> None:
    """A version-1 file from before the labels (images without them) still loads."""
    doc = _planes_doc(labelled_annotation_file)
    for key in ("planes_cam", "visible", "visibility_source"):
        _image(doc).pop(key)
    labelled_annotation_file.write_text(json.dumps(doc))
    assert len(read_annotation_json(labelled_annotation_file)["images"]) == 1
