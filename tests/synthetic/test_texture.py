"""``symplane.synthetic.texture``: folded, mirror-symmetric appearance and its checks."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from symplane.errors import ArgumentTypeError, NonFiniteInputError, ShapeError, SymplaneError
from symplane.synthetic import fold_points, symmetry_group


def _raises(cls: type[Exception], name: str, func: Any, /, *args: Any, **kwargs: Any) -> None:
    with pytest.raises(cls) as info:
        func(*args, **kwargs)
    assert isinstance(info.value, SymplaneError)
    assert name in str(info.value), str(info.value)


def test_fold_points_bad_arrays() -> None:
    g = symmetry_group([[1.0, 0.0, 0.0]])
    pts = np.ones((4, 3))
    _raises(ShapeError, "`points`", fold_points, np.ones((4, 2)), g)
    _raises(ArgumentTypeError, "`points`", fold_points, pts.astype(complex), g)
    _raises(NonFiniteInputError, "`points`", fold_points, [[math.nan, 0, 0]], g)
    _raises(ShapeError, "`group`", fold_points, pts, g[:0])
    _raises(ShapeError, "`group`", fold_points, pts, g[..., :2])
    g_inf = g.copy()
    g_inf[1, 0, 0] = math.inf
    _raises(NonFiniteInputError, "`group`", fold_points, pts, g_inf)
    folded, index = fold_points(np.zeros((0, 3)), g)  # a set-level function: empty in, empty out
    assert folded.shape == (0, 3)
    assert index.shape == (0,)
