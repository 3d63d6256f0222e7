"""Issue 12 for Plane and camera: each class of bad input gets a typed error naming the argument.

One test per class of fix found by the fuzz suite (tests/fuzz), so that the fixes stay pinned
outside it: ragged lists, numpy mixed with torch, objects that are not planes, bad options,
huge values that used to overflow with a RuntimeWarning.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
import pytest

from symplane import Plane
from symplane.camera import (
    Camera,
    intrinsics_matrix,
    project_points,
    unproject_depth,
    unproject_pixels,
)
from symplane.errors import (
    ArgumentTypeError,
    DegenerateInputError,
    InvalidArgumentError,
    NonFiniteInputError,
    ShapeError,
)
from symplane.plane._sets import check_plane, planes_np

try:
    import torch
except ImportError:  # pragma: no cover
    torch = None

needs_torch = pytest.mark.skipif(torch is None, reason="needs torch")

NORMALS = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.2], [0.3, 0.0, 1.0]])
PLANES = Plane(NORMALS, [0.5, -1.0, 2.0])
RAGGED = [[1.0, 0.0], [0.0, 1.0, 0.0]]


@pytest.fixture(autouse=True)
def _warnings_are_errors() -> Any:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


# ------------------------------------------------------------------------------ ragged lists
@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: Plane(RAGGED, [0.0, 1.0]), "normal"),
        (lambda: Plane(NORMALS, [[0.0], [1.0, 2.0]]), "offset"),
        (lambda: Plane.from_unit(RAGGED, [0.0, 1.0]), "normal"),
        (lambda: Plane.from_equation([[0.0, 0, 1, 2], [1.0, 0]]), "equation"),
        (lambda: Plane.from_point_normal(RAGGED, [0.0, 0, 1]), "point"),
        (lambda: PLANES.signed_distance(RAGGED), "points"),
        (lambda: PLANES.canonical(reference=RAGGED), "reference"),
        (lambda: PLANES.oriented_toward([0, 0, 0.0], tie_direction=[[1.0], [0.0, 1.0]]), "tie"),
        (lambda: PLANES.transform(RAGGED, np.zeros(3)), "rotation"),
    ],
)
def test_ragged_lists_are_shape_errors(call: Any, name: str):
    with pytest.raises(ShapeError, match=rf"`{name}[a-z_]*` must be a rectangular"):
        call()


# ------------------------------------------------------------------------ numpy mixed with torch
@needs_torch
@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda t: Plane(t(NORMALS), [0.5, -1.0, 2.0] * np.ones(3)), "normal"),
        (lambda t: Plane(NORMALS, t(np.ones(3))), "offset"),
        (lambda t: Plane.from_point_normal(t(NORMALS), NORMALS), "point"),
        (lambda t: PLANES.signed_distance(t(NORMALS)), "points"),
        (lambda t: PLANES.oriented_toward(t(np.zeros(3))), "point"),
        (
            lambda t: PLANES.oriented_toward(np.zeros(3), tie_direction=t(np.ones(3))),
            "tie_direction",
        ),
        (lambda t: PLANES.transform(np.eye(3), t(np.zeros(3))), "translation"),
        (lambda t: PLANES.transform(np.eye(3), np.zeros(3), t(np.ones(3))), "scale"),
        (lambda t: PLANES.angle_to(PLANES.as_torch()), "other"),
        (lambda t: PLANES.offset_difference(PLANES.as_torch()), "other"),
        (lambda t: Plane.stack([PLANES, PLANES.as_torch()]), r"planes\[1\]"),
    ],
)
def test_mixed_backends_name_the_argument(call: Any, name: str):
    with pytest.raises(ArgumentTypeError, match=rf"`{name}`"):
        call(torch.as_tensor)


# ------------------------------------------------------------------------ wrong `other`
@pytest.mark.parametrize("method", ["angle_to", "offset_difference", "isclose"])
def test_other_batch_must_broadcast(method: str):
    with pytest.raises(ShapeError, match="`other`"):
        getattr(PLANES, method)(Plane(np.eye(3)[[0, 1, 2, 0]], np.zeros(4)))
    with pytest.raises(ShapeError, match="`other`"):
        getattr(PLANES, method)(Plane.stack([]))


@pytest.mark.parametrize("method", ["angle_to", "offset_difference", "isclose"])
def test_other_must_be_real(method: str):
    complex_planes = Plane.from_unit(
        PLANES.normal.astype(complex), PLANES.offset.astype(complex), validate=False
    )
    with pytest.raises(ArgumentTypeError, match="`other` must hold real floating"):
        getattr(PLANES, method)(complex_planes)
    with pytest.raises(ArgumentTypeError, match="`other`"):
        getattr(PLANES, method)(list(PLANES))


def test_valid_comparisons_are_unchanged():
    other = Plane(NORMALS[::-1], [1.0, 0.0, -1.0])
    ang = PLANES.angle_to(other)
    assert ang.shape == (3,)
    assert ang[1] == 0.0
    assert PLANES[0].angle_to(other).shape == (3,)  # broadcasting still works
    np.testing.assert_array_equal(PLANES.offset_difference(PLANES.flipped()), 0.0)


# ------------------------------------------------------------------------------ bad options
BAD_NUMBERS = [None, "x", 1 + 1j, True, np.array([1.0])]


@pytest.mark.parametrize("bad", BAD_NUMBERS)
@pytest.mark.parametrize("name", ["angle_tol_deg", "offset_tol"])
def test_isclose_tolerances_are_numbers(name: str, bad: Any):
    with pytest.raises(ArgumentTypeError, match=f"`{name}`"):
        PLANES.isclose(PLANES, **{name: bad})


@pytest.mark.parametrize("bad", [-1.0, math.nan])
def test_isclose_tolerances_are_non_negative(bad: float):
    with pytest.raises(InvalidArgumentError, match="`offset_tol` must be >= 0"):
        PLANES.isclose(PLANES, offset_tol=bad)


@pytest.mark.parametrize("bad", [*BAD_NUMBERS, -1.0, math.nan, math.inf])
def test_oriented_toward_atol(bad: Any):
    with pytest.raises(InvalidArgumentError, match="`atol`"):
        PLANES.oriented_toward([0.0, 0.0, 0.0], atol=bad)


@pytest.mark.parametrize(
    ("shape", "err"),
    [
        (None, ArgumentTypeError),
        ("x", ArgumentTypeError),
        (2.5, ArgumentTypeError),
        (True, ArgumentTypeError),
        ((2, 2.0), ArgumentTypeError),
        ((math.nan, 2), ArgumentTypeError),
        (0, ShapeError),
        ((2, 2, 2), ShapeError),
        ((-1, -1), ShapeError),
        ((-2, -2), InvalidArgumentError),
    ],
)
def test_reshape_checks_the_shape(shape: Any, err: type[Exception]):
    p = Plane(np.eye(3)[[0, 1, 2, 0]], np.zeros(4))
    with pytest.raises(err, match="`shape`"):
        p.reshape(shape)


def test_reshape_valid_shapes():
    p = Plane(np.eye(3)[[0, 1, 2, 0]], np.zeros(4))
    assert p.reshape(2, 2).shape == (2, 2)
    assert p.reshape((2, -1)).shape == (2, 2)
    assert p.reshape([4]).shape == (4,)
    assert p.reshape(np.int64(4)).shape == (4,)
    assert Plane([0, 0, 1.0], 0.0).reshape(()).shape == ()


@pytest.mark.parametrize(
    ("planes", "err"),
    [
        ({"a": PLANES}, ArgumentTypeError),
        ("abc", ArgumentTypeError),
        ([None, PLANES], ArgumentTypeError),
        ([PLANES, PLANES[0]], ShapeError),
        ([PLANES, PLANES.reshape(1, 3)], ShapeError),
    ],
)
def test_stack_checks_planes(planes: Any, err: type[Exception]):
    with pytest.raises(err, match="`planes`"):
        Plane.stack(planes)


@pytest.mark.parametrize(
    ("axis", "err"),
    [(None, ArgumentTypeError), ("x", ArgumentTypeError), (2.5, ArgumentTypeError),
     (1 + 1j, ArgumentTypeError), (5, InvalidArgumentError), (-3, InvalidArgumentError)],
)  # fmt: skip
def test_stack_checks_axis(axis: Any, err: type[Exception]):
    with pytest.raises(err, match="`axis`"):
        Plane.stack([PLANES, PLANES], axis=axis)


def test_stack_valid_axes():
    assert Plane.stack([PLANES, PLANES], axis=-1).shape == (3, 2)
    assert Plane.stack([PLANES, PLANES], axis=1).shape == (3, 2)
    assert Plane.stack([]).shape == (0,)


@pytest.mark.parametrize("bad", ["x", -1, 0, 2.5, math.nan, True, 1e300, 1 + 1j, np.int64])
def test_to_checks_the_numpy_dtype(bad: Any):
    with pytest.raises(ArgumentTypeError, match="`dtype`"):
        PLANES.to(dtype=bad)


def test_to_valid_numpy_dtypes():
    assert PLANES.to(dtype=np.float32).dtype == np.float32
    assert PLANES.to(dtype="float32").dtype == np.float32
    assert PLANES.to(device="cpu").dtype == np.float64
    with pytest.raises(ArgumentTypeError, match="device"):
        PLANES.to(device="cuda")


@needs_torch
@pytest.mark.parametrize("bad", [2.5, math.nan, True, 1e300, 1 + 1j, [0]])
def test_as_torch_checks_the_device_type(bad: Any):
    with pytest.raises(ArgumentTypeError, match="`device`"):
        PLANES.as_torch(device=bad)


@needs_torch
@pytest.mark.parametrize("bad", ["x", -1])
def test_as_torch_checks_the_device_name(bad: Any):
    with pytest.raises(InvalidArgumentError, match="`device`"):
        PLANES.as_torch(device=bad)


@needs_torch
@pytest.mark.skipif(torch is not None and torch.cuda.is_available(), reason="has a GPU")
def test_as_torch_names_a_device_this_machine_lacks():
    with pytest.raises(InvalidArgumentError, match="`device` 0"):
        PLANES.as_torch(device=0)


@needs_torch
@pytest.mark.parametrize("bad", ["x", -1, 0, 2.5, True, np.float32, "float32"])
def test_as_torch_and_to_check_the_torch_dtype(bad: Any):
    with pytest.raises(ArgumentTypeError, match="`dtype`"):
        PLANES.as_torch(dtype=bad)
    with pytest.raises(ArgumentTypeError, match="`dtype`"):
        PLANES.as_torch().to(dtype=bad)


@needs_torch
def test_as_torch_valid():
    t = PLANES.as_torch(device="cpu", dtype=torch.float32)
    assert t.dtype == torch.float32
    assert t.normal.device.type == "cpu"
    assert t.to(dtype=torch.float64).dtype == torch.float64
    assert t.as_torch(device=torch.device("cpu")).dtype == torch.float32


# ------------------------------------------------------------------------ shapes and values
@pytest.mark.parametrize(
    ("scale", "match"), [(np.ones(2), "`scale`"), (np.ones(4), "`scale`"), (np.ones(0), "`scale`")]
)
def test_transform_batches_must_broadcast(scale: Any, match: str):
    with pytest.raises(ShapeError, match=match):
        PLANES.transform(np.eye(3), np.zeros(3), scale)


def test_transform_huge_rotation_is_not_orthogonal():
    with pytest.raises(DegenerateInputError, match="`rotation` must be orthogonal"):
        PLANES.transform(1e300 * np.eye(3), np.zeros(3))


def test_from_unit_huge_normal_is_not_unit():
    with pytest.raises(DegenerateInputError, match="`normal` must have unit length"):
        Plane.from_unit(1e300 * NORMALS, np.zeros(3))


def test_from_point_normal_shapes_must_broadcast():
    with pytest.raises(ShapeError, match=r"`point`.*`normal`"):
        Plane.from_point_normal(np.zeros((0, 3)), NORMALS)


@pytest.mark.parametrize("method", ["project", "reflect"])
def test_infinite_points_give_nan_not_a_warning(method: str):
    pts = np.array([[0.0, 0.0, np.inf], [1.0, 2.0, 3.0]])
    out = getattr(Plane([0.0, 0.0, 1.0], 0.0), method)(pts)
    assert not np.isfinite(out[0]).all()
    assert np.isfinite(out[1]).all()


@pytest.mark.parametrize(
    ("point", "match"), [(np.zeros((4, 3)), "`point`"), (np.zeros((2, 3)), "`point`")]
)
def test_oriented_toward_point_must_broadcast_to_the_batch(point: Any, match: str):
    with pytest.raises(ShapeError, match=match):
        PLANES.oriented_toward(point)


def test_oriented_toward_names_tie_direction():
    for bad in ([1.0, 0.0], np.zeros((3, 1)), "abc", np.array([1j, 0, 0])):
        with pytest.raises((ShapeError, ArgumentTypeError), match="`tie_direction`"):
            PLANES.oriented_toward(np.zeros(3), tie_direction=bad)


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


# ------------------------------------------------------------------------------ camera
@pytest.mark.parametrize("name", ["fx", "fy", "cx", "cy", "skew"])
@pytest.mark.parametrize("bad", [None, "x", 1 + 1j, math.nan, math.inf])
def test_intrinsics_matrix_checks_each_number(name: str, bad: Any):
    args = {"fx": 100.0, "fy": 90.0, "cx": 31.5, "cy": 23.5, "skew": 0.0, name: bad}
    with pytest.raises((ArgumentTypeError, InvalidArgumentError), match=f"`{name}`"):
        intrinsics_matrix(**args)


@pytest.mark.parametrize("name", ["fx", "fy"])
def test_intrinsics_matrix_zero_focal_length(name: str):
    args = {"fx": 100.0, "fy": 90.0, "cx": 31.5, "cy": 23.5, name: 0.0}
    with pytest.raises(DegenerateInputError, match=f"`{name}`"):
        intrinsics_matrix(**args)


def test_intrinsics_matrix_accepts_ints_and_0d_arrays():
    k = intrinsics_matrix(100, np.float32(90), np.array(31.5), 23, skew=np.int64(0))
    np.testing.assert_array_equal(k, [[100, 0, 31.5], [0, 90, 23], [0, 0, 1]])


def test_project_points_refuses_a_singular_pose():
    k = intrinsics_matrix(100.0, 100.0, 50.0, 40.0)
    with pytest.raises(DegenerateInputError, match="`cam_from_world`"):
        project_points([[0.1, -0.2, 2.0]], k, np.zeros((4, 4)))


def test_unproject_huge_pose_is_named():
    k = intrinsics_matrix(10.0, 10.0, 1.0, 1.0)
    pose = np.eye(4)
    pose[:3, 3] = [1.0, 2.0, 3.0]
    with pytest.raises(NonFiniteInputError, match="cam_from_world"):
        unproject_pixels([[1.0, 1.0]], [2.0], k, 1e300 * pose)
    with pytest.raises(NonFiniteInputError, match="cam_from_world"):
        unproject_depth(np.full((3, 3), 2.0), k, 1e300 * pose)


@pytest.mark.parametrize(
    ("valid", "err", "match"),
    [
        (np.ones((3, 4), bool), ShapeError, "shape of `depth`"),
        ([[True, False], [True]], ShapeError, "`valid` must be a rectangular"),
        (np.array(["a"] * 9).reshape(3, 3), ArgumentTypeError, "`valid`"),
    ],
)
def test_unproject_depth_checks_valid(valid: Any, err: type[Exception], match: str):
    k = intrinsics_matrix(10.0, 10.0, 1.0, 1.0)
    with pytest.raises(err, match=match):
        unproject_depth(np.full((3, 3), 2.0), k, np.eye(4), valid=valid)
    cam = Camera(k, np.eye(4), 3, 3)
    with pytest.raises(err, match=match):
        cam.unproject(np.full((3, 3), 2.0), valid=valid)
