"""Sign rules for SDF targets: the camera orientation and the sign-invariant loss.

A plane (n, d) and its flip (-n, -d) are the same plane; a target must not depend on which of
the two an annotation stored. Properties: under ``orientation="camera"`` flipping any GT plane
leaves the targets unchanged; with ``sign_invariant=True`` flipping any target map leaves the
assignment and the loss unchanged. Extraction follows Eq. 9 (threshold, unweighted fit).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from symplane import Plane, fit_plane_to_sdf, sdf_map, sdf_targets
from symplane.errors import InvalidArgumentError

torch = pytest.importorskip("torch")
from support.strategies import planes, rotations  # noqa: E402

from symplane.torch import (  # noqa: E402
    SymmetryCriterion,
    SymmetryMatcher,
    extract_detections,
    extract_planes,
)


def _scene(seed: int, m: int) -> tuple[np.ndarray, np.ndarray, Plane]:
    rng = np.random.default_rng(seed)
    gt = rng.normal(size=(6, 7, 3)) + np.array([0.0, 0.0, 4.0])  # in front of the camera
    normals = rng.normal(size=(m, 3))
    gt_planes = Plane(normals, rng.normal(size=m))
    return gt, rng.normal(size=3), gt_planes


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 4), rotations(), st.floats(0.3, 3.0), st.data())
def test_camera_orientation_makes_targets_independent_of_stored_signs(seed, m, rot, s, data):
    gt, shift, gt_planes = _scene(seed, m)
    pred = s * gt @ rot.T + shift  # the predicted frame: the camera at `shift`
    flips = np.array(data.draw(st.lists(st.booleans(), min_size=m, max_size=m)))
    sign = np.where(flips, -1.0, 1.0)
    flipped = Plane(gt_planes.normal * sign[:, None], gt_planes.offset * sign)
    a = sdf_targets(pred, gt, gt_planes, camera_center=shift)
    b = sdf_targets(pred, gt, flipped, camera_center=shift)
    np.testing.assert_allclose(a.sdf, b.sdf, rtol=1e-9, atol=1e-9 * s)
    # the camera centre is on the positive side of every oriented plane
    assert np.all(a.planes.signed_distance(shift[None]) >= -1e-9 * s)
    # as_given keeps the stored sign: the flipped planes' maps are negated
    g1 = sdf_targets(pred, gt, gt_planes, orientation="as_given").sdf
    g2 = sdf_targets(pred, gt, flipped, orientation="as_given").sdf
    np.testing.assert_allclose(g2, g1 * sign[:, None, None], rtol=1e-9, atol=1e-9 * s)


@given(planes())
def test_oriented_toward_puts_the_point_on_the_positive_side(plane):
    p = np.array([0.2, -0.4, 0.7])
    for q in (plane, plane.flipped()):
        o = q.oriented_toward(p)
        assert float(o.signed_distance(p)) >= 0.0
        assert o.isclose(plane)  # the same plane


def test_planes_through_the_camera_use_the_tie_direction():
    through = Plane([[-1.0, 0.0, 0.2], [0.0, 0.0, -1.0]], [0.0, 0.0])
    o = through.oriented_toward(np.zeros(3))
    assert o.normal[0, 0] > 0  # normal to the image's right
    assert o.normal[1, 2] > 0  # orthogonal to x: the largest-component rule
    o = Plane([1.0, 0.0, 0.0], -1e-12).oriented_toward(np.zeros(3), atol=1e-9)
    assert o.normal[0] > 0
    with pytest.raises(InvalidArgumentError, match="`atol`"):
        through.oriented_toward(np.zeros(3), atol=-1.0)
    with pytest.raises(InvalidArgumentError, match="`orientation`"):
        sdf_targets(np.ones((2, 2, 3)), np.ones((2, 2, 3)), through, orientation="up")


def test_oriented_toward_on_torch():
    p = Plane(torch.tensor([[0.0, 0.0, 1.0]], dtype=torch.float64), torch.tensor([-2.0]).double())
    o = p.oriented_toward(torch.zeros(3, dtype=torch.float64))
    assert isinstance(o.normal, torch.Tensor)
    assert o.offset.tolist() == [2.0]


def _outputs(rng: np.random.Generator, m: int, h: int = 6, w: int = 5) -> dict:
    return {
        "sdf": torch.from_numpy(rng.normal(size=(1, m, h, w))),
        "conf": torch.from_numpy(1.0 + rng.exponential(size=(1, m, h, w))),
        "logits": torch.from_numpy(rng.normal(size=(1, m))),
    }


@pytest.mark.filterwarnings("ignore:SymmetryMatcher")
@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 4), st.integers(1, 4), st.data())
def test_sign_invariant_assignment_and_loss_ignore_target_signs(seed, m, n, data):
    rng = np.random.default_rng(seed)
    outputs = _outputs(rng, m)
    g = torch.from_numpy(rng.normal(size=(n, 6, 5)))
    valid = torch.from_numpy(rng.uniform(size=(6, 5)) > 0.2)
    valid[0, 0] = True
    flips = data.draw(st.lists(st.booleans(), min_size=n, max_size=n))
    sign = torch.tensor([-1.0 if f else 1.0 for f in flips], dtype=torch.float64)
    crit = SymmetryCriterion(SymmetryMatcher(num_points=None, sign_invariant=True))
    a = crit(outputs, [{"sdf": g, "valid": valid}])
    b = crit(outputs, [{"sdf": g * sign[:, None, None], "valid": valid}])
    ia = crit.matcher(outputs, [{"sdf": g, "valid": valid}])
    ib = crit.matcher(outputs, [{"sdf": g * sign[:, None, None], "valid": valid}])
    assert all(torch.equal(x, y) for x, y in zip(ia[0], ib[0], strict=True))
    for key in ("loss", "loss_sdf", "loss_cls", "l1_sdf"):
        torch.testing.assert_close(a[key], b[key], rtol=1e-12, atol=1e-12)


def test_sign_invariant_loss_is_the_better_sign_and_plain_loss_is_not():
    g = torch.full((1, 4, 4), 0.5, dtype=torch.float64)
    outputs = {
        "sdf": -g[None],
        "conf": torch.ones(1, 1, 4, 4, dtype=torch.float64),
        "logits": torch.zeros(1, 1, dtype=torch.float64),
    }
    target = [{"sdf": g, "valid": torch.ones(4, 4, dtype=torch.bool)}]
    inv = SymmetryCriterion(SymmetryMatcher(num_points=None, sign_invariant=True))(outputs, target)
    plain = SymmetryCriterion(SymmetryMatcher(num_points=None))(outputs, target)
    assert float(inv["l1_sdf"]) == 0.0
    assert float(plain["l1_sdf"]) == pytest.approx(1.0)
    # gradients still flow through the chosen sign
    outputs["sdf"].requires_grad_(True)
    SymmetryCriterion(SymmetryMatcher(num_points=None, sign_invariant=True))(outputs, target)[
        "loss"
    ].backward()
    assert outputs["sdf"].grad is not None


def test_extraction_is_eq9_threshold_and_unweighted_fit():
    rng = np.random.default_rng(3)
    pm = torch.from_numpy(rng.normal(size=(1, 8, 8, 3)))
    truth = Plane(torch.tensor([[0.0, 0.6, 0.8]]).double(), torch.tensor([0.3]).double())
    sdf = sdf_map(pm[0], truth)[None] + torch.from_numpy(rng.normal(0, 0.05, size=(1, 1, 8, 8)))
    conf = torch.from_numpy(1.0 + 4.0 * rng.uniform(size=(1, 1, 8, 8)))
    outputs = {"sdf": sdf, "conf": conf, "logits": torch.ones(1, 1)}
    keep = (conf[0, 0] >= 2.0).reshape(-1)  # the default threshold
    pts = pm[0].reshape(-1, 3)
    want = fit_plane_to_sdf(pts[keep], sdf[0, 0].reshape(-1)[keep])
    got = extract_planes(outputs, pm)[0]
    torch.testing.assert_close(got.normal[0], want.normal, rtol=1e-10, atol=1e-12)
    det = extract_detections(outputs, pm)[0]
    assert int(det.num_pixels[0]) == int(keep.sum())
    weighted = extract_planes(outputs, pm, weighting="confidence")[0]
    w = conf[0, 0].reshape(-1)[keep]
    want_w = fit_plane_to_sdf(pts[keep], sdf[0, 0].reshape(-1)[keep], weights=w)
    torch.testing.assert_close(weighted.normal[0], want_w.normal, rtol=1e-10, atol=1e-12)
    assert not torch.allclose(weighted.normal, got.normal, rtol=0, atol=1e-9)
    with pytest.raises(InvalidArgumentError, match="`weighting`"):
        extract_planes(outputs, pm, weighting="conf")


def test_bad_options_and_confidences_get_typed_errors():
    from symplane import camera, plane_from_reflection

    pm = torch.randn(1, 4, 4, 3, dtype=torch.float64)
    outputs = {
        "sdf": torch.zeros(1, 1, 4, 4),
        "conf": torch.full((1, 1, 4, 4), 3.0),
        "logits": torch.ones(1, 1),
    }
    for kw in ({"min_pixels": -1}, {"min_pixels": 2.5}, {"conf_threshold": float("nan")}):
        with pytest.raises(InvalidArgumentError, match=f"`{next(iter(kw))}`"):
            extract_planes(outputs, pm, **kw)
    target = [{"sdf": torch.zeros(1, 4, 4), "valid": torch.ones(4, 4, dtype=torch.bool)}]
    for bad in (0.0, -1.0, float("nan")):
        conf = outputs["conf"].clone()
        conf[0, 0, 1, 1] = bad
        with pytest.raises(InvalidArgumentError, match=r"outputs\['conf'\] must be positive"):
            SymmetryCriterion(SymmetryMatcher(num_points=None))({**outputs, "conf": conf}, target)
    with pytest.raises(InvalidArgumentError, match="`atol`"):
        plane_from_reflection(np.eye(4), atol=float("nan"))
    with pytest.raises(InvalidArgumentError, match="`width`"):
        camera.flip_intrinsics(np.diag([100.0, 100.0, 1.0]), -5)
