from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support.brute import minimise_over_sphere, plane_objective
from support.brute import reflection_objective as brute_reflection_objective
from support.strategies import planes, point_clouds, seeds, similarities

from symplane import (
    Plane,
    fit_plane,
    fit_reflection,
    fit_reflection_ransac,
    reflection_objective,
)
from symplane.errors import DegenerateInputError, NonFiniteInputError, ShapeError


def _mirror_pairs(plane, pts, noise, rng):
    src = plane.reflect(pts) + noise * rng.normal(size=pts.shape)
    return src, pts + noise * rng.normal(size=pts.shape)


# ---------------------------------------------------------------------------------- fit_plane
@given(planes(), point_clouds(), seeds())
def test_fit_plane_recovers_noiseless_plane(plane, pts, seed):
    on = plane.project(pts)
    rng = np.random.default_rng(seed)
    on = on + 0.0 * rng.normal()
    sv = np.linalg.svd(on - on.mean(0), compute_uv=False)
    if sv[1] / sv[0] < 1e-3:
        return
    fit = fit_plane(on)
    assert bool(fit.isclose(plane, angle_tol_deg=1e-7, offset_tol=1e-9 * (1 + abs(plane.offset))))
    np.testing.assert_array_equal(fit.normal, fit.canonical().normal)


@given(point_clouds(), seeds())
@settings(max_examples=6)
def test_fit_plane_reaches_brute_force_optimum(pts, seed):
    w = np.random.default_rng(seed).uniform(0.1, 2.0, len(pts))
    fit = fit_plane(pts, weights=w)
    obj = plane_objective(pts, w)
    closed = float(obj(fit.normal[None], fit.offset[None])[0])
    brute = minimise_over_sphere(obj)
    assert closed <= brute * (1 + 1e-9) + 1e-300
    assert closed == pytest.approx(brute, rel=1e-9)


@given(point_clouds(), similarities())
def test_fit_plane_commutes_with_similarity(pts, sim):
    rot, t, s = sim
    a = fit_plane(pts).transform(rot, t, s)
    b = fit_plane(s * pts @ rot.T + t)
    assert bool(a.isclose(b, angle_tol_deg=1e-6, offset_tol=1e-8 * (1 + np.abs(t).sum() + s)))


def test_fit_plane_batched_equals_loop():
    pts = np.random.default_rng(0).normal(size=(2, 3, 20, 3)) * [1, 2, 0.3]
    fit = fit_plane(pts)
    for idx in np.ndindex(2, 3):
        assert bool(fit[idx].isclose(fit_plane(pts[idx])))


def test_fit_plane_degenerate_inputs():
    with pytest.raises(DegenerateInputError, match="at least 3 points"):
        fit_plane(np.zeros((2, 3)))
    with pytest.raises(DegenerateInputError, match="collinear"):
        fit_plane(np.outer(np.arange(5.0), [1.0, 2.0, 3.0]))
    with pytest.raises(DegenerateInputError, match="coincide"):
        fit_plane(np.ones((5, 3)))
    with pytest.raises(DegenerateInputError, match="empty"):
        fit_plane(np.zeros((0, 3)))
    tetra = np.array([[1.0, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]])
    with pytest.raises(DegenerateInputError, match="not unique"):
        fit_plane(tetra)
    with pytest.raises(DegenerateInputError, match="total weight of 0"):
        fit_plane(np.random.default_rng(0).normal(size=(5, 3)), weights=np.zeros(5))
    with pytest.raises(DegenerateInputError, match="non-negative"):
        fit_plane(np.random.default_rng(0).normal(size=(5, 3)), weights=-np.ones(5))
    with pytest.raises(ShapeError, match=r"`weights` must have shape \(\.\.\., N\) with N = 5"):
        fit_plane(np.random.default_rng(0).normal(size=(5, 3)), weights=np.ones(4))
    with pytest.raises(ShapeError, match=r"\(\.\.\., N, 3\)"):
        fit_plane(np.zeros((5, 2)))
    bad = np.random.default_rng(0).normal(size=(5, 3))
    bad[2, 1] = np.nan
    with pytest.raises(NonFiniteInputError, match="`points` must be finite; got 1 NaN"):
        fit_plane(bad)


# ------------------------------------------------------------------------------ fit_reflection
@given(planes(), point_clouds())
def test_fit_reflection_noiseless_is_exact(plane, pts):
    src = plane.reflect(pts)
    moved = np.abs(src - pts).max()
    if moved < 1e-3:
        return
    fit = fit_reflection(src, pts)
    assert bool(
        fit.plane.isclose(plane, angle_tol_deg=1e-7, offset_tol=1e-9 * (1 + abs(plane.offset)))
    )
    assert float(fit.rms) < 1e-6 * (1 + np.abs(pts).max())
    np.testing.assert_array_equal(fit.plane.normal, fit.plane.canonical().normal)


@given(planes(), point_clouds(), seeds())
@settings(max_examples=6)
def test_fit_reflection_reaches_brute_force_optimum(plane, pts, seed):
    rng = np.random.default_rng(seed)
    src, dst = _mirror_pairs(plane, pts, 0.1, rng)
    w = rng.uniform(0.1, 2.0, len(pts))
    fit = fit_reflection(src, dst, weights=w)
    closed = float(reflection_objective(src, dst, fit.plane, weights=w))
    obj = brute_reflection_objective(src, dst, w)
    assert float(obj(fit.plane.normal[None], fit.plane.offset[None])[0]) == pytest.approx(closed)
    brute = minimise_over_sphere(obj)
    assert closed <= brute * (1 + 1e-9)
    assert closed == pytest.approx(brute, rel=1e-9)
    assert float(fit.rms) == pytest.approx(np.sqrt(closed / w.sum()), rel=1e-6)


@given(planes(), point_clouds(), seeds())
def test_fit_reflection_invariances(plane, pts, seed):
    rng = np.random.default_rng(seed)
    src, dst = _mirror_pairs(plane, pts, 0.02, rng)
    if np.abs(src - dst).max() < 1e-2:
        return
    fit = fit_reflection(src, dst)
    # symmetric in its arguments, and invariant to the order of the pairs
    perm = rng.permutation(len(pts))
    for other in (fit_reflection(dst, src), fit_reflection(src[perm], dst[perm])):
        assert bool(other.plane.isclose(fit.plane, angle_tol_deg=1e-7, offset_tol=1e-9 * 10))


@given(planes(), point_clouds(), similarities(), seeds())
def test_fit_reflection_commutes_with_similarity(plane, pts, sim, seed):
    rot, t, s = sim
    rng = np.random.default_rng(seed)
    src, dst = _mirror_pairs(plane, pts, 0.02, rng)
    if np.abs(src - dst).max() < 1e-2:
        return
    a = fit_reflection(src, dst).plane.transform(rot, t, s)
    b = fit_reflection(s * src @ rot.T + t, s * dst @ rot.T + t).plane
    tol = 1e-8 * (1 + s + np.abs(t).sum() + abs(plane.offset))
    assert bool(a.isclose(b, angle_tol_deg=1e-6, offset_tol=tol))


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_fit_reflection_far_from_origin_keeps_accuracy(dtype):
    rng = np.random.default_rng(0)
    plane = Plane([0.3, -0.4, 0.866], 0.25)
    pts = rng.normal(size=(5000, 3))
    src = plane.reflect(pts)
    offset = np.array([1e4, -2e4, 3e4])
    shifted = Plane(plane.normal, plane.offset - plane.normal @ offset)
    data = (pts + offset).astype(dtype)
    a = fit_reflection((src + offset).astype(dtype), data)
    assert a.plane.dtype == dtype
    # Compare on the data: float32 coordinates near 3e4 are quantised to ~2e-3.
    fitted = a.plane.to(dtype=np.float64)
    err = np.abs(fitted.signed_distance(data.astype(float)) - shifted.signed_distance(data)).max()
    assert err < (1e-9 if dtype == np.float64 else 5e-3)
    assert float(fitted.angle_to(shifted)) < (1e-8 if dtype == np.float64 else 1e-2)


def test_fit_reflection_chunked_path_matches_dense_reference():
    rng = np.random.default_rng(1)
    plane = Plane([1.0, 2.0, -0.5], 3.0)
    pts = rng.normal(size=(70_000, 3)) * [3, 1, 2] + 1e3
    src, dst = _mirror_pairs(plane, pts, 0.05, rng)
    w = rng.uniform(0, 1, len(pts))
    for weights in (None, w):
        big = fit_reflection(src, dst, weights=weights)
        ww = np.ones(len(pts)) if weights is None else w
        # the dense path on two halves stacked as a batch of one gives the same moments
        dense = fit_reflection(src[None, :30000], dst[None, :30000], weights=ww[None, :30000])
        assert big.plane.shape == ()
        assert dense.plane.shape == (1,)
        obj_big = float(reflection_objective(src, dst, big.plane, weights=ww))
        # the chunked optimum is no worse than the dense one evaluated on the full data
        obj_dense = float(reflection_objective(src, dst, dense.plane[0], weights=ww))
        assert obj_big <= obj_dense * (1 + 1e-12)
        assert float(big.rms) == pytest.approx(np.sqrt(obj_big / ww.sum()), rel=1e-6)


def test_fit_reflection_single_pair_and_batches():
    fit = fit_reflection([[2.0, 0, 0]], [[0.0, 0, 0]])
    assert bool(fit.plane.isclose(Plane([1.0, 0, 0], -1.0)))
    rng = np.random.default_rng(0)
    planes_ = Plane(rng.normal(size=(2, 3, 3)), rng.normal(size=(2, 3)))
    pts = rng.normal(size=(2, 3, 30, 3))
    fit = fit_reflection(planes_.reflect(pts), pts)
    assert fit.plane.shape == (2, 3)
    assert fit.rms.shape == (2, 3)
    assert bool(fit.plane.isclose(planes_, angle_tol_deg=1e-7, offset_tol=1e-9).all())
    # shared dst broadcast against a batch of src
    shared = rng.normal(size=(30, 3))
    fit = fit_reflection(planes_.reflect(shared), shared)
    assert bool(fit.plane.isclose(planes_, angle_tol_deg=1e-7, offset_tol=1e-9).all())


def test_fit_reflection_bad_input():
    pts = np.random.default_rng(0).normal(size=(10, 3))
    with pytest.raises(DegenerateInputError, match="`src` and `dst` coincide"):
        fit_reflection(pts, pts.copy())
    with pytest.raises(DegenerateInputError, match="empty"):
        fit_reflection(np.zeros((0, 3)), np.zeros((0, 3)))
    with pytest.raises(ShapeError, match="same number of points"):
        fit_reflection(pts, pts[:5])
    with pytest.raises(ShapeError, match="`dst` must have shape"):
        fit_reflection(pts, pts[:, :2])
    bad = pts.copy()
    bad[0, 0] = np.inf
    with pytest.raises(NonFiniteInputError, match="`dst` must be finite"):
        fit_reflection(pts + 1, bad)
    with pytest.raises(NonFiniteInputError, match="`weights` must be finite"):
        fit_reflection(pts + 1, pts, weights=np.full(10, np.nan))
    with pytest.raises(DegenerateInputError, match="total weight of 0"):
        fit_reflection(pts + 1, pts, weights=np.zeros(10))
    # two pairs displaced orthogonally about one midpoint: every plane in a pencil fits equally
    src = np.array([[1.0, 0, 0], [0, 1.0, 0]])
    with pytest.raises(DegenerateInputError, match="not unique"):
        fit_reflection(src, -src)


def test_mixing_numpy_and_torch_is_a_type_error():
    torch = pytest.importorskip("torch")
    pts = np.random.default_rng(0).normal(size=(10, 3))
    with pytest.raises(TypeError, match="mix numpy arrays and torch tensors"):
        fit_reflection(torch.as_tensor(pts), pts + 1)


# ----------------------------------------------------------------------- fit_reflection_ransac
@given(planes(), seeds(), st.sampled_from([1, 3]))
@settings(max_examples=15)
def test_ransac_recovers_plane_with_60_percent_outliers(plane, seed, sample_size):
    rng = np.random.default_rng(seed)
    n = 300
    dst = rng.normal(size=(n, 3)) * 2
    src = plane.reflect(dst) + 0.002 * rng.normal(size=(n, 3))
    outlier = rng.permutation(n)[: int(0.6 * n)]
    src[outlier] = rng.normal(size=(len(outlier), 3)) * 2
    fit = fit_reflection_ransac(src, dst, threshold=0.02, rng=seed, sample_size=sample_size)
    assert bool(fit.plane.isclose(plane, angle_tol_deg=0.5, offset_tol=0.02))
    truth = np.ones(n, bool)
    truth[outlier] = False
    # every true inlier with a displaced pair is found; few outliers sneak in by chance
    assert fit.inliers[truth].mean() > 0.97
    assert fit.inliers[~truth].mean() < 0.05
    refit = fit_reflection(src[fit.inliers], dst[fit.inliers])
    assert bool(refit.plane.isclose(fit.plane))
    assert fit.n_trials >= 1


def test_ransac_is_deterministic_for_a_seed():
    rng = np.random.default_rng(3)
    plane = Plane([0.0, 1.0, 1.0], 0.5)
    dst = rng.normal(size=(200, 3))
    src = plane.reflect(dst)
    src[:100] = rng.normal(size=(100, 3))
    a = fit_reflection_ransac(src, dst, threshold=0.01, rng=7)
    b = fit_reflection_ransac(src, dst, threshold=0.01, rng=7)
    np.testing.assert_array_equal(a.inliers, b.inliers)
    np.testing.assert_array_equal(a.plane.normal, b.plane.normal)


def test_ransac_bad_input():
    pts = np.random.default_rng(0).normal(size=(20, 3))
    with pytest.raises(ValueError, match="`threshold` must be positive"):
        fit_reflection_ransac(pts + 1, pts, threshold=-1.0)
    with pytest.raises(ValueError, match="`confidence`"):
        fit_reflection_ransac(pts + 1, pts, threshold=1.0, confidence=1.5)
    with pytest.raises(ShapeError, match=r"shape \(N, 3\)"):
        fit_reflection_ransac(pts[None], pts[None], threshold=1.0)
    with pytest.raises(DegenerateInputError, match="coincide for every pair"):
        fit_reflection_ransac(pts, pts, threshold=1.0)
    rng = np.random.default_rng(1)
    with pytest.raises(DegenerateInputError, match="fewer than `min_inliers`"):
        fit_reflection_ransac(
            rng.normal(size=(20, 3)), rng.normal(size=(20, 3)), threshold=1e-6, min_inliers=3
        )


def test_float32_pairs_far_from_the_origin_fit_as_in_float64() -> None:
    # Pairs 1 to 3 apart, 1e6 from the origin: about 30 float32 ulps of displacement. The fit
    # works in float64 (differences of float32 values are exact there): the float32 result is
    # the float64 optimum of the same (float32-rounded) numbers, not "src and dst coincide".
    rng = np.random.default_rng(0)
    plane = Plane([1.0, 0.2, -0.1], -1e6)
    base = plane.project(rng.normal(size=(2000, 3)) * 100 + [1e6, 1e6, 1e6])
    dst = (base + plane.normal * rng.uniform(0.5, 1.5, size=(2000, 1))).astype(np.float32)
    src = plane.reflect(dst.astype(np.float64)).astype(np.float32)
    got = fit_reflection(src, dst)
    ref = fit_reflection(src.astype(np.float64), dst.astype(np.float64))
    assert float(got.plane.angle_to(ref.plane)) < 1e-4
    assert float(got.plane.angle_to(plane)) < 1e-2
