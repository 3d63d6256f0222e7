from __future__ import annotations

import re
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support.brute import minimise_over_sphere
from support.brute import sdf_objective as brute_sdf_objective
from support.strategies import planes, point_clouds, seeds, similarities

import symplane as sp
from symplane import Plane, fit_plane_to_sdf, random_planes, sdf_map, sdf_objective
from symplane.errors import (
    ArgumentTypeError,
    DegenerateInputError,
    NonFiniteInputError,
    ShapeError,
    SymplaneError,
)
from symplane.sdf import solve_sphere_quadratic


@given(planes(), point_clouds())
def test_noiseless_sdf_gives_the_exact_plane(plane, pts):
    fit = fit_plane_to_sdf(pts, plane.signed_distance(pts))
    assert bool(fit.isclose(plane, angle_tol_deg=1e-7, offset_tol=1e-9 * (1 + abs(plane.offset))))


@given(planes(), point_clouds(), seeds())
@settings(max_examples=8)
def test_noisy_sdf_reaches_brute_force_optimum(plane, pts, seed):
    rng = np.random.default_rng(seed)
    sdf = plane.signed_distance(pts) + 0.3 * rng.normal(size=len(pts))
    w = rng.uniform(0.1, 2.0, len(pts))
    fit = fit_plane_to_sdf(pts, sdf, weights=w)
    closed = float(sdf_objective(pts, sdf, fit, weights=w))
    brute = minimise_over_sphere(brute_sdf_objective(pts, sdf, w))
    assert closed <= brute * (1 + 1e-9)
    assert closed == pytest.approx(brute, rel=1e-9)


@given(planes(), point_clouds(), seeds())
def test_negated_sdf_gives_the_flipped_plane(plane, pts, seed):
    sdf = plane.signed_distance(pts) + 0.1 * np.random.default_rng(seed).normal(size=len(pts))
    a = fit_plane_to_sdf(pts, sdf)
    b = fit_plane_to_sdf(pts, -sdf)
    np.testing.assert_allclose(b.normal, -a.normal, atol=1e-9)
    np.testing.assert_allclose(b.offset, -a.offset, atol=1e-9 * (1 + abs(float(a.offset))))


@given(planes(), point_clouds(), similarities(), seeds())
def test_sdf_fit_commutes_with_similarity(plane, pts, sim, seed):
    rot, t, s = sim
    sdf = plane.signed_distance(pts) + 0.1 * np.random.default_rng(seed).normal(size=len(pts))
    a = fit_plane_to_sdf(pts, sdf).transform(rot, t, s)
    b = fit_plane_to_sdf(s * pts @ rot.T + t, s * sdf)
    tol = 1e-8 * (1 + s + np.abs(t).sum() + abs(plane.offset))
    np.testing.assert_allclose(b.normal, a.normal, atol=1e-7)
    np.testing.assert_allclose(b.offset, a.offset, atol=tol)


def _hard_case_data(alpha: float):
    """Points with scatter eigenvalues ∝ (1, 4, 9) and sdf = α p̃·q2 (so b ⟂ q1)."""
    rng = np.random.default_rng(0)
    raw = rng.normal(size=(400, 3))
    raw -= raw.mean(0)
    # whiten exactly, then scale the axes so that the scatter is diag(1, 4, 9) * N
    evals, evecs = np.linalg.eigh(raw.T @ raw / len(raw))
    white = raw @ evecs / np.sqrt(evals)
    rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    pts = (white * [1.0, 2.0, 3.0]) @ rot.T + [5.0, -2.0, 1.0]
    q1, q2 = rot[:, 0], rot[:, 1]
    centred = pts - pts.mean(0)
    return pts, alpha * centred @ q2 + 0.7, q1, q2


def test_hard_case_is_solved_exactly():
    pts, sdf, q1, q2 = _hard_case_data(0.5)  # β = (0, 2, 0), φ(0) = (2/3)² < 1: hard case
    c = (pts - pts.mean(0)).T @ (pts - pts.mean(0))
    b = (pts - pts.mean(0)).T @ (sdf - sdf.mean())
    _n, lam, hard = solve_sphere_quadratic(c, b)
    assert bool(hard)
    assert float(lam) == pytest.approx(np.linalg.eigvalsh(c)[0], rel=1e-9)
    fit = fit_plane_to_sdf(pts, sdf)
    expected_q2 = 0.5 * 4 / (4 - 1)  # β2 / (λ2 - λ1) in units where the scatter is N·diag(1,4,9)
    assert float(fit.normal @ q2) == pytest.approx(expected_q2, abs=1e-9)
    assert abs(float(fit.normal @ q1)) == pytest.approx(np.sqrt(1 - expected_q2**2), abs=1e-9)
    # both signs of the q1 component are optimal, and they are the global optimum
    w = np.ones(len(pts))
    closed = float(sdf_objective(pts, sdf, fit))
    mirror_n = fit.normal - 2 * (fit.normal @ q1) * q1
    mirror = Plane(mirror_n, sdf.mean() - mirror_n @ pts.mean(0))
    assert float(sdf_objective(pts, sdf, mirror)) == pytest.approx(closed, rel=1e-12)
    brute = minimise_over_sphere(brute_sdf_objective(pts, sdf, w))
    assert closed <= brute * (1 + 1e-9)
    assert closed == pytest.approx(brute, rel=1e-9)


def test_just_outside_the_hard_case():
    pts, sdf, _, _ = _hard_case_data(0.9)  # φ(0) = (3.6/3)² > 1: an ordinary root with β1 = 0
    c = (pts - pts.mean(0)).T @ (pts - pts.mean(0))
    b = (pts - pts.mean(0)).T @ (sdf - sdf.mean())
    _, lam, hard = solve_sphere_quadratic(c, b)
    assert not bool(hard)
    assert float(lam) < np.linalg.eigvalsh(c)[0]
    fit = fit_plane_to_sdf(pts, sdf)
    closed = float(sdf_objective(pts, sdf, fit))
    brute = minimise_over_sphere(brute_sdf_objective(pts, sdf, np.ones(len(pts))))
    assert closed == pytest.approx(brute, rel=1e-9)


def test_constant_sdf_returns_a_parallel_plane_at_that_distance():
    pts, _, q1, _ = _hard_case_data(0.0)
    fit = fit_plane_to_sdf(pts, np.full(len(pts), 2.0))
    assert abs(float(fit.normal @ q1)) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(fit.signed_distance(pts).mean(), 2.0, rtol=1e-12)


def test_secular_solver_batched_matches_loop_and_is_on_the_sphere():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(50, 3, 3))
    c = a @ np.swapaxes(a, -1, -2)
    b = rng.normal(size=(50, 3)) * rng.uniform(0.01, 10, size=(50, 1))
    n, lam, _ = solve_sphere_quadratic(c, b)
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, rtol=1e-15)
    # stationarity: (C - λI) n = b
    res = np.einsum("kij,kj->ki", c, n) - lam[:, None] * n - b
    np.testing.assert_allclose(res, 0.0, atol=1e-10 * (1 + np.abs(b).max()))
    assert np.all(lam <= np.linalg.eigvalsh(c)[:, 0] + 1e-12)
    for k in range(0, 50, 7):
        nk, _lk, _ = solve_sphere_quadratic(c[k], b[k])
        np.testing.assert_allclose(nk, n[k], atol=1e-12)


def test_batched_instances_share_points():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(200, 3))
    truth = random_planes(8, rng=1)
    sdf = truth.signed_distance(pts) + 0.01 * rng.normal(size=(8, 200))
    conf = rng.uniform(0.5, 1.5, size=(8, 200))
    fit = fit_plane_to_sdf(pts, sdf, weights=conf)
    assert fit.shape == (8,)
    for m in range(8):
        single = fit_plane_to_sdf(pts, sdf[m], weights=conf[m])
        np.testing.assert_allclose(fit.normal[m], single.normal, atol=1e-12)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_far_from_origin_and_float32_keep_accuracy(dtype):
    rng = np.random.default_rng(0)
    plane = Plane([0.3, -0.4, 0.866], 0.25)
    pts = rng.normal(size=(50_000, 3))  # large enough for the chunked path
    sdf = plane.signed_distance(pts)
    offset = np.array([1e4, -2e4, 3e4])
    shifted = Plane(plane.normal, plane.offset - plane.normal @ offset)
    data = (pts + offset).astype(dtype)
    fit = fit_plane_to_sdf(data, sdf.astype(dtype))
    assert fit.dtype == dtype
    # Compare where it matters, on the data: float32 coordinates near 3e4 are quantised to
    # ~2e-3, so the fitted distances can be no better than that; float64 keeps ~1e-11.
    err = np.abs(
        fit.as_numpy().to(dtype=np.float64).signed_distance(data.astype(np.float64))
        - shifted.signed_distance(data.astype(np.float64))
    ).max()
    assert err < (1e-9 if dtype == np.float64 else 5e-3)
    assert float(fit.angle_to(shifted)) < (1e-8 if dtype == np.float64 else 1e-2)


def test_bad_input():
    pts = np.random.default_rng(0).normal(size=(10, 3))
    with pytest.raises(ShapeError, match=r"`sdf` must have shape \(\.\.\., N\) with N = 10"):
        fit_plane_to_sdf(pts, np.zeros(9))
    with pytest.raises(DegenerateInputError, match="collinear"):
        fit_plane_to_sdf(np.outer(np.arange(10.0), [1, 1, 0]), np.arange(10.0))
    with pytest.raises(DegenerateInputError, match="at least 3 points"):
        fit_plane_to_sdf(pts[:2], np.zeros(2))
    with pytest.raises(DegenerateInputError, match="total weight of 0"):
        fit_plane_to_sdf(pts, np.zeros(10), weights=np.zeros(10))
    sdf = np.zeros(10)
    sdf[3] = np.nan
    with pytest.raises(NonFiniteInputError, match="`sdf` must be finite"):
        fit_plane_to_sdf(pts, sdf)
    with pytest.raises(DegenerateInputError, match="empty"):
        fit_plane_to_sdf(np.zeros((0, 3)), np.zeros(0))


def test_sdf_map_shapes_valid_and_fill():
    rng = np.random.default_rng(0)
    pm = rng.normal(size=(2, 4, 5, 3))
    planes_ = random_planes(2, rng=0)
    out = sdf_map(pm, planes_)
    assert out.shape == (2, 4, 5)
    np.testing.assert_allclose(
        out[1], planes_[1].signed_distance(pm[1].reshape(-1, 3)).reshape(4, 5)
    )
    valid = rng.uniform(size=(2, 4, 5)) > 0.5
    masked = sdf_map(pm, planes_, valid=valid, fill_value=-7.0)
    np.testing.assert_array_equal(masked[~valid], -7.0)
    np.testing.assert_array_equal(masked[valid], out[valid])
    # M planes on one point map
    assert sdf_map(pm[0], random_planes(6, rng=1)).shape == (6, 4, 5)
    with pytest.raises(ShapeError, match=r"\(\.\.\., H, W, 3\)"):
        sdf_map(pm[0, 0], planes_[0])
    with pytest.raises(ShapeError, match="`valid`"):
        sdf_map(pm, planes_, valid=np.ones((3, 3), bool))
    assert sdf_map(np.zeros((0, 0, 3)), planes_[0]).shape == (0, 0)


_P = np.random.default_rng(0).normal(size=(200, 3)) * [3.0, 2.0, 1.0]
_S = _P @ np.array([1 / 3, -2 / 3, 2 / 3]) + 0.05 * np.random.default_rng(1).normal(size=200)


@settings(max_examples=40, deadline=None)
@given(exponent=st.floats(-150.0, 150.0))
def test_sdf_fit_is_scale_equivariant_over_the_float_range(exponent):
    s = 10.0**exponent
    ref = fit_plane_to_sdf(_P, _S)
    got = fit_plane_to_sdf(_P * s, _S * s)
    np.testing.assert_allclose(got.normal, ref.normal, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got.offset / s, ref.offset, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("w", [1e-200, 1e200])
def test_sdf_fit_ignores_a_common_weight_scale(w):
    ref = fit_plane_to_sdf(_P, _S)
    got = fit_plane_to_sdf(_P, _S, weights=np.full(len(_P), w))
    np.testing.assert_allclose(got.normal, ref.normal, atol=1e-12)
    np.testing.assert_allclose(got.offset, ref.offset, atol=1e-12)


def test_sdf_fit_gradient_is_defined_for_a_constant_prediction():
    torch = pytest.importorskip("torch")
    pts = torch.as_tensor(_P[None].repeat(2, 0))
    const = torch.zeros(2, 200, dtype=torch.float64, requires_grad=True)
    fit = fit_plane_to_sdf(pts, const)  # what a zero-initialised output layer predicts
    (fit.normal.sum() + fit.offset.sum()).backward()
    assert torch.isfinite(const.grad).all()
    # a batch with one constant instance: the other instance's gradient is the usual one
    mixed = torch.stack([torch.zeros(200), torch.as_tensor(_S)]).double().requires_grad_(True)
    fit = fit_plane_to_sdf(pts, mixed)
    (fit.normal.sum() + fit.offset.sum()).backward()
    alone = torch.as_tensor(_S).double().requires_grad_(True)
    single = fit_plane_to_sdf(pts[1], alone)
    (single.normal.sum() + single.offset.sum()).backward()
    assert torch.isfinite(mixed.grad).all()
    torch.testing.assert_close(mixed.grad[1], alone.grad)
    # the constant instance: zero gradient through the normal, the mean through the offset
    torch.testing.assert_close(mixed.grad[0], torch.full((200,), 1 / 200, dtype=torch.float64))


def test_sdf_map_and_objective_reject_bad_options_and_overflow():
    from symplane.errors import ArgumentTypeError, InvalidArgumentError

    pm = np.zeros((2, 2, 3))
    plane = Plane([0.0, 0.0, 1.0], 1e300)
    valid = np.ones((2, 2), bool)
    for bad in (None, "0", float("nan"), True):
        with pytest.raises(InvalidArgumentError, match="fill_value"):
            sdf_map(pm, plane, valid=valid, fill_value=bad)
    with pytest.raises(ArgumentTypeError, match="plane"):
        sdf_map(pm, np.eye(4))
    with pytest.raises(NonFiniteInputError, match="float32"):
        sdf_map(pm.astype(np.float32), plane)
    with pytest.raises(NonFiniteInputError, match="overflow"):
        sdf_objective(np.full((3, 3), 1e300), np.zeros(3), Plane([1.0, 0, 0], 0.0))
    with pytest.raises(ShapeError, match="sdf"):
        sdf_objective(np.zeros((3, 3)), np.zeros(4), Plane([1.0, 0, 0], 0.0))


def test_sdf_map_near_the_float_maximum_is_exact() -> None:
    import warnings

    n = np.ones(3) / np.sqrt(3.0)
    pm = np.broadcast_to(np.array([1.7e308, 1.7e308, -1.7e308]), (2, 2, 3))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = sdf_map(pm, Plane(n, 0.0))
    np.testing.assert_allclose(got, np.full((2, 2), 1.7e308 / np.sqrt(3.0)), rtol=1e-15)
    with pytest.raises(NonFiniteInputError, match="`point_map`"):
        sdf_map(np.full((1, 1, 3), 1.7e308), Plane(n, 0.0))


N3 = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])


def _raises_naming(name: str, call: Any, cls: type[Exception] = SymplaneError) -> None:
    with pytest.raises(cls) as info:
        call()
    assert re.search(rf"`{re.escape(name)}`", str(info.value)), str(info.value)


# --------------------------------------------------------------------- unchecked plane sets
def _unchecked(normal: Any, offset: Any) -> Plane[Any]:
    return Plane.from_unit(np.asarray(normal), np.asarray(offset), validate=False)


@pytest.mark.parametrize("bad", [{"a": 1}, "abc", None, [Plane(N3[0], 0.0)]], ids=repr)
def test_sdf_targets_needs_a_plane(bad: Any) -> None:
    gt = np.random.default_rng(0).normal(size=(4, 5, 3))
    _raises_naming("gt_planes", lambda: sp.sdf_targets(gt, gt, bad), ArgumentTypeError)


def test_sdf_targets_names_its_own_arguments() -> None:
    gt = np.random.default_rng(0).normal(size=(4, 5, 3))
    planes = Plane(N3[:2], [0.0, 0.0])
    bad = gt.copy()
    bad[0, 0, 0] = np.nan
    _raises_naming("pred_points", lambda: sp.sdf_targets(bad, gt, planes), NonFiniteInputError)
    _raises_naming("gt_points", lambda: sp.sdf_targets(gt, bad, planes), NonFiniteInputError)
    _raises_naming("valid", lambda: sp.sdf_targets(gt, gt, planes, valid=np.zeros((4, 5))))
    zero = _unchecked([[0.0, 0, 0], [0, 1.0, 0]], [0.0, 0.0])
    _raises_naming("gt_planes", lambda: sp.sdf_targets(gt, gt, zero), DegenerateInputError)
    with pytest.raises(ShapeError, match="`camera_center`"):
        sp.sdf_targets(gt, gt, planes, camera_center=np.zeros((1, 3)))


@given(planes(), point_clouds())
def test_sdf_map_is_the_per_pixel_signed_distance(plane, pts):
    n = len(pts) - len(pts) % 2
    pm = pts[:n].reshape(2, n // 2, 3)
    out = sp.sdf_map(pm, plane)
    np.testing.assert_allclose(
        out.reshape(-1), plane.signed_distance(pts[:n]), rtol=1e-12, atol=1e-12
    )
    np.testing.assert_allclose(sp.sdf_map(pm, plane.flipped()), -out, atol=1e-12)


@given(planes(), similarities(), seeds())
def test_sdf_targets_follow_the_prediction_frame(plane, sim, seed):
    rot, t, s = sim
    gen = np.random.default_rng(seed)
    gt = gen.normal(size=(5, 6, 3)) * [1.0, 2.0, 0.5]
    pred = s * gt @ rot.T + t
    both = sp.Plane.stack([plane, plane.flipped()])
    out = sp.sdf_targets(pred, gt, both, orientation="as_given")
    # exact up to a similarity: the targets are the GT distances scaled by s, sign preserved
    np.testing.assert_allclose(out.sdf[0], s * sp.sdf_map(gt, plane), atol=1e-8 * (1 + s))
    np.testing.assert_allclose(out.sdf[1], -out.sdf[0], atol=1e-8 * (1 + s))
    # the default camera rule gives a plane and its flip the same targets, up to the sign rule
    cam = sp.sdf_targets(pred, gt, both)
    np.testing.assert_allclose(cam.sdf[1], cam.sdf[0], atol=1e-8 * (1 + s))
    np.testing.assert_allclose(np.abs(cam.sdf[0]), np.abs(out.sdf[0]), atol=1e-8 * (1 + s))
    # and a plane refitted from predicted points and targets is the moved GT plane
    refit = sp.fit_plane_to_sdf(pred.reshape(-1, 3), out.sdf[0].reshape(-1))
    assert bool(
        refit.isclose(
            out.planes[0], angle_tol_deg=1e-6, offset_tol=1e-7 * (1 + s + np.abs(t).sum())
        )
    )
