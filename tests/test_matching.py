"""Tests for symplane.matching: Hungarian matching of plane sets."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from symplane import Plane
from symplane.errors import NonFiniteInputError, ShapeError
from symplane.matching import angle_matrix, dense_error_matrix, match_planes


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _brute_best(cost):
    n_p, n_g = cost.shape
    k = min(n_p, n_g)
    best = np.inf
    for rows in itertools.permutations(range(n_p), k):
        for cols in itertools.combinations(range(n_g), k):
            best = min(best, sum(cost[r, c] for r, c in zip(rows, cols, strict=True)))
    return best


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 4), st.integers(0, 4))
def test_optimal_rectangular_and_sign_invariant(seed, n_p, n_g):
    rng = np.random.default_rng(seed)
    pred, gt = _unit(rng.normal(size=(n_p, 3))), _unit(rng.normal(size=(n_g, 3)))
    m = match_planes(pred, gt)
    assert len(m) == min(n_p, n_g)
    assert m.cost_matrix.shape == (n_p, n_g)
    if len(m):
        assert m.cost.sum() == pytest.approx(_brute_best(m.cost_matrix), abs=1e-9)
        assert np.all(np.diff(m.pred_index) > 0)
    s = rng.choice([-1.0, 1.0], n_p)
    flipped = match_planes(pred * s[:, None], gt)
    assert np.allclose(flipped.cost_matrix, m.cost_matrix, atol=1e-12)
    assert flipped.cost.sum() == pytest.approx(m.cost.sum(), abs=1e-9)
    assert set(m.unmatched_pred.tolist()) | set(m.pred_index.tolist()) == set(range(n_p))
    assert set(m.unmatched_gt.tolist()) | set(m.gt_index.tolist()) == set(range(n_g))


def test_worked_example_and_empty():
    x, y = [1.0, 0, 0], [0, 1.0, 0]
    xp = _unit(np.array([1.0, 0.01, 0]))
    m = match_planes([x, xp], [x, y])
    assert m.pred_index.tolist() == [0, 1]
    assert m.gt_index.tolist() == [0, 1]
    assert m.cost == pytest.approx([0.0, 89.427061], abs=1e-5)
    e = match_planes(np.zeros((0, 3)), np.zeros((0, 3)))
    assert len(e) == 0
    assert e.cost_matrix.shape == (0, 0)
    assert match_planes([x], np.zeros((0, 3))).unmatched_pred.tolist() == [0]
    assert np.allclose(angle_matrix([x], [y]), [[90.0]])


def test_small_angles_keep_precision():
    eps = 1e-9
    ang = angle_matrix([[1.0, 0, 0]], [[1.0, eps, 0]])
    assert ang[0, 0] == pytest.approx(np.degrees(eps), rel=1e-6)


def test_dense_cost_and_callable():
    pts = np.random.default_rng(0).normal(size=(200, 3))
    gt = Plane(np.eye(3)[:2], [0.0, 0.0])
    pred = Plane(np.eye(3)[[1, 0]], [0.2, 0.0])
    m = match_planes(pred, gt, cost="dense", points=pts)
    assert m.pred_index.tolist() == [0, 1]
    assert m.gt_index.tolist() == [1, 0]
    assert m.cost[1] == pytest.approx(0.0, abs=1e-12)
    # A plane shifted by 0.2 along its normal: every point moves by 0.4 relative to GT.
    rho = np.abs(pts[:, 1]).max()
    assert m.cost[0] == pytest.approx(0.4 / rho)
    half = dense_error_matrix(pred, gt, pts, rho="max_displacement")
    assert np.allclose(half, m.cost_matrix / 2)
    m2 = match_planes(pred, gt, cost=lambda a, b: np.asarray(a.angle_to(b[:, None])).T)
    assert m2.gt_index.tolist() == [1, 0]


def test_bad_input():
    with pytest.raises(ShapeError, match="pred"):
        match_planes(np.zeros((2, 2)), [[1.0, 0, 0]])
    with pytest.raises(NonFiniteInputError, match="gt"):
        match_planes([[1.0, 0, 0]], [[np.nan, 0, 0]])
    with pytest.raises(ValueError, match="points"):
        match_planes(Plane([1.0, 0, 0], 0.0), Plane([1.0, 0, 0], 0.0), cost="dense")
    with pytest.raises(ValueError, match="cost"):
        match_planes([[1.0, 0, 0]], [[1.0, 0, 0]], cost="euclid")  # type: ignore[arg-type]
    with pytest.raises(ShapeError, match="callable"):
        match_planes([[1.0, 0, 0]], [[1.0, 0, 0]], cost=lambda a, b: np.zeros((2, 2)))
    with pytest.raises(ValueError, match="rho"):
        dense_error_matrix(
            Plane([1.0, 0, 0], 0.0), Plane([1.0, 0, 0], 0.0), np.ones((2, 3)), rho="max"
        )  # type: ignore[arg-type]


def test_torch_input():
    torch = pytest.importorskip("torch")
    m = match_planes(torch.eye(3), torch.eye(3)[[2, 0]])
    assert isinstance(m.pred_index, np.ndarray)
    assert m.gt_index.tolist() == [1, 0]


def test_plane_sets_are_normalised_like_plane_at_any_scale():
    """The shared plane-set parser pre-scales by the largest component, as ``Plane`` does."""
    from symplane import cluster_planes
    from symplane.metrics import geodesic_distance

    true = np.degrees(np.arccos(1 / np.sqrt(3)))  # (1, 1, 1) against (1, 0, 0): 54.74°
    assert geodesic_distance(np.full((1, 3), 1e200), np.eye(3)[:1]).value == pytest.approx(true)
    assert geodesic_distance(np.full((1, 3), 1e-300), np.eye(3)[:1]).value == pytest.approx(true)
    huge = match_planes(np.array([[1e200, 1e200, 0.0, 0.0]]), np.eye(4)[:1])
    assert float(huge.cost[0]) == pytest.approx(45.0)
    tiny = cluster_planes(np.array([[1e-300, 0.0, 0.0, 1e-300]] * 5), min_samples=2)
    assert tiny.labels.tolist() == [0] * 5
    with pytest.raises(NonFiniteInputError, match="overflows"):
        match_planes(np.array([[1e-300, 0.0, 0.0, 1e10]]), np.eye(4)[:1])
