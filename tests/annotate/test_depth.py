"""Dense depth for annotation: the plane sweep, depth files, lifting and labels with dense maps.

The geometry tests render textured planes exactly (every pixel's ray, through the lens model,
meets the plane; the texture is sampled there), so the depth of every pixel is known in closed
form.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from symplane import Plane
from symplane.annotate import (
    AnnotationInputError,
    DepthMaps,
    DepthRecord,
    DepthSettings,
    Frame,
    SceneImages,
    SparseGeometry,
    annotate_many,
    dense_depth,
    frame_labels,
    lift,
    lift_depth,
    read_depth_folder,
    read_depth_map,
    stereo_depth,
    write_depth_maps,
)
from symplane.annotate._distortion import check_distortion, distort, pixel_rays, undistort
from symplane.annotate.depth_io import find_depth_file
from symplane.annotate.scene import is_resized_size
from symplane.camera import intrinsics_matrix
from symplane.errors import FileFormatError, InvalidArgumentError, ShapeError

cv2 = pytest.importorskip("cv2")


# --------------------------------------------------------------------------- rendered planes
def _look(center: np.ndarray, target: np.ndarray) -> np.ndarray:
    """OpenCV pose of a camera at ``center`` looking at ``target``, upright (world z up)."""
    z = target - center
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    r = np.stack([x, y, z])
    pose = np.eye(4)
    pose[:3, :3] = r
    pose[:3, 3] = -r @ center
    return pose


def _texture(seed: int = 0, n: int = 512) -> np.ndarray:
    rng = np.random.default_rng(seed)
    tex = np.zeros((n, n), np.float32)
    for sigma, weight in ((1.0, 0.5), (3.0, 1.0), (9.0, 1.0)):
        noise = rng.standard_normal((n, n)).astype(np.float32)
        tex += weight * cv2.GaussianBlur(noise, (0, 0), sigma) * sigma
    tex -= tex.min()
    return tex / tex.max()


def _render(
    pose: np.ndarray,
    k: np.ndarray,
    size: tuple[int, int],
    plane: tuple[np.ndarray, float],
    tex: np.ndarray,
    dist: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Image and exact z-depth of the textured plane ``n . X + d = 0`` (texture over x, y)."""
    h, w = size
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    rays, _ = pixel_rays(np.stack([u, v], -1), k, dist)
    r, t = pose[:3, :3], pose[:3, 3]
    centre = -r.T @ t
    dirs = rays @ r  # world directions (R^T ray, row-wise)
    n, d = plane
    s = -(n @ centre + d) / (dirs @ n)
    pts = centre + s[..., None] * dirs
    z = s  # the ray (x, y, 1) scaled by s: its camera z is s
    # The texture lies on the plane's own coordinates (two axes orthogonal to n).
    a = np.cross(n, [0.0, 1.0, 0.0] if abs(n[1]) < 0.9 else [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    m = tex.shape[0]
    tu = ((pts @ a) / 24.0 + 0.5) * (m - 1)
    tv = ((pts @ b) / 24.0 + 0.5) * (m - 1)
    img = cv2.remap(tex, tu.astype(np.float32), tv.astype(np.float32), cv2.INTER_LINEAR)
    gray = np.clip(img * 255, 0, 255).astype(np.uint8)
    return np.stack([gray] * 3, -1), z


def _plane_scene(
    plane: tuple[np.ndarray, float],
    centres: list[np.ndarray],
    target: np.ndarray,
    size: tuple[int, int] = (120, 160),
    dist: np.ndarray | None = None,
    n_points: int = 400,
) -> tuple[SceneImages, list[np.ndarray]]:
    """Frames (images, cameras, SfM-like points, no depth) of a textured plane, exact depths."""
    h, w = size
    k = intrinsics_matrix(0.9 * w, 0.9 * w, (w - 1) / 2, (h - 1) / 2)
    tex = _texture()
    n, d = plane
    rng = np.random.default_rng(1)
    a = np.cross(n, [0.0, 1.0, 0.0] if abs(n[1]) < 0.9 else [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    foot = -d * n
    world = foot + rng.uniform(-12, 12, (n_points, 1)) * a + rng.uniform(-12, 12, (n_points, 1)) * b
    frames, depths = [], []
    for i, c in enumerate(centres):
        pose = _look(np.asarray(c, float), target)
        img, z = _render(pose, k, size, plane, tex, dist)
        xc = world @ pose[:3, :3].T + pose[:3, 3]
        xy = xc[:, :2] / xc[:, 2:3]
        if dist is not None:
            xy = distort(xy, dist)
        uv = xy @ k[:2, :2].T + k[:2, 2]
        seen = (xc[:, 2] > 0) & (uv[:, 0] >= 0) & (uv[:, 0] <= w - 1)
        seen &= (uv[:, 1] >= 0) & (uv[:, 1] <= h - 1)
        ids = np.flatnonzero(seen)
        g = SparseGeometry(uv[seen], world[seen], ids.astype(np.int64))
        frames.append(Frame(f"v{i}.png", k, pose, w, h, image=img, sparse=g, distortion=dist))
        depths.append(z)
    return SceneImages(frames, world, source="arrays"), depths


FRONT = (np.array([0.0, 1.0, 0.0]), -10.0)  # the wall y = 10, seen from y < 0
CENTRES = [np.array([x, 0.0, 0.0]) for x in (-1.0, 0.0, 1.0)]
TARGET = np.array([0.0, 10.0, 0.0])
SMALL = DepthSettings(window=7)


def _relative_errors(maps: list[np.ndarray], depths: list[np.ndarray]) -> np.ndarray:
    out = []
    for m, z in zip(maps, depths, strict=True):
        ok = m > 0
        out.append(np.abs(m[ok] - z[ok]) / z[ok])
    return np.concatenate(out)


@pytest.fixture(scope="module")
def wall() -> tuple[SceneImages, list[np.ndarray], DepthMaps]:
    scene, depths = _plane_scene(FRONT, CENTRES, TARGET)
    return scene, depths, stereo_depth(scene, settings=SMALL)


# --------------------------------------------------------------------------- the plane sweep
def test_stereo_recovers_a_textured_wall(wall: Any) -> None:
    _, depths, d = wall
    err = _relative_errors(d.maps, depths)
    assert d.source == "stereo"
    assert [r.source for r in d.records] == ["stereo"] * 3
    assert np.median(err) < 0.005
    assert np.mean(err < 0.02) > 0.98  # what survives the consistency checks is right
    assert d.median_coverage > 0.6
    for rec, m in zip(d.records, d.maps, strict=True):
        assert m.dtype == np.float32
        assert m.shape == (120, 160)
        assert rec.coverage == pytest.approx(float((m > 0).mean()))
        assert len(rec.neighbors) == 2  # fused over two neighbours
        assert rec.name not in rec.neighbors


def test_stereo_is_deterministic_across_executors(wall: Any) -> None:
    scene, _, d = wall
    again = stereo_depth(scene, settings=SMALL, executor="process", n_workers=2)
    for a, b in zip(d.maps, again.maps, strict=True):
        np.testing.assert_array_equal(a, b)


def test_stereo_through_a_distorted_lens() -> None:
    # A wall turned by 25 degrees: its depth changes across the image, so a depth put at the
    # wrong pixel (a lens ignored) is a wrong depth, most of all near the corners.
    dist = check_distortion([0.3, 0.05, 0.0, 0.0], "test")
    turned = (np.array([math.sin(0.44), math.cos(0.44), 0.0]), -10.0)
    scene, depths = _plane_scene(turned, CENTRES, TARGET, dist=dist)
    pinhole = replace(scene, frames=[replace(f, distortion=None) for f in scene.frames])
    v, u = np.mgrid[0:120, 0:160]
    outer = np.hypot((u - 79.5) / 80, (v - 59.5) / 60) >= 0.8

    def outer_error(d: DepthMaps) -> float:
        return float(np.median(_relative_errors([m * outer for m in d.maps], depths)))

    lens = stereo_depth(scene, settings=SMALL)
    ignored = stereo_depth(pinhole, settings=SMALL)
    assert np.median(_relative_errors(lens.maps, depths)) < 0.005  # the image's own grid
    assert outer_error(lens) < 0.005
    assert outer_error(ignored) > 2 * outer_error(lens)
    assert lens.median_coverage > max(0.6, ignored.median_coverage)


def test_stereo_sweeps_the_ground_plane() -> None:
    # A ground (z = -3) seen obliquely by upright cameras: the fronto-parallel windows are
    # foreshortened, the ground family is not.
    ground = (np.array([0.0, 0.0, 1.0]), 3.0)
    centres = [np.array([x, 0.0, 0.0]) for x in (-1.0, 0.0, 1.0)]
    scene, depths = _plane_scene(ground, centres, np.array([0.0, 8.0, -3.0]))
    fronto = stereo_depth(scene, settings=replace(SMALL, plane_directions=1))
    both = stereo_depth(scene, settings=SMALL)
    e_fronto = np.median(_relative_errors(fronto.maps, depths))
    e_both = np.median(_relative_errors(both.maps, depths))
    assert e_fronto > 0.008  # foreshortened windows: a biased, noisy depth
    assert e_both < 0.004
    assert both.median_coverage > fronto.median_coverage


def test_consistency_checks_only_remove_pixels(wall: Any) -> None:
    scene, _, d = wall
    loose = stereo_depth(scene, settings=replace(SMALL, min_views=1))
    strict = stereo_depth(scene, settings=replace(SMALL, min_views=3))
    for a, b, c in zip(loose.maps, d.maps, strict.maps, strict=True):
        # min_views 1 (no left-right check) >= 2 (default) >= 3: the same depths, fewer kept
        assert ((b > 0) <= (a > 0)).all()
        assert ((c > 0) <= (b > 0)).all()
        np.testing.assert_array_equal(b[b > 0], a[b > 0])


def test_frames_without_neighbours_or_points_get_empty_maps(wall: Any) -> None:
    scene, _, _ = wall
    lonely = replace(scene, frames=scene.frames[:1])
    d = stereo_depth(lonely, settings=SMALL)
    assert d.records[0].source == "none"
    assert "neighbour" in (d.records[0].note or "")
    assert not d.maps[0].any()
    only = stereo_depth(scene, settings=SMALL, frames=[1])
    assert [r.source for r in only.records] == ["none", "stereo", "none"]


def test_stereo_rejects_bad_arguments(wall: Any) -> None:
    scene, _, _ = wall
    with pytest.raises(InvalidArgumentError, match="window"):
        DepthSettings(window=8)
    with pytest.raises(InvalidArgumentError, match="n_neighbors"):
        DepthSettings(n_neighbors=0)
    with pytest.raises(InvalidArgumentError, match=r"frames\[0\]"):
        stereo_depth(scene, frames=[7])
    with pytest.raises(TypeError, match="settings"):
        stereo_depth(scene, settings={"window": 7})  # type: ignore[arg-type]


# --------------------------------------------------------------------------- lens model
@given(
    k1=st.floats(-0.3, 0.45),
    k2=st.floats(-0.1, 0.1),
    p=st.tuples(st.floats(-0.01, 0.01), st.floats(-0.01, 0.01)),
    xy=st.tuples(st.floats(-0.5, 0.5), st.floats(-0.4, 0.4)),
)
def test_undistort_inverts_distort(k1: float, k2: float, p: Any, xy: Any) -> None:
    d = check_distortion([k1, k2, p[0], p[1]], "test")
    assert d is not None
    pt = np.array([xy])
    back, ok = undistort(distort(pt, d), d)
    assert ok.all()
    np.testing.assert_allclose(back, pt, atol=1e-9)


def test_pixel_rays_match_opencv() -> None:
    k = intrinsics_matrix(800.0, 790.0, 320.0, 240.0)
    d = check_distortion([0.2, -0.05, 0.001, -0.002, 0.01], "test")
    rng = np.random.default_rng(0)
    uv = rng.uniform([0, 0], [640, 480], (200, 2))
    rays, ok = pixel_rays(uv, k, d)
    assert ok.all()
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14)
    ref = cv2.undistortPoints(uv.reshape(-1, 1, 2), k, d[:5], None, None, None, crit).reshape(-1, 2)
    np.testing.assert_allclose(rays[:, :2], ref, atol=1e-8)
    np.testing.assert_allclose(
        pixel_rays(uv, k, None)[0], np.c_[uv, np.ones(200)] @ np.linalg.inv(k).T
    )
    with pytest.raises(ShapeError, match="4, 5 or 8"):
        check_distortion([0.1, 0.2, 0.3], "test")


@given(scale=st.floats(0.05, 1.0), hw=st.tuples(st.integers(50, 4000), st.integers(50, 4000)))
@example(scale=0.25, hw=(110, 113))  # both sides round to 28: the transpose is the same size
def test_resized_sizes_are_recognised(scale: float, hw: tuple[int, int]) -> None:
    h, w = hw
    small = (max(1, round(h * scale)), max(1, round(w * scale)))
    assert is_resized_size(small[0], small[1], h, w)
    # Transposed: refused once the sides differ by more than the rounding can explain
    # (|small_h - small_w| > 2 gives s |h - w| > 1, beyond the tolerance of (h + w) / 2).
    if abs(small[0] - small[1]) > 2:
        assert not is_resized_size(small[1], small[0], h, w)


# --------------------------------------------------------------------------- lifting, labels
def test_lift_depth_reads_a_downscaled_map_at_the_pixel() -> None:
    k = intrinsics_matrix(100.0, 100.0, 63.5, 47.5)
    pose = np.eye(4)
    # z linear in the image pixel: bilinear sampling of the map is then exact
    v, u = np.mgrid[0:96, 0:128].astype(np.float64)
    full = 5.0 + 0.002 * u + 0.004 * v
    hv, hu = np.mgrid[0:48, 0:64].astype(np.float64)
    half = 5.0 + 0.002 * ((hu + 0.5) * 2 - 0.5) + 0.004 * ((hv + 0.5) * 2 - 0.5)
    uv = np.random.default_rng(0).uniform([4, 4], [120, 88], (50, 2))
    a = lift_depth(Frame("a", k, pose, 128, 96, depth=full), uv)
    b = lift_depth(Frame("a", k, pose, 128, 96, depth=half), uv)
    assert a.ok.all()
    assert b.ok.all()
    np.testing.assert_allclose(b.points, a.points, rtol=1e-12)


def test_lift_depth_follows_the_lens() -> None:
    k = intrinsics_matrix(100.0, 100.0, 63.5, 47.5)
    d = check_distortion([0.3, 0.0, 0.0, 0.0], "test")
    f = Frame("a", k, np.eye(4), 128, 96, depth=np.full((96, 128), 4.0), distortion=d)
    uv = np.array([[10.0, 10.0], [63.5, 47.5]])
    r = lift_depth(f, uv)
    xy = r.points[:, :2] / r.points[:, 2:3]
    back = distort(xy, d) @ k[:2, :2].T + k[:2, 2]
    np.testing.assert_allclose(back, uv, atol=1e-9)
    np.testing.assert_allclose(r.points[:, 2], 4.0)


def test_lift_falls_back_to_sparse_points_in_depth_holes() -> None:
    k = intrinsics_matrix(50.0, 50.0, 19.5, 19.5)
    depth = np.full((40, 40), 3.0)
    depth[:, 20:] = 0.0  # a hole on the right
    g = SparseGeometry(np.array([[30.0, 20.0]]), np.array([[9.0, 9.0, 9.0]]), np.array([5]))
    f = Frame("a", k, np.eye(4), 40, 40, depth=depth, sparse=g)
    r = lift(f, [[10.0, 20.0], [30.5, 20.0], [30.0, 5.0]])
    assert r.ok.tolist() == [True, True, False]
    assert r.point_ids.tolist() == [-1, 5, -1]
    np.testing.assert_allclose(r.points[1], [9.0, 9.0, 9.0])


def test_labels_of_a_downscaled_map_match_the_full_one() -> None:
    k = intrinsics_matrix(100.0, 100.0, 99.5, 79.5)
    pose = np.eye(4)
    planes = Plane([[1.0, 0, 0], [1.0, 0, 0]], [0.0, -5.0])
    full = Frame("a", k, pose, 200, 160, depth=np.full((160, 200), 4.0))
    half = Frame("a", k, pose, 200, 160, depth=np.full((80, 100), 4.0))
    a, b = frame_labels(planes, full), frame_labels(planes, half)
    assert a.visible.tolist() == b.visible.tolist() == [True, False]
    assert b.n_points == a.n_points // 4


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
