"""``read_colmap`` on hostile models: each is refused with a FileFormatError naming the file
and the record, before pycolmap reads a count it cannot trust; the scene scale never falls back
on a NaN median."""

from __future__ import annotations

import shutil
import struct
import time
from pathlib import Path

import numpy as np
import pytest

from symplane.annotate import AnnotationInputError, Frame, SceneImages, SparseGeometry
from symplane.errors import FileFormatError, SymplaneError

pycolmap = pytest.importorskip("pycolmap")

from support.colmap_model import N_POINTS, write_model  # noqa: E402

from symplane.annotate.colmap import read_colmap  # noqa: E402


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
