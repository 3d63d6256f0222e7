from __future__ import annotations

import re
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from support.strategies import planes, point_clouds, similarities

import symplane as sp
from symplane import (
    Plane,
    Similarity,
    plane_from_reflection,
    random_planes,
    reflect,
    reflection_matrix,
)
from symplane.errors import ArgumentTypeError, DegenerateInputError, ShapeError, SymplaneError


@given(planes(), point_clouds())
def test_reflection_is_an_involution_and_isometry_fixing_the_plane(plane, pts):
    r = reflect(pts, plane)
    scale = 1.0 + np.abs(pts).max()
    np.testing.assert_allclose(reflect(r, plane), pts, atol=1e-12 * scale)
    dist = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    dist_r = np.linalg.norm(r[:, None] - r[None], axis=-1)
    np.testing.assert_allclose(dist_r, dist, atol=1e-11 * scale)
    on = plane.project(pts)
    np.testing.assert_allclose(reflect(on, plane), on, atol=1e-12 * scale)
    # signed distance changes sign, and the result does not depend on orientation
    np.testing.assert_allclose(
        plane.signed_distance(r), -plane.signed_distance(pts), atol=1e-12 * scale
    )
    np.testing.assert_allclose(reflect(pts, plane.flipped()), r, atol=1e-12 * scale)


@given(planes(), similarities(), point_clouds())
def test_reflection_commutes_with_similarities(plane, sim, pts):
    rot, t, s = sim

    def move(x):
        return s * x @ rot.T + t

    moved_plane = plane.transform(rot, t, s)
    scale = 1.0 + np.abs(move(pts)).max()
    np.testing.assert_allclose(
        reflect(move(pts), moved_plane), move(reflect(pts, plane)), atol=1e-11 * scale
    )


@given(planes(), point_clouds())
def test_matrix_agrees_with_reflect(plane, pts):
    m = reflection_matrix(plane)
    homo = np.c_[pts, np.ones(len(pts))]
    np.testing.assert_allclose((homo @ m.T)[:, :3], reflect(pts, plane), atol=1e-12 * 10)
    lin = m[:3, :3]
    np.testing.assert_allclose(lin, lin.T)
    np.testing.assert_allclose(lin @ lin.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(lin) == pytest.approx(-1.0)
    np.testing.assert_allclose(m @ m, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(reflection_matrix(plane.flipped()), m, atol=1e-15)


@given(planes())
def test_plane_from_reflection_round_trip(plane):
    back = plane_from_reflection(reflection_matrix(plane))
    assert bool(back.isclose(plane, angle_tol_deg=1e-6, offset_tol=1e-9))


def test_batched_matrices():
    p = random_planes((2, 3), rng=0)
    m = reflection_matrix(p)
    assert m.shape == (2, 3, 4, 4)
    assert bool(plane_from_reflection(m).isclose(p).all())


def test_matches_trimesh_convention():
    trimesh = pytest.importorskip("trimesh")
    plane = Plane([1.0, 2.0, -2.0], 0.7)
    ref = trimesh.transformations.reflection_matrix(plane.origin_point, plane.normal)
    np.testing.assert_allclose(reflection_matrix(plane), ref, atol=1e-14)


@pytest.mark.parametrize(
    ("matrix", "match"),
    [
        (np.eye(4), r"det\(A\) = 1"),
        (np.diag([-1.0, -1.0, -1.0, 1.0]), "trace"),
        (np.diag([2.0, 1.0, 1.0, 1.0]), "orthogonal"),
        (np.array([[-1.0, 0, 0, 0], [0, 1, 0, 1.0], [0, 0, 1, 0], [0, 0, 0, 1]]), "translation"),
        (np.array([[0.0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]), "symmetric"),
        (np.array([[-1.0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]), "last row"),
    ],
)
def test_plane_from_reflection_validates(matrix, match):
    with pytest.raises(DegenerateInputError, match=match):
        plane_from_reflection(matrix)


def test_plane_from_reflection_shape():
    with pytest.raises(ShapeError, match=r"\(\.\.\., 4, 4\)"):
        plane_from_reflection(np.eye(3))


def test_reflect_validates_points():
    with pytest.raises(ShapeError, match="`points`"):
        reflect(np.zeros((4, 2)), Plane([0.0, 0.0, 1.0], 0.0))


N3 = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])


def _raises_naming(name: str, call: Any, cls: type[Exception] = SymplaneError) -> None:
    with pytest.raises(cls) as info:
        call()
    assert re.search(rf"`{re.escape(name)}`", str(info.value)), str(info.value)


# ------------------------------------------------------------------------ shapes, empties
def test_batch_mismatches_are_shape_errors() -> None:
    planes = Plane(N3, [0.0] * 3)
    _raises_naming("plane", lambda: sp.reflect(np.zeros((4, 5, 3)), planes), ShapeError)
    _raises_naming("points", lambda: sp.reflect(np.zeros((0, 5, 3)), planes), ShapeError)
    sim = Similarity(np.ones(2), np.tile(np.eye(3), (2, 1, 1)), np.zeros((2, 3)))
    _raises_naming("points", lambda: sim.apply(np.zeros((3, 4, 3))), ShapeError)
    _raises_naming("plane", lambda: sim.apply_to_plane(planes), ShapeError)
    assert sp.plane_from_reflection(np.zeros((0, 4, 4))).shape == (0,)


def test_reflect_swapped_arguments() -> None:
    with pytest.raises(ArgumentTypeError, match=r"swapped.*`points`.*Plane.*`plane`"):
        sp.reflect(Plane(N3[0], 0.0), np.zeros((2, 3)))  # type: ignore[arg-type]
