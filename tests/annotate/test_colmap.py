"""``read_colmap`` on hostile models: each is refused with a FileFormatError naming the file
and the record, before pycolmap reads a count it cannot trust; the scene scale never falls back
on a NaN median."""

from __future__ import annotations

import math
import shutil
import struct
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from support.errors import names

from symplane.annotate import (
    AnnotationInputError,
    Frame,
    SceneImages,
    SparseGeometry,
    load_scene_images,
)
from symplane.errors import FileFormatError, InvalidArgumentError, SymplaneError

pycolmap = pytest.importorskip("pycolmap")

from support.colmap_model import N_POINTS, write_model  # noqa: E402

from symplane.annotate.colmap import read_colmap  # noqa: E402
from symplane.synthetic import write_png  # noqa: E402


@pytest.fixture(scope="module")
def pristine(tmp_path_factory: pytest.TempPathFactory) -> Path:
    base = tmp_path_factory.mktemp("colmap")
    write_model(base)
    return base


@pytest.fixture
def model(pristine: Path, tmp_path: Path) -> tuple[Path, Path]:
    shutil.copytree(pristine, tmp_path / "m")
    return tmp_path / "m" / "images", tmp_path / "m" / "sparse"


def _refused(images: Path, sparse: Path, *words: str) -> str:
    t0 = time.perf_counter()
    with pytest.raises(FileFormatError) as info:
        read_colmap(sparse, images)
    assert time.perf_counter() - t0 < 10.0
    msg = str(info.value)
    for word in words:
        assert word in msg, (word, msg)
    return msg


def test_the_pristine_model_loads_with_its_true_scale(model: tuple[Path, Path]) -> None:
    scene = read_colmap(model[1], model[0])
    assert len(scene) == 2
    assert scene.points.shape == (N_POINTS, 3)
    assert 3.0 < scene.scale() < 5.0


@pytest.mark.parametrize("stem", ["cameras", "images", "points3D", "rigs", "frames"])
def test_every_file_cut_by_one_byte(model: tuple[Path, Path], stem: str) -> None:
    f = model[1] / f"{stem}.bin"
    f.write_bytes(f.read_bytes()[:-1])
    _refused(*model, f"{stem}.bin")


@pytest.mark.parametrize("stem", ["cameras", "images", "points3D", "rigs", "frames"])
def test_counts_of_two_to_the_62(model: tuple[Path, Path], stem: str) -> None:
    f = model[1] / f"{stem}.bin"
    f.write_bytes(struct.pack("<Q", 2**62) + f.read_bytes()[8:])
    _refused(*model, f"{stem}.bin", str(2**62))


def test_trailing_bytes(model: tuple[Path, Path]) -> None:
    f = model[1] / "images.bin"
    f.write_bytes(f.read_bytes() + b"\0")
    _refused(*model, "images.bin", "1 bytes after its last record")


def test_nan_points_are_refused_and_never_set_the_scale(model: tuple[Path, Path]) -> None:
    f = model[1] / "points3D.bin"
    data = bytearray(f.read_bytes())
    data[16:24] = struct.pack("<d", float("nan"))  # x of the first point
    f.write_bytes(bytes(data))
    _refused(*model, "points3D.bin", "xyz", "point 1")


def test_nan_focal_length(model: tuple[Path, Path]) -> None:
    f = model[1] / "cameras.bin"
    data = bytearray(f.read_bytes())
    data[32:40] = struct.pack("<d", float("nan"))  # the first parameter: f
    f.write_bytes(bytes(data))
    _refused(*model, "cameras.bin", "camera 1", "nan")


def test_zero_focal_length(model: tuple[Path, Path]) -> None:
    f = model[1] / "cameras.bin"
    data = bytearray(f.read_bytes())
    data[32:40] = struct.pack("<d", 0.0)
    f.write_bytes(bytes(data))
    _refused(*model, "camera 1", "positive focal lengths")


def test_non_utf8_image_name(model: tuple[Path, Path]) -> None:
    f = model[1] / "images.bin"
    data = bytearray(f.read_bytes())
    data[data.index(b"a.png")] = 0xFF
    f.write_bytes(bytes(data))
    _refused(*model, "images.bin", "not UTF-8", "image 1")


def test_name_without_its_nul(model: tuple[Path, Path]) -> None:
    f = model[1] / "images.bin"
    data = f.read_bytes()
    f.write_bytes(data[: data.rindex(b"b.png") + 5])
    _refused(*model, "images.bin", "no terminating NUL")


def test_unknown_camera_model(model: tuple[Path, Path]) -> None:
    f = model[1] / "cameras.bin"
    data = bytearray(f.read_bytes())
    data[12:16] = struct.pack("<i", 99)
    f.write_bytes(bytes(data))
    _refused(*model, "cameras.bin", "unknown camera model id 99")


def test_model_files_must_be_regular_files_inside_the_folder(
    model: tuple[Path, Path], tmp_path: Path
) -> None:
    outside = tmp_path / "elsewhere.bin"
    shutil.move(model[1] / "points3D.bin", outside)
    (model[1] / "points3D.bin").symlink_to(outside)
    _refused(*model, "points3D.bin", "leads outside")
    (model[1] / "points3D.bin").unlink()
    shutil.move(outside, model[1] / "points3D.bin")
    inner = model[1] / "real_points.bin"
    shutil.move(model[1] / "points3D.bin", inner)
    (model[1] / "points3D.bin").symlink_to(inner)  # a link inside the folder is fine
    assert len(read_colmap(model[1], model[0])) == 2


def test_fifo_is_refused_not_opened(model: tuple[Path, Path]) -> None:
    import os

    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs here")
    (model[1] / "frames.bin").unlink()
    os.mkfifo(model[1] / "frames.bin")
    _refused(*model, "frames.bin", "not a regular file")


def test_text_model_with_nan_point(model: tuple[Path, Path], tmp_path: Path) -> None:
    rec = pycolmap.Reconstruction(str(model[1]))
    text = tmp_path / "text"
    text.mkdir()
    rec.write_text(str(text))
    lines = (text / "points3D.txt").read_text().splitlines()
    row = next(i for i, line in enumerate(lines) if line and not line.startswith("#"))
    parts = lines[row].split()
    parts[1] = "nan"
    lines[row] = " ".join(parts)
    (text / "points3D.txt").write_text("\n".join(lines) + "\n")
    # pycolmap's text reader refuses "nan" itself; whichever refuses, it is one typed error
    with pytest.raises(SymplaneError, match=r"points3D|text"):
        read_colmap(text, model[0])


def test_image_link_out_of_the_image_folder(model: tuple[Path, Path], tmp_path: Path) -> None:
    shutil.move(model[0] / "a.png", tmp_path / "a.png")
    (model[0] / "a.png").symlink_to(tmp_path / "a.png")
    _refused(*model, "'a.png'", "leads outside")


def test_scale_never_falls_back_on_a_nan_median() -> None:
    xyz = np.array([[0.0, 0, 4], [0, 0, 5], [np.nan, 0, 6]])
    geo = SparseGeometry(np.zeros((3, 2)), xyz, np.arange(3))
    scene = SceneImages([Frame("a", np.eye(3), np.eye(4), 4, 4, sparse=geo)], xyz)
    with pytest.raises(AnnotationInputError, match="1 of 3 camera-to-point distances"):
        scene.scale()
    flat = SceneImages([Frame("a", np.eye(3), np.eye(4), 4, 4)], np.zeros((2, 3)))
    with pytest.raises(AnnotationInputError, match="median camera-to-point distance is 0"):
        flat.scale()
    assert SceneImages([Frame("a", np.eye(3), np.eye(4), 4, 4)], np.zeros((0, 3))).scale() == 1.0


def test_reconstruction_object_with_nan_point(model: tuple[Path, Path]) -> None:
    rec = pycolmap.Reconstruction(str(model[1]))
    pid = next(iter(rec.points3D))
    rec.points3D[pid].xyz = np.array([np.nan, 0.0, 1.0])
    with pytest.raises(AnnotationInputError, match=r"`reconstruction`.*xyz"):
        read_colmap(rec, model[0])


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


def test_load_scene_images_options(tmp_path: Path) -> None:
    for kwargs, arg in [
        ({"log": "x"}, "log"),
        ({"max_image_size": 2.5}, "max_image_size"),
        ({"min_registered": None}, "min_registered"),
        ({"deterministic": "yes"}, "deterministic"),
        ({"reconstruction": 3}, "reconstruction"),
    ]:
        with pytest.raises(InvalidArgumentError) as err:
            load_scene_images(tmp_path, **kwargs)
        assert names(err, arg)


# --------------------------------------------------------------------------- COLMAP
def test_read_colmap_arguments(tmp_path: Path) -> None:
    pytest.importorskip("pycolmap")
    from symplane.annotate.colmap import read_colmap

    for kwargs, arg in [
        ({"reconstruction": None}, "reconstruction"),
        ({"reconstruction": 2.5}, "reconstruction"),
        ({"image_dir": None}, "image_dir"),
        ({"min_registered": 2.5}, "min_registered"),
        ({"min_registered": math.inf}, "min_registered"),
        ({"n_images": "x"}, "n_images"),
    ]:
        args = {"reconstruction": tmp_path, "image_dir": tmp_path, **kwargs}
        with pytest.raises(InvalidArgumentError) as err:
            read_colmap(**args)
        assert names(err, arg)


@pytest.mark.parametrize(
    ("kwargs", "arg"),
    [
        ({"image_dir": None}, "image_dir"),
        ({"image_dir": ""}, "image_dir"),
        ({"work_dir": 0}, "work_dir"),
        ({"max_image_size": True}, "max_image_size"),
        ({"max_image_size": 1e300}, "max_image_size"),
        ({"max_image_size": 10**30}, "max_image_size"),
        ({"max_num_features": 0}, "max_num_features"),
        ({"max_num_features": 2.5}, "max_num_features"),
        ({"num_threads": "x"}, "num_threads"),
        ({"min_registered": math.inf}, "min_registered"),
        ({"single_camera": None}, "single_camera"),
        ({"seed": -1}, "seed"),
    ],
)
def test_run_sfm_options_before_colmap(
    kwargs: dict[str, Any], arg: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    pycolmap = pytest.importorskip("pycolmap")
    from symplane.annotate.colmap import run_sfm
    from symplane.synthetic import write_png

    def boom(*args: Any, **kw: Any) -> Any:
        raise AssertionError("COLMAP ran before the options were checked")

    monkeypatch.setattr(pycolmap, "extract_features", boom)
    write_png(tmp_path / "a.png", np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(InvalidArgumentError) as err:
        run_sfm(**{"image_dir": tmp_path, **kwargs})
    assert names(err, arg)
