"""Tests of symplane.mirror: recovery on meshes and generated shapes, equivariance, checks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from symplane import Plane, mirror_error
from symplane.errors import (
    ArgumentTypeError,
    DegenerateInputError,
    InvalidArgumentError,
    NonFiniteInputError,
    ShapeError,
)
from symplane.mirror import MirrorPlanes, find_mirror_planes, sample_surface

trimesh = pytest.importorskip("trimesh")

TRUTH = {"teapot.stl": Plane([0.0, 1.0, 0.0], 0.0), "suzanne.ply": Plane([1.0, 0.0, 0.0], 0.0)}


def _diag(points: np.ndarray) -> float:
    return float(np.linalg.norm(points.max(0) - points.min(0)))


def _similarity(seed: int) -> tuple[np.ndarray, np.ndarray, float]:
    rng = np.random.default_rng(seed)
    rot = Rotation.random(random_state=seed).as_matrix()
    return rot, rng.normal(size=3) * 5.0, float(rng.uniform(0.2, 5.0))


def _ellipsoid(n: int, axes: tuple[float, float, float], seed: int) -> np.ndarray:
    s = np.random.default_rng(seed).normal(size=(n, 3))
    return s / np.linalg.norm(s, axis=1, keepdims=True) * np.asarray(axes)


def _tower() -> object:
    """An octagonal prism with a pyramid roof: 8 vertical mirror planes, no horizontal one."""
    k = np.arange(8) * np.pi / 4
    ring = np.c_[np.cos(k), np.sin(k)]
    verts = np.r_[np.c_[ring, np.zeros(8)], np.c_[ring, np.full(8, 2.0)], [[0.0, 0.0, 3.0]]]
    return trimesh.convex.convex_hull(verts)


@pytest.fixture(scope="module")
def meshes(data_dir: Path) -> dict[str, object]:
    folder = data_dir / "meshes"
    if not folder.is_dir():
        pytest.skip(f"{folder} is absent")
    return {
        name: trimesh.load(folder / name) for name in ("teapot.stl", "suzanne.ply", "bunny.ply")
    }


# ---------------------------------------------------------------------------- real meshes
@pytest.mark.parametrize("name", sorted(TRUTH))
@pytest.mark.parametrize("seed", [1, 2])
def test_clean_mesh_under_similarity(meshes: dict[str, object], name: str, seed: int) -> None:
    pts, _ = sample_surface(meshes[name], 20_000, rng=seed)
    rot, t, s = _similarity(seed)
    moved = s * pts @ rot.T + t
    res = find_mirror_planes(moved, rng=0)
    truth = TRUTH[name].transform(rot, t, s)
    assert float(res.planes[0].angle_to(truth)) <= 0.02
    assert abs(float(res.planes[0].offset_difference(truth))) <= 1e-3 * s * _diag(pts)
    # Every other plane returned is a symmetry by PRS-Net's measure (SDE <= 1e-4, issue 24): the
    # teapot's plane x = 0 is one (6.7e-5; its spout and handle are small), while its other
    # vertical planes through its axis (partial symmetries) are dropped.
    if len(res.planes) > 1:
        err = mirror_error(meshes[name], res.planes[1:].transform(rot.T, -(rot.T @ t) / s, 1 / s))
        assert np.all(err.sde <= 1e-4)
    assert len(res.planes) <= (2 if name == "teapot.stl" else 1)


@pytest.mark.parametrize("name", sorted(TRUTH))
def test_noisy_cropped_mesh(meshes: dict[str, object], name: str) -> None:
    rng = np.random.default_rng(3)
    pts, _ = sample_surface(meshes[name], 30_000, rng=3)
    # Crop 30 % of the surface. Suzanne: along a random direction (the crop breaks the
    # symmetry). The teapot: its bottom, since any crop off its axis makes a vertical plane
    # through the axis (its body of revolution) a better symmetry of what is left than y = 0.
    v = rng.normal(size=3) if name == "suzanne.ply" else np.array([0.0, 0.0, -1.0])
    h = pts @ (v / np.linalg.norm(v))
    kept = pts[h < np.quantile(h, 0.7)]
    noisy = kept + 0.01 * _diag(pts) * rng.normal(size=kept.shape)
    res = find_mirror_planes(noisy, rng=0)
    assert len(res.planes) >= 1
    # The noise at the cut limits the precision (docs/mirror.rst, Limits): Suzanne's top plane
    # is 0.31° off, the teapot's well under; 0.5° bounds both with the margin of a noisy fit.
    assert float(res.planes[0].angle_to(TRUTH[name])) <= 0.5


def test_partial_symmetries_kept_without_relative_bar(meshes: dict[str, object]) -> None:
    # The planes far below the best are not refined on many points; with no relative bar the
    # teapot's vertical planes through its axis (about 0.9 of its true plane's score) are.
    pts, _ = sample_surface(meshes["teapot.stl"], 20_000, rng=1)
    res = find_mirror_planes(pts, rng=0, min_relative_score=0.0)
    assert len(res.planes) >= 3
    assert float(res.planes[0].angle_to(TRUTH["teapot.stl"])) <= 0.02
    assert np.all(res.score[1:] <= 0.95 * res.score[0])
    assert np.all(np.abs(res.planes.normal[:, 2]) <= 0.01)  # vertical, like the true plane


def test_bunny_has_no_plane(meshes: dict[str, object]) -> None:
    res = find_mirror_planes(meshes["bunny.ply"], rng=0)
    assert len(res.planes) == 0
    assert res.score.shape == (0,)


# ---------------------------------------------------------------------- generated shapes
def test_box_yields_its_three_planes() -> None:
    res = find_mirror_planes(trimesh.creation.box(extents=(1.0, 1.6, 2.3)), rng=0)
    assert len(res.planes) == 3
    for truth in Plane(np.eye(3), np.zeros(3)):
        assert float(res.planes.angle_to(truth).min()) <= 0.02


def test_octagonal_tower_yields_its_eight_planes() -> None:
    res = find_mirror_planes(_tower(), rng=0)
    assert len(res.planes) == 8
    phi = np.arange(8) * np.pi / 8
    for truth in Plane(np.c_[np.cos(phi), np.sin(phi), np.zeros(8)], np.zeros(8)):
        assert float(res.planes.angle_to(truth).min()) <= 0.02
    assert np.all(np.diff(res.score) <= 0)


@settings(max_examples=5, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    scale=st.floats(0.05, 50.0),
    noise=st.floats(0.0, 0.005),
)
def test_recovers_a_known_plane_under_noise(seed: int, scale: float, noise: float) -> None:
    rng = np.random.default_rng(seed)
    box = trimesh.creation.box(extents=(1.0, 1.6, 2.3))
    pts = sample_surface(box, 5000, rng=seed)[0] * scale
    diag = _diag(pts)
    rot, t, _ = _similarity(seed)
    moved = pts @ rot.T + t * scale + noise * diag * rng.normal(size=pts.shape)
    res = find_mirror_planes(moved, rng=0, max_planes=3)
    truth = Plane(rot.T, -(rot.T @ (t * scale)))  # the box's planes, moved
    assert len(res.planes) == 3
    for plane in truth:
        k = int(np.argmin(res.planes.angle_to(plane)))
        assert float(res.planes[k].angle_to(plane)) <= 0.3
        # the offset where the shape is: each true plane passes through the box's centre (the
        # world origin is several diagonals away, where the angle error alone moves the offset)
        assert abs(float(res.planes[k].signed_distance(t * scale))) <= 2e-3 * diag


@settings(max_examples=5, deadline=None)
@given(seed=st.integers(0, 2**16))
def test_similarity_equivariance(seed: int) -> None:
    pts, nrm = sample_surface(_tower(), 4000, rng=seed % 7)
    rot, t, s = _similarity(seed)
    base = find_mirror_planes(pts, nrm, rng=5, max_planes=3)
    moved = find_mirror_planes(s * pts @ rot.T + t, nrm @ rot.T, rng=5, max_planes=3)
    assert len(moved.planes) == len(base.planes) == 3
    np.testing.assert_allclose(moved.score, base.score, atol=0.02)
    expected = base.planes.transform(rot, t, s)
    for plane in expected:
        assert float(moved.planes.angle_to(plane).min()) <= 0.05
    assert moved.scale == pytest.approx(s * base.scale, rel=1e-6)


@settings(max_examples=4, deadline=None)
@given(seed=st.integers(0, 2**16))
def test_normal_signs_do_not_matter_and_order_is_stable(seed: int) -> None:
    pts, nrm = sample_surface(trimesh.creation.box(extents=(1.0, 1.6, 2.3)), 3000, rng=seed)
    signs = np.random.default_rng(seed).choice([-1.0, 1.0], size=(len(nrm), 1))
    a = find_mirror_planes(pts, nrm, rng=1)
    b = find_mirror_planes(pts, nrm * signs, rng=1)
    np.testing.assert_array_equal(a.score, b.score)
    np.testing.assert_array_equal(a.planes.equation, b.planes.equation)
    assert np.all(np.diff(a.score) <= 0)


# ------------------------------------------------------------------------ API contract
def test_deterministic_bytes() -> None:
    pts = _ellipsoid(3000, (3.0, 2.0, 1.0), 0)
    a, b = find_mirror_planes(pts, rng=4), find_mirror_planes(pts, rng=4)
    assert a.planes.equation.tobytes() == b.planes.equation.tobytes()
    assert a.score.tobytes() == b.score.tobytes()
    assert isinstance(a, MirrorPlanes)


def test_deterministic_bytes_many_points() -> None:
    # Enough points for the KD-tree searches to run on several threads, many planes per search.
    pts, _ = sample_surface(_tower(), 40_000, rng=2)
    a, b = find_mirror_planes(pts, rng=4), find_mirror_planes(pts, rng=4)
    assert len(a.planes) == 8
    assert a.planes.equation.tobytes() == b.planes.equation.tobytes()
    assert a.score.tobytes() == b.score.tobytes()


def test_torch_in_torch_out() -> None:
    torch = pytest.importorskip("torch")
    pts = _ellipsoid(3000, (3.0, 2.0, 1.0), 0)
    ref = find_mirror_planes(pts, rng=0)
    got = find_mirror_planes(torch.tensor(pts, dtype=torch.float32), rng=0)
    assert isinstance(got.planes.normal, torch.Tensor)
    assert got.planes.dtype == torch.float32
    assert isinstance(got.score, torch.Tensor)
    assert got.score.dtype == torch.float32
    assert len(got.planes) == len(ref.planes)
    np.testing.assert_allclose(got.planes.normal.numpy(), ref.planes.normal, atol=1e-3)


def test_float32_numpy_kept() -> None:
    res = find_mirror_planes(_ellipsoid(3000, (3.0, 2.0, 1.0), 0).astype(np.float32), rng=0)
    assert res.planes.dtype == np.float32
    assert res.score.dtype == np.float32


def test_sample_surface() -> None:
    box = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    a, na = sample_surface(box, 500, rng=3)
    b, _ = sample_surface(box, 500, rng=3)
    assert a.shape == na.shape == (500, 3)
    assert a.tobytes() == b.tobytes()
    assert np.allclose(np.linalg.norm(na, axis=1), 1.0)
    assert np.all(np.abs(a) <= np.array([0.5, 1.0, 1.5]) + 1e-12)


@pytest.mark.parametrize(
    ("kwargs", "error", "name"),
    [
        ({"max_planes": 0}, InvalidArgumentError, "max_planes"),
        ({"max_planes": 2.0}, ArgumentTypeError, "max_planes"),
        ({"min_score": 1.5}, InvalidArgumentError, "min_score"),
        ({"min_relative_score": -0.1}, InvalidArgumentError, "min_relative_score"),
        ({"tolerance": 0.0}, InvalidArgumentError, "tolerance"),
        ({"tolerance": 1e300}, InvalidArgumentError, "tolerance"),  # no OverflowError
        ({"normal_angle_deg": 95.0}, InvalidArgumentError, "normal_angle_deg"),
        ({"oriented": 1}, ArgumentTypeError, "oriented"),
        ({"samples": 0}, InvalidArgumentError, "samples"),
        ({"max_points": 10}, InvalidArgumentError, "max_points"),
        ({"max_iter": 0}, InvalidArgumentError, "max_iter"),
        ({"nms_angle_deg": 0.0}, InvalidArgumentError, "nms_angle_deg"),
        ({"nms_offset": -1.0}, InvalidArgumentError, "nms_offset"),
        ({"rng": "x"}, ArgumentTypeError, "rng"),
    ],
)
def test_options_checked(kwargs: dict[str, object], error: type, name: str) -> None:
    with pytest.raises(error, match=f"find_mirror_planes: `{name}`"):
        find_mirror_planes(np.zeros((0, 3)), **kwargs)  # checked before the points


def test_bad_points() -> None:
    with pytest.raises(DegenerateInputError, match="`points`"):
        find_mirror_planes(np.zeros((0, 3)))
    with pytest.raises(DegenerateInputError, match="`points`"):
        find_mirror_planes(np.ones((50, 3)))
    with pytest.raises(DegenerateInputError, match="at least 8"):
        find_mirror_planes(np.eye(3))
    with pytest.raises(ShapeError, match="`points`"):
        find_mirror_planes(np.zeros((2, 10, 3)))
    with pytest.raises(ShapeError, match="`points`"):
        find_mirror_planes(np.zeros((10, 2)))
    bad = np.random.default_rng(0).normal(size=(20, 3))
    bad[3, 1] = np.nan
    with pytest.raises(NonFiniteInputError, match="`points`"):
        find_mirror_planes(bad)
    pts = np.random.default_rng(0).normal(size=(20, 3))
    with pytest.raises(ShapeError, match="`normals`"):
        find_mirror_planes(pts, np.ones((19, 3)))
    with pytest.raises(DegenerateInputError, match="`normals`"):
        find_mirror_planes(pts, np.zeros((20, 3)))


def test_bad_mesh_arguments() -> None:
    with pytest.raises(ArgumentTypeError, match="sample_surface: `mesh`"):
        sample_surface(np.zeros((3, 3)), 10)
    with pytest.raises(InvalidArgumentError, match="sample_surface: `n`"):
        sample_surface(trimesh.creation.box(), 0)
    flat = trimesh.Trimesh(vertices=np.zeros((3, 3)), faces=[[0, 1, 2]], process=False)
    with pytest.raises(DegenerateInputError, match="zero surface area"):
        sample_surface(flat, 10)
    with pytest.raises(ArgumentTypeError, match="`normals`"):
        find_mirror_planes(trimesh.creation.box(), np.ones((8, 3)))
