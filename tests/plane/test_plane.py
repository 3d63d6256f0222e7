from __future__ import annotations

import math
import re
import warnings
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from support.strategies import planes, point_clouds, similarities

import symplane as sp
from symplane import Plane, random_planes
from symplane.errors import (
    ArgumentTypeError,
    DegenerateInputError,
    InvalidArgumentError,
    NonFiniteInputError,
    ShapeError,
    SymplaneError,
)


def test_normalises_normal_and_offset_together():
    p = Plane([0.0, 0.0, 2.0], -4.0)
    np.testing.assert_allclose(p.normal, [0, 0, 1])
    np.testing.assert_allclose(p.offset, -2.0)
    assert p.shape == ()


def test_arrays_are_copied_and_read_only():
    n = np.array([1.0, 0.0, 0.0])
    p = Plane(n, 0.0)
    n[0] = 5.0
    assert p.normal[0] == 1.0
    with pytest.raises(ValueError, match="read-only"):
        p.normal[0] = 2.0
    with pytest.raises(AttributeError):
        p.normal = n  # type: ignore[misc]


def test_integer_input_becomes_float64_and_float32_is_kept():
    assert Plane([0, 0, 3], 1).dtype == np.float64
    assert Plane(np.array([0, 0, 1], np.float32), np.float32(1)).dtype == np.float32


@pytest.mark.parametrize(
    ("normal", "offset", "err", "match"),
    [
        ([0.0, 0.0, 0.0], 0.0, DegenerateInputError, "`normal` must be non-zero"),
        ([1.0, 0.0], 0.0, ShapeError, r"`normal` must have shape \(\.\.\., 3\); got shape \(2,\)"),
        (np.ones((2, 3)), np.zeros(3), ShapeError, "does not broadcast"),
        ([np.nan, 0.0, 1.0], 0.0, NonFiniteInputError, "`normal` must be finite"),
        ([0.0, 0.0, 1.0], np.inf, NonFiniteInputError, "`offset` must be finite"),
    ],
)
def test_bad_construction(normal, offset, err, match):
    with pytest.raises(err, match=match):
        Plane(normal, offset)


def test_errors_are_value_errors():
    with pytest.raises(ValueError):  # noqa: PT011
        Plane([0.0, 0.0, 0.0], 1.0)


def test_complex_input_is_a_type_error():
    with pytest.raises(TypeError, match="must be real"):
        Plane(np.array([1j, 0, 1]), 0.0)


def test_tiny_and_huge_normals_normalise_without_overflow():
    for scale in (1e-200, 1e200):
        p = Plane(np.array([3.0, 4.0, 0.0]) * scale, 5.0 * scale)
        np.testing.assert_allclose(p.normal, [0.6, 0.8, 0.0], rtol=1e-15)
        np.testing.assert_allclose(p.offset, 1.0, rtol=1e-15)


def test_equation_and_constructors_round_trip():
    p = Plane.from_point_normal([1.0, 2.0, 3.0], [1.0, 1.0, 0.0])
    q = Plane.from_equation(p.equation * 7.0)
    assert q.isclose(p)
    np.testing.assert_allclose(p.signed_distance(p.origin_point[None]), [0.0], atol=1e-15)


@given(planes(), point_clouds())
def test_signed_distance_sign_flip_and_projection(plane, pts):
    sd = plane.signed_distance(pts)
    np.testing.assert_allclose(plane.flipped().signed_distance(pts), -sd, rtol=1e-12, atol=1e-12)
    proj = plane.project(pts)
    np.testing.assert_allclose(plane.signed_distance(proj), 0.0, atol=1e-12)
    np.testing.assert_allclose(plane.project(proj), proj, atol=1e-12)
    # the projection moves each point along the normal by its signed distance
    np.testing.assert_allclose(np.linalg.norm(pts - proj, axis=1), np.abs(sd), atol=1e-12)


@given(planes(), similarities(), point_clouds())
def test_transform_moves_points_with_the_plane(plane, sim, pts):
    rot, t, s = sim
    on_plane = plane.project(pts)
    moved = s * on_plane @ rot.T + t
    new = plane.transform(rot, t, s)
    scale = 1.0 + np.abs(moved).max()
    np.testing.assert_allclose(new.signed_distance(moved), 0.0, atol=1e-12 * scale)
    # distances scale with s
    np.testing.assert_allclose(
        new.signed_distance(s * pts @ rot.T + t), s * plane.signed_distance(pts), atol=1e-11 * scale
    )


def test_transform_rejects_non_orthogonal_and_bad_scale():
    p = Plane([0.0, 0.0, 1.0], 0.0)
    with pytest.raises(DegenerateInputError, match="`rotation` must be orthogonal"):
        p.transform(np.diag([1.0, 2.0, 1.0]), np.zeros(3))
    with pytest.raises(DegenerateInputError, match="`scale` must be positive"):
        p.transform(np.eye(3), np.zeros(3), -1.0)
    with pytest.raises(ShapeError, match="`rotation`"):
        p.transform(np.eye(2), np.zeros(3))


def test_canonical_rule_and_ties():
    p = Plane([[0.0, -2.0, 1.0], [-1.0, 1.0, 0.0], [0.0, 0.0, -1.0]], [1.0, 2.0, 3.0]).canonical()
    np.testing.assert_allclose(p.normal[0], np.array([0.0, 2.0, -1.0]) / np.sqrt(5))
    # tie between |x| and |y|: the lowest index decides
    np.testing.assert_allclose(p.normal[1], np.array([1.0, -1.0, 0.0]) / np.sqrt(2))
    np.testing.assert_allclose(p.offset, [-1 / np.sqrt(5), -2 / np.sqrt(2), -3.0])


@given(planes())
def test_canonical_is_sign_invariant_and_idempotent(plane):
    a, b = plane.canonical(), plane.flipped().canonical()
    np.testing.assert_array_equal(a.normal, b.normal)
    np.testing.assert_array_equal(a.offset, b.offset)
    np.testing.assert_array_equal(a.canonical().normal, a.normal)
    ref = plane.canonical(reference=[0.0, 0.0, 1.0])
    assert ref.normal[2] >= 0 or abs(ref.normal[2]) == 0


@given(planes(), planes())
def test_angle_is_sign_invariant_symmetric_and_bounded(a, b):
    ang = float(a.angle_to(b))
    assert 0.0 <= ang <= 90.0
    assert ang == pytest.approx(float(b.angle_to(a)), abs=1e-12)
    assert ang == pytest.approx(float(a.flipped().angle_to(b)), abs=1e-12)
    assert float(a.angle_to(a.flipped())) == 0.0


def test_angle_keeps_precision_for_tiny_angles():
    a = Plane([1.0, 0.0, 0.0], 0.0)
    b = Plane([1.0, 1e-9, 0.0], 0.0)
    assert float(a.angle_to(b)) == pytest.approx(np.degrees(1e-9), rel=1e-6)


def test_isclose_is_sign_invariant_and_checks_tolerances():
    a = Plane([0.0, 0.0, 1.0], 1.0)
    assert bool(a.isclose(a.flipped()))
    assert not bool(a.isclose(Plane([0.0, 0.0, 1.0], -1.0)))
    with pytest.raises(ValueError, match="must be >= 0"):
        a.isclose(a, angle_tol_deg=-1.0)


@pytest.mark.parametrize("shape", [(), (4,), (2, 3)])
def test_batched_operations_broadcast(shape):
    planes_ = random_planes(shape, rng=1)
    pts = np.random.default_rng(2).normal(size=(7, 3))
    sd = planes_.signed_distance(pts)
    assert sd.shape == (*shape, 7)
    ref = np.einsum("...i,ni->...n", planes_.normal, pts) + planes_.offset[..., None]
    np.testing.assert_allclose(sd, ref, rtol=1e-13)
    assert planes_.reflect(pts).shape == (*shape, 7, 3)
    if shape:
        for idx in np.ndindex(*shape):
            np.testing.assert_allclose(planes_[idx].signed_distance(pts), sd[idx])


def test_indexing_slicing_stack_reshape_len_iter():
    p = random_planes((4, 2), rng=0)
    assert p[1:3].shape == (2, 2)
    assert p[:, 0].shape == (4,)
    assert p[np.array([True, False, True, False])].shape == (2, 2)
    assert p[..., 1].shape == (4,)
    assert len(p) == 4
    assert [q.shape for q in p] == [(2,)] * 4
    assert p.reshape(8).shape == (8,)
    st_ = Plane.stack([p[0], p[1]])
    assert st_.shape == (2, 2)
    np.testing.assert_array_equal(st_.normal, p.normal[:2])
    assert Plane.stack([]).shape == (0,)
    with pytest.raises(IndexError):
        Plane([0.0, 0.0, 1.0], 0.0)[0]
    with pytest.raises(TypeError):
        len(Plane([0.0, 0.0, 1.0], 0.0))


@given(st.integers(0, 2**31))
def test_random_planes_are_unit_and_reproducible(seed):
    a = random_planes(10, rng=seed)
    b = random_planes(10, rng=seed)
    np.testing.assert_array_equal(a.normal, b.normal)
    np.testing.assert_allclose(np.linalg.norm(a.normal, axis=-1), 1.0, rtol=1e-15)
    assert np.all(np.abs(a.offset) <= 1.0)


def test_repr():
    assert "Plane(shape=(3,)" in repr(random_planes(3, rng=0))
    assert repr(Plane([0.0, 0.0, 1.0], 2.0)) == "Plane(normal=[0. 0. 1.], offset=2.0)"


def test_plane_has_no_hash_and_equality_says_to_use_isclose():
    p = Plane([0.0, 0.0, 1.0], 2.0)
    for other in (p, Plane([0.0, 0.0, 1.0], 2.0)):
        with pytest.raises(ArgumentTypeError, match=r"isclose"):
            _ = p == other
        with pytest.raises(TypeError, match=r"isclose"):  # ArgumentTypeError is a TypeError
            _ = p != other
    assert (p == None) is False  # noqa: E711 - not a Plane: plain Python comparison
    assert p != "plane"
    assert p in [p]  # containment finds the same object (identity first)
    with pytest.raises(TypeError):
        hash(p)


def test_from_unit_keeps_offsets_and_checks_unit_length():
    p = Plane.from_unit([0.0, 0.6, 0.8], 5.0)
    np.testing.assert_array_equal(p.offset, 5.0)
    np.testing.assert_allclose(np.linalg.norm(p.normal), 1.0, rtol=1e-15)
    assert not p.normal.flags.writeable
    batch = Plane.from_unit(np.eye(3), [1.0, 2.0, 3.0])
    assert batch.shape == (3,)
    np.testing.assert_array_equal(batch.offset, [1.0, 2.0, 3.0])
    with pytest.raises(DegenerateInputError, match=r"unit length.*Plane\(normal, offset\)"):
        Plane.from_unit([0.0, 0.0, 2.0], 1.0)
    with pytest.raises(NonFiniteInputError, match="offset"):
        Plane.from_unit([0.0, 0.0, 1.0], np.nan)
    with pytest.raises(ShapeError, match="normal"):
        Plane.from_unit([0.0, 1.0], 1.0)
    fast = Plane.from_unit(np.array([0.0, 0.0, 1.0]), np.array(-2.0), validate=False)
    np.testing.assert_array_equal(fast.offset, -2.0)
    assert Plane.from_unit(np.array([[0.0, 0.0, 1.0]]), np.zeros(1)).shape == (1,)


def test_from_unit_torch_without_validation_keeps_the_graph():
    torch = pytest.importorskip("torch")
    n = torch.tensor([0.0, 0.0, 1.0], requires_grad=True)
    d = torch.tensor(2.0, requires_grad=True)
    p = Plane.from_unit(n, d, validate=False)
    p.signed_distance(torch.ones(1, 3)).sum().backward()
    assert d.grad is not None
    assert float(d.grad) == 1.0


def test_subnormal_normal_with_an_offset_and_random_planes_options():
    from symplane.errors import ArgumentTypeError, InvalidArgumentError

    with pytest.raises(NonFiniteInputError, match="offset"):
        Plane(np.full(3, 1e-320), 1.0)
    np.testing.assert_allclose(Plane(np.full(3, 1e-320), 0.0).normal, np.full(3, 3**-0.5))
    with pytest.raises(InvalidArgumentError, match="floating dtype"):
        random_planes(3, dtype=np.int64)
    for bad, err in (
        (-1, InvalidArgumentError),
        (2.5, ArgumentTypeError),
        ((2, -1), InvalidArgumentError),
    ):
        with pytest.raises(err, match="size"):
            random_planes(bad)
    with pytest.raises(ArgumentTypeError, match="rng"):
        random_planes(3, rng="seed")
    with pytest.raises(InvalidArgumentError, match="offset_scale"):
        random_planes(3, offset_scale=float("inf"))
    assert random_planes(0).shape == (0,)
    assert random_planes((2, 3), rng=1).shape == (2, 3)


# --------------------------------------------------------------- the whole floating range
_N3 = np.ones(3) / np.sqrt(3.0)
_FAR = np.array([1.7e308, 1.7e308, -1.7e308])  # n·x overflows in a partial sum; n·x does not


def test_signed_distance_near_the_float_maximum_is_exact() -> None:
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = Plane(_N3, 0.0).signed_distance(_FAR)
    assert got == pytest.approx(1.7e308 / np.sqrt(3.0), rel=1e-15)


def test_reflect_near_the_float_maximum_is_exact() -> None:
    # exact: [-1e308, 0, 0]; the direct formula gave [-inf, nan, nan] (2 (n·x) overflows)
    got = Plane([1.0, 0.0, 0.0], 0.0).reflect(np.array([1e308, 0.0, 0.0]))
    np.testing.assert_array_equal(got, [-1e308, 0.0, 0.0])
    got = Plane([1.0, 0.0, 0.0], -1e308).reflect(np.array([[1.5e308, 1.0, 2.0]]))
    np.testing.assert_allclose(got, [[0.5e308, 1.0, 2.0]], rtol=1e-15)


@pytest.mark.parametrize("method", ["signed_distance", "reflect"])
def test_results_beyond_the_range_are_refused_by_name(method: str) -> None:
    plane = Plane(_N3, 1.7e308)
    with pytest.raises(NonFiniteInputError, match=r"overflows float64: `points`"):
        getattr(plane, method)(np.full(3, 1.7e308))


def test_project_near_the_float_maximum_is_exact() -> None:
    # n·x + d overflows, the projection x - (n·x + d) n does not
    got = Plane(_N3, 1.7e308).project(np.full(3, 1.7e308))
    # in units of 1.7e308: x = 1, n·x + d = sqrt(3) + 1, x - (n·x + d) n = 1 - (sqrt 3 + 1)/sqrt 3
    expected = 1.7e308 * (1.0 - (np.sqrt(3.0) + 1.0) / np.sqrt(3.0))
    np.testing.assert_allclose(got, np.full(3, expected), rtol=1e-14)


def test_torch_near_the_float_maximum() -> None:
    torch = pytest.importorskip("torch")
    got = Plane(torch.tensor(_N3), torch.tensor(0.0)).signed_distance(torch.tensor(_FAR))
    assert float(got) == pytest.approx(1.7e308 / np.sqrt(3.0), rel=1e-15)


def test_non_finite_points_still_propagate() -> None:
    out = Plane([1.0, 0.0, 0.0], 0.0).signed_distance(np.array([[np.inf, 0, 0], [1.0, 2, 3]]))
    assert np.isinf(out[0])
    assert out[1] == 1.0


@pytest.mark.parametrize("normal", [[1.0, 0.0, 0.0], (1.0, 0.0, 0.0)])
@pytest.mark.parametrize("offset", [1.0, 1, np.float32(1.0)])
def test_from_unit_fast_path_takes_lists_and_numbers(normal: Any, offset: Any) -> None:
    fast = Plane.from_unit(normal, offset, validate=False)
    checked = Plane.from_unit(normal, offset)
    np.testing.assert_array_equal(fast.normal, checked.normal)
    np.testing.assert_array_equal(fast.offset, checked.offset)
    assert fast.normal.dtype == np.float64


def test_from_unit_fast_path_offset_follows_tensor_normals() -> None:
    torch = pytest.importorskip("torch")
    p = Plane.from_unit(torch.tensor([1.0, 0.0, 0.0]), 2.0, validate=False)
    assert p.offset.shape == ()
    assert p.offset.dtype == torch.float32


try:
    import torch
except ImportError:  # pragma: no cover
    torch = None

needs_torch = pytest.mark.skipif(torch is None, reason="needs torch")

NORMALS = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.2], [0.3, 0.0, 1.0]])
PLANES = Plane(NORMALS, [0.5, -1.0, 2.0])
RAGGED = [[1.0, 0.0], [0.0, 1.0, 0.0]]


@pytest.fixture
def _warnings_are_errors() -> Any:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


# ------------------------------------------------------------------------------ ragged lists
@pytest.mark.usefixtures("_warnings_are_errors")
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
@pytest.mark.usefixtures("_warnings_are_errors")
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
@pytest.mark.usefixtures("_warnings_are_errors")
@pytest.mark.parametrize("method", ["angle_to", "offset_difference", "isclose"])
def test_other_batch_must_broadcast(method: str):
    with pytest.raises(ShapeError, match="`other`"):
        getattr(PLANES, method)(Plane(np.eye(3)[[0, 1, 2, 0]], np.zeros(4)))
    with pytest.raises(ShapeError, match="`other`"):
        getattr(PLANES, method)(Plane.stack([]))


@pytest.mark.usefixtures("_warnings_are_errors")
@pytest.mark.parametrize("method", ["angle_to", "offset_difference", "isclose"])
def test_other_must_be_real(method: str):
    complex_planes = Plane.from_unit(
        PLANES.normal.astype(complex), PLANES.offset.astype(complex), validate=False
    )
    with pytest.raises(ArgumentTypeError, match="`other` must hold real floating"):
        getattr(PLANES, method)(complex_planes)
    with pytest.raises(ArgumentTypeError, match="`other`"):
        getattr(PLANES, method)(list(PLANES))


@pytest.mark.usefixtures("_warnings_are_errors")
def test_valid_comparisons_are_unchanged():
    other = Plane(NORMALS[::-1], [1.0, 0.0, -1.0])
    ang = PLANES.angle_to(other)
    assert ang.shape == (3,)
    assert ang[1] == 0.0
    assert PLANES[0].angle_to(other).shape == (3,)  # broadcasting still works
    np.testing.assert_array_equal(PLANES.offset_difference(PLANES.flipped()), 0.0)


# ------------------------------------------------------------------------------ bad options
BAD_NUMBERS = [None, "x", 1 + 1j, True, np.array([1.0])]


@pytest.mark.usefixtures("_warnings_are_errors")
@pytest.mark.parametrize("bad", BAD_NUMBERS)
@pytest.mark.parametrize("name", ["angle_tol_deg", "offset_tol"])
def test_isclose_tolerances_are_numbers(name: str, bad: Any):
    with pytest.raises(ArgumentTypeError, match=f"`{name}`"):
        PLANES.isclose(PLANES, **{name: bad})


@pytest.mark.usefixtures("_warnings_are_errors")
@pytest.mark.parametrize("bad", [-1.0, math.nan])
def test_isclose_tolerances_are_non_negative(bad: float):
    with pytest.raises(InvalidArgumentError, match="`offset_tol` must be >= 0"):
        PLANES.isclose(PLANES, offset_tol=bad)


@pytest.mark.usefixtures("_warnings_are_errors")
@pytest.mark.parametrize("bad", [*BAD_NUMBERS, -1.0, math.nan, math.inf])
def test_oriented_toward_atol(bad: Any):
    with pytest.raises(InvalidArgumentError, match="`atol`"):
        PLANES.oriented_toward([0.0, 0.0, 0.0], atol=bad)


@pytest.mark.usefixtures("_warnings_are_errors")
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


@pytest.mark.usefixtures("_warnings_are_errors")
def test_reshape_valid_shapes():
    p = Plane(np.eye(3)[[0, 1, 2, 0]], np.zeros(4))
    assert p.reshape(2, 2).shape == (2, 2)
    assert p.reshape((2, -1)).shape == (2, 2)
    assert p.reshape([4]).shape == (4,)
    assert p.reshape(np.int64(4)).shape == (4,)
    assert Plane([0, 0, 1.0], 0.0).reshape(()).shape == ()


@pytest.mark.usefixtures("_warnings_are_errors")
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


@pytest.mark.usefixtures("_warnings_are_errors")
@pytest.mark.parametrize(
    ("axis", "err"),
    [(None, ArgumentTypeError), ("x", ArgumentTypeError), (2.5, ArgumentTypeError),
     (1 + 1j, ArgumentTypeError), (5, InvalidArgumentError), (-3, InvalidArgumentError)],
)  # fmt: skip
def test_stack_checks_axis(axis: Any, err: type[Exception]):
    with pytest.raises(err, match="`axis`"):
        Plane.stack([PLANES, PLANES], axis=axis)


@pytest.mark.usefixtures("_warnings_are_errors")
def test_stack_valid_axes():
    assert Plane.stack([PLANES, PLANES], axis=-1).shape == (3, 2)
    assert Plane.stack([PLANES, PLANES], axis=1).shape == (3, 2)
    assert Plane.stack([]).shape == (0,)


@pytest.mark.usefixtures("_warnings_are_errors")
@pytest.mark.parametrize("bad", ["x", -1, 0, 2.5, math.nan, True, 1e300, 1 + 1j, np.int64])
def test_to_checks_the_numpy_dtype(bad: Any):
    with pytest.raises(ArgumentTypeError, match="`dtype`"):
        PLANES.to(dtype=bad)


@pytest.mark.usefixtures("_warnings_are_errors")
def test_to_valid_numpy_dtypes():
    assert PLANES.to(dtype=np.float32).dtype == np.float32
    assert PLANES.to(dtype="float32").dtype == np.float32
    assert PLANES.to(device="cpu").dtype == np.float64
    with pytest.raises(ArgumentTypeError, match="device"):
        PLANES.to(device="cuda")


@pytest.mark.usefixtures("_warnings_are_errors")
@needs_torch
@pytest.mark.parametrize("bad", [2.5, math.nan, True, 1e300, 1 + 1j, [0]])
def test_as_torch_checks_the_device_type(bad: Any):
    with pytest.raises(ArgumentTypeError, match="`device`"):
        PLANES.as_torch(device=bad)


@pytest.mark.usefixtures("_warnings_are_errors")
@needs_torch
@pytest.mark.parametrize("bad", ["x", -1])
def test_as_torch_checks_the_device_name(bad: Any):
    with pytest.raises(InvalidArgumentError, match="`device`"):
        PLANES.as_torch(device=bad)


@pytest.mark.usefixtures("_warnings_are_errors")
@needs_torch
@pytest.mark.skipif(torch is not None and torch.cuda.is_available(), reason="has a GPU")
def test_as_torch_names_a_device_this_machine_lacks():
    with pytest.raises(InvalidArgumentError, match="`device` 0"):
        PLANES.as_torch(device=0)


@pytest.mark.usefixtures("_warnings_are_errors")
@needs_torch
@pytest.mark.parametrize("bad", ["x", -1, 0, 2.5, True, np.float32, "float32"])
def test_as_torch_and_to_check_the_torch_dtype(bad: Any):
    with pytest.raises(ArgumentTypeError, match="`dtype`"):
        PLANES.as_torch(dtype=bad)
    with pytest.raises(ArgumentTypeError, match="`dtype`"):
        PLANES.as_torch().to(dtype=bad)


@pytest.mark.usefixtures("_warnings_are_errors")
@needs_torch
def test_as_torch_valid():
    t = PLANES.as_torch(device="cpu", dtype=torch.float32)
    assert t.dtype == torch.float32
    assert t.normal.device.type == "cpu"
    assert t.to(dtype=torch.float64).dtype == torch.float64
    assert t.as_torch(device=torch.device("cpu")).dtype == torch.float32


# ------------------------------------------------------------------------ shapes and values
@pytest.mark.usefixtures("_warnings_are_errors")
@pytest.mark.parametrize(
    ("scale", "match"), [(np.ones(2), "`scale`"), (np.ones(4), "`scale`"), (np.ones(0), "`scale`")]
)
def test_transform_batches_must_broadcast(scale: Any, match: str):
    with pytest.raises(ShapeError, match=match):
        PLANES.transform(np.eye(3), np.zeros(3), scale)


@pytest.mark.usefixtures("_warnings_are_errors")
def test_transform_huge_rotation_is_not_orthogonal():
    with pytest.raises(DegenerateInputError, match="`rotation` must be orthogonal"):
        PLANES.transform(1e300 * np.eye(3), np.zeros(3))


@pytest.mark.usefixtures("_warnings_are_errors")
def test_from_unit_huge_normal_is_not_unit():
    with pytest.raises(DegenerateInputError, match="`normal` must have unit length"):
        Plane.from_unit(1e300 * NORMALS, np.zeros(3))


@pytest.mark.usefixtures("_warnings_are_errors")
def test_from_point_normal_shapes_must_broadcast():
    with pytest.raises(ShapeError, match=r"`point`.*`normal`"):
        Plane.from_point_normal(np.zeros((0, 3)), NORMALS)


@pytest.mark.usefixtures("_warnings_are_errors")
@pytest.mark.parametrize("method", ["project", "reflect"])
def test_infinite_points_give_nan_not_a_warning(method: str):
    pts = np.array([[0.0, 0.0, np.inf], [1.0, 2.0, 3.0]])
    out = getattr(Plane([0.0, 0.0, 1.0], 0.0), method)(pts)
    assert not np.isfinite(out[0]).all()
    assert np.isfinite(out[1]).all()


@pytest.mark.usefixtures("_warnings_are_errors")
@pytest.mark.parametrize(
    ("point", "match"), [(np.zeros((4, 3)), "`point`"), (np.zeros((2, 3)), "`point`")]
)
def test_oriented_toward_point_must_broadcast_to_the_batch(point: Any, match: str):
    with pytest.raises(ShapeError, match=match):
        PLANES.oriented_toward(point)


@pytest.mark.usefixtures("_warnings_are_errors")
def test_oriented_toward_names_tie_direction():
    for bad in ([1.0, 0.0], np.zeros((3, 1)), "abc", np.array([1j, 0, 0])):
        with pytest.raises((ShapeError, ArgumentTypeError), match="`tie_direction`"):
            PLANES.oriented_toward(np.zeros(3), tie_direction=bad)


# ------------------------------------------------------------------------------------ equality
def test_eq_raises_pointing_to_isclose_and_planes_are_not_hashable():
    a = Plane([0.0, 0.0, 1.0], 2.0)
    same_values = Plane([0.0, 0.0, 1.0], 2.0)
    for b in (a, same_values, Plane(np.eye(3), np.zeros(3))):
        with pytest.raises(ArgumentTypeError, match="isclose"):
            _ = a == b
        with pytest.raises(ArgumentTypeError, match="isclose"):
            _ = a != b
    assert bool(a.isclose(same_values))
    assert Plane.__hash__ is None
    with pytest.raises(TypeError):
        hash(a)
    with pytest.raises(TypeError):
        {a}  # noqa: B018  (a set would "deduplicate" by identity)
    doc = Plane.__doc__ or ""
    assert "isclose" in doc
    assert "ArgumentTypeError" in doc


@pytest.mark.parametrize("name", ["atol", "rtol", "tol", "equal_nan"])
def test_isclose_names_the_keywords_it_takes(name: str):
    a = Plane([0.0, 0.0, 1.0], 2.0)
    with pytest.raises(
        ArgumentTypeError, match=rf"takes angle_tol_deg= and offset_tol=; got {name}"
    ):
        a.isclose(a, **{name: 1e-3})


def test_isclose_keywords_work():
    a = Plane([0.0, 0.0, 1.0], 2.0)
    b = Plane([0.0, 0.01, 1.0], 2.0005)
    assert not bool(a.isclose(b))
    assert bool(a.isclose(b, angle_tol_deg=1.0, offset_tol=1e-3))


def test_offset_difference_keeps_float64_against_a_scalar_plane():
    # a torch batch against a 0-d plane: the aligned offsets stay float64 (they were rounded
    # to float32 through a float32 sign, and isclose failed on identical planes)
    torch = pytest.importorskip("torch")
    n = torch.tensor([[0.6, 0.0, 0.8], [0.0, 1.0, 0.0]], dtype=torch.float64)
    d = torch.tensor([0.03286046742811354, -0.2], dtype=torch.float64)
    batch = Plane(n, d)
    one = Plane(n[0], d[0])
    assert batch.offset_difference(one).dtype == torch.float64
    assert float(batch.offset_difference(one)[0]) == 0.0
    assert batch.isclose(one).tolist() == [True, False]
    assert float(one.offset_difference(batch.flipped())[0]) == 0.0
    npb = Plane(n.numpy(), d.numpy().astype(np.float32))
    assert float(npb.offset_difference(Plane(n[0].numpy(), d[0].numpy()))[0]) < 1e-8


@pytest.mark.parametrize("method", ["angle_to", "offset_difference", "isclose"])
@pytest.mark.parametrize(
    "other",
    [np.eye(3), np.zeros((3, 4)), [[0.0, 0.0, 1.0]], None, {"normal": [0, 0, 1.0]}, "plane"],
    ids=["normals", "equations", "list", "None", "dict", "str"],
)
def test_comparisons_expect_a_plane(method: str, other: Any):
    p = Plane(np.eye(3), [0.0, 1.0, 2.0])
    with pytest.raises(ArgumentTypeError, match=r"`other` must be a Plane; got .*Build one"):
        getattr(p, method)(other)


# ------------------------------------------------------------------------------------ offsets
def test_constructor_divides_the_offset_and_from_unit_keeps_it():
    p = Plane([0.0, 0.0, 2.0], -2.0)
    assert float(p.offset) == -1.0
    assert float(Plane.from_unit([0.0, 0.0, 1.0], -2.0).offset) == -2.0
    doc = Plane.__doc__ or ""
    assert "divided by |normal|" in doc
    assert "from_unit" in doc


# ------------------------------------------------------------------------------------ concatenate
def test_concatenate_numpy():
    a = Plane(np.eye(3)[:2], [0.0, 1.0])
    b = Plane([[0.0, 0.0, 1.0]], np.array([2.0], np.float32))
    both = Plane.concatenate([a, b])
    assert both.shape == (3,)
    assert both.dtype == np.float64  # promoted
    np.testing.assert_array_equal(both.offset, [0.0, 1.0, 2.0])
    np.testing.assert_array_equal(both.normal, np.eye(3))
    assert not both.normal.flags.writeable
    assert Plane.concatenate((a,)).shape == (2,)


def test_concatenate_along_an_inner_axis():
    p = Plane(np.tile(np.eye(3), (2, 1, 1)), np.arange(6.0).reshape(2, 3))
    q = Plane(np.tile(np.eye(3)[:1], (2, 1, 1)), np.zeros((2, 1)))
    out = Plane.concatenate([p, q], axis=-1)
    assert out.shape == (2, 4)
    np.testing.assert_array_equal(out.offset[:, :3], p.offset)
    assert Plane.concatenate([p, p], axis=0).shape == (4, 3)


@needs_torch
def test_concatenate_torch():
    a = Plane(np.eye(3)[:2], [0.0, 1.0]).as_torch()
    b = Plane([[0.0, 0.0, 1.0]], [2.0]).as_torch(dtype=torch.float32)
    both = Plane.concatenate([a, b])
    assert isinstance(both.normal, torch.Tensor)
    assert both.shape == (3,)
    assert both.dtype == torch.float64
    assert both.offset.tolist() == [0.0, 1.0, 2.0]


@pytest.mark.parametrize(
    ("planes", "err", "match"),
    [
        ([], InvalidArgumentError, r"`planes` is empty"),
        ([Plane([0, 0, 1.0], 0.0)], ShapeError, r"`planes` must be batches"),
        (
            [Plane(np.eye(3), np.zeros(3)), Plane(np.eye(3), np.zeros(3)).reshape(3, 1)],
            ShapeError,
            r"`planes` must be batches with one number",
        ),
        (
            [Plane(np.ones((2, 3, 3)), 0.0), Plane(np.ones((2, 2, 3)), 0.0)],
            ShapeError,
            r"same batch shape off axis 0",
        ),
        ([np.eye(3)], ArgumentTypeError, r"`planes` must hold only Planes"),
        (Plane(np.eye(3), np.zeros(3)), ArgumentTypeError, r"`planes` must be a list or tuple"),
    ],
)
def test_concatenate_errors(planes: Any, err: type[Exception], match: str):
    with pytest.raises(err, match=match):
        Plane.concatenate(planes)


@pytest.mark.parametrize(
    ("axis", "err"),
    [
        (1, InvalidArgumentError),
        (-2, InvalidArgumentError),
        (0.0, ArgumentTypeError),
        (True, ArgumentTypeError),
    ],
)
def test_concatenate_checks_axis(axis: Any, err: type[Exception]):
    p = Plane(np.eye(3), np.zeros(3))
    with pytest.raises(err, match="`axis`"):
        Plane.concatenate([p, p], axis=axis)


@needs_torch
def test_concatenate_refuses_mixed_backends():
    p = Plane(np.eye(3), np.zeros(3))
    with pytest.raises(ArgumentTypeError, match=r"`planes\[1\]`: torch"):
        Plane.concatenate([p, p.as_torch()])


# ------------------------------------------------------------------------------------ repr
def test_repr_of_a_single_plane_is_unchanged():
    assert repr(Plane([0.0, 0.0, 1.0], 2.0)) == "Plane(normal=[0. 0. 1.], offset=2.0)"


def test_repr_shows_the_values_of_a_small_batch():
    text = repr(Plane(np.eye(3)[:2], [0.0, 1.5]))
    assert text == (
        "Plane(shape=(2,), dtype=float64, backend=numpy,\n"
        "      normal=[[1. 0. 0.]\n"
        "              [0. 1. 0.]],\n"
        "      offset=[0.  1.5])"
    )


def test_repr_summarises_a_big_batch():
    big = Plane(np.tile([0.0, 0.0, 1.0], (1000, 1)), np.arange(1000.0))
    text = repr(big)
    assert text.startswith("Plane(shape=(1000,), dtype=float64, backend=numpy,")
    assert "..." in text
    assert "999." in text
    assert len(text.splitlines()) < 20


@needs_torch
def test_repr_of_torch_planes():
    p = Plane(np.eye(3)[:2], [0.0, 1.5]).as_torch(dtype=torch.float32)
    text = repr(p)
    assert text.startswith("Plane(shape=(2,), dtype=torch.float32, backend=torch, device=cpu,")
    assert "offset=[0.  1.5])" in text
    grad = Plane.from_unit(torch.eye(3, requires_grad=True), torch.zeros(3), validate=False)
    assert "requires_grad=True" in repr(grad)
    half = Plane(np.eye(3), np.zeros(3)).as_torch(dtype=torch.bfloat16)
    assert "dtype=torch.bfloat16" in repr(half)


def _raises_naming(name: str, call: Any, cls: type[Exception] = SymplaneError) -> None:
    with pytest.raises(cls) as info:
        call()
    assert re.search(rf"`{re.escape(name)}`", str(info.value)), str(info.value)


@pytest.mark.parametrize("device", ["x", 2.5, True])
def test_random_planes_bad_device(device: Any) -> None:
    pytest.importorskip("torch")
    _raises_naming("device", lambda: sp.random_planes(3, rng=0, device=device))
