from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from support.strategies import planes, point_clouds, seeds, similarities

from symplane import Plane, Similarity, align_similarity, random_planes, sdf_map, sdf_targets
from symplane.errors import DegenerateInputError, ShapeError


@given(point_clouds(), similarities())
def test_recovers_exact_similarity(pts, sim):
    rot, t, s = sim
    est = align_similarity(pts, s * pts @ rot.T + t)
    np.testing.assert_allclose(est.rotation, rot, atol=1e-9)
    assert float(est.scale) == pytest.approx(s, rel=1e-10)
    np.testing.assert_allclose(est.translation, t, atol=1e-8 * (1 + s))
    assert np.linalg.det(est.rotation) == pytest.approx(1.0)


@given(point_clouds(), similarities(), planes())
def test_never_returns_a_reflection(pts, sim, plane):
    rot, t, s = sim
    mirrored = plane.reflect(s * pts @ rot.T + t)
    est = align_similarity(pts, mirrored)
    assert np.linalg.det(est.rotation) == pytest.approx(1.0)
    assert float(est.scale) > 0


@given(point_clouds(), similarities(), seeds())
def test_weights_and_inverse(pts, sim, seed):
    rot, t, s = sim
    dst = s * pts @ rot.T + t
    rng = np.random.default_rng(seed)
    noisy = dst.copy()
    bad = rng.uniform(size=len(pts)) < 0.2
    bad[:4] = False  # 4 inliers at least: with fewer, the weighted points can be collinear
    noisy[bad] += rng.normal(size=(int(bad.sum()), 3)) * 10
    est = align_similarity(pts, noisy, weights=(~bad).astype(float))
    if (~bad).sum() >= 4:
        np.testing.assert_allclose(est.apply(pts)[~bad], dst[~bad], atol=1e-7 * (1 + s))
    back = est.inverse().apply(est.apply(pts))
    np.testing.assert_allclose(back, pts, atol=1e-9 * (1 + np.abs(pts).max()))
    homo = np.c_[pts, np.ones(len(pts))] @ est.matrix.T
    np.testing.assert_allclose(homo[:, :3], est.apply(pts), atol=1e-9 * (1 + s))


def test_rigid_mode_and_batches():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(3, 20, 3))
    est = align_similarity(pts, 2.0 * pts, estimate_scale=False)
    np.testing.assert_allclose(est.scale, 1.0)
    est = align_similarity(pts, 2.0 * pts)
    assert est.shape == (3,)
    np.testing.assert_allclose(est.scale, 2.0)


def test_degenerate():
    line = np.outer(np.arange(5.0), [1.0, 0, 0])
    with pytest.raises(DegenerateInputError, match="collinear"):
        align_similarity(line, line + 1)
    with pytest.raises(DegenerateInputError, match="zero spread"):
        align_similarity(np.ones((5, 3)), np.random.default_rng(0).normal(size=(5, 3)))
    with pytest.raises(ShapeError, match="same number of points"):
        align_similarity(np.ones((5, 3)), np.ones((4, 3)))


def test_apply_to_plane_matches_transform():
    sim = Similarity(np.array(2.0), np.eye(3)[[1, 0, 2]] * [1, -1, 1], np.array([1.0, 2, 3]))
    plane = Plane([1.0, 1.0, 0.0], 0.5)
    pts = plane.project(np.random.default_rng(0).normal(size=(10, 3)))
    moved = sim.apply_to_plane(plane)
    np.testing.assert_allclose(moved.signed_distance(sim.apply(pts)), 0.0, atol=1e-12)


def test_sdf_targets_are_self_consistent():
    rng = np.random.default_rng(0)
    gt = rng.normal(size=(2, 6, 7, 3))
    rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    rot *= np.sign(np.linalg.det(rot))
    pred = 0.5 * gt @ rot.T + [1.0, 0.0, -1.0]
    gt_planes = random_planes((2, 3), rng=1)
    valid = rng.uniform(size=(2, 6, 7)) > 0.2
    out = sdf_targets(pred, gt, gt_planes, valid=valid, orientation="as_given")
    assert out.sdf.shape == (2, 3, 6, 7)
    # the distances of the moved planes on the predicted points are the GT distances, scaled
    gt_sdf = sdf_map(gt[:, None], gt_planes)
    np.testing.assert_allclose(
        out.sdf[valid[:, None].repeat(3, 1)], 0.5 * gt_sdf[valid[:, None].repeat(3, 1)], atol=1e-10
    )
    assert np.all(out.sdf[~valid[:, None].repeat(3, 1)] == 0.0)
    np.testing.assert_allclose(out.similarity.scale, 0.5)
    # one shared set of GT planes for a batch of images
    shared = sdf_targets(pred, gt, gt_planes[0], valid=valid)
    assert shared.sdf.shape == (2, 3, 6, 7)
    # the default sign rule: the same maps up to sign, with the camera (origin) on the + side
    oriented = sdf_targets(pred, gt, gt_planes, valid=valid)
    np.testing.assert_allclose(np.abs(oriented.sdf), np.abs(out.sdf), atol=1e-12)
    assert np.all(oriented.planes.offset >= 0.0)


def test_sdf_targets_shape_errors():
    with pytest.raises(ShapeError, match="`gt_points` must have the shape"):
        sdf_targets(np.zeros((4, 4, 3)), np.zeros((4, 5, 3)), random_planes(2, rng=0))
