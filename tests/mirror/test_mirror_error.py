"""mirror_error: the exact SDE of meshes (against brute force), point clouds, partial shapes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from symplane import Plane, mirror_error
from symplane.errors import (
    ArgumentTypeError,
    DegenerateInputError,
    InvalidArgumentError,
    NonFiniteInputError,
    ShapeError,
)
from symplane.mirror import MirrorError, sample_surface
from symplane.mirror._surface import MeshSurface, closest_on_triangles, mesh_arrays

trimesh = pytest.importorskip("trimesh")


def _brute_distance(x: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Distance of each point to every triangle (dense sampling of barycentric coordinates).

    An upper bound of the exact distance that converges to it: the exact closest point is
    within one grid step of a sampled one.
    """
    g = np.linspace(0.0, 1.0, 61)
    u, v = np.meshgrid(g, g)
    keep = u + v <= 1.0 + 1e-12
    u, v = u[keep], v[keep]
    pts = (
        tri[:, 0, None]
        + u[None, :, None] * (tri[:, 1] - tri[:, 0])[:, None]
        + v[None, :, None] * (tri[:, 2] - tri[:, 0])[:, None]
    )
    flat = pts.reshape(-1, 3)
    d = np.sqrt(((x[:, None, :] - flat[None]) ** 2).sum(-1))
    return d.min(axis=1)


def _house() -> object:
    walls = trimesh.creation.box(extents=(2.0, 3.0, 1.5))
    roof = trimesh.convex.convex_hull(
        [
            [-1, -1.5, 0.75],
            [1, -1.5, 0.75],
            [-1, 1.5, 0.75],
            [1, 1.5, 0.75],
            [0, -1.5, 1.6],
            [0, 1.5, 1.6],
        ]
    )
    return trimesh.util.concatenate([walls, roof])


def test_closest_point_on_triangles_against_dense_sampling() -> None:
    rng = np.random.default_rng(0)
    tri = rng.normal(size=(40, 3, 3))
    x = rng.normal(size=(40, 3)) * 1.5
    pts, region = closest_on_triangles(x, tri[:, 0], tri[:, 1], tri[:, 2])
    exact = np.linalg.norm(pts - x, axis=1)
    for k in range(len(x)):
        brute = _brute_distance(x[k : k + 1], tri[k : k + 1])[0]
        edge = max(np.linalg.norm(tri[k, 1] - tri[k, 0]), np.linalg.norm(tri[k, 2] - tri[k, 0]))
        assert exact[k] <= brute + 1e-12
        assert brute - exact[k] <= 2.0 * edge / 60  # within a grid step
    assert set(region.tolist()) <= set(range(7))


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**16))
def test_mesh_distance_is_the_minimum_over_all_triangles(seed: int) -> None:
    mesh = _house()
    verts, faces = mesh_arrays(mesh, "test")
    surface = MeshSurface(verts, faces)
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(60, 3)) * rng.uniform(0.1, 3.0) + rng.normal(size=3)
    dist, point, tri, _ = surface.nearest(x)
    t = surface.tri
    # brute force: the closest point on every triangle, the minimum
    every = np.stack(
        [
            np.linalg.norm(
                closest_on_triangles(x, *(np.broadcast_to(t[i, j], x.shape) for j in range(3)))[0]
                - x,
                axis=1,
            )
            for i in range(len(t))
        ],
        axis=1,
    )
    np.testing.assert_allclose(dist, every.min(axis=1), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(point - x, axis=1), dist, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(every[np.arange(len(x)), tri], dist, rtol=1e-12, atol=1e-12)


def test_exact_planes_have_zero_sde_and_full_inliers() -> None:
    box = trimesh.creation.box(extents=(1.0, 1.6, 2.3))
    err = mirror_error(box, Plane(np.eye(3), np.zeros(3)), rng=0)
    assert isinstance(err, MirrorError)
    assert np.all(err.sde < 1e-28)
    np.testing.assert_array_equal(err.inlier_fraction, 1.0)
    np.testing.assert_array_equal(err.observed, 1.0)
    assert err.scale == pytest.approx(np.sqrt(1 + 1.6**2 + 2.3**2))
    assert err.samples == 1000


def test_sde_is_the_mean_squared_distance_in_diagonal_units() -> None:
    # a unit square plate in z = 0 and the plane x = 0.1: reflections of x in [-0.5, -0.3)
    # land beyond the plate's edge x = 0.5, at distance (0.2 - 2 (x + 0.5))... computed here
    plate = trimesh.Trimesh(
        vertices=[[-0.5, -0.5, 0], [0.5, -0.5, 0], [0.5, 0.5, 0], [-0.5, 0.5, 0]],
        faces=[[0, 1, 2], [0, 2, 3]],
    )
    plane = Plane([1.0, 0.0, 0.0], -0.1)
    err = mirror_error(plate, plane, samples=4000, rng=1)
    pts, _ = sample_surface(plate, 4000, rng=1)
    refl = plane.reflect(pts)
    dist = np.maximum(refl[:, 0] - 0.5, 0.0)  # the plate continues in y and z = 0
    assert err.sde[0] == pytest.approx(np.mean(dist**2) / 2.0, rel=1e-12)  # diagonal sqrt(2)
    assert err.inlier_fraction[0] == pytest.approx(np.mean(dist <= 0.01 * np.sqrt(2.0)))


def test_similarity_invariance_with_the_scale_given() -> None:
    mesh = _house()
    plane = Plane([1.0, 0.2, 0.0], -0.05)
    base = mirror_error(mesh, plane, rng=3)
    rot = trimesh.transformations.random_rotation_matrix(np.random.default_rng(2).random(3))
    moved = mesh.copy()
    moved.apply_transform(rot @ np.diag([3.0, 3.0, 3.0, 1.0]))
    err = mirror_error(
        moved, plane.transform(rot[:3, :3], np.zeros(3), 3.0), scale=3.0 * base.scale, rng=3
    )
    np.testing.assert_allclose(err.sde, base.sde, rtol=1e-9)
    # the roof and the walls meet at edges where two triangles are nearest: rounding may pick
    # the other one (and its normal) for a few samples
    np.testing.assert_allclose(err.inlier_fraction, base.inlier_fraction, atol=0.02)


def test_point_clouds_use_the_tangent_planes() -> None:
    box = trimesh.creation.box(extents=(1.0, 1.6, 2.3))
    pts, nrm = sample_surface(box, 6000, rng=0)
    truth = Plane(np.eye(3), np.zeros(3))
    with_normals = mirror_error(pts, truth, normals=nrm, rng=0)
    estimated = mirror_error(pts, truth, rng=0)
    assert np.all(with_normals.sde < 1e-6)  # the sample spacing adds little error
    assert np.all(with_normals.inlier_fraction > 0.99)
    assert np.all(estimated.sde < 1e-4)
    wrong = mirror_error(pts, Plane([1.0, 1.0, 0.0], 0.0), normals=nrm, rng=0)
    assert wrong.sde[0] > 1e-3
    assert wrong.inlier_fraction[0] < 0.5


def test_partial_mesh_leaves_out_reflections_beyond_the_cut() -> None:
    box = trimesh.creation.box(extents=(1.0, 1.6, 2.3))
    box = box.subdivide().subdivide().subdivide()
    keep = box.triangles_center[:, 0] < 0.3  # crop the box at x = 0.3: an open boundary
    cut = trimesh.Trimesh(box.vertices, box.faces[keep])
    plane = Plane([1.0, 0.0, 0.0], 0.0)
    full = mirror_error(cut, plane, rng=0)
    part = mirror_error(cut, plane, partial=True, rng=0)
    assert full.sde[0] > 1e-3
    assert full.inlier_fraction[0] < 0.9
    assert part.sde[0] < 1e-5
    assert part.inlier_fraction[0] > 0.99
    assert 0.5 < part.observed[0] < 0.95
    # a plane that is no symmetry stays one: its misses inside the box are observed
    bad = mirror_error(cut, Plane([1.0, 0.0, 1.0], 0.0), partial=True, rng=0)
    assert bad.inlier_fraction[0] < 0.6


@pytest.mark.parametrize(
    ("kwargs", "error", "name"),
    [
        ({"samples": 0}, InvalidArgumentError, "samples"),
        ({"tolerance": -1.0}, InvalidArgumentError, "tolerance"),
        ({"normal_angle_deg": 0.0}, InvalidArgumentError, "normal_angle_deg"),
        ({"oriented": 1}, ArgumentTypeError, "oriented"),
        ({"partial": "yes"}, ArgumentTypeError, "partial"),
        ({"scale": 0.0}, InvalidArgumentError, "scale"),
        ({"rng": 1.5}, ArgumentTypeError, "rng"),
    ],
)
def test_options_checked(kwargs: dict[str, object], error: type, name: str) -> None:
    with pytest.raises(error, match=f"mirror_error: `{name}`"):
        mirror_error(np.zeros((0, 3)), Plane([1.0, 0, 0], 0.0), **kwargs)


def test_bad_inputs() -> None:
    plane = Plane([1.0, 0, 0], 0.0)
    with pytest.raises(ShapeError, match="`points_or_mesh`"):
        mirror_error(np.zeros((5, 2)), plane)
    with pytest.raises(DegenerateInputError, match="`points_or_mesh`"):
        mirror_error(np.ones((5, 3)), plane)
    bad = np.random.default_rng(0).normal(size=(20, 3))
    bad[2, 2] = np.inf
    with pytest.raises(NonFiniteInputError, match="`points_or_mesh`"):
        mirror_error(bad, plane)
    with pytest.raises(ShapeError, match="`planes`"):
        mirror_error(np.random.default_rng(0).normal(size=(20, 3)), np.zeros((2, 5)))
    with pytest.raises(ArgumentTypeError, match="`normals`"):
        mirror_error(trimesh.creation.box(), plane, normals=np.ones((8, 3)))
    flat = trimesh.Trimesh(vertices=np.zeros((3, 3)), faces=[[0, 1, 2]], process=False)
    with pytest.raises(DegenerateInputError, match="`points_or_mesh`"):
        mirror_error(flat, plane)
    line = trimesh.Trimesh(
        vertices=[[0, 0, 0], [1, 0, 0], [2, 0, 0]], faces=[[0, 1, 2]], process=False
    )
    with pytest.raises(DegenerateInputError, match="zero surface area"):
        mirror_error(line, plane)
    with pytest.raises(NonFiniteInputError, match="`scale`"):
        mirror_error(np.random.default_rng(0).normal(size=(20, 3)) * 1e300, plane, scale=1.0)
