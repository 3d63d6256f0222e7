from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from support.strategies import planes, point_clouds, similarities

from symplane import Plane, random_planes
from symplane.errors import (
    ArgumentTypeError,
    DegenerateInputError,
    NonFiniteInputError,
    ShapeError,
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
