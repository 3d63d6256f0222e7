"""The metamorphic layer of the fuzz suite: relations between calls that must hold for any input.

Where the fault suite (``test_fuzz_api.py``) spoils one argument and judges the outcome, this
layer transforms *valid* input in a way whose effect on the answer is known and checks that the
answer moves accordingly:

- **similarity equivariance**: random rotation ``R``, translation ``t`` and scale ``s``
  applied to the data move the fitted planes, the signed distances and the alignments by the
  same similarity (:meth:`Plane.transform`);
- **permutation**: reordering points, pairs or candidates changes nothing (or reorders labels);
- **sign flips**: ``(n, d)`` and ``(-n, -d)`` are one plane, candidate by candidate;
- **weights are repetition**: an integer weight ``k`` equals the row repeated ``k`` times;
- **batch equals loop**: a batched call equals the loop of single calls;
- **numpy equals torch**, and the torch gradients match finite differences (``gradcheck``).

All of it passes; it guards the relations against regressions. Tolerances are relative and the
strategies well conditioned (``tests/support/strategies.py``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from support.strategies import planes, point_clouds, rotations, seeds, similarities

from symplane import (
    Plane,
    align_similarity,
    cluster_planes,
    complete_dihedral,
    fit_plane,
    fit_plane_to_sdf,
    fit_reflection,
    fit_reflection_ransac,
    match_planes,
    reflect,
    rotation_axes,
    sdf_map,
)
from symplane.metrics import f_score, geodesic_distance

SETTINGS = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def move(points: np.ndarray, sim: tuple[np.ndarray, np.ndarray, float]) -> np.ndarray:
    rot, t, s = sim
    return s * points @ rot.T + t


def moved_plane(plane: Plane, sim: tuple[np.ndarray, np.ndarray, float]) -> Plane:
    rot, t, s = sim
    return plane.transform(rot, t, s)


def same_plane(a: Plane, b: Plane, scale: float = 1.0, angle: float = 1e-7) -> None:
    assert float(np.max(a.angle_to(b))) < angle
    assert float(np.max(a.offset_difference(b))) < 1e-7 * max(1.0, scale)


def mirror_pairs(seed: int, plane: Plane, n: int = 60) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    dst = rng.normal(size=(n, 3)) * [2.0, 1.0, 0.7] + rng.uniform(-2, 2, 3)
    src = np.asarray(plane.reflect(dst)) + 1e-3 * rng.normal(size=(n, 3))
    return src, dst


def by_members(res: Any, index: np.ndarray | None = None) -> dict[frozenset[int], Plane]:
    """The clusters of a clustering as ``{members: plane}`` (members mapped through ``index``).

    Labels are numbered by support, ties broken by the planes' components, which a rotation
    changes: the partition and the planes are what must be equivariant, not the numbers.
    """
    out = {}
    for c in res:
        members = c.members if index is None else index[c.members]
        out[frozenset(int(m) for m in members)] = c.plane
    return out


def candidates(seed: int, n_true: int = 3, per: int = 30) -> Plane:
    """Tight clusters of candidate planes around ``n_true`` random planes, random signs."""
    rng = np.random.default_rng(seed)
    n = rng.normal(size=(n_true, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    d = rng.uniform(-1, 1, n_true)
    k = np.repeat(np.arange(n_true), per)
    normals = n[k] + np.radians(0.3) * rng.normal(size=(len(k), 3))
    offsets = d[k] + 0.005 * rng.normal(size=len(k))
    sign = rng.choice([-1.0, 1.0], len(k))
    return Plane(normals * sign[:, None], offsets * sign)


# ---------------------------------------------------------------- similarity equivariance
@SETTINGS
@given(planes(), similarities(), seeds())
def test_fit_reflection_is_similarity_equivariant(plane: Plane, sim: Any, seed: int) -> None:
    src, dst = mirror_pairs(seed, plane)
    fit = fit_reflection(src, dst).plane
    moved = fit_reflection(move(src, sim), move(dst, sim)).plane
    same_plane(moved, moved_plane(fit, sim), scale=sim[2] * 10)


@SETTINGS
@given(planes(), similarities(), seeds())
def test_fit_reflection_ransac_is_similarity_equivariant(plane: Plane, sim: Any, seed: int) -> None:
    src, dst = mirror_pairs(seed, plane, 80)
    src[:20] = np.random.default_rng(seed + 1).normal(size=(20, 3)) * 3  # outliers
    fit = fit_reflection_ransac(src, dst, threshold=0.05, rng=0)
    moved = fit_reflection_ransac(move(src, sim), move(dst, sim), threshold=0.05 * sim[2], rng=0)
    assert np.array_equal(fit.inliers, moved.inliers)
    same_plane(moved.plane, moved_plane(fit.plane, sim), scale=sim[2] * 10, angle=1e-6)


@SETTINGS
@given(point_clouds(), similarities())
def test_fit_plane_is_similarity_equivariant(points: np.ndarray, sim: Any) -> None:
    fit = fit_plane(points)
    same_plane(fit_plane(move(points, sim)), moved_plane(fit, sim), scale=sim[2] * 10)


@SETTINGS
@given(point_clouds(), planes(), similarities())
def test_sdf_fit_and_map_are_similarity_equivariant(
    points: np.ndarray, plane: Plane, sim: Any
) -> None:
    s = sim[2]
    sdf = np.asarray(plane.signed_distance(points))
    moved_pts = move(points, sim)
    # distances scale with s: the moved plane fits the moved points and s times the distances
    same_plane(fit_plane_to_sdf(moved_pts, s * sdf), moved_plane(plane, sim), scale=s * 10)
    got = sdf_map(moved_pts[None], moved_plane(plane, sim))[0]
    np.testing.assert_allclose(got, s * sdf, rtol=1e-9, atol=1e-9 * s * 10)


@SETTINGS
@given(planes(), point_clouds(), similarities())
def test_reflect_commutes_with_similarities(plane: Plane, points: np.ndarray, sim: Any) -> None:
    direct = move(np.asarray(reflect(points, plane)), sim)
    moved = np.asarray(reflect(move(points, sim), moved_plane(plane, sim)))
    np.testing.assert_allclose(moved, direct, rtol=1e-9, atol=1e-9 * (sim[2] + 10))


@SETTINGS
@given(point_clouds(), similarities(), similarities())
def test_align_similarity_recovers_the_similarity_in_any_frame(
    points: np.ndarray, a: Any, b: Any
) -> None:
    # aligning P to b(P) gives b, also after a similarity a moved P first (b conjugated by a)
    fit = align_similarity(points, move(points, b))
    np.testing.assert_allclose(np.asarray(fit.rotation), b[0], atol=1e-9)
    np.testing.assert_allclose(np.asarray(fit.translation), b[1], atol=1e-8 * (1 + b[2]))
    assert float(fit.scale) == pytest.approx(b[2], rel=1e-10)
    src = move(points, a)
    again = align_similarity(src, move(src, b))
    np.testing.assert_allclose(
        np.asarray(again.apply(src)), move(src, b), atol=1e-7 * (1 + a[2] * b[2])
    )
    assert float(again.scale) == pytest.approx(b[2], rel=1e-10)


@SETTINGS
@given(seeds(), similarities())
def test_cluster_planes_is_similarity_equivariant(seed: int, sim: Any) -> None:
    # Rotations and scalings move the clusters exactly. Not translations: they move each
    # candidate's offset by its own n_i·t, so the offset neighbourhoods of candidates whose
    # normals differ change (by about 0.3° × |t| here), a property of the method, not a bug.
    rot, _, s = sim
    cand = candidates(seed)
    kw = {"angle_eps_deg": 2.0, "offset_eps": 0.05, "min_samples": 5, "scale": 1.0}
    res = by_members(cluster_planes(cand, **kw))
    turned = (rot, np.zeros(3), s)
    moved = by_members(cluster_planes(moved_plane(cand, turned), **{**kw, "scale": s}))
    assert set(res) == set(moved)
    for members, plane in res.items():
        same_plane(moved[members], moved_plane(plane, turned), scale=s, angle=1e-6)


@SETTINGS
@given(st.integers(3, 8), rotations(), st.floats(0.5, 3.0), seeds())
def test_dihedral_groups_are_rotation_invariant(k: int, rot: np.ndarray, s: float, seed: int):
    # k planes through one axis at multiples of 180°/k: one k-fold group, found in any frame
    phi = np.pi * np.arange(k) / k
    group = Plane(np.stack([np.cos(phi), np.sin(phi), np.zeros(k)], axis=1), np.zeros(k))
    t = np.random.default_rng(seed).uniform(-3, 3, 3)
    moved = group.transform(rot, t, s)
    res, ref = complete_dihedral(moved), complete_dihedral(group)
    assert [g.order for g in res.groups] == [g.order for g in ref.groups] == [k]
    axis = rot @ np.array([0.0, 0.0, 1.0])
    assert abs(abs(float(res.groups[0].axis_direction @ axis)) - 1.0) < 1e-9
    axes = rotation_axes(moved)
    assert np.allclose(np.abs(axes.direction @ axis), 1.0, atol=1e-9)


# ------------------------------------------------------------------------------ permutation
@SETTINGS
@given(planes(), seeds())
def test_fits_ignore_the_order_of_the_data(plane: Plane, seed: int) -> None:
    src, dst = mirror_pairs(seed, plane)
    perm = np.random.default_rng(seed).permutation(len(src))
    same_plane(fit_reflection(src[perm], dst[perm]).plane, fit_reflection(src, dst).plane)
    same_plane(fit_plane(dst[perm]), fit_plane(dst))
    sdf = np.asarray(plane.signed_distance(dst))
    same_plane(fit_plane_to_sdf(dst[perm], sdf[perm]), fit_plane_to_sdf(dst, sdf))


@SETTINGS
@given(seeds())
def test_cluster_planes_ignores_the_order_of_the_candidates(seed: int) -> None:
    cand = candidates(seed)
    perm = np.random.default_rng(seed).permutation(len(cand))
    kw = {"angle_eps_deg": 2.0, "offset_eps": 0.05, "min_samples": 5, "scale": 1.0}
    res = by_members(cluster_planes(cand, **kw))
    shuffled = by_members(cluster_planes(cand[perm], **kw), index=perm)
    assert set(res) == set(shuffled)
    for members, plane in res.items():
        same_plane(shuffled[members], plane, angle=1e-6)


@SETTINGS
@given(seeds(), st.integers(1, 6), st.integers(1, 6))
def test_matching_and_metrics_ignore_the_order_of_predictions(seed: int, m: int, g: int) -> None:
    rng = np.random.default_rng(seed)
    pred, gt = (
        Plane(rng.normal(size=(m, 3)), rng.normal(size=m)),
        Plane(rng.normal(size=(g, 3)), rng.normal(size=g)),
    )
    perm = rng.permutation(m)
    a, b = match_planes(pred, gt), match_planes(pred[perm], gt)
    assert float(np.sum(a.cost)) == pytest.approx(float(np.sum(b.cost)))
    assert np.array_equal(
        perm[b.pred_index], a.pred_index[np.argsort(a.gt_index)][np.argsort(np.argsort(b.gt_index))]
    )
    visible = rng.uniform(size=g) < 0.7
    for f in (
        lambda p: geodesic_distance(p.normal, gt.normal, visible=visible).value,
        lambda p: f_score(p, gt, visible=visible, threshold_deg=15.0),
    ):
        # NaN (no visible ground truth) is the documented value and stays NaN
        np.testing.assert_allclose(f(pred[perm]), f(pred), rtol=1e-12, equal_nan=True)


# ------------------------------------------------------------------------------- sign flips
@SETTINGS
@given(seeds())
def test_sign_flips_of_single_candidates_change_nothing(seed: int) -> None:
    rng = np.random.default_rng(seed)
    cand = candidates(seed)
    flip = np.where(rng.uniform(size=len(cand)) < 0.5, -1.0, 1.0)
    flipped = Plane.from_unit(cand.normal * flip[:, None], cand.offset * flip)
    kw = {"angle_eps_deg": 2.0, "offset_eps": 0.05, "min_samples": 5, "scale": 1.0}
    assert set(by_members(cluster_planes(flipped, **kw))) == set(
        by_members(cluster_planes(cand, **kw))
    )
    gt = cand[:: len(cand) // 3]
    a, b = match_planes(flipped, gt), match_planes(cand, gt)
    np.testing.assert_allclose(a.cost_matrix, b.cost_matrix, rtol=1e-12, atol=1e-12)
    assert f_score(flipped, gt, threshold_deg=5.0) == f_score(cand, gt, threshold_deg=5.0)
    k = 5  # a dihedral group of five planes, some flipped
    phi = np.pi * np.arange(k) / k
    group = Plane(np.stack([np.cos(phi), np.sin(phi), np.zeros(k)], axis=1), np.zeros(k))
    some = np.where(rng.uniform(size=k) < 0.5, -1.0, 1.0)
    flipped_group = Plane.from_unit(group.normal * some[:, None], group.offset * some)
    orders = [g.order for g in complete_dihedral(flipped_group).groups]
    assert orders == [g.order for g in complete_dihedral(group).groups] == [k]


@SETTINGS
@given(planes(), seeds())
def test_reflect_and_fits_do_not_see_the_sign(plane: Plane, seed: int) -> None:
    _, dst = mirror_pairs(seed, plane)
    np.testing.assert_allclose(reflect(dst, plane.flipped()), reflect(dst, plane), atol=1e-12)
    sdf = np.asarray(plane.signed_distance(dst))
    same_plane(fit_plane_to_sdf(dst, -sdf), fit_plane_to_sdf(dst, sdf).flipped())


# ---------------------------------------------------------------- weights are repetition
@SETTINGS
@given(planes(), seeds())
def test_integer_weights_equal_repeated_rows(plane: Plane, seed: int) -> None:
    src, dst = mirror_pairs(seed, plane, 40)
    k = np.random.default_rng(seed).integers(1, 4, len(src))
    rep = np.repeat(np.arange(len(src)), k)
    same_plane(
        fit_reflection(src, dst, weights=k.astype(float)).plane,
        fit_reflection(src[rep], dst[rep]).plane,
    )
    same_plane(fit_plane(dst, weights=k.astype(float)), fit_plane(dst[rep]))
    sdf = np.asarray(plane.signed_distance(dst)) + 0.01 * np.sin(np.arange(len(dst)))
    same_plane(
        fit_plane_to_sdf(dst, sdf, weights=k.astype(float)), fit_plane_to_sdf(dst[rep], sdf[rep])
    )


@SETTINGS
@given(seeds())
def test_cluster_weights_equal_repeated_candidates(seed: int) -> None:
    cand = candidates(seed, per=12)
    k = np.random.default_rng(seed).integers(1, 4, len(cand))
    rep = np.repeat(np.arange(len(cand)), k)
    kw = {"angle_eps_deg": 2.0, "offset_eps": 0.05, "min_samples": 10, "scale": 1.0}
    weighted = cluster_planes(cand, weights=k.astype(float), **kw)
    repeated = cluster_planes(cand[rep], **kw)
    got = {frozenset(int(i) for i in rep[c.members]): c.plane for c in repeated}
    assert set(got) == set(by_members(weighted))
    for members, plane in by_members(weighted).items():
        same_plane(got[members], plane, angle=1e-6)


# -------------------------------------------------------------------- batch equals loop
@SETTINGS
@given(seeds(), st.integers(1, 4))
def test_batched_calls_equal_the_loop(seed: int, b: int) -> None:
    rng = np.random.default_rng(seed)
    truth = Plane(rng.normal(size=(b, 3)), rng.normal(size=b))
    dst = rng.normal(size=(b, 50, 3)) * [2.0, 1.0, 0.5]
    src = np.asarray(truth.reflect(dst))
    batched = fit_reflection(src, dst).plane
    sdf = np.asarray(truth.signed_distance(dst))
    sdf_fit = fit_plane_to_sdf(dst, sdf)
    pm = dst.reshape(b, 5, 10, 3)
    maps = sdf_map(pm, truth)
    for i in range(b):
        same_plane(batched[i], fit_reflection(src[i], dst[i]).plane)
        same_plane(sdf_fit[i], fit_plane_to_sdf(dst[i], sdf[i]))
        same_plane(fit_plane(dst)[i], fit_plane(dst[i]))
        np.testing.assert_allclose(maps[i], sdf_map(pm[i], truth[i]), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(reflect(dst, truth)[i], reflect(dst[i], truth[i]), atol=1e-12)


# --------------------------------------------------------------------- numpy equals torch
torch = pytest.importorskip("torch")


def _t(x: np.ndarray, grad: bool = False) -> Any:
    return torch.tensor(x, dtype=torch.float64, requires_grad=grad)


@SETTINGS
@given(planes(), seeds())
def test_numpy_and_torch_agree(plane: Plane, seed: int) -> None:
    src, dst = mirror_pairs(seed, plane)
    tp = plane.as_torch()
    same_plane(fit_reflection(_t(src), _t(dst)).plane.as_numpy(), fit_reflection(src, dst).plane)
    sdf = np.asarray(plane.signed_distance(dst))
    same_plane(fit_plane_to_sdf(_t(dst), _t(sdf)).as_numpy(), fit_plane_to_sdf(dst, sdf))
    np.testing.assert_allclose(
        sdf_map(_t(dst[None]), tp).numpy(), sdf_map(dst[None], plane), rtol=1e-12, atol=1e-12
    )
    np.testing.assert_allclose(reflect(_t(dst), tp).numpy(), reflect(dst, plane), atol=1e-12)
    a, b = align_similarity(_t(src), _t(dst)), align_similarity(src, dst)
    np.testing.assert_allclose(a.rotation.numpy(), b.rotation, atol=1e-9)


@settings(max_examples=4, deadline=None)
@given(planes(), seeds())
def test_torch_gradients_match_finite_differences(plane: Plane, seed: int) -> None:
    src, dst = mirror_pairs(seed, plane, 12)
    sdf = np.asarray(plane.signed_distance(dst)) + 0.01 * np.cos(np.arange(12))

    def reflection_fit(s: Any, t: Any) -> Any:
        p = fit_reflection(s, t).plane.canonical(reference=_t(np.asarray(plane.normal)))
        return torch.cat([p.normal, p.offset[None]])

    def sdf_fit(p: Any, s: Any) -> Any:
        f = fit_plane_to_sdf(p, s)
        return torch.cat([f.normal, f.offset[None]])

    assert torch.autograd.gradcheck(reflection_fit, (_t(src, True), _t(dst, True)))
    assert torch.autograd.gradcheck(sdf_fit, (_t(dst, True), _t(sdf, True)))
    pm = _t(dst[None], True)
    assert torch.autograd.gradcheck(lambda x: sdf_map(x, plane.as_torch()), (pm,))
    assert torch.autograd.gradcheck(lambda x: reflect(x, plane.as_torch()), (pm,))
