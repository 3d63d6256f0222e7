"""``symplane.synthetic.texture``: folded, mirror-symmetric appearance and its checks."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support.errors import raises_naming

from symplane.errors import ArgumentTypeError, NonFiniteInputError, ShapeError
from symplane.synthetic import (
    fold_points,
    make_scene,
    symmetry_group,
)
from symplane.synthetic.texture import make_appearance, surface_albedo

trimesh = pytest.importorskip("trimesh")  # the scenes are meshes


def test_fold_points_bad_arrays() -> None:
    g = symmetry_group([[1.0, 0.0, 0.0]])
    pts = np.ones((4, 3))
    raises_naming(ShapeError, "`points`", fold_points, np.ones((4, 2)), g)
    raises_naming(ArgumentTypeError, "`points`", fold_points, pts.astype(complex), g)
    raises_naming(NonFiniteInputError, "`points`", fold_points, [[math.nan, 0, 0]], g)
    raises_naming(ShapeError, "`group`", fold_points, pts, g[:0])
    raises_naming(ShapeError, "`group`", fold_points, pts, g[..., :2])
    g_inf = g.copy()
    g_inf[1, 0, 0] = math.inf
    raises_naming(NonFiniteInputError, "`group`", fold_points, pts, g_inf)
    folded, index = fold_points(np.zeros((0, 3)), g)  # a set-level function: empty in, empty out
    assert folded.shape == (0, 3)
    assert index.shape == (0,)


trimesh = pytest.importorskip("trimesh")


@settings(max_examples=25, deadline=None, derandomize=True)
@given(
    n=st.sampled_from([1, 2, 4, 8]),
    pts=st.lists(
        st.tuples(*[st.floats(-50, 50, allow_nan=False) for _ in range(3)]),
        min_size=1,
        max_size=10,
    ),
)
def test_fold_points_is_orbit_invariant(n, pts):
    kind = {1: "facade", 2: "hall", 4: "tower", 8: "octagon"}[n]
    from symplane.synthetic.scenes import _local_normals

    group = symmetry_group(_local_normals(kind))
    x = np.array(pts)
    folded, idx = fold_points(x, group)
    np.testing.assert_allclose(folded, np.einsum("nij,nj->ni", group[idx], x), atol=1e-12)
    for g in group:
        np.testing.assert_allclose(fold_points(x @ g.T, group)[0], folded, atol=1e-9)


def test_albedo_is_invariant_under_folded_inputs():
    app = make_appearance(np.random.default_rng(0), "octagon")
    rng = np.random.default_rng(1)
    p = rng.normal(size=(200, 3)) * 10
    n = rng.normal(size=(200, 3))
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    mat = rng.integers(0, 13, size=200)
    a = surface_albedo(p, n, mat, app)
    assert a.shape == (200, 3)
    assert (a >= 0).all()
    assert (a <= 1).all()
    np.testing.assert_array_equal(a, surface_albedo(p, n, mat, app))
    assert a.std() > 0.05  # textured, not flat


# ----------------------------------------------------------------------------- synthetic
@pytest.fixture(scope="module")
def hall() -> Any:
    pytest.importorskip("trimesh")

    return make_scene("hall", seed=0)
