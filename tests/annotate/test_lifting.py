"""``symplane.annotate.lifting``: pixels lifted to 3D by depth or by sparse points."""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
import pytest

from symplane.annotate import Frame, lift, lift_depth, lift_sparse
from symplane.annotate.scene import SparseGeometry
from symplane.errors import InvalidArgumentError, SymplaneError


def _frame() -> Frame:
    k = np.array([[20.0, 0, 15.5], [0, 20.0, 11.5], [0, 0, 1]])
    gen = np.random.default_rng(0)
    sparse = SparseGeometry(gen.random((5, 2)) * 20, gen.random((5, 3)) + 3, np.arange(5))
    return Frame("a", k, np.eye(4), 32, 24, depth=np.full((24, 32), 3.0), sparse=sparse)


def test_lift_options() -> None:
    f = _frame()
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
        func(_frame(), uv)


def test_lift_depth_far_pixels_are_not_lifted() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = lift_depth(_frame(), np.array([[1e300, 3.0], [-1e300, 5.0], [10.0, 10.0]]))
    assert r.ok.tolist() == [False, False, True]
    assert np.isfinite(r.points).all()
