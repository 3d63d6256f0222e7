"""The shared plane-set parser of ``symplane.plane._sets``: its scaling and its checks."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pytest

from symplane import Plane
from symplane.errors import ArgumentTypeError
from symplane.plane._sets import check_plane, planes_np


@pytest.fixture(autouse=True)
def _warnings_are_errors() -> Any:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


# ------------------------------------------------------------------------ the shared parser
def test_planes_np_prescales_like_plane():
    n, d = planes_np(np.array([[1e200, 1e200, 0.0, 0.0]]), "f", "planes")
    np.testing.assert_allclose(n, [[2**-0.5, 2**-0.5, 0.0]], rtol=1e-15)
    np.testing.assert_array_equal(d, [0.0])
    n, d = planes_np(np.array([[1e-300, 0.0, 0.0, 1.0]]), "f", "planes")
    p = Plane([1e-300, 0.0, 0.0], 1.0)
    np.testing.assert_array_equal(n, [[1.0, 0.0, 0.0]])
    np.testing.assert_allclose(d, p.offset, rtol=1e-15)


def test_complex_planes_are_refused_by_the_shared_checks():
    cplx = Plane.from_unit(np.eye(3).astype(complex), np.zeros(3, complex), validate=False)
    with pytest.raises(ArgumentTypeError, match="`planes` must hold real"):
        planes_np(cplx, "f", "planes")
    with pytest.raises(ArgumentTypeError, match="`plane` must hold real"):
        check_plane(cplx, "f")
