from __future__ import annotations

import dataclasses
import math
import warnings
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from symplane import Plane
from symplane.camera import (
    Camera,
    camera_center,
    colmap_to_opencv_pixels,
    flip_camera,
    flip_image,
    flip_intrinsics,
    flip_pixels,
    intrinsics_matrix,
    invert_pose,
    opencv_to_colmap_pixels,
    plane_extent,
    project_plane,
    project_points,
    scale_intrinsics,
    unproject_depth,
    unproject_pixels,
)
from symplane.errors import (
    ArgumentTypeError,
    DegenerateInputError,
    InvalidArgumentError,
    NonFiniteInputError,
    ShapeError,
)


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def _pose(rng: np.random.Generator) -> np.ndarray:
    p = np.eye(4)
    p[:3, :3] = _rotation(rng)
    p[:3, 3] = rng.normal(size=3)
    return p


seeds = st.integers(0, 2**31 - 1)


@given(seeds)
def test_project_unproject_round_trip(seed: int) -> None:
    rng = np.random.default_rng(seed)
    k = intrinsics_matrix(*rng.uniform(50, 500, 2), *rng.uniform(0, 200, 2), rng.normal())
    pose = _pose(rng)
    uv = rng.uniform(0, 200, size=(20, 2))
    depth = rng.uniform(0.5, 30.0, size=20)
    x = unproject_pixels(uv, depth, k, pose)
    proj = project_points(x, k, pose)
    np.testing.assert_allclose(proj.uv, uv, atol=1e-7)
    np.testing.assert_allclose(proj.depth, depth, rtol=1e-10)
    assert proj.in_front.all()


@given(seeds, st.integers(1, 4000), st.sampled_from(["opencv", "colmap"]))
def test_flip_twice_is_identity(seed: int, width: int, convention: str) -> None:
    uv = np.random.default_rng(seed).uniform(-10, width + 10, size=(7, 2))
    once = flip_pixels(uv, width, convention=convention)  # type: ignore[arg-type]
    np.testing.assert_allclose(flip_pixels(once, width, convention=convention), uv, atol=1e-9)  # type: ignore[arg-type]
    np.testing.assert_array_equal(once[:, 1], uv[:, 1])


def test_flip_pixel_conventions_agree_with_arrays() -> None:
    img = np.arange(2 * 5).reshape(2, 5)
    flipped = flip_image(img)
    for u in range(5):
        ((fu, _),) = flip_pixels(np.array([[u, 0.0]]), 5)
        assert flipped[0, int(fu)] == img[0, u]
    # The same pixel in COLMAP coordinates: convert, flip, convert back.
    uv_cv = np.array([[1.0, 1.0]])
    via_colmap = colmap_to_opencv_pixels(
        flip_pixels(opencv_to_colmap_pixels(uv_cv), 5, convention="colmap")
    )
    np.testing.assert_allclose(via_colmap, flip_pixels(uv_cv, 5))


def test_flip_pixels_torch() -> None:
    torch = pytest.importorskip("torch")
    t = torch.tensor([[0.0, 1.0], [3.0, 2.0]])
    out = flip_pixels(t, 4)
    assert isinstance(out, torch.Tensor)
    assert out.tolist() == [[3.0, 1.0], [0.0, 2.0]]
    assert t.tolist() == [[0.0, 1.0], [3.0, 2.0]]  # input untouched


@given(seeds)
def test_flip_camera_matches_flipped_projection(seed: int) -> None:
    rng = np.random.default_rng(seed)
    w = int(rng.integers(16, 1000))
    k = intrinsics_matrix(300.0, 310.0, w / 2 + rng.normal(), 120.0, 0.3)
    pose = _pose(rng)
    x = camera_center(pose) + invert_pose(pose)[:3, :3] @ np.array([0.1, -0.2, 3.0])
    kf, pf = flip_camera(k, pose, w)
    a = project_points(x[None], kf, pf).uv
    b = flip_pixels(project_points(x[None], k, pose).uv, w)
    np.testing.assert_allclose(a, b, atol=1e-7)
    assert np.linalg.det(pf[:3, :3]) == pytest.approx(-1.0)
    np.testing.assert_allclose(flip_intrinsics(flip_intrinsics(k, w), w), k, atol=1e-12)


@given(seeds)
def test_mirror_camera_of_symmetric_scene_is_a_real_camera(seed: int) -> None:
    # data.md §4.3: F P M = K' [D R A | ...] with a proper rotation D R A.
    rng = np.random.default_rng(seed)
    plane = Plane(rng.normal(size=3), rng.normal())
    m = np.eye(4)
    n = np.asarray(plane.normal)
    m[:3, :3] = np.eye(3) - 2 * np.outer(n, n)
    m[:3, 3] = -2 * float(plane.offset) * n
    k = intrinsics_matrix(200.0, 200.0, 100.0, 80.0)
    pose = _pose(rng)
    kf, pf = flip_camera(k, pose, 201)
    proper = pf @ m
    assert np.linalg.det(proper[:3, :3]) == pytest.approx(1.0)
    x = rng.normal(size=(5, 3)) + camera_center(pose) + 5 * invert_pose(pose)[:3, 2]
    # The flipped image of X equals the mirrored camera's image of the mirror point M X.
    mx = x @ m[:3, :3].T + m[:3, 3]
    np.testing.assert_allclose(
        project_points(x, kf, pf).uv, project_points(mx, kf, proper).uv, atol=1e-6
    )


def test_unproject_depth_matches_pixels_and_mask() -> None:
    rng = np.random.default_rng(0)
    k = intrinsics_matrix(40.0, 40.0, 7.5, 5.5)
    pose = _pose(rng)
    depth = rng.uniform(1, 5, size=(12, 16))
    depth[0, 0] = 0.0
    depth[1, 1] = np.nan
    extra = np.ones_like(depth, bool)
    extra[2, 2] = False
    pm = unproject_depth(depth, k, pose, valid=extra)
    assert pm.points.shape == (12, 16, 3)
    assert not pm.valid[0, 0]
    assert not pm.valid[1, 1]
    assert not pm.valid[2, 2]
    assert pm.valid.sum() == 12 * 16 - 3
    assert np.isfinite(pm.points).all()
    proj = project_points(pm.points[pm.valid], k, pose)
    v, u = np.nonzero(pm.valid)
    np.testing.assert_allclose(proj.uv, np.stack([u, v], 1), atol=1e-8)
    np.testing.assert_allclose(proj.depth, depth[pm.valid])


def test_scale_intrinsics_keeps_rays() -> None:
    k = intrinsics_matrix(100.0, 100.0, 63.5, 47.5)
    ks = scale_intrinsics(k, 0.5)
    x = np.array([[0.3, -0.1, 2.0]])
    uv = project_points(x, k, np.eye(4)).uv
    uvs = project_points(x, ks, np.eye(4)).uv
    np.testing.assert_allclose(uvs, (uv + 0.5) * 0.5 - 0.5)
    with pytest.raises(ValueError, match="factor"):
        scale_intrinsics(k, 0.0)


def test_plane_extent_and_projection() -> None:
    k = intrinsics_matrix(100.0, 100.0, 99.5, 99.5)
    pose = np.eye(4)
    pose[:3, 3] = [0.0, 0.0, 10.0]  # camera 10 m in front of the plane x = 0 ... looking +z
    plane = Plane([1.0, 0.0, 0.0], 0.0)
    rng = np.random.default_rng(1)
    pts = np.concatenate(
        [
            np.stack([np.zeros(200), rng.uniform(-2, 2, 200), rng.uniform(-3, 3, 200)], 1),
            rng.normal(size=(50, 3)) + np.array([5.0, 0.0, 0.0]),
        ]
    )
    quad = plane_extent(plane, pts, band=0.05, quantiles=(0.0, 1.0))
    np.testing.assert_allclose(np.asarray(plane.signed_distance(quad)), 0.0, atol=1e-12)
    assert quad[:, 1].min() > -2.01
    assert quad[:, 1].max() < 2.01
    poly = project_plane(quad, k, pose)
    assert poly.shape == (4, 2)
    # The plane x = 0 contains the optical axis: it projects onto the vertical line u = cx.
    np.testing.assert_allclose(poly[:, 0], 99.5, atol=1e-9)
    # Half behind the camera: clipped at the near plane, never wrapped around.
    pose2 = np.eye(4)
    half = project_plane(quad, k, pose2, near=0.1)
    assert len(half) >= 3
    assert np.isfinite(half).all()


def test_camera_errors() -> None:
    with pytest.raises(ShapeError):
        project_points(np.zeros((3, 2)), np.eye(3), np.eye(4))
    with pytest.raises(ShapeError):
        project_points(np.zeros((3, 3)), np.eye(3), np.eye(3))
    with pytest.raises(DegenerateInputError):
        intrinsics_matrix(0.0, 1.0, 0.0, 0.0)
    with pytest.raises(NonFiniteInputError):
        unproject_pixels([[np.nan, 0.0]], [1.0], np.eye(3), np.eye(4))
    with pytest.raises(ShapeError):
        unproject_pixels([[0.0, 0.0]], [1.0, 2.0], np.eye(3), np.eye(4))
    with pytest.raises(ValueError, match="convention"):
        flip_pixels(np.zeros((1, 2)), 4, convention="matlab")  # type: ignore[arg-type]
    with pytest.raises(ShapeError):
        flip_pixels(np.zeros((1, 3)), 4)
    with pytest.raises(ShapeError):
        unproject_depth(np.zeros(4), np.eye(3), np.eye(4))
    with pytest.raises(ShapeError):
        plane_extent(Plane(np.eye(3), 0.0), np.zeros((4, 3)), band=1.0)


def test_scale_intrinsics_per_axis():
    """``(s_x, s_y)`` maps pixel centres per axis: ``S K`` with ``S`` the centre map."""
    k = intrinsics_matrix(100.0, 90.0, 31.5, 23.5)
    sx, sy = 0.5, 0.75
    s = np.array([[sx, 0.0, 0.5 * sx - 0.5], [0.0, sy, 0.5 * sy - 0.5], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(scale_intrinsics(k, (sx, sy)), s @ k, rtol=1e-15, atol=1e-13)
    np.testing.assert_array_equal(scale_intrinsics(k, (0.5, 0.5)), scale_intrinsics(k, 0.5))
    with pytest.raises(InvalidArgumentError, match="`factor`"):
        scale_intrinsics(k, (0.5, -1.0))
    with pytest.raises(InvalidArgumentError, match="`factor`"):
        scale_intrinsics(k, "2")


# --------------------------------------------------------------------------- the Camera model
def _camera(seed: int, h: int = 12, w: int = 16) -> Camera:
    rng = np.random.default_rng(seed)
    k = intrinsics_matrix(*rng.uniform(20, 80, 2), *rng.uniform(2, 12, 2), rng.normal())
    return Camera(k, _pose(rng), h, w)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"K": np.eye(2)}, ShapeError, "`K` must have shape"),
        ({"K": np.diag([np.nan, 1.0, 1.0])}, NonFiniteInputError, "`K` must be finite"),
        ({"K": np.diag([-10.0, 10.0, 1.0])}, DegenerateInputError, "positive focal"),
        ({"K": np.diag([10.0, 0.0, 1.0])}, DegenerateInputError, "non-zero focal"),
        ({"K": np.diag([10.0, 10.0, 2.0])}, DegenerateInputError, r"last row \[0, 0, 1\]"),
        ({"cam_from_world": np.eye(3)}, ShapeError, "`cam_from_world` must have shape"),
        ({"cam_from_world": np.full((4, 4), np.inf)}, NonFiniteInputError, "must be finite"),
        ({"cam_from_world": 2.0 * np.eye(4)}, DegenerateInputError, "must be rigid"),
        ({"cam_from_world": np.diag([1.0, 1.0, 1.0, 2.0])}, DegenerateInputError, "rigid"),
        ({"cam_from_world": np.eye(4) + 0.01 * np.eye(4, k=1)}, DegenerateInputError, "rigid"),
        ({"height": 0}, InvalidArgumentError, "`height` must be a positive integer"),
        ({"width": 4.0}, InvalidArgumentError, "`width` must be a positive integer"),
        ({"width": True}, InvalidArgumentError, "`width`"),
    ],
)
def test_camera_rejects_invalid_fields(kwargs: dict, error: type, match: str) -> None:
    fields = {"K": np.diag([10.0, 10.0, 1.0]), "cam_from_world": np.eye(4), "height": 8, "width": 8}
    fields.update(kwargs)
    with pytest.raises(error, match=match):
        Camera(**fields)


def test_camera_copies_normalises_and_freezes() -> None:
    k = intrinsics_matrix(50.0, 40.0, 7.5, 5.5)
    pose = np.eye(4)[:3] + 0.0
    pose[:, 3] = [1.0, 2.0, 3.0]
    cam = Camera(k, pose, np.int64(12), 16)
    assert [f.name for f in dataclasses.fields(Camera)] == [
        "K",
        "cam_from_world",
        "height",
        "width",
    ]
    assert cam.cam_from_world.shape == (4, 4)
    np.testing.assert_array_equal(cam.cam_from_world[3], [0, 0, 0, 1])
    assert type(cam.height) is int
    assert cam.height == 12
    k[0, 0] = 1.0  # the camera holds its own copy
    assert cam.K[0, 0] == 50.0
    with pytest.raises(ValueError, match="read-only"):
        cam.K[0, 0] = 2.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        cam.width = 3  # type: ignore[misc]
    # An improper orthogonal pose (a flipped camera) is a valid camera.
    assert np.linalg.det(Camera(k, np.diag([-1.0, 1, 1, 1]), 4, 4).cam_from_world) == -1.0


@given(seeds)
def test_camera_methods_are_the_module_functions(seed: int) -> None:
    cam = _camera(seed)
    k, pose = cam.K, cam.cam_from_world
    rng = np.random.default_rng(seed + 1)
    np.testing.assert_array_equal(cam.world_from_cam, invert_pose(pose))
    np.testing.assert_array_equal(cam.center, camera_center(pose))
    np.testing.assert_allclose(cam.world_from_cam @ pose, np.eye(4), atol=1e-12)
    x = rng.normal(size=(7, 3)) + np.array([0.0, 0.0, 4.0])
    for got, want in zip(cam.project(x), project_points(x, k, pose), strict=True):
        np.testing.assert_array_equal(got, want)
    depth = rng.uniform(1.0, 5.0, (cam.height, cam.width))
    depth[0, 0], depth[1, 1], depth[2, 2] = 0.0, -1.0, np.nan
    mask = rng.random(depth.shape) < 0.8
    got_pm, want_pm = cam.unproject(depth, valid=mask), unproject_depth(depth, k, pose, valid=mask)
    np.testing.assert_array_equal(got_pm.points, want_pm.points)
    np.testing.assert_array_equal(got_pm.valid, want_pm.valid)
    # unproject_cam: the same rays in the camera frame, zeros where the depth is unusable.
    pc = cam.unproject_cam(depth)
    ok = np.isfinite(depth) & (depth > 0)
    np.testing.assert_allclose(pc[..., 2], np.where(ok, depth, 0.0), rtol=1e-15)
    world = (pc - pose[:3, 3]) @ pose[:3, :3]
    np.testing.assert_allclose(world, cam.unproject(depth).points, atol=1e-9)
    v, u = np.nonzero(ok)
    np.testing.assert_allclose(
        pc[v, u], unproject_pixels(np.stack([u, v], -1), depth[v, u], k, np.eye(4)), atol=1e-12
    )
    kf, pf = flip_camera(k, pose, cam.width)
    np.testing.assert_array_equal(cam.flipped().K, kf)
    np.testing.assert_array_equal(cam.flipped().cam_from_world, pf)
    uv = cam.project(x).uv
    np.testing.assert_allclose(cam.flipped().project(x).uv, flip_pixels(uv, cam.width), atol=1e-9)
    small = cam.resized(6, 4)
    assert (small.height, small.width) == (6, 4)
    np.testing.assert_array_equal(small.K, scale_intrinsics(k, (4 / 16, 6 / 12)))
    np.testing.assert_array_equal(small.cam_from_world, pose)


def test_camera_unproject_checks_the_image_size() -> None:
    cam = Camera(intrinsics_matrix(10.0, 10.0, 1.0, 1.0), np.eye(4), 3, 4)
    for method in (cam.unproject, cam.unproject_cam):
        with pytest.raises(ShapeError, match=r"image's shape \(3, 4\)"):
            method(np.ones((4, 3)))
    with pytest.raises(InvalidArgumentError, match="`width`"):
        cam.resized(3, 0)


def test_unprojection_beyond_the_pinhole_form() -> None:
    # A K that is not upper triangular still unprojects exactly (linear solve, not closed form).
    k = np.array([[80.0, 0.5, 30.0], [2.0, 70.0, 20.0], [0.0, 0.0, 1.0]])
    rng = np.random.default_rng(3)
    pose = _pose(rng)
    uv = rng.uniform(0, 60, (10, 2))
    x = unproject_pixels(uv, rng.uniform(1, 5, 10), k, pose)
    np.testing.assert_allclose(project_points(x, k, pose).uv, uv, atol=1e-9)


def test_frame_camera_is_the_camera_model() -> None:
    from symplane.annotate import Frame

    rng = np.random.default_rng(5)
    k, pose = intrinsics_matrix(40.0, 40.0, 9.5, 5.5), _pose(rng)
    f = Frame("a", k, pose, 20, 12)
    cam = f.camera
    assert isinstance(cam, Camera)
    assert (cam.height, cam.width) == (12, 20)
    np.testing.assert_array_equal(cam.K, k)
    np.testing.assert_array_equal(cam.cam_from_world, pose)
    np.testing.assert_array_equal(f.center, cam.center)
    with pytest.raises(DegenerateInputError, match="rigid"):
        _ = Frame("b", k, 3.0 * pose, 20, 12).camera


def test_hardened_camera_and_plane_geometry_options():
    from symplane import camera as cam
    from symplane.errors import ArgumentTypeError, DegenerateInputError, InvalidArgumentError

    K = np.diag([100.0, 100.0, 1.0])
    with pytest.raises(DegenerateInputError, match="camera_center: `cam_from_world` must be rigid"):
        cam.camera_center(np.full((4, 4), 1e300))
    with pytest.raises(DegenerateInputError, match="rigid"):
        cam.invert_pose(np.diag([2.0, 2.0, 2.0, 1.0]))
    poly = np.array([[0, 0, 1.0], [1, 0, 1], [1, 1, 0.5]])
    for near in (0.0, -1.0, float("nan"), None):
        with pytest.raises(InvalidArgumentError, match="near"):
            cam.project_plane(poly, K, np.eye(4), near=near)
    pts = np.random.default_rng(0).random((10, 3))
    flat = Plane([0.0, 0.0, 1.0], 0.0)
    for q in ((0.9, 0.1), (0.5, 0.5), (-0.1, 1.0), (0.1,), "ab"):
        with pytest.raises(InvalidArgumentError, match="quantiles"):
            cam.plane_extent(flat, pts, band=0.1, quantiles=q)
    with pytest.raises(InvalidArgumentError, match="band"):
        cam.plane_extent(flat, pts, band=-1.0)
    with pytest.raises(ArgumentTypeError, match="must be real"):
        cam.project_points(np.ones((2, 3)) + 1j, K, np.eye(4))
    with pytest.raises(ArgumentTypeError, match="numeric"):
        cam.unproject_depth(np.array([["a"]]), K, np.eye(4))


@pytest.fixture
def _warnings_are_errors() -> Any:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


# ------------------------------------------------------------------------------ camera
@pytest.mark.usefixtures("_warnings_are_errors")
@pytest.mark.parametrize("name", ["fx", "fy", "cx", "cy", "skew"])
@pytest.mark.parametrize("bad", [None, "x", 1 + 1j, math.nan, math.inf])
def test_intrinsics_matrix_checks_each_number(name: str, bad: Any):
    args = {"fx": 100.0, "fy": 90.0, "cx": 31.5, "cy": 23.5, "skew": 0.0, name: bad}
    with pytest.raises((ArgumentTypeError, InvalidArgumentError), match=f"`{name}`"):
        intrinsics_matrix(**args)


@pytest.mark.usefixtures("_warnings_are_errors")
@pytest.mark.parametrize("name", ["fx", "fy"])
def test_intrinsics_matrix_zero_focal_length(name: str):
    args = {"fx": 100.0, "fy": 90.0, "cx": 31.5, "cy": 23.5, name: 0.0}
    with pytest.raises(DegenerateInputError, match=f"`{name}`"):
        intrinsics_matrix(**args)


@pytest.mark.usefixtures("_warnings_are_errors")
def test_intrinsics_matrix_accepts_ints_and_0d_arrays():
    k = intrinsics_matrix(100, np.float32(90), np.array(31.5), 23, skew=np.int64(0))
    np.testing.assert_array_equal(k, [[100, 0, 31.5], [0, 90, 23], [0, 0, 1]])


@pytest.mark.usefixtures("_warnings_are_errors")
def test_project_points_refuses_a_singular_pose():
    k = intrinsics_matrix(100.0, 100.0, 50.0, 40.0)
    with pytest.raises(DegenerateInputError, match="`cam_from_world`"):
        project_points([[0.1, -0.2, 2.0]], k, np.zeros((4, 4)))


@pytest.mark.usefixtures("_warnings_are_errors")
def test_unproject_huge_pose_is_named():
    k = intrinsics_matrix(10.0, 10.0, 1.0, 1.0)
    pose = np.eye(4)
    pose[:3, 3] = [1.0, 2.0, 3.0]
    with pytest.raises(NonFiniteInputError, match="cam_from_world"):
        unproject_pixels([[1.0, 1.0]], [2.0], k, 1e300 * pose)
    with pytest.raises(NonFiniteInputError, match="cam_from_world"):
        unproject_depth(np.full((3, 3), 2.0), k, 1e300 * pose)


@pytest.mark.usefixtures("_warnings_are_errors")
@pytest.mark.parametrize(
    ("valid", "err", "match"),
    [
        (np.ones((3, 4), bool), ShapeError, "shape of `depth`"),
        ([[True, False], [True]], ShapeError, "`valid` must be a rectangular"),
        (np.array(["a"] * 9).reshape(3, 3), ArgumentTypeError, "`valid`"),
    ],
)
def test_unproject_depth_checks_valid(valid: Any, err: type[Exception], match: str):
    k = intrinsics_matrix(10.0, 10.0, 1.0, 1.0)
    with pytest.raises(err, match=match):
        unproject_depth(np.full((3, 3), 2.0), k, np.eye(4), valid=valid)
    cam = Camera(k, np.eye(4), 3, 3)
    with pytest.raises(err, match=match):
        cam.unproject(np.full((3, 3), 2.0), valid=valid)
