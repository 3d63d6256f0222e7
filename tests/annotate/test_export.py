"""``read_annotation_json`` checks meaning, not only syntax: what ``--resume`` keeps is valid."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from support.errors import raises_naming

from symplane import Plane
from symplane.annotate import (
    Frame,
    PlaneAnnotation,
    SceneAnnotation,
    SceneImages,
)
from symplane.annotate.export import read_annotation_json, write_annotation_json
from symplane.errors import (
    ArgumentTypeError,
    FileFormatError,
    InvalidArgumentError,
    NonFiniteInputError,
    ShapeError,
    SymplaneError,
)


@pytest.fixture
def planes_json(tmp_path: Path) -> Path:
    planes = Plane(np.eye(3)[:2], [0.0, -1.5])
    none = np.zeros(0, np.int64)
    ann = SceneAnnotation(
        [PlaneAnnotation(planes[i], 10.0 - i, 3, none) for i in range(2)], [], none, 2.0, ["a"]
    )
    k = np.array([[50.0, 0, 49.5], [0, 50.0, 49.5], [0, 0, 1]])
    frame = Frame("a", k, np.eye(4), 100, 100, depth=np.full((100, 100), 2.0))
    return write_annotation_json(
        tmp_path / "planes.json", ann, SceneImages([frame], np.zeros((0, 3)))
    )


def _edit(path: Path, edit: Any) -> None:
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda d: d.__setitem__("scale", "x"), "scale"),
        (lambda d: d.__setitem__("scale", "1"), "scale"),
        (lambda d: d.__setitem__("scale", -1), "scale"),
        (lambda d: d.__setitem__("scale", 0), "scale"),
        (lambda d: d.__setitem__("scale", float("nan")), "scale"),
        (lambda d: d.pop("scale"), "scale"),
        (lambda d: d.__setitem__("frame", "camera"), "frame"),
        (lambda d: d.pop("frame"), "frame"),
        (lambda d: d["images"][0].__setitem__("name", "../x"), "images[0].name"),
        (lambda d: d["images"][0].__setitem__("name", "/etc/x"), "images[0].name"),
        (lambda d: d["images"].append(dict(d["images"][0])), "twice"),
        (lambda d: d["images"][0].__setitem__("cam_from_world", (2 * np.eye(4)).tolist()), "rigid"),
        (lambda d: d["images"][0].__setitem__("K", np.zeros((3, 3)).tolist()), "K"),
        (lambda d: d["images"][0].__setitem__("width", 10**6), "MAX_IMAGE_PIXELS"),
        (lambda d: d["planes"][0].__setitem__("support", -1), "support"),
        (lambda d: d["planes"][0].__setitem__("n_pairs", -1), "n_pairs"),
        (lambda d: d["planes"][0].__setitem__("pairs", [["../a", "b"]]), "pairs[0][0]"),
        (lambda d: d.__setitem__("timings", {"total": -1}), "timings.total"),
        (lambda d: d.__setitem__("settings", [1]), "settings"),
    ],
)
def test_semantically_corrupt_files_are_refused(planes_json: Path, edit: Any, field: str) -> None:
    _edit(planes_json, edit)
    with pytest.raises(FileFormatError) as info:
        read_annotation_json(planes_json)
    assert "planes.json" in str(info.value)
    assert field in str(info.value)


def test_images_are_optional_and_names_may_be_relative_paths(planes_json: Path) -> None:
    _edit(planes_json, lambda d: d["images"][0].__setitem__("name", "sub/a.jpg"))
    assert read_annotation_json(planes_json)["images"][0]["name"] == "sub/a.jpg"
    _edit(planes_json, lambda d: d.pop("images"))
    assert len(read_annotation_json(planes_json)["planes"]) == 2


def test_duplicate_keys_are_refused(planes_json: Path) -> None:
    text = planes_json.read_text()
    planes_json.write_text(text.replace('"scale":', '"scale": 3.0, "scale":', 1))
    with pytest.raises(FileFormatError, match="repeats the key 'scale'"):
        read_annotation_json(planes_json)


QUAD = np.array([[-1.0, -1, 4], [1, -1, 4], [1, 1, 4], [-1, 1, 4]])
K = np.array([[30.0, 0, 15.5], [0, 30.0, 11.5], [0, 0, 1]])


# ---------------------------------------------------------------------------------- JSON
def test_write_json_atomic_bad_documents(tmp_path: Path) -> None:
    from symplane.annotate.export import write_json_atomic

    dest = tmp_path / "d.json"
    raises_naming(NonFiniteInputError, "`document`", write_json_atomic, dest, {"x": math.nan})
    raises_naming(ArgumentTypeError, "`document`", write_json_atomic, dest, {"x": object()})
    loop: list[Any] = []
    loop.append(loop)
    raises_naming(InvalidArgumentError, "`document`", write_json_atomic, dest, loop)
    assert not dest.exists()
    with pytest.raises(TypeError):  # still a TypeError, as documented before
        write_json_atomic(dest, {1j})
    assert write_json_atomic(dest, {"x": [1.5]}).read_text() == '{\n "x": [\n  1.5\n ]\n}\n'


# ------------------------------------------------------------------------------- drawing
def _draw(**kwargs: Any) -> Any:
    from symplane.annotate.export import draw_planes

    args: dict[str, Any] = {
        "image": np.zeros((24, 32, 3), np.uint8),
        "polygons": [QUAD],
        "K": K,
        "cam_from_world": np.eye(4),
    }
    args.update(kwargs)
    return draw_planes(**args)


@pytest.mark.parametrize(
    ("kwargs", "error", "name"),
    [
        ({"image": np.zeros((24, 32, 2), np.uint8)}, ShapeError, "`image`"),
        ({"image": np.zeros((0, 32, 3), np.uint8)}, ShapeError, "`image`"),
        ({"image": np.zeros((1, 24, 32, 3), np.uint8)}, ShapeError, "`image`"),
        ({"image": None}, ArgumentTypeError, "`image`"),
        ({"image": np.zeros((24, 32, 3), complex)}, ArgumentTypeError, "`image`"),
        ({"image": np.full((24, 32, 3), math.nan)}, NonFiniteInputError, "`image`"),
        ({"image": np.full((24, 32, 3), 1e300)}, InvalidArgumentError, "`image`"),
        ({"polygons": None}, ArgumentTypeError, "`polygons`"),
        ({"polygons": "abc"}, ArgumentTypeError, "`polygons`"),
        ({"polygons": [None]}, ArgumentTypeError, "`polygons[0]`"),
        ({"polygons": [QUAD, QUAD[:, :2]]}, ShapeError, "`polygons[1]`"),
        ({"polygons": [[[0, 0, 1], [1, 1]]]}, ShapeError, "`polygons[0]`"),
        ({"polygons": [QUAD * math.nan]}, NonFiniteInputError, "`polygons[0]`"),
        ({"polygons": [QUAD.astype(complex)]}, ArgumentTypeError, "`polygons[0]`"),
        ({"labels": 3}, ArgumentTypeError, "`labels`"),
        ({"labels": (-1,)}, ArgumentTypeError, "`labels[0]`"),
        ({"alpha": None}, ArgumentTypeError, "`alpha`"),
        ({"alpha": True}, ArgumentTypeError, "`alpha`"),
        ({"alpha": 2.5}, InvalidArgumentError, "`alpha`"),
        ({"thickness": 2.5}, ArgumentTypeError, "`thickness`"),
        ({"thickness": -1}, InvalidArgumentError, "`thickness`"),
        ({"thickness": 10**6}, InvalidArgumentError, "`thickness`"),
    ],
)
def test_draw_planes_bad_input(kwargs: dict[str, Any], error: type[Exception], name: str) -> None:
    pytest.importorskip("cv2")
    raises_naming(error, name, _draw, **kwargs)


def test_draw_planes_valid_variants_still_draw() -> None:
    pytest.importorskip("cv2")
    ref = _draw(labels=["a"])
    assert ref.shape == (24, 32, 3)
    assert ref.any()
    assert np.array_equal(_draw(labels=("a",), polygons=(QUAD.tolist(),)), ref)
    assert np.array_equal(_draw(labels=["a"], thickness=0), ref)  # 0 stays the default width
    assert _draw(polygons=[]).shape == (24, 32, 3)


# ------------------------------------------------------------------------------ exports
@pytest.fixture
def small_scene() -> tuple[Any, Any]:
    from symplane.annotate import Frame, SceneAnnotation, SceneImages

    img = np.zeros((8, 8, 3), np.uint8)
    frame = Frame("a", np.eye(3), np.eye(4), 8, 8, image=img)
    scene = SceneImages([frame], np.random.default_rng(0).normal(size=(10, 3)))
    return scene, SceneAnnotation([], [], np.zeros(0, np.int64), 1.0, [])


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("band", None),
        ("band", "x"),
        ("band", -1.0),
        ("max_planes", None),
        ("max_planes", 2.5),
        ("max_planes", 1j),
        ("max_size", 0),
        ("max_size", "x"),
        ("out_dir", 3),
    ],
)
def test_save_plane_overlays_bad_options(
    small_scene: tuple[Any, Any], option: str, value: Any, tmp_path: Path
) -> None:
    pytest.importorskip("cv2")
    from symplane.annotate.export import save_plane_overlays

    scene, ann = small_scene
    kwargs: dict[str, Any] = {"out_dir": tmp_path, option: value}
    raises_naming(SymplaneError, f"`{option}`", save_plane_overlays, scene, ann, **kwargs)


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("band", None),
        ("max_points", 0),
        ("max_points", -1),
        ("max_points", True),
        ("max_planes", "x"),
        ("path", None),
        ("path", "missing/sub/x"),
        ("path", ""),
    ],
)
def test_export_scene_3d_bad_options(
    small_scene: tuple[Any, Any], option: str, value: Any, tmp_path: Path
) -> None:
    pytest.importorskip("trimesh")
    from symplane.annotate.export import export_scene_3d

    scene, ann = small_scene
    kwargs: dict[str, Any] = {"path": tmp_path / "s.ply", option: value}
    raises_naming(SymplaneError, f"`{option}`", export_scene_3d, scene, ann, **kwargs)
    assert not list(tmp_path.iterdir())


def test_write_annotation_json_bad_path(small_scene: tuple[Any, Any]) -> None:
    from symplane.annotate.export import write_annotation_json

    _, ann = small_scene
    raises_naming(ArgumentTypeError, "`path`", write_annotation_json, 1.5, ann)
    raises_naming(InvalidArgumentError, "`path`", write_annotation_json, "", ann)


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


def test_atomic_write_keeps_old_file_on_failure(tmp_path: Path) -> None:
    from symplane.annotate.export import write_json_atomic

    dest = tmp_path / "planes.json"
    write_json_atomic(dest, {"planes": [1]})
    with pytest.raises(TypeError):
        write_json_atomic(dest, {"planes": [object()]})  # fails half-way through dumping
    assert json.loads(dest.read_text()) == {"planes": [1]}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["planes.json"]


def test_atomic_writes_keep_the_old_file_and_leave_no_temporary(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:

    from symplane.annotate.export import write_json_atomic
    from symplane.synthetic import read_png, write_png

    old = np.full((2, 3), 7, np.uint8)
    png, js = tmp_path / "a.png", tmp_path / "a.json"
    write_png(png, old)
    write_json_atomic(js, {"v": 1})
    # A file written atomically gets the permissions of an ordinary new file (the umask's).
    (tmp_path / "plain").write_text("x")
    assert js.stat().st_mode == png.stat().st_mode == (tmp_path / "plain").stat().st_mode
    (tmp_path / "plain").unlink()

    def failing_fsync(fd: int) -> None:  # the data is written; the disk then fails
        raise OSError("disk full")

    monkeypatch.setattr(os, "fsync", failing_fsync)
    with pytest.raises(OSError, match="disk full"):
        write_png(png, np.zeros((4, 4), np.uint8))
    with pytest.raises(OSError, match="disk full"):
        write_json_atomic(js, {"v": 2})
    with pytest.raises(OSError, match="disk full"):
        write_png(tmp_path / "new.png", old)  # no previous file: none is left either
    monkeypatch.undo()
    np.testing.assert_array_equal(read_png(png), old)
    assert json.loads(js.read_text()) == {"v": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "a.png"]


def test_exports_keep_their_documented_names() -> None:
    import symplane.annotate as ann

    # Each is importable from its documented module and defined once (the regroup of issue 20
    # removed the __module__ rewrites this test used to pin).
    from symplane.annotate import _pictures, export
    from symplane.synthetic import io, read_png, write_png

    for f in (export.draw_planes, export.save_plane_overlays, export.export_scene_3d):
        assert f is getattr(_pictures, f.__name__)
    assert (read_png, write_png) == (io.read_png, io.write_png)
    assert ann.CandidateSettings is ann.candidates.CandidateSettings
