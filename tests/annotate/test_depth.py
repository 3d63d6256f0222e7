"""Dense depth for annotation: the plane sweep, the lens model, lifting and labels with dense
maps (the depth files: test_depth_io.py).

The geometry tests render textured planes exactly (tests/support/depth_scenes.py: every pixel's
ray, through the lens model, meets the plane), so the depth of every pixel is known in closed
form.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from support.depth_scenes import (
    CENTRES,
    SMALL,
    TARGET,
    _plane_scene,
    _relative_errors,
)

from symplane import Plane
from symplane.annotate import (
    DepthMaps,
    DepthSettings,
    Frame,
    SparseGeometry,
    frame_labels,
    lift,
    lift_depth,
    stereo_depth,
)
from symplane.annotate._distortion import check_distortion, distort, pixel_rays, undistort
from symplane.annotate.scene import is_resized_size
from symplane.camera import intrinsics_matrix
from symplane.errors import InvalidArgumentError, ShapeError

cv2 = pytest.importorskip("cv2")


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
