"""Tests for symplane.cluster: exact neighbourhoods, DBSCAN, centres, symmetry groups.

The grid DBSCAN is checked label for label against the pair-list algorithm it replaced
(``support/reference_cluster.py``).
"""

from __future__ import annotations

import math
import re
import time
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.cluster import DBSCAN
from support.reference_cluster import reference_dbscan

import symplane as sp
import symplane.cluster._cluster as cluster_module
import symplane.cluster._dbscan as grid_dbscan
from symplane import Plane
from symplane.cluster import cluster_planes, complete_dihedral, default_scale, rotation_axes
from symplane.cluster._dbscan import SPLIT as _SPLIT
from symplane.cluster._dbscan import neighbour_pairs as _neighbour_pairs
from symplane.errors import NonFiniteInputError, ShapeError, SymplaneError


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _brute_pairs(n, d, eps_deg, off_tol):
    planes = Plane(n, d)
    ang = np.asarray(planes[:, None].angle_to(planes[None, :]))
    dot = n @ n.T
    off = np.abs(d[:, None] - np.where(dot >= 0, 1.0, -1.0) * d[None, :])
    ok = (ang <= eps_deg) & (off <= off_tol)
    i, j = np.nonzero(np.triu(ok, 1))
    return set(zip(i.tolist(), j.tolist(), strict=True))


def _scene(rng, n_true=4, per=15, n_out=10, noise_deg=0.3, noise_off=0.005):
    true_n = _unit(rng.normal(size=(n_true, 3)))
    true_d = rng.uniform(0.5, 2.0, n_true)
    k = np.repeat(np.arange(n_true), per)
    n = true_n[k] + math.radians(noise_deg) * rng.normal(size=(len(k), 3))
    d = true_d[k] + noise_off * rng.normal(size=len(k))
    n = np.vstack([n, rng.normal(size=(n_out, 3))])
    d = np.concatenate([d, rng.uniform(-3, 3, n_out)])
    s = rng.choice([-1.0, 1.0], len(d))
    return _unit(n) * s[:, None], d * s, true_n, true_d


# ------------------------------------------------------------------ the embedding
@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.5, 40.0), st.floats(0.01, 2.0))
def test_neighbour_pairs_equal_brute_force(seed, eps, off_tol):
    rng = np.random.default_rng(seed)
    # Clumps of planes, many of them near the hemisphere boundary n . u = 0 of the embedding.
    base = _unit(rng.normal(size=(6, 3)))
    base[:3] = _unit(base[:3] - (base[:3] @ _SPLIT)[:, None] * _SPLIT)
    k = rng.integers(0, 6, 80)
    n = _unit(base[k] + math.radians(eps) * rng.normal(size=(80, 3)))
    d = rng.normal(size=6)[k] + off_tol * rng.normal(size=80)
    s = rng.choice([-1.0, 1.0], 80)
    n, d = n * s[:, None], d * s
    i, j, _, _ = _neighbour_pairs(n, d, eps, off_tol)
    got = set(zip(i.tolist(), j.tolist(), strict=True))
    assert len(got) == len(i)  # no duplicates
    assert got == _brute_pairs(n, d, eps, off_tol)


def test_neighbourhood_is_non_strict_and_means_what_it_says():
    # Angles 1.9°, 2.1° and offset gaps 0.049, 0.051 against eps 2° / 0.05.
    a = math.radians
    n = np.array(
        [
            [1.0, 0, 0],
            [math.cos(a(1.9)), math.sin(a(1.9)), 0],
            [math.cos(a(2.1)), math.sin(a(2.1)), 0],
        ]
    )
    got = _neighbour_pairs(n, np.zeros(3), 2.0, 0.05)
    assert set(zip(got[0].tolist(), got[1].tolist(), strict=True)) == {(0, 1), (1, 2)}
    got = _neighbour_pairs(np.tile([0.0, 0, 1], (3, 1)), np.array([0.0, 0.049, -0.051]), 2.0, 0.05)
    assert set(zip(got[0].tolist(), got[1].tolist(), strict=True)) == {(0, 1)}
    assert _brute_pairs(np.tile([0.0, 0, 1], (2, 1)), np.array([0.0, 0.5]), 2.0, 0.5) == {(0, 1)}


def test_offset_eps_inf_ignores_offsets():
    n = np.tile([0.0, 0, 1], (4, 1))
    res = cluster_planes(Plane(n, [0.0, 10.0, -50.0, 3.0]), offset_eps=math.inf, min_samples=4)
    assert len(res) == 1
    assert res.noise.size == 0


# ------------------------------------------------------------------ DBSCAN
def _combined_metric(eps, off_tol):
    def metric(u, v):
        dot = float(u[:3] @ v[:3])
        ang = math.degrees(math.atan2(np.linalg.norm(np.cross(u[:3], v[:3])), abs(dot)))
        off = abs(u[3] - math.copysign(1.0, dot) * v[3])
        return max(ang / eps, off / off_tol)

    return metric


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 6))
def test_matches_sklearn_dbscan_with_callable_metric(seed, min_samples):
    rng = np.random.default_rng(seed)
    n, d, _, _ = _scene(rng, per=8, n_out=8)
    res = cluster_planes(
        Plane(n, d), angle_eps_deg=2.0, offset_eps=0.05, min_samples=min_samples, scale=1.0
    )
    ref = DBSCAN(
        eps=1.0, min_samples=min_samples, metric=_combined_metric(2.0, 0.05), algorithm="brute"
    )
    ref.fit(np.column_stack([n, d]))
    assert set(np.nonzero(ref.labels_ < 0)[0]) == set(res.noise.tolist())
    core = ref.core_sample_indices_
    # Same partition of the core points.
    pairs_ref = ref.labels_[core][:, None] == ref.labels_[core][None, :]
    pairs_got = res.labels[core][:, None] == res.labels[core][None, :]
    assert np.array_equal(pairs_ref, pairs_got)


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_graph_and_sklearn_algorithms_agree(seed):
    rng = np.random.default_rng(seed)
    n, d, _, _ = _scene(rng)
    w = rng.uniform(0.2, 2.0, len(d))
    a = cluster_planes(Plane(n, d), min_samples=4, weights=w)
    b = cluster_planes(Plane(n, d), min_samples=4, weights=w, algorithm="sklearn")
    assert np.array_equal(a.labels, b.labels)
    assert [c.support for c in a] == pytest.approx([c.support for c in b])


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_invariant_to_order_and_sign_flips(seed):
    rng = np.random.default_rng(seed)
    n, d, _, _ = _scene(rng)
    base = cluster_planes(Plane(n, d), min_samples=4)
    perm = rng.permutation(len(d))
    s = rng.choice([-1.0, 1.0], len(d))
    other = cluster_planes(Plane(n[perm] * s[perm, None], d[perm] * s[perm]), min_samples=4)
    assert len(base) == len(other)
    assert other.scale == pytest.approx(base.scale)
    assert set(perm[other.noise].tolist()) == set(base.noise.tolist())
    for c1, c2 in zip(base, other, strict=True):
        assert set(perm[c2.members].tolist()) == set(c1.members.tolist())
        assert c1.support == c2.support
        assert float(c1.plane.angle_to(c2.plane)) < 1e-9
        assert np.allclose(c1.plane.normal, c2.plane.normal, atol=1e-9)
        assert float(c1.plane.offset) == pytest.approx(float(c2.plane.offset), abs=1e-12)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(40, 80))
def test_centre_closer_than_average_member(seed, size):
    # With n >= 40 samples the median's error is ~1/sqrt(n) of a member's: a failure would need
    # a > 4 sigma event, so this is a property, not a coin toss.
    rng = np.random.default_rng(seed)
    true = Plane(_unit(rng.normal(size=3)), rng.uniform(-2, 2))
    n = _unit(np.asarray(true.normal) + math.radians(0.5) * rng.normal(size=(size, 3)))
    d = float(true.offset) + 0.01 * rng.normal(size=size)
    s = rng.choice([-1.0, 1.0], size)
    res = cluster_planes(
        Plane(n * s[:, None], d * s), angle_eps_deg=10.0, offset_eps=1.0, min_samples=2, scale=1.0
    )
    assert len(res) == 1
    assert len(res[0].members) == size
    centre = res[0].plane
    members = Plane(n, d)
    assert float(centre.angle_to(true)) < float(np.mean(members.angle_to(true)))
    assert float(centre.offset_difference(true)) < float(np.mean(members.offset_difference(true)))


def test_recovers_true_planes_and_reports_noise():
    rng = np.random.default_rng(3)
    n, d, true_n, true_d = _scene(rng, n_true=3, per=30, n_out=5)
    res = cluster_planes(Plane(n, d), angle_eps_deg=2.0, offset_eps=0.05, min_samples=5, scale=1.0)
    assert len(res) == 3
    assert [c.support for c in res] == [30.0, 30.0, 30.0]
    truth = Plane(true_n, true_d)
    for c in res:
        assert float(np.min(c.plane.angle_to(truth))) < 0.3
        # canonical sign: largest component positive
        assert c.plane.normal[np.argmax(np.abs(c.plane.normal))] > 0
    assert set(res.noise.tolist()) == set(range(90, 95))
    assert np.all(res.labels[res.noise] == -1)
    assert res.planes.shape == (3,)
    covered = np.sort(np.concatenate([*(c.members for c in res), res.noise]))
    assert np.array_equal(covered, np.arange(95))


def test_weights_and_support_order():
    n = np.tile([0.0, 0, 1], (5, 1))
    d = np.array([0.0, 0.0, 0.0, 5.0, 5.0])
    res = cluster_planes(Plane(n, d), min_samples=2, weights=[1, 1, 1, 4, 4], scale=1.0)
    assert [c.support for c in res] == [8.0, 3.0]
    assert res[0].members.tolist() == [3, 4]
    # A heavy single candidate is a cluster on its own with min_samples=2.
    res = cluster_planes(Plane(n[:1], d[:1]), min_samples=2, weights=[2.0])
    assert len(res) == 1
    assert res[0].support == 2.0


def test_torch_input_matches_numpy():
    torch = pytest.importorskip("torch")
    rng = np.random.default_rng(0)
    n, d, _, _ = _scene(rng)
    a = cluster_planes(Plane(n, d), min_samples=4)
    b = cluster_planes(Plane(torch.as_tensor(n), torch.as_tensor(d)), min_samples=4)
    assert np.array_equal(a.labels, b.labels)


def test_empty_and_bad_input():
    res = cluster_planes(Plane.stack([]))
    assert res == []
    assert res.labels.shape == (0,)
    assert res.noise.shape == (0,)
    assert cluster_planes(np.zeros((0, 4))) == []
    p = Plane(np.eye(3), np.zeros(3))
    with pytest.raises(ValueError, match="angle_eps_deg"):
        cluster_planes(p, angle_eps_deg=-1.0)
    with pytest.raises(ValueError, match="angle_eps_deg"):
        cluster_planes(p, angle_eps_deg=90.0)
    with pytest.raises(ValueError, match="offset_eps"):
        cluster_planes(p, offset_eps=0.0)
    with pytest.raises(ValueError, match="scale"):
        cluster_planes(p, scale=-1.0)
    with pytest.raises(ValueError, match="min_samples"):
        cluster_planes(p, min_samples=0)
    with pytest.raises(ShapeError, match="weights"):
        cluster_planes(p, weights=[1.0, 2.0])
    with pytest.raises(ValueError, match="weights"):
        cluster_planes(p, weights=[1.0, -2.0, 1.0])
    with pytest.raises(NonFiniteInputError, match="planes"):
        cluster_planes(np.array([[0.0, 0, 1, np.nan]]))
    with pytest.raises(ShapeError, match="planes"):
        cluster_planes(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="algorithm"):
        cluster_planes(p, algorithm="fast")  # type: ignore[arg-type]


def test_default_scale():
    assert default_scale([1.0, -3.0, 2.0, 10.0]) == 2.5
    assert default_scale([0.0, 0.0, 0.0, 4.0]) == 1.0  # median 0 -> mean |d|
    assert default_scale([]) == 1.0
    assert default_scale([0.0]) == 1.0
    res = cluster_planes(Plane(np.tile([0.0, 0, 1], (3, 1)), [2.0, -2.0, 2.0]), min_samples=2)
    assert res.scale == 2.0


# ------------------------------------------------------------------ grid DBSCAN vs the reference
def _rotate(n, axis, deg):
    """Rodrigues rotation of the unit vector ``n`` about the unit ``axis`` by ``deg`` degrees."""
    a = math.radians(deg)
    return n * math.cos(a) + np.cross(axis, n) * math.sin(a) + axis * (axis @ n) * (1 - math.cos(a))


@st.composite
def clustering_inputs(draw, min_eps=0.2, max_eps=59.0, at_radii=True):
    """Well-conditioned DBSCAN inputs: clumps, outliers, exact duplicates, random signs, planes
    at exactly the angular/offset radius of others, normals near the hemisphere boundary of the
    embedding and offsets on a dyadic lattice (the offset cells' boundaries)."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    eps = draw(st.floats(min_eps, max_eps))
    tol = draw(st.one_of(st.floats(0.005, 2.0), st.just(math.inf)))
    sizes = draw(st.lists(st.integers(1, 40), max_size=5))
    n_out = draw(st.integers(0 if sizes else 1, 20))  # at least one plane
    spread = draw(st.floats(0.05, 1.5))  # clump spread relative to the radii
    off_unit = 1.0 if math.isinf(tol) else tol
    centres = _unit(rng.normal(size=(len(sizes), 3)))
    if draw(st.booleans()):  # clumps across the hemisphere boundary n . u = 0
        centres = _unit(centres - (centres @ _SPLIT)[:, None] * _SPLIT)
    k = np.repeat(np.arange(len(sizes)), sizes).astype(int)
    n = centres[k] + math.radians(eps) * spread * rng.normal(size=(len(k), 3))
    d = rng.uniform(-2, 2, len(sizes))[k] + off_unit * spread * rng.normal(size=len(k))
    n = _unit(np.vstack([n, rng.normal(size=(n_out, 3))]))
    d = np.concatenate([d, rng.uniform(-3, 3, n_out)])
    for _ in range(draw(st.integers(0, 10)) if at_radii else 0):  # at the radii, up to rounding
        i = int(rng.integers(len(d)))
        axis = _unit(np.cross(n[i], rng.normal(size=3)))
        step = eps * float(rng.choice([1.0, 1.0 - 1e-12, 1.0 + 1e-12]))
        gap = off_unit * float(rng.choice([-1.0, 1.0, 0.0, 1.0 + 1e-12]))
        n = np.vstack([n, _rotate(n[i], axis, step)])
        d = np.append(d, d[i] + gap)
    dup = rng.integers(len(d), size=draw(st.integers(0, 15)))
    n, d = np.vstack([n, n[dup]]), np.concatenate([d, d[dup]])
    if draw(st.booleans()):
        d = np.round(d * 64.0) / 64.0
    s = rng.choice([-1.0, 1.0], len(d))
    planes = Plane(n * s[:, None], d * s)
    kind = draw(st.sampled_from(["none", "integer", "quarter"]))
    w = {
        "none": np.ones(len(d)),
        "integer": rng.integers(0, 4, len(d)).astype(float),
        "quarter": rng.integers(0, 9, len(d)) / 4.0,  # dyadic: sums are exact in any order
    }[kind]
    ms = draw(st.integers(1, 12))
    return np.asarray(planes.normal), np.asarray(planes.offset), w, eps, tol, ms


def _assert_same_as_reference(n, d, w, eps, tol, ms):
    raw, core = grid_dbscan.dbscan(n, d, w, eps, tol, ms)
    ref_raw, ref_core = reference_dbscan(n, d, w, eps, tol, ms)
    assert np.array_equal(core, ref_core)
    # Both number clusters by their smallest core index: equal labels, not just the partition.
    assert np.array_equal(raw, ref_raw)


@settings(max_examples=60, deadline=None)
@given(clustering_inputs())
def test_grid_dbscan_equals_the_reference(args):
    _assert_same_as_reference(*args)


@settings(max_examples=30, deadline=None)
@given(clustering_inputs(), st.integers(1, 3), st.sampled_from([1, 2, 24]))
def test_grid_dbscan_equals_the_reference_in_tiny_chunks(args, size, levels):
    # Tiny chunks, witness tries and node pairs exercise the chunk boundaries, every witness
    # round and every level of the refined witness search (down to its last level).
    names = ("CHUNK", "WITNESS_TRIES", "SMALL_PAIR", "MAX_LEVEL")
    saved = [getattr(grid_dbscan, k) for k in names]
    for k, value in zip(names, (4 * size + 3, (1, size + 1), size, levels), strict=True):
        setattr(grid_dbscan, k, value)
    try:
        _assert_same_as_reference(*args)
    finally:
        for k, value in zip(names, saved, strict=True):
            setattr(grid_dbscan, k, value)


@settings(max_examples=15, deadline=None)
@given(clustering_inputs(min_eps=59.0, max_eps=89.0, at_radii=False))
def test_grid_dbscan_equals_the_reference_at_wide_angles(args):
    # From 60° on (chord c >= 1) the reference can meet a pair through both hemisphere copies
    # and keeps the one it meets first, whose squared chord (4 - |x_i + x_j|^2 instead of
    # |x_i - x_j|^2) may in principle differ in the last bit (never seen in 1,500 examples with
    # planes at the radii): so no planes placed exactly at the radii here.
    _assert_same_as_reference(*args)


def test_grid_dbscan_tiny_radius_huge_offsets_and_overflow():
    rng = np.random.default_rng(5)
    base = _unit(rng.normal(size=(40, 3)))
    # Below c ~ 1e-14 the normal cells are powers of two; near-duplicates straddle the radius.
    n = _unit(np.repeat(base, 4, axis=0) + 1e-15 * rng.normal(size=(160, 3)))
    d = np.repeat(rng.uniform(-1, 1, 40), 4) + 1e-15 * rng.normal(size=160)
    planes = Plane(n, d)
    n, d = np.asarray(planes.normal), np.asarray(planes.offset)
    for eps, tol in ((1e-13, 2e-15), (1e-13, math.inf), (3e-6, 1e-12)):
        _assert_same_as_reference(n, d, np.ones(160), eps, tol, 2)
    # Offsets 1e9 times the radius: power-of-two offset cells stay exact.
    n = _unit(np.repeat(base[:8], 25, axis=0) + 0.01 * rng.normal(size=(200, 3)))
    d = 1e8 + 0.3 * rng.normal(size=200)
    got = _neighbour_pairs(n, d, 2.0, 0.1)
    assert set(zip(got[0].tolist(), got[1].tolist(), strict=True)) == _brute_pairs(n, d, 2.0, 0.1)
    with pytest.raises(ValueError, match="overflow"):
        cluster_planes(Plane(np.eye(3), [1e300, 0.0, 1.0]), offset_eps=1e-10, scale=1e-10)


def test_dense_clusters_just_beyond_the_radius():
    # Two tight clusters (caps of 0.07°) whose normals are 2.15° apart (2° radius), oblique to
    # the grid: their cells face each other without a witness, which the refined search settles
    # without testing the ~size^2 pairs.
    rng = np.random.default_rng(2)
    n0 = _unit(np.array([1.0, 1.0, 1.0]))
    axis = _unit(np.cross(n0, [0.0, 0.0, 1.0]))

    def clump(centre, size):
        tangent = _unit(np.cross(centre, rng.normal(size=(size, 3))))
        radius = math.radians(0.07) * np.sqrt(rng.uniform(size=size))
        return _unit(centre + radius[:, None] * tangent)

    for size in (600, 20_000):
        n = np.vstack([clump(n0, size), clump(_rotate(n0, axis, 2.15), size)])
        d = 0.001 * rng.uniform(-1, 1, 2 * size)
        t0 = time.perf_counter()
        raw, core = grid_dbscan.dbscan(n, d, np.ones(2 * size), 2.0, 0.05, 5)
        assert time.perf_counter() - t0 < 3.0
        assert raw.max() == 1
        assert core.all()
        if size < 1000:
            _assert_same_as_reference(n, d, np.ones(2 * size), 2.0, 0.05, 5)


def test_grid_dbscan_empty_and_single():
    for num in (0, 1):
        n, d = np.tile([0.0, 0.6, 0.8], (num, 1)), np.zeros(num)
        for ms in (1, 2):
            _assert_same_as_reference(n, d, np.ones(num), 2.0, 0.05, ms)
    assert cluster_planes(Plane([0.0, 0.6, 0.8], 1.0), min_samples=1).labels.tolist() == [0]


def _dense(rng, n_clusters, per, n_out, spread_deg=0.5, off_noise=0.02):
    """The dense benchmark scene: tight clusters of candidates plus uniform outliers."""
    true_n = _unit(rng.normal(size=(n_clusters, 3)))
    k = np.repeat(np.arange(n_clusters), per)
    n = _unit(np.vstack([true_n[k] + math.radians(spread_deg) * rng.normal(size=(len(k), 3)),
                         rng.normal(size=(n_out, 3))]))  # fmt: skip
    d = np.concatenate([rng.uniform(-3, 3, n_clusters)[k] + off_noise * rng.normal(size=len(k)),
                        rng.uniform(-3, 3, n_out)])  # fmt: skip
    s = rng.choice([-1.0, 1.0], len(d))
    planes = Plane(n * s[:, None], d * s)
    return np.asarray(planes.normal), np.asarray(planes.offset)


@pytest.mark.parametrize("min_samples", [3, 10, 60])
def test_dense_scene_scaled_down_equals_the_reference(min_samples):
    # 3 x 1,000 + 300: the reference lists ~1.5 million pairs; the 20,000 case is below.
    n, d = _dense(np.random.default_rng(min_samples), 3, 1000, 300)
    _assert_same_as_reference(n, d, np.ones(len(d)), 2.0, 0.15, min_samples)


def test_dense_20k_scene_is_fast_deterministic_and_exact_on_a_sample():
    n, d = _dense(np.random.default_rng(0), 3, 6000, 2000)
    kw = {"angle_eps_deg": 2.0, "offset_eps": 0.05, "min_samples": 10, "scale": 3.0}
    t0 = time.perf_counter()
    res = cluster_planes(Plane(n, d), **kw)
    assert time.perf_counter() - t0 < 8.0  # the pair-list algorithm took ~30 s here
    assert len(res) == 3
    assert all(6000.0 <= c.support <= 6010.0 for c in res)  # a few outliers may join
    again = cluster_planes(Plane(n, d), **kw)
    assert res.labels.tobytes() == again.labels.tobytes()
    assert res.planes.equation.tobytes() == again.planes.equation.tobytes()
    # Brute force on a sample: neighbourhood sizes decide the core points, and each non-core
    # point has the label of its nearest core neighbour (or none).
    raw, core = grid_dbscan.dbscan(n, d, np.ones(len(d)), 2.0, 0.15, 10)
    sample = np.random.default_rng(1).choice(len(d), 150, replace=False)
    sample = np.union1d(sample, np.nonzero(~core)[0][:150])
    ang = np.asarray(Plane(n[sample], d[sample])[:, None].angle_to(Plane(n, d)[None, :]))
    al = np.where(n[sample] @ n.T >= 0, 1.0, -1.0)
    off = np.abs(d[sample][:, None] - al * d[None, :])
    # Away from the radii the exact chord test and the angle agree; skip rows that touch them.
    clear = ~((np.abs(ang - 2.0) < 1e-9) | (np.abs(off - 0.15) < 1e-12)).any(axis=1)
    nb = (ang <= 2.0) & (off <= 0.15)
    assert np.array_equal((nb.sum(axis=1) >= 10)[clear], core[sample][clear])
    ratio = np.where(nb & core[None, :], np.maximum(ang / 2.0, off / 0.15), np.inf)
    best = np.argmin(ratio, axis=1)
    want = np.where(np.isfinite(ratio.min(axis=1)), raw[best], -1)
    nc = clear & ~core[sample]
    assert np.array_equal(want[nc], raw[sample][nc])


@settings(max_examples=15, deadline=None)
@given(clustering_inputs())
def test_cluster_planes_outputs_equal_those_on_reference_labels(args):
    # The whole result (centres, members, order) follows from the raw labels: with the
    # reference's labels patched in, it is identical byte for byte.
    n, d, w, eps, tol, ms = args
    kw = {"angle_eps_deg": eps, "offset_eps": tol, "min_samples": ms, "scale": 1.0, "weights": w}
    got = cluster_planes(Plane(n, d), **kw)
    saved = cluster_module.dbscan
    cluster_module.dbscan = lambda n, d, w, *, algorithm, **kw: reference_dbscan(n, d, w, **kw)
    try:
        ref = cluster_planes(Plane(n, d), **kw)
    finally:
        cluster_module.dbscan = saved
    assert got.labels.tobytes() == ref.labels.tobytes()
    assert got.noise.tobytes() == ref.noise.tobytes()
    assert got.planes.equation.tobytes() == ref.planes.equation.tobytes()
    for a, b in zip(got, ref, strict=True):
        assert a.members.tobytes() == b.members.tobytes()
        assert a.support == b.support


# ------------------------------------------------------------------ symmetry groups
def _fan(angles_deg, point=(0.0, 0.0, 0.0), axis_rot=None):
    a = np.radians(np.asarray(angles_deg, dtype=float))
    n = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)
    if axis_rot is not None:
        n = n @ axis_rot.T
    point = np.asarray(point)
    return Plane(n, -(n @ point))


def _random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q * np.linalg.det(q)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([3, 4, 5, 6, 8, 12]))
def test_complete_dihedral_recovers_the_full_group(seed, k):
    rng = np.random.default_rng(seed)
    rot = _random_rotation(rng)
    point = rng.uniform(-2, 2, 3)
    phase = rng.uniform(0, 180)
    slots = np.sort(rng.choice(k, size=max(3, k - 3), replace=False)) if k > 3 else np.arange(3)
    if (
        len(set(np.diff(np.r_[slots, slots[0] + k]))) == 1
        and k % len(slots) == 0
        and len(slots) < k
    ):
        slots = np.r_[slots[:-1], (slots[-1] + 1) % k]  # avoid a subgroup lattice of lower order
    slots = np.unique(slots)
    found = _fan(phase + 180.0 / k * slots + rng.normal(0, 0.05, len(slots)), point, rot)
    res = complete_dihedral(found, angle_tol_deg=1.0, distance_tol=0.05)
    full = _fan(phase + 180.0 / k * np.arange(k), point, rot)
    g = res.groups[0]
    assert g.order == k
    assert len(res.added) == k - len(slots)
    assert res.planes.shape == (len(slots) + k - len(slots),)
    # Every ideal plane of the group is close to a true mirror plane, and so is every added one.
    for planes in (g.planes, res.added):
        ang = np.asarray(planes[:, None].angle_to(full[None, :])).min(axis=1)
        assert np.all(ang < 0.2)
        assert np.all(np.abs(planes.signed_distance(point[None, :]).reshape(-1)) < 1e-6 + 0.05)
    assert abs(abs(float(g.axis_direction @ rot[:, 2])) - 1.0) < 1e-4
    assert np.linalg.norm(np.cross(g.axis_point - point, rot[:, 2])) < 1e-6


def test_complete_dihedral_worked_octagon_and_no_group():
    res = complete_dihedral(_fan([0.0, 22.5, 45.0, 90.0, 112.5]))
    g = res.groups[0]
    assert g.order == 8
    assert g.members.tolist() == [0, 1, 2, 3, 4]
    added = np.degrees(np.arctan2(res.added.normal[:, 1], res.added.normal[:, 0])) % 180.0
    assert np.allclose(np.sort(added), [67.5, 135.0, 157.5])
    # Planes not sharing a line: nothing to complete.
    none = complete_dihedral(Plane(np.eye(3), [0.0, 1.0, 2.0]))
    assert none.groups == []
    assert len(none.added) == 0
    assert none.planes.shape == (3,)
    # A complete group needs nothing.
    full = complete_dihedral(_fan([0.0, 60.0, 120.0]))
    assert full.groups[0].order == 3
    assert len(full.added) == 0
    with pytest.raises(ValueError, match="angle_tol_deg"):
        complete_dihedral(_fan([0.0, 60.0]), angle_tol_deg=0.0)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_rotation_axes_equal_composed_reflections(seed):
    rng = np.random.default_rng(seed)
    planes = Plane(_unit(rng.normal(size=(4, 3))), rng.uniform(-1, 1, 4))
    ax = rotation_axes(planes)
    assert len(ax.angle_deg) == 6
    pts = rng.normal(size=(10, 3))
    mats = ax.matrices()
    for (i, j), m, ang in zip(ax.pairs, mats, ax.angle_deg, strict=True):
        composed = planes[int(j)].reflect(planes[int(i)].reflect(pts))
        assert np.allclose(pts @ m[:3, :3].T + m[:3, 3], composed, atol=1e-9)
        assert ang == pytest.approx(2 * float(planes[int(i)].angle_to(planes[int(j)])))
    # Sign flips of the planes change nothing.
    flipped = rotation_axes(planes.flipped())
    assert np.allclose(flipped.matrices(), mats, atol=1e-12)
    assert np.allclose(flipped.direction, ax.direction)


def test_rotation_axes_parallel_and_empty():
    ax = rotation_axes(Plane(np.tile([0.0, 0, 1], (2, 1)), [0.0, 1.0]))
    assert ax.angle_deg.shape == (0,)
    assert ax.pairs.shape == (0, 2)
    assert ax.matrices().shape == (0, 4, 4)
    assert rotation_axes(Plane.stack([])).point.shape == (0, 3)


N3 = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])


def _raises_naming(name: str, call: Any, cls: type[Exception] = SymplaneError) -> None:
    with pytest.raises(cls) as info:
        call()
    assert re.search(rf"`{re.escape(name)}`", str(info.value)), str(info.value)


@pytest.mark.parametrize("value", [2.5, -1, 1e300])
def test_integer_options_reject_non_integers_and_negatives(value: float) -> None:
    planes = Plane(N3, [0.0, 1.0, 2.0])
    _raises_naming("max_order", lambda: sp.complete_dihedral(planes, max_order=value))  # type: ignore[arg-type]
    _raises_naming("min_samples", lambda: sp.cluster_planes(planes, min_samples=value))  # type: ignore[arg-type]


def test_default_scale_input() -> None:
    _raises_naming("offsets", lambda: default_scale({"a": 1}))
    _raises_naming("offsets", lambda: default_scale([1.0, math.inf]))
    assert default_scale([1.0, -2.0, 3.0]) == 2.0
