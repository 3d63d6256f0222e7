"""Tests for symplane.visibility: the ArchSym visibility heuristic."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from symplane import Plane
from symplane.errors import ShapeError
from symplane.visibility import _crop_slices, plane_side_counts, visible_planes

K = np.array([[60.0, 0.0, 39.5], [0.0, 60.0, 29.5], [0.0, 0.0, 1.0]])


def _random_pose(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    q = q * np.linalg.det(q)
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = q, rng.normal(size=3)
    return pose


def _world_point_map(depth, pose):
    h, w = depth.shape
    v, u = np.mgrid[0:h, 0:w]
    pix = np.stack([u, v, np.ones_like(u)], axis=-1).astype(float)
    cam = (pix @ np.linalg.inv(K).T) * depth[..., None]
    rot, t = pose[:3, :3], pose[:3, 3]
    return (cam - t) @ rot  # R^T (x_cam - t)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_depth_and_point_map_agree(seed):
    rng = np.random.default_rng(seed)
    pose = _random_pose(rng)
    depth = rng.uniform(1.0, 4.0, (60, 80))
    depth[rng.random((60, 80)) < 0.1] = 0.0  # invalid pixels
    pm = _world_point_map(depth, pose)
    pm[depth <= 0] = np.nan
    # Planes through random world points of the image, with random normals.
    idx = rng.integers(0, 60 * 80, 6)
    pts = pm.reshape(-1, 3)[idx]
    pts = np.where(np.isfinite(pts), pts, 0.0)
    n = rng.normal(size=(6, 3))
    planes = Plane.from_point_normal(pts, n)
    a = plane_side_counts(planes, depth=depth, intrinsics=K, cam_from_world=pose)
    b = plane_side_counts(planes, point_map=pm)
    assert a.n_valid == b.n_valid
    assert np.abs(a.n_positive - b.n_positive).max() <= 1  # points on the plane up to rounding
    assert np.abs(a.n_negative - b.n_negative).max() <= 1
    va = visible_planes(planes, depth=depth, intrinsics=K, cam_from_world=pose, min_pixels=100)
    vb = visible_planes(planes, point_map=pm, min_pixels=100)
    assert va.dtype == bool
    assert va.shape == (6,)
    # Sign flips never change visibility.
    vf = visible_planes(planes.flipped(), point_map=pm, min_pixels=100)
    assert np.array_equal(vb, vf)
    assert np.sum(va != vb) <= 1


def test_thresholds_are_non_strict():
    # A 50 x 50 crop (of a 62 x 62 map with crop 0.8 -> rows 6..55) = 2500 valid pixels.
    assert _crop_slices(62, 62, 0.8) == (slice(6, 56), slice(6, 56))
    pm = np.zeros((62, 62, 3))
    pm[..., 0] = np.arange(62)[None, :]  # x = column index
    # Plane x = 8.5: columns 6, 7, 8 of the crop are negative -> 150 px = 6 %.
    plane = Plane([1.0, 0, 0], -8.5)
    c = plane_side_counts(plane, point_map=pm)
    assert (c.n_valid, int(c.n_negative[0]), int(c.n_positive[0])) == (2500, 150, 2350)
    assert visible_planes(plane, point_map=pm, min_pixels=2500, min_fraction=0.06)[0]
    assert not visible_planes(plane, point_map=pm, min_pixels=2501)[0]
    assert not visible_planes(plane, point_map=pm, min_pixels=0, min_fraction=0.0601)[0]
    # Default parameters: 1000 pixels, 5 %.
    assert visible_planes(plane, point_map=pm)[0]
    # Points exactly on the plane count for neither side.
    on = plane_side_counts(Plane([1.0, 0, 0], -10.0), point_map=pm)
    assert int(on.n_negative[0]) + int(on.n_positive[0]) == 2500 - 50


def test_outside_crop_and_invalid_pixels_do_not_count():
    pm = np.zeros((10, 10, 3))
    pm[..., 0] = 1.0
    pm[0, :, 0] = -1.0  # only the border row is on the negative side: outside the crop
    assert plane_side_counts(Plane([1.0, 0, 0], 0.0), point_map=pm).n_negative[0] == 0
    valid = np.ones((10, 10), bool)
    valid[5] = False
    assert plane_side_counts(Plane([1.0, 0, 0], 0.0), point_map=pm, valid=valid).n_valid == 56
    pm[3] = np.nan
    assert plane_side_counts(Plane([1.0, 0, 0], 0.0), point_map=pm).n_valid == 56


def test_empty_planes_and_no_valid_pixels():
    pm = np.full((10, 10, 3), np.nan)
    assert visible_planes(Plane.stack([]), point_map=pm).shape == (0,)
    assert not visible_planes(Plane([1.0, 0, 0], 0.0), point_map=pm, min_pixels=0)[0]


def test_bad_input():
    depth = np.ones((10, 10))
    with pytest.raises(ValueError, match="either"):
        visible_planes(Plane([1.0, 0, 0], 0.0))
    with pytest.raises(ValueError, match="intrinsics"):
        visible_planes(Plane([1.0, 0, 0], 0.0), depth=depth)
    with pytest.raises(ShapeError, match="intrinsics"):
        visible_planes(
            Plane([1.0, 0, 0], 0.0), depth=depth, intrinsics=np.eye(2), cam_from_world=np.eye(4)
        )
    with pytest.raises(ShapeError, match="point_map"):
        visible_planes(Plane([1.0, 0, 0], 0.0), point_map=np.zeros((4, 4)))
    with pytest.raises(ValueError, match="min_fraction"):
        visible_planes(Plane([1.0, 0, 0], 0.0), point_map=np.zeros((4, 4, 3)), min_fraction=-0.1)
    with pytest.raises(ValueError, match="min_pixels"):
        visible_planes(Plane([1.0, 0, 0], 0.0), point_map=np.zeros((4, 4, 3)), min_pixels=-1)
    with pytest.raises(ValueError, match="crop"):
        visible_planes(Plane([1.0, 0, 0], 0.0), point_map=np.zeros((4, 4, 3)), crop=0.0)


@pytest.mark.parametrize(
    "k",
    [
        K,  # the pinhole form: closed-form unprojection
        np.array([[60.0, 0.7, 39.5], [1.5, 58.0, 29.5], [0.0, 0.0, 1.0]]),  # general: a solve
    ],
)
def test_depth_counts_use_the_camera_unprojection(k):
    from symplane.camera import unproject_pixels

    rng = np.random.default_rng(7)
    pose = _random_pose(rng)
    depth = rng.uniform(1.0, 4.0, (60, 80))
    v, u = np.mgrid[0:60, 0:80]
    pm = unproject_pixels(np.stack([u, v], -1).astype(float), depth, k, pose)
    planes = Plane.from_point_normal(pm[[10, 30, 50], [20, 40, 60]], rng.normal(size=(3, 3)))
    a = plane_side_counts(planes, depth=depth, intrinsics=k, cam_from_world=pose)
    b = plane_side_counts(planes, point_map=pm)
    assert a.n_valid == b.n_valid == 48 * 64
    assert np.abs(a.n_positive - b.n_positive).max() <= 1  # points on a plane, up to rounding
    assert np.abs(a.n_negative - b.n_negative).max() <= 1
