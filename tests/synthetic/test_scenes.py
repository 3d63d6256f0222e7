"""``symplane.synthetic.scenes``: the buildings, their symmetry groups and their checks."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from symplane.errors import (
    ArgumentTypeError,
    DegenerateInputError,
    NonFiniteInputError,
    ShapeError,
    SymplaneError,
)
from symplane.synthetic import symmetry_group


def _raises(cls: type[Exception], name: str, func: Any, /, *args: Any, **kwargs: Any) -> None:
    with pytest.raises(cls) as info:
        func(*args, **kwargs)
    assert isinstance(info.value, SymplaneError)
    assert name in str(info.value), str(info.value)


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
    _raises(error, "`normals`", symmetry_group, normals)
