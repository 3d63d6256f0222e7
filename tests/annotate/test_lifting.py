"""``symplane.annotate.lifting``: pixels lifted to 3D by depth or by sparse points."""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
import pytest
from support.annotate_inputs import small_frame

from symplane.annotate import (
    AnnotationInputError,
    Frame,
    SparseGeometry,
    lift,
    lift_depth,
    lift_sparse,
)
from symplane.camera import intrinsics_matrix, project_points, unproject_pixels
from symplane.errors import InvalidArgumentError, SymplaneError


def test_lift_options() -> None:
    f = small_frame()
    for bad in (None, "x", math.nan, -1.0):
        with pytest.raises(InvalidArgumentError, match="`max_relative_step`"):
            lift_depth(f, np.zeros((1, 2)), max_relative_step=bad)
        with pytest.raises(InvalidArgumentError, match="`radius`"):
            lift_sparse(f, np.zeros((1, 2)), radius=bad)
        with pytest.raises(InvalidArgumentError, match="`sparse_radius`"):
            lift(f, np.zeros((1, 2)), sparse_radius=bad)
    # inf stays a valid "no bound"
    assert lift_sparse(f, np.zeros((1, 2)), radius=math.inf).ok.all()


# --------------------------------------------------------------------------- arrays, images
@pytest.mark.parametrize("func", [lift, lift_depth, lift_sparse])
@pytest.mark.parametrize(
    "uv",
    [[[1.0, 2.0], [3.0]], np.ones((2, 2), complex), {"value": 1}, "abc", np.zeros((2, 3))],
)
def test_lift_pixels_checked(func: Any, uv: Any) -> None:
    with pytest.raises(SymplaneError, match="`uv`"):
        func(small_frame(), uv)


def test_lift_depth_far_pixels_are_not_lifted() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = lift_depth(small_frame(), np.array([[1e300, 3.0], [-1e300, 5.0], [10.0, 10.0]]))
    assert r.ok.tolist() == [False, False, True]
    assert np.isfinite(r.points).all()


def test_lift_depth_exact_and_rejects_edges() -> None:
    k = intrinsics_matrix(100.0, 100.0, 31.5, 23.5)
    rng = np.random.default_rng(1)
    pose = np.eye(4)
    pose[:3, 3] = [0.5, -0.2, 1.0]
    depth = np.full((48, 64), 4.0)
    depth[:, 40:] = 9.0  # a depth step at u = 39.5
    f = Frame("a", k, pose, 64, 48, depth=depth)
    uv = np.stack([rng.uniform(2, 36, 50), rng.uniform(2, 45, 50)], 1)
    r = lift_depth(f, np.concatenate([uv, [[39.6, 20.0], [-5.0, 3.0]]]))
    assert r.ok[:50].all()
    assert not r.ok[50]
    assert not r.ok[51]
    np.testing.assert_allclose(r.points[:50], unproject_pixels(uv, np.full(50, 4.0), k, pose))
    np.testing.assert_allclose(project_points(r.points[:50], k, pose).uv, uv, atol=1e-9)
    with pytest.raises(AnnotationInputError):
        lift_depth(Frame("b", k, pose, 64, 48), uv)


def test_lift_sparse_radius_and_provenance() -> None:
    g = SparseGeometry(np.array([[10.0, 10.0], [30.0, 5.0]]), np.eye(3)[:2], np.array([11, 12]))
    f = Frame("s", np.eye(3), np.eye(4), 40, 20, sparse=g)
    r = lift_sparse(f, [[12.5, 10.0], [30.0, 9.0], [29.0, 5.5]], radius=3.0)
    assert r.ok.tolist() == [True, False, True]
    assert r.point_ids.tolist() == [11, -1, 12]
    assert r.frame == "s"


def test_lift_depth_window_is_bounded() -> None:
    from symplane.annotate.lifting import MAX_DEPTH_WINDOW
    from symplane.errors import InvalidArgumentError

    f = Frame("a", intrinsics_matrix(10, 10, 2, 2), np.eye(4), 5, 5, depth=np.full((5, 5), 2.0))
    none = np.zeros((0, 2))
    for bad in (10**6, MAX_DEPTH_WINDOW + 1, -1):  # 10**6 used to loop (2e6 + 1)**2 times
        with pytest.raises(InvalidArgumentError, match="`window`"):
            lift_depth(f, none, window=bad)
    with pytest.raises(TypeError, match="`window` must be an integer"):
        lift_depth(f, none, window=1.5)  # type: ignore[arg-type]
    assert lift_depth(f, none, window=MAX_DEPTH_WINDOW).points.shape == (0, 3)
    r = lift_depth(f, [[2.0, 2.0]], window=0)  # the pixel alone
    assert r.ok.tolist() == [True]
    assert not lift_depth(f, [[2.0, 2.0]], window=3).ok[0]  # larger than the image
