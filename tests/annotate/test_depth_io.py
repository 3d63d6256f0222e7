"""Depth files (symplane.annotate.depth_io): COLMAP .bin, .npy and 16-bit PNG maps, depth folders
aligned to the SfM points, the maps written back, and what is never read.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from support.depth_scenes import (
    SMALL,
)

from symplane.annotate import (
    AnnotationInputError,
    DepthMaps,
    DepthRecord,
    annotate_many,
    dense_depth,
    read_depth_folder,
    read_depth_map,
    write_depth_maps,
)
from symplane.annotate.depth_io import find_depth_file
from symplane.errors import FileFormatError, InvalidArgumentError

cv2 = pytest.importorskip("cv2")


# --------------------------------------------------------------------------- depth files
def _colmap_bin(path: Path, a: np.ndarray) -> None:
    """COLMAP's layout: ``W&H&C&`` and the (W, H, C) array in column-major order."""
    h, w = a.shape[:2]
    c = 1 if a.ndim == 2 else a.shape[2]
    data = np.asarray(a, "<f4").reshape(h, w, c).transpose(1, 0, 2).reshape(-1, order="F")
    path.write_bytes(f"{w}&{h}&{c}&".encode() + data.tobytes())


def test_colmap_depth_map_round_trip(tmp_path: Path) -> None:
    a = np.random.default_rng(0).uniform(1, 9, (5, 7)).astype(np.float32)
    a[0, 0] = 0.0
    p = tmp_path / "img.jpg.geometric.bin"
    _colmap_bin(p, a)
    np.testing.assert_array_equal(read_depth_map(p), a.astype(np.float64))
    normals = tmp_path / "n.bin"
    _colmap_bin(normals, np.zeros((5, 7, 3)))
    with pytest.raises(FileFormatError, match=r"n\.bin.*3 channels"):
        read_depth_map(normals)
    p.write_bytes(p.read_bytes()[:-4])
    with pytest.raises(FileFormatError, match=r"geometric\.bin.*bytes of data"):
        read_depth_map(p)
    (tmp_path / "bad.bin").write_bytes(b"not a depth map")
    with pytest.raises(FileFormatError, match=r"bad\.bin.*header"):
        read_depth_map(tmp_path / "bad.bin")


@pytest.mark.parametrize(
    ("value", "match"), [(np.nan, "non-finite"), (np.inf, "non-finite"), (-1.0, "negative")]
)
def test_bad_depth_values_name_the_file(tmp_path: Path, value: float, match: str) -> None:
    a = np.ones((4, 4))
    a[1, 2] = value
    for name, write in (
        ("a.npy", lambda p: np.save(p, a)),
        ("a.jpg.bin", lambda p: _colmap_bin(p, a)),
    ):
        path = tmp_path / name
        write(path)
        with pytest.raises(FileFormatError, match=rf"{name}.*{match}"):
            read_depth_map(path)


def test_png_depth_in_millimetres(tmp_path: Path) -> None:
    mm = np.array([[0, 1500], [2000, 65535]], np.uint16)
    cv2.imwrite(str(tmp_path / "a.png"), mm)
    np.testing.assert_allclose(read_depth_map(tmp_path / "a.png"), mm / 1000.0)
    cv2.imwrite(str(tmp_path / "b.png"), np.zeros((2, 2), np.uint8))
    with pytest.raises(FileFormatError, match=r"b\.png.*16-bit"):
        read_depth_map(tmp_path / "b.png")
    np.save(tmp_path / "c.npy", np.zeros((2, 2, 2)))
    with pytest.raises(FileFormatError, match=r"c\.npy.*shape"):
        read_depth_map(tmp_path / "c.npy")
    (tmp_path / "a.txt").write_text("1 2")
    with pytest.raises(InvalidArgumentError, match="not a depth map file"):
        read_depth_map(tmp_path / "a.txt")


def test_depth_folder_is_aligned_to_the_sfm_points(wall: Any, tmp_path: Path) -> None:
    scene, depths, _ = wall
    for f, z in zip(scene.frames, depths, strict=True):  # in "millimetres", half size
        small = cv2.resize(z, (80, 60), interpolation=cv2.INTER_NEAREST)
        np.save(tmp_path / f"{f.name}.npy", (1000.0 * small).astype(np.float32))
    d = read_depth_folder(tmp_path, scene)
    assert d.source == "folder"
    for rec, m in zip(d.records, d.maps, strict=True):
        assert rec.source == "file"
        assert rec.scale == pytest.approx(1e-3, rel=0.01)
        assert rec.n_aligned >= 10
        assert rec.align_error is not None
        assert rec.align_error < 0.01
        assert m.shape == (60, 80)
        assert Path(str(rec.file)).name == f"{rec.name}.npy"
    # A scene without SfM points or depth cannot be aligned.
    bare = replace(scene, frames=[replace(f, sparse=None) for f in scene.frames])
    with pytest.raises(AnnotationInputError, match="cannot align"):
        read_depth_folder(tmp_path, bare)


def test_depth_folder_errors_name_the_file(wall: Any, tmp_path: Path) -> None:
    scene, depths, _ = wall
    for f, z in zip(scene.frames[:2], depths[:2], strict=True):
        np.save(tmp_path / f"{f.name}.npy", z)
    with pytest.raises(AnnotationInputError, match=r"no depth map of image 'v2\.png'"):
        read_depth_folder(tmp_path, scene)
    np.save(tmp_path / "v2.png.npy", np.ones((120, 100)))  # not the image's shape
    with pytest.raises(FileFormatError, match=r"v2\.png\.npy.*100x120 pixels.*160x120"):
        read_depth_folder(tmp_path, scene)
    with pytest.raises(AnnotationInputError, match="not a directory"):
        read_depth_folder(tmp_path / "nope", scene)
    assert find_depth_file(tmp_path, "v0.png").name == "v0.png.npy"


def test_written_maps_read_back_exactly(wall: Any, tmp_path: Path) -> None:
    scene, _, d = wall
    renamed = DepthMaps(
        d.source, d.maps, [replace(r, name=f"sub/{r.name}") for r in d.records], d.settings
    )
    paths = write_depth_maps(tmp_path / "depth", renamed)
    assert [p.relative_to(tmp_path).as_posix() for p in paths] == [
        f"depth/sub/{f.name}.npy" for f in scene.frames
    ]
    named = replace(scene, frames=[replace(f, name=f"sub/{f.name}") for f in scene.frames])
    back = read_depth_folder(tmp_path / "depth", named, align=False)
    for a, b in zip(d.maps, back.maps, strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(FileFormatError, match="outside"):
        write_depth_maps(tmp_path, replace(d, records=[replace(d.records[0], name="../x")] * 3))


def test_dense_depth_options(wall: Any, tmp_path: Path) -> None:
    scene, depths, _ = wall
    assert dense_depth(scene, "sparse") is None
    given_scene = replace(
        scene, frames=[replace(f, depth=z) for f, z in zip(scene.frames, depths, strict=True)]
    )
    g = dense_depth(given_scene)
    assert g is not None
    assert g.source == "given"
    assert g.apply(given_scene).frames[0] is given_scene.frames[0]  # kept as it was
    with pytest.raises(AnnotationInputError, match="not a directory"):
        dense_depth(scene, tmp_path / "nope")
    with pytest.raises(InvalidArgumentError, match="'stereo', 'sparse' or a folder"):
        dense_depth(scene, 3)  # type: ignore[arg-type]
    mixed = replace(given_scene, frames=[scene.frames[0], *given_scene.frames[1:]])
    m = dense_depth(mixed, settings=SMALL)
    assert m is not None
    assert [r.source for r in m.records] == ["stereo", "given", "given"]


def test_depth_records_serialise() -> None:
    r = DepthRecord("a", "file", (2, 3), 0.5, file="x.npy", scale=2.0, n_aligned=12)
    d = DepthMaps("folder", [np.ones((2, 3), np.float32)], [r], {"folder": "f"})
    doc = json.loads(json.dumps(d.to_dict()))
    assert doc["maps"][0]["size"] == [2, 3]
    assert doc["median_coverage"] == 0.5  # the records' coverage
    assert math.isfinite(doc["maps"][0]["scale"])


def test_cli_reads_the_maps_it_wrote(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("trimesh")
    from symplane.cli import main
    from symplane.synthetic import make_scene, render_views, save_scene

    sc = make_scene("facade", seed=0)
    root = save_scene(tmp_path / "facade", sc, render_views(sc, 4, size=(180, 240), seed=0))
    first, second = tmp_path / "a" / "planes.json", tmp_path / "b" / "planes.json"
    base = ["annotate", str(root), "--serial"]
    assert main([*base, "--out", str(first), "--quiet"]) == 0
    assert main([*base, "--out", str(second), "--depth", str(first.parent / "depth")]) == 0
    err = capsys.readouterr().err
    assert "depth: folder, coverage median" in err
    assert "aligned to the SfM points: scale" in err
    doc = json.loads(second.read_text())
    assert doc["depth"]["source"] == "folder"
    assert all(abs(m["scale"] - 1.0) < 1e-3 for m in doc["depth"]["maps"])  # the same frame
    before = json.loads(first.read_text())["planes"]
    assert len(before) == len(doc["planes"]) >= 1
    for a, b in zip(before, doc["planes"], strict=True):  # float32 maps: the same planes
        np.testing.assert_allclose(a["normal"], b["normal"], atol=1e-4)
    assert main([*base, "--out", str(second), "--depth", str(tmp_path / "none")]) == 2
    assert "is not a directory" in capsys.readouterr().err


def test_depth_files_outside_their_folder_are_never_read(wall: Any, tmp_path: Path) -> None:
    scene, depths, _ = wall
    folder, outside = tmp_path / "maps", tmp_path / "outside"
    folder.mkdir()
    outside.mkdir()
    for f, z in zip(scene.frames, depths, strict=True):
        np.save(outside / f"{f.name}.npy", z)
    for f in scene.frames[:2]:
        (folder / f"{f.name}.npy").symlink_to(outside / f"{f.name}.npy")
    with pytest.raises(FileFormatError, match="leads outside"):
        read_depth_folder(folder, scene)
    with pytest.raises(FileFormatError, match="leads outside"):
        read_depth_map(folder / f"{scene.frames[0].name}.npy")
    with pytest.raises(FileFormatError, match="leads outside"):
        find_depth_file(folder, "../outside/v0.png")
    inner = tmp_path / "inner"
    inner.mkdir()
    np.save(inner / "real.npy", depths[0])
    (inner / "v0.png.npy").symlink_to(inner / "real.npy")  # a link inside the folder: fine
    np.testing.assert_array_equal(read_depth_map(inner / "v0.png.npy"), depths[0])


def test_depth_map_sizes_are_checked_before_the_data(wall: Any, tmp_path: Path) -> None:
    scene, depths, _ = wall
    for f, z in zip(scene.frames, depths, strict=True):
        np.save(tmp_path / f"{f.name}.npy", z)
    # a header declaring a map far larger than its image, with no data behind it
    (tmp_path / "v1.png.npy").unlink()
    (tmp_path / "v1.png.bin").write_bytes(b"8000&6000&1&" + b"\0" * 16)
    with pytest.raises(FileFormatError, match=r"v1\.png\.bin.*8000x6000 pixels.*160x120"):
        read_depth_folder(tmp_path, scene)
    with pytest.raises(FileFormatError, match="holds 16 bytes of data"):
        read_depth_map(tmp_path / "v1.png.bin")
    for head in (b"-8&6&1&", b" 8&6&1&", b"8_0&6&1&"):  # int() would take these
        (tmp_path / "v1.png.bin").write_bytes(head + b"\0" * 192)
        with pytest.raises(FileFormatError, match="malformed COLMAP header"):
            read_depth_map(tmp_path / "v1.png.bin")


def test_aligned_depths_beyond_float32_are_refused(wall: Any, tmp_path: Path) -> None:
    scene, depths, _ = wall
    for f, z in zip(scene.frames, depths, strict=True):
        np.save(tmp_path / f"{f.name}.npy", z * 1e-3)  # millimetres as metres: scale ~1000
    bad = depths[0] * 1e-3
    bad[5, 5] = 3e38
    np.save(tmp_path / "v0.png.npy", bad)
    with pytest.raises(FileFormatError, match=r"v0\.png\.npy.*exceed float32"):
        read_depth_folder(tmp_path, scene)


def test_batch_refuses_a_depth_folder_linked_from_outside(tmp_path: Path) -> None:
    root, outside = tmp_path / "root", tmp_path / "outside"
    (root / "a").mkdir(parents=True)
    outside.mkdir()
    (root / "a" / "x.jpg").touch()
    (root / "a" / "maps").symlink_to(outside)
    records = annotate_many(root, tmp_path / "out", depth="maps", progress=False, workers=1)
    assert [r.status for r in records] == ["failed"]
    assert "leads outside" in str(records[0].reason)
