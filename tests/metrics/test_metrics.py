"""Tests for symplane.metrics: worked examples (design note §6), properties, aggregation."""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from symplane import Plane
from symplane import metrics as M
from symplane.errors import ArgumentTypeError, NonFiniteInputError, ShapeError, SymplaneError
from symplane.metrics import (
    REFLECT3D_THRESHOLDS_DEG,
    dense_symmetry_error,
    evaluate,
    evaluate_batch,
    f_score,
    f_score_counts,
    geodesic_distance,
    summarize,
    table1_markdown,
)

X = np.array([1.0, 0.0, 0.0])
Y = np.array([0.0, 1.0, 0.0])
XP = (X + 0.01 * Y) / np.linalg.norm(X + 0.01 * Y)  # 0.573° from x
A = math.degrees(math.atan(0.01))  # 0.5729...


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q * np.linalg.det(q)


# ------------------------------------------------------------------ worked examples (§6)
def test_duplicates_both_modes():
    pred, gt = [X, XP], [X, Y]
    r3 = geodesic_distance(pred, gt, mode="reflect3d")
    assert r3.exactness == pytest.approx(A / 2, rel=1e-6)
    assert r3.completeness == pytest.approx((90 - A) / 2, rel=1e-6)
    assert r3.value == pytest.approx(22.5, rel=1e-9)
    assert f_score(pred, gt, threshold_deg=5.0, mode="reflect3d") == pytest.approx(2 / 3)
    c = f_score_counts(pred, gt, threshold_deg=5.0)
    assert (c.tp, c.fp, c.fn, c.ignored) == (1, 1, 1, 0)
    assert c.fscore == pytest.approx(0.5)
    assert geodesic_distance(pred, gt).value == pytest.approx(22.5, rel=1e-9)


def test_invisible_gt_both_modes():
    vis = [True, False]
    r3 = geodesic_distance([X], [X, Y], visible=vis, mode="reflect3d")
    assert r3.value == pytest.approx(22.5)
    assert f_score([X], [X, Y], visible=vis, threshold_deg=5.0, mode="reflect3d") == pytest.approx(
        2 / 3
    )
    g = geodesic_distance([X], [X, Y], visible=vis)
    assert (g.exactness, g.completeness, g.value) == (0.0, 0.0, 0.0)
    c = f_score_counts([X], [X, Y], visible=vis, threshold_deg=5.0)
    assert (c.tp, c.fp, c.fn, c.ignored, c.fscore) == (1, 0, 0, 0, 1.0)
    # An accurate prediction of the invisible plane is ignored, not a false positive.
    c = f_score_counts([X, Y], [X, Y], visible=vis, threshold_deg=5.0)
    assert (c.tp, c.fp, c.fn, c.ignored, c.fscore) == (1, 0, 0, 1, 1.0)
    # ... but a wrong prediction matched to an invisible plane is.
    c = f_score_counts([X, [0, 0, 1.0]], [X, Y], visible=vis, threshold_deg=5.0)
    assert (c.tp, c.fp, c.fn, c.ignored) == (1, 1, 0, 0)


def test_empty_image_aggregation_both_modes():
    def recs(mode):
        return [
            evaluate([X], [X], scene="s", image="A", mode=mode, thresholds_deg=[5.0]),
            evaluate(np.zeros((0, 3)), [X], scene="s", image="B", mode=mode, thresholds_deg=[5.0]),
        ]

    r3 = summarize(recs("reflect3d"))
    assert r3.overall.fscore[0] == pytest.approx(0.5)
    assert r3.overall.geodesic.value == 0.0
    assert r3.overall.n_both == 1
    ar = summarize(recs("archsym"))
    assert ar.overall.fscore[0] == pytest.approx(0.5)
    assert ar.overall.geodesic.value == 0.0
    b = recs("archsym")[1]
    assert math.isnan(b.geodesic.exactness)
    assert math.isnan(b.geodesic.completeness)
    assert (int(b.tp[0]), int(b.fn[0]), float(b.fscore[0])) == (0, 1, 0.0)


@pytest.mark.parametrize("k", [1, 2, 3, 5])
@pytest.mark.parametrize("mode", ["archsym", "reflect3d"])
def test_one_prediction_k_gt(k, mode):
    gt = np.eye(3)[:k] if k <= 3 else _unit(np.vstack([np.eye(3), [[1, 1, 0], [1, -1, 0]]]))[:k]
    c = f_score_counts(gt[:1], gt, threshold_deg=5.0, mode=mode)
    assert c.fscore == pytest.approx(2 / (k + 1))
    assert c.fn == k - 1


def test_empty_set_rules():
    none = np.zeros((0, 3))
    # Nothing predicted, nothing to find.
    assert f_score(none, none, threshold_deg=5.0) == 1.0
    assert math.isnan(f_score(none, none, threshold_deg=5.0, empty_fscore=math.nan))
    assert f_score(none, [X], visible=[False], threshold_deg=5.0) == 1.0
    assert f_score(none, none, threshold_deg=5.0, mode="reflect3d") == 0.0
    # Predictions without GT.
    c = f_score_counts([X, Y], none, threshold_deg=5.0)
    assert (c.tp, c.fp, c.fn, c.fscore) == (0, 2, 0, 0.0)
    g = geodesic_distance([X], none)
    assert math.isnan(g.exactness)
    assert math.isnan(g.value)
    # GT all invisible: completeness undefined, exactness defined.
    g = geodesic_distance([X], [Y], visible=[False])
    assert g.exactness == pytest.approx(90.0)
    assert math.isnan(g.completeness)
    assert math.isnan(g.value)
    # Dataset without any image having both: archsym NaN, reflect3d 0 (its code's rule).
    recs = [evaluate(none, [X], mode=m, thresholds_deg=[5.0]) for m in ("archsym", "reflect3d")]
    assert math.isnan(summarize([recs[0]]).overall.geodesic.value)
    assert summarize([recs[1]]).overall.geodesic.value == 0.0
    empty = summarize([])
    assert empty.scenes == ()
    assert empty.overall.n_images == 0


def test_strictness():
    p = [[math.cos(math.radians(5.0)), math.sin(math.radians(5.0)), 0.0]]
    ang = geodesic_distance(p, [X]).value
    assert ang == pytest.approx(5.0, abs=1e-12)
    t = ang  # exactly the computed angle
    assert f_score(p, [X], threshold_deg=t) == 0.0
    assert f_score(p, [X], threshold_deg=t, strict=False) == 1.0
    assert f_score(p, [X], threshold_deg=t + 1e-9, mode="reflect3d") == 1.0


def test_dense_scale_worked_example():
    z = np.linspace(-1, 1, 21)
    pts = np.stack([np.zeros_like(z), np.zeros_like(z), z], axis=1)
    gt, pred = Plane([0, 0, 1.0], 0.0), Plane([0, 0, 1.0], -0.1)
    e = dense_symmetry_error(pred, gt, pts, rho="max_distance")
    assert e.value == pytest.approx(0.2)
    e2 = dense_symmetry_error(pred, gt, pts, rho="max_displacement")
    assert e2.value == pytest.approx(0.1)
    flipped = dense_symmetry_error(pred.flipped(), gt.flipped(), pts, rho="max_distance")
    assert flipped.value == pytest.approx(0.2)
    assert math.isnan(dense_symmetry_error(pred, gt, np.zeros((0, 3)), rho="max_distance").value)
    with pytest.raises(ValueError, match="rho"):
        dense_symmetry_error(pred, gt, pts, rho="symmetrynet")  # type: ignore[arg-type]


def test_upper_median_and_tables():
    recs = [
        evaluate(
            [[math.cos(math.radians(a)), math.sin(math.radians(a)), 0]],
            [X],
            scene="s",
            thresholds_deg=[5.0],
        )
        for a in (1.0, 2.0, 3.0, 10.0)
    ]
    assert summarize(recs).overall.geodesic.value == pytest.approx(2.5)
    assert summarize(recs, median="upper").overall.geodesic.value == pytest.approx(3.0)
    more = [*recs, evaluate([X], [X], scene="t", thresholds_deg=[5.0])]
    s = summarize(more)
    assert [r.name for r in s.scenes] == ["s", "t"]
    # Overall = mean over scenes, not over images.
    assert s.overall.geodesic.value == pytest.approx((2.5 + 0.0) / 2)
    assert s.overall.fscore[0] == pytest.approx((0.75 + 1.0) / 2)
    md = s.per_scene_markdown().splitlines()
    assert md[0].startswith("| Scene | Images |")
    assert len(md) == 5
    assert "**overall**" in md[-1]
    csv = s.to_csv().splitlines()
    assert csv[0].split(",")[-1] == "f@5"
    assert csv[-1].startswith("overall,5,5,")
    assert float(csv[1].split(",")[3]) == pytest.approx(2.5)
    t1 = table1_markdown({"ours": s, "base": summarize(recs)}).splitlines()
    assert len(t1) == 4
    assert t1[2].startswith("| ours | 1.25 |")
    with pytest.raises(ValueError, match="mix"):
        summarize([recs[0], evaluate([X], [X], mode="reflect3d")])
    with pytest.raises(ValueError, match="median"):
        summarize(recs, median="lower")


def test_dense_columns_in_summary():
    pts = np.random.default_rng(0).normal(size=(50, 3))
    rec = evaluate(
        Plane([1.0, 0, 0], 0.0), Plane([1.0, 0, 0], 0.0), points=pts, thresholds_deg=[5.0]
    )
    s = summarize([rec])
    assert s.overall.dense is not None
    assert s.overall.dense.value == pytest.approx(0.0, abs=1e-12)
    assert "Dense" in s.to_markdown()
    assert "dense_exactness" in s.to_csv()


def test_default_thresholds():
    assert evaluate([X], [X], mode="reflect3d").thresholds_deg == REFLECT3D_THRESHOLDS_DEG
    assert len(REFLECT3D_THRESHOLDS_DEG) == 14


# ------------------------------------------------------------------ properties
def _well_separated(rng, k, min_sep=25.0):
    for _ in range(1000):
        g = _unit(rng.normal(size=(k, 3)))
        ang = np.degrees(np.arccos(np.clip(np.abs(g @ g.T), 0, 1)))
        if k == 1 or ang[np.triu_indices(k, 1)].min() > min_sep:
            return g
    raise RuntimeError("no separated set")


def _perturb(rng, n, deg):
    return _unit(n + math.radians(deg) * rng.normal(size=n.shape) / math.sqrt(3))


@settings(max_examples=50, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.integers(1, 5),
    st.integers(0, 6),
    st.sampled_from(["archsym", "reflect3d"]),
)
def test_invariant_to_signs_permutations_and_rigid_motions(seed, n_g, n_p, mode):
    rng = np.random.default_rng(seed)
    gt = Plane(_unit(rng.normal(size=(n_g, 3))), rng.uniform(-1, 1, n_g))
    pred = Plane(_unit(rng.normal(size=(n_p, 3))), rng.uniform(-1, 1, n_p))
    vis = rng.random(n_g) < 0.7
    pts = rng.normal(size=(64, 3))
    base = evaluate(pred, gt, visible=vis, points=pts, mode=mode)
    sp, sg = rng.choice([-1.0, 1.0], n_p), rng.choice([-1.0, 1.0], n_g)
    pp, pg = rng.permutation(n_p), rng.permutation(n_g)
    rot, t = _random_rotation(rng), rng.normal(size=3)
    pred2 = Plane(pred.normal[pp] * sp[:, None], pred.offset[pp] * sp).transform(rot, t)
    gt2 = Plane(gt.normal[pg] * sg[:, None], gt.offset[pg] * sg).transform(rot, t)
    other = evaluate(pred2, gt2, visible=vis[pg], points=pts @ rot.T + t, mode=mode)
    for a, b in ((base.geodesic, other.geodesic), (base.dense, other.dense)):
        assert a is not None
        assert b is not None
        for f in ("exactness", "completeness", "value"):
            x, y = getattr(a, f), getattr(b, f)
            assert (math.isnan(x) and math.isnan(y)) or x == pytest.approx(y, rel=1e-7, abs=1e-7)
    # Counts can only differ on exact ties of the assignment; random data has none.
    assert np.array_equal(base.tp, other.tp)
    assert np.array_equal(base.fp, other.fp)
    assert np.allclose(base.fscore, other.fscore)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 6), st.sampled_from(["archsym", "reflect3d"]))
def test_perfect_predictions(seed, k, mode):
    rng = np.random.default_rng(seed)
    gt = Plane(_unit(rng.normal(size=(k, 3))), rng.uniform(-1, 1, k))
    perm = rng.permutation(k)
    s = rng.choice([-1.0, 1.0], k)
    pred = Plane(gt.normal[perm] * s[:, None], gt.offset[perm] * s)
    rec = evaluate(pred, gt, points=rng.normal(size=(32, 3)), mode=mode, thresholds_deg=[0.5, 5.0])
    # reflect3d's arccos of |cos| rounded just below 1 resolves angles only to ~1e-6 degrees.
    assert rec.geodesic.value == pytest.approx(0.0, abs=1e-9 if mode == "archsym" else 1e-5)
    assert rec.dense is not None
    assert rec.dense.value == pytest.approx(0.0, abs=1e-9)
    assert np.all(rec.fscore == 1.0)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 5), st.data())
def test_invisible_accurate_prediction_never_lowers_but_duplicate_does(seed, k, data):
    rng = np.random.default_rng(seed)
    gt = _well_separated(rng, k)
    vis = rng.random(k) < 0.6
    vis[0] = True  # at least one visible plane with a prediction
    inv = np.nonzero(~vis)[0]
    has = rng.random(k) < 0.6
    has[0] = True
    assume(len(inv) > 0)
    target = int(data.draw(st.sampled_from(inv.tolist())))
    has[target] = False  # the invisible plane has no prediction yet
    idx = np.nonzero(has)[0]
    copies = rng.integers(1, 3, len(idx))
    pred = _perturb(rng, np.repeat(gt[idx], copies, axis=0), 1.0)
    kw = {"visible": vis, "threshold_deg": 5.0, "matching": "max_under_threshold"}
    before = f_score(pred, gt, **kw)
    added = np.vstack([pred, _perturb(rng, gt[target : target + 1], 0.5)])
    assert f_score(added, gt, **kw) >= before
    dup = np.vstack([pred, _perturb(rng, gt[:1], 0.5)])  # plane 0 is visible and predicted
    assert f_score(dup, gt, **kw) < before


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["archsym", "reflect3d"]))
def test_batch_equals_per_image(seed, mode):
    rng = np.random.default_rng(seed)
    b, p, g = 7, 5, 3
    pred, gt = rng.normal(size=(b, p, 3)), rng.normal(size=(b, g, 3))
    pm, gm = rng.random((b, p)) < 0.7, rng.random((b, g)) < 0.8
    vis = rng.random((b, g)) < 0.7
    recs = evaluate_batch(
        pred, gt, visible=vis, pred_mask=pm, gt_mask=gm, mode=mode, scenes=["a"] * b
    )
    for k, rec in enumerate(recs):
        ref = evaluate(pred[k][pm[k]], gt[k][gm[k]], visible=vis[k][gm[k]], mode=mode)
        assert np.allclose(rec.fscore, ref.fscore)
        assert np.array_equal(rec.tp, ref.tp)
        assert np.array_equal(rec.ignored, ref.ignored)
        for f in ("exactness", "completeness"):
            x, y = getattr(rec.geodesic, f), getattr(ref.geodesic, f)
            assert (math.isnan(x) and math.isnan(y)) or x == pytest.approx(y, abs=1e-9)
        assert rec.scene == "a"
        assert rec.image == str(k)


def test_torch_input():
    torch = pytest.importorskip("torch")
    a = evaluate(torch.tensor(np.array([X, XP])), torch.tensor(np.array([X, Y])))
    b = evaluate([X, XP], [X, Y])
    assert np.allclose(a.fscore, b.fscore)
    assert a.geodesic == b.geodesic


# ------------------------------------------------------------------ bad input
def test_bad_input():
    with pytest.raises(ValueError, match="threshold_deg"):
        f_score([X], [X], threshold_deg=-1.0)
    with pytest.raises(ValueError, match="threshold_deg"):
        f_score([X], [X], threshold_deg=math.nan)
    with pytest.raises(ValueError, match="thresholds_deg"):
        evaluate([X], [X], thresholds_deg=[1.0, -5.0])
    with pytest.raises(ShapeError, match="visible"):
        geodesic_distance([X], [X, Y], visible=[True])
    with pytest.raises(ShapeError, match="pred"):
        geodesic_distance(np.zeros((2, 5)), [X])
    with pytest.raises(NonFiniteInputError, match="gt"):
        f_score([X], [[np.nan, 0.0, 0.0]], threshold_deg=5.0)
    with pytest.raises(ValueError, match="mode"):
        geodesic_distance([X], [X], mode="nerd")  # type: ignore[arg-type]
    with pytest.raises(ShapeError, match="pred_mask"):
        evaluate_batch(np.ones((2, 3, 3)), np.ones((2, 1, 3)), pred_mask=np.ones((2, 2), bool))
    with pytest.raises(ShapeError, match="same B"):
        evaluate_batch(np.ones((2, 3, 3)), np.ones((3, 1, 3)))
    with pytest.raises(NonFiniteInputError, match="pred"):
        evaluate_batch(np.full((1, 1, 3), np.nan), np.ones((1, 1, 3)))


def test_hungarian_reading_can_lose_a_true_positive_that_the_default_keeps():
    # Regression for a counterexample found by Hypothesis: with the literal "Hungarian on angles,
    # then threshold" reading, adding an accurate prediction of an invisible GT plane lowered F
    # from 0.75 to 0.5; the default matching keeps it at 0.75.
    pred = np.array(
        [
            [0.48804663, -0.74305324, -0.45791088],
            [0.48170878, -0.75699199, -0.4414972],
            [0.66205216, -0.74934915, 0.01275854],
            [-0.0079417, 0.79799508, -0.60261163],
        ]
    )
    gt = np.array(
        [
            [0.48167952, -0.75581573, -0.44353964],
            [0.65651551, -0.75415707, 0.01531335],
            [-0.01254437, 0.79795369, -0.60258821],
            [-0.23838434, 0.00624031, 0.97115085],
            [0.48964665, -0.19855861, 0.84901157],
        ]
    )
    added = np.vstack([pred, [[-0.23865279, 0.00499904, 0.9710921]]])
    kw = {"visible": [True, True, True, False, True], "threshold_deg": 5.0}
    mut = "max_under_threshold"
    assert f_score(pred, gt, matching=mut, **kw) == pytest.approx(0.75)
    assert f_score(added, gt, matching=mut, **kw) == pytest.approx(0.75)
    # the default is the paper's Alg. 2 as written, which this case shows is not monotone
    assert f_score(added, gt, matching="hungarian", **kw) == pytest.approx(0.5)
    assert f_score(added, gt, **kw) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="`matching` must be"):
        f_score(pred, gt, matching="greedy", **kw)


# --------------------------------------------------------------------------- what F hides
def _brute_duplicates(eq, angle_deg, offset):
    """Pairs within the tolerance, by trying both signs of the second plane explicitly."""
    count = 0
    for i in range(len(eq)):
        for j in range(i + 1, len(eq)):
            a, b = eq[i] / np.linalg.norm(eq[i, :3]), eq[j] / np.linalg.norm(eq[j, :3])
            for sgn in (1.0, -1.0):
                c = sgn * b
                ang = math.degrees(math.acos(min(1.0, float(a[:3] @ c[:3]))))
                if ang <= angle_deg + 1e-9 and abs(a[3] - c[3]) <= offset + 1e-12:
                    count += 1
                    break
    return count


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 7), st.integers(0, 5))
def test_precision_and_recall_split_the_f_score(seed, n_p, n_g):
    rng = np.random.default_rng(seed)
    gt = _unit(rng.normal(size=(n_g, 3)))
    # predictions near some GT planes, and random ones
    near = gt[rng.integers(0, max(n_g, 1), n_p)] if n_g else rng.normal(size=(n_p, 3))
    pred = _unit(near + rng.normal(scale=rng.choice([0.01, 0.3]), size=(n_p, 3)))
    vis = rng.random(n_g) < 0.7
    for mode in ("archsym", "reflect3d"):
        rec = evaluate(pred, gt, visible=vis, mode=mode, thresholds_deg=[1.0, 5.0, 15.0])
        p, r, f = rec.precision, rec.recall, rec.fscore
        both = np.isfinite(p) & np.isfinite(r) & (p + r > 0)
        np.testing.assert_allclose(f[both], (2 * p * r / np.where(both, p + r, 1.0))[both])
        assert ((p >= 0) & (p <= 1) | np.isnan(p)).all()
        assert ((r >= 0) & (r <= 1) | np.isnan(r)).all()
        n_ref = int(vis.sum()) if mode == "archsym" else n_g
        assert np.isnan(r).all() == (n_ref == 0)
        if mode == "archsym":
            np.testing.assert_array_equal(rec.tp + rec.fn, np.full(3, n_ref))


def test_precision_recall_worked_examples():
    # duplicates: [x, x'] against [x, y] (design note §6): tp 1, fp 1, fn 1
    rec = evaluate([X, XP], [X, Y], thresholds_deg=[5.0])
    assert rec.precision.tolist() == [0.5]
    assert rec.recall.tolist() == [0.5]
    # invisible GT: the prediction matched to it is ignored, neither right nor wrong
    rec = evaluate([X, Y], [X, Y], visible=[True, False], thresholds_deg=[5.0])
    assert rec.precision.tolist() == [1.0]
    assert rec.recall.tolist() == [1.0]
    # reflect3d: recall is the fraction of GT with a prediction under t (its code's "precision")
    rec = evaluate([X, XP], [X, Y], mode="reflect3d", thresholds_deg=[5.0])
    assert rec.precision.tolist() == [1.0]
    assert rec.recall.tolist() == [0.5]
    # nothing predicted: precision undefined, recall 0
    rec = evaluate(np.zeros((0, 3)), [X], thresholds_deg=[5.0])
    assert math.isnan(rec.precision[0])
    assert rec.recall.tolist() == [0.0]


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 7))
def test_duplicate_count_matches_brute_force(seed, n):
    rng = np.random.default_rng(seed)
    base = _unit(rng.normal(size=(3, 3)))
    normals = base[rng.integers(0, 3, n)] + rng.normal(scale=0.04, size=(n, 3))
    offsets = rng.choice([0.0, 0.3], n) + rng.normal(scale=0.02, size=n)
    signs = rng.choice([-1.0, 1.0], n)
    eq = np.column_stack([normals, offsets]) * signs[:, None]
    gt = np.array([[1.0, 0.0, 0.0, 0.0]])
    for tol in ((5.0, 0.02), (3.0, 0.05), (5.0, math.inf)):
        rec = evaluate(eq, gt, duplicate_tol=tol, thresholds_deg=[5.0])
        assert rec.n_duplicates == _brute_duplicates(eq, *tol)
    # flipping any plane's sign changes nothing
    flip = eq * rng.choice([-1.0, 1.0], n)[:, None]
    a = evaluate(eq, gt, duplicate_tol=(5.0, 0.02), thresholds_deg=[5.0]).n_duplicates
    assert evaluate(flip, gt, duplicate_tol=(5.0, 0.02), thresholds_deg=[5.0]).n_duplicates == a


def test_duplicate_tol_options_and_errors():
    assert evaluate([X], [X]).n_duplicates is None
    # normals only: a finite offset tolerance needs equations, inf does not
    assert evaluate([X, XP], [X], duplicate_tol=(5.0, math.inf)).n_duplicates == 1
    with pytest.raises(ShapeError, match="pred"):
        evaluate([X, XP], [X], duplicate_tol=(5.0, 0.02))
    for bad, match in (((5.0,), "pair"), ((95.0, 0.1), "< 90"), ((5.0, -1.0), "offset"),
                       ("ab", "pair"), ((math.nan, 0.1), "angle_deg")):  # fmt: skip
        with pytest.raises(ValueError, match=match):
            evaluate([X], [X], duplicate_tol=bad)


def test_summary_counts_precision_recall_and_duplicates():
    e = [1.0, 0.0, 0.0, 0.1]
    recs = [
        # scene a: 3 predictions (two duplicates of x), GT x (visible) and y (invisible)
        evaluate([e, e, [0, 0, 1.0, 0]], [e, [0, 1.0, 0, 0]], visible=[True, False],
                 scene="a", thresholds_deg=[5.0], duplicate_tol=(5.0, 0.02)),
        evaluate(np.zeros((0, 4)), [e], scene="a", thresholds_deg=[5.0],
                 duplicate_tol=(5.0, 0.02)),
        # scene b: perfect
        evaluate([e], [e], scene="b", thresholds_deg=[5.0], duplicate_tol=(5.0, 0.02)),
    ]  # fmt: skip
    s = summarize(recs)
    a, _b = s.scenes
    assert (a.planes_per_image, a.gt_per_image, a.visible_gt_per_image) == (1.5, 1.5, 1.0)
    assert a.duplicates_per_image == 0.5
    assert a.precision.tolist() == [1 / 3]  # the empty image has no precision
    assert a.recall.tolist() == [0.5]  # recall 1, then 0
    o = s.overall
    assert o.planes_per_image == (1.5 + 1.0) / 2
    assert o.duplicates_per_image == 0.25
    np.testing.assert_allclose(o.precision, [(1 / 3 + 1) / 2])
    np.testing.assert_allclose(o.recall, [(0.5 + 1) / 2])
    # without a duplicate count the field is None
    assert summarize([evaluate([X], [X])]).overall.duplicates_per_image is None
    # reflect3d pools images
    r3 = summarize([evaluate([X, Y], [X], mode="reflect3d"), evaluate([X], [X], mode="reflect3d")])
    assert r3.overall.planes_per_image == 1.5


N3 = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])


def _raises_naming(name: str, call: Any, cls: type[Exception] = SymplaneError) -> None:
    with pytest.raises(cls) as info:
        call()
    assert re.search(rf"`{re.escape(name)}`", str(info.value)), str(info.value)


# ------------------------------------------------------------------------ report helpers
@pytest.mark.parametrize("bad", [None, "abc", {"a": 1}, [None]], ids=repr)
def test_report_helpers_check_types(bad: Any) -> None:
    s = M.summarize([M.evaluate(N3, N3)])
    _raises_naming("records", lambda: M.summarize(bad), ArgumentTypeError)
    _raises_naming("summaries", lambda: M.table1_markdown(bad), ArgumentTypeError)
    with pytest.raises(ArgumentTypeError, match="`method`"):
        s.to_markdown(1)  # type: ignore[arg-type]
    with pytest.raises(ArgumentTypeError, match="`scenes`"):
        M.evaluate_batch(N3[None], N3[None], scenes=3)  # type: ignore[arg-type]
