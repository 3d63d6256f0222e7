"""``symplane.synthetic.scenes``: the buildings, their symmetry groups and their checks."""

from __future__ import annotations

import math
import sys
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree
from support.errors import raises_naming

from symplane import Plane
from symplane.errors import (
    ArgumentTypeError,
    DegenerateInputError,
    NonFiniteInputError,
    ShapeError,
)
from symplane.synthetic import (
    SCENE_KINDS,
    make_scene,
    symmetry_group,
)

trimesh = pytest.importorskip("trimesh")  # the scenes are meshes


# -------------------------------------------------------------------------- group arrays
@pytest.mark.parametrize(
    ("normals", "error"),
    [
        ([[1.0, 0.0]], ShapeError),
        ([[[1.0, 0.0, 0.0]]], ShapeError),
        ([[1.0, 0.0, 0.0], [0.0, 1.0]], ShapeError),
        ("abc", ArgumentTypeError),
        (None, ArgumentTypeError),
        (np.array([[1.0, 0.0, 0.0]], complex), ArgumentTypeError),
        ([[math.inf, 0.0, 0.0]], NonFiniteInputError),
        ([[1e300, 0.0, 0.0]], DegenerateInputError),
        ([[0.0, 0.0, 0.0]], DegenerateInputError),
    ],
)
def test_symmetry_group_bad_normals(normals: Any, error: type[Exception]) -> None:
    raises_naming(error, "`normals`", symmetry_group, normals)


trimesh = pytest.importorskip("trimesh")

KINDS = list(SCENE_KINDS)


@pytest.fixture(scope="module")
def scenes() -> dict[str, object]:
    return {kind: make_scene(kind, seed=11) for kind in KINDS}


def _symmetry_error(points: np.ndarray, planes: Plane) -> np.ndarray:
    """Per plane, the largest distance from a reflected point to the nearest original point."""
    tree = cKDTree(points)
    return np.array([tree.query(p.reflect(points))[0].max() for p in planes])


# --------------------------------------------------------------------------- geometry
@pytest.mark.parametrize("kind", KINDS)
def test_scene_structure(kind, scenes):
    scene = scenes[kind]
    n_planes = SCENE_KINDS[kind]
    assert scene.kind == kind
    assert scene.planes.shape == (n_planes,)
    assert scene.group.shape == (2 * n_planes, 3, 3)
    np.testing.assert_allclose(np.linalg.norm(scene.planes.normal, axis=-1), 1.0)
    # every plane passes through the recorded centre and is vertical (z up)
    np.testing.assert_allclose(scene.planes.signed_distance(scene.center), 0.0, atol=1e-9)
    np.testing.assert_allclose(scene.planes.normal[:, 2], 0.0, atol=1e-12)
    # pairwise distinct planes
    ang = scene.planes[:, None].angle_to(scene.planes[None, :])
    assert (ang + np.eye(n_planes) * 90 > 1.0).all()
    assert len(scene.face_material) == len(scene.mesh.faces)
    assert 0 < scene.n_building_faces < len(scene.mesh.faces)  # clutter exists
    assert scene.mesh.vertices.shape[1] == 3


@settings(max_examples=12, deadline=None, derandomize=True)
@given(kind=st.sampled_from(KINDS), seed=st.integers(0, 2**31 - 1))
def test_building_vertices_exactly_symmetric(kind, seed):
    scene = make_scene(kind, seed=seed)
    v = scene.building_vertices
    err = _symmetry_error(v, scene.planes) / scene.scale
    assert err.max() < 1e-9, (kind, seed, err)


@pytest.mark.parametrize("kind", KINDS)
def test_world_group_maps_building_onto_itself(kind, scenes):
    scene = scenes[kind]
    v = scene.building_vertices
    tree = cKDTree(v)
    g = scene.world_group
    assert np.linalg.det(g[:, :3, :3]).round().tolist().count(-1.0) == len(g) // 2
    for m in g:
        assert tree.query(v @ m[:3, :3].T + m[:3, 3])[0].max() < 1e-9 * scene.scale


@pytest.mark.parametrize("kind", KINDS)
def test_clutter_breaks_symmetry(kind, scenes):
    scene = scenes[kind]
    all_v = np.asarray(scene.mesh.vertices)
    err = _symmetry_error(all_v, scene.planes)
    assert (err > 0.05 * scene.scale).all()


def test_make_scene_deterministic_and_seed_dependent():
    a, b = make_scene("tower", seed=5), make_scene("tower", seed=5)
    c = make_scene("tower", seed=6)
    np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
    np.testing.assert_array_equal(a.planes.equation, b.planes.equation)
    assert a.params == b.params
    assert a.mesh.vertices.shape != c.mesh.vertices.shape or not np.array_equal(
        a.mesh.vertices, c.mesh.vertices
    )


def test_symmetry_group_orders():
    assert len(symmetry_group([[1.0, 0, 0]])) == 2
    angles = np.arange(8) * np.pi / 8
    normals = np.stack([np.cos(angles), np.sin(angles), 0 * angles], -1)
    g = symmetry_group(normals)
    assert len(g) == 16
    eye = np.eye(3)
    for a in g:
        np.testing.assert_allclose(a @ a.T, eye, atol=1e-12)
    with pytest.raises(ValueError, match="more than 64"):
        symmetry_group([[1.0, 0, 0], [np.cos(1.0), np.sin(1.0), 0]])  # irrational angle


@pytest.mark.parametrize("kind", ["cathedral", "", "Facade", 3, None])
def test_unknown_kind(kind):
    with pytest.raises(ValueError, match="kind"):
        make_scene(kind, seed=0)


@pytest.mark.parametrize("seed", [1.5, "1", None, True])
def test_bad_seed(seed):
    with pytest.raises(TypeError, match="seed"):
        make_scene("facade", seed=seed)


def test_missing_trimesh_gives_actionable_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "trimesh", None)  # makes `import trimesh` fail
    with pytest.raises(ImportError, match=r"symplane\[synthetic\]"):
        make_scene("facade", seed=0)
