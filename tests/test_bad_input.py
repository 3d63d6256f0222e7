"""Every public core function rejects bad input with a typed error naming the argument."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from support.strategies import planes, point_clouds, seeds, similarities

import symplane as sp
from symplane.errors import DegenerateInputError, NonFiniteInputError, ShapeError

rng = np.random.default_rng(0)
P = rng.normal(size=(12, 3))
Q = P * [-1.0, 1.0, 1.0] + 0.01 * rng.normal(size=(12, 3))
S = rng.normal(size=12)
PLANE = sp.Plane([1.0, 0.0, 0.0], 0.0)


def _nan(x):
    y = np.array(x, dtype=float)
    y.flat[1] = np.nan
    return y


CALLS = {
    "fit_plane": lambda a: sp.fit_plane(a["p"], weights=a["w"]),
    "fit_reflection": lambda a: sp.fit_reflection(a["p"], a["q"], weights=a["w"]),
    "fit_reflection_ransac": lambda a: sp.fit_reflection_ransac(a["p"], a["q"], threshold=0.1),
    "fit_plane_to_sdf": lambda a: sp.fit_plane_to_sdf(a["p"], a["s"], weights=a["w"]),
    "align_similarity": lambda a: sp.align_similarity(a["p"], a["q"], weights=a["w"]),
}
GOOD = {"p": P, "q": Q, "s": S, "w": None}


@pytest.mark.parametrize("func", sorted(CALLS))
def test_good_input_works(func):
    CALLS[func](GOOD)


@pytest.mark.parametrize("func", sorted(CALLS))
@pytest.mark.parametrize(
    ("change", "err", "match"),
    [
        ({"p": P[:, :2]}, ShapeError, r"`(points|src)` must have shape \(\.\.\., N, 3\)"),
        ({"p": P[0]}, ShapeError, r"`(points|src)` must have shape"),
        ({"p": _nan(P)}, NonFiniteInputError, r"`(points|src)` must be finite"),
        (
            {"p": np.zeros((0, 3)), "q": np.zeros((0, 3)), "s": np.zeros(0)},
            DegenerateInputError,
            "empty",
        ),
    ],
)
def test_points_argument(func, change, err, match):
    with pytest.raises(err, match=match):
        CALLS[func]({**GOOD, **change})


@pytest.mark.parametrize(
    "func", ["fit_plane", "fit_reflection", "fit_plane_to_sdf", "align_similarity"]
)
@pytest.mark.parametrize(
    ("w", "err", "match"),
    [
        (np.zeros(12), DegenerateInputError, "total weight of 0"),
        (-np.ones(12), DegenerateInputError, "non-negative"),
        (np.ones(11), ShapeError, r"`weights` must have shape \(\.\.\., N\) with N = 12"),
        (_nan(np.ones(12)), NonFiniteInputError, "`weights` must be finite"),
    ],
)
def test_weights_argument(func, w, err, match):
    with pytest.raises(err, match=match):
        CALLS[func]({**GOOD, "w": w})


def test_errors_are_value_errors_and_symplane_errors():
    for cls in (ShapeError, DegenerateInputError, NonFiniteInputError):
        assert issubclass(cls, ValueError)
        assert issubclass(cls, sp.errors.SymplaneError)


def test_complex_and_mixed_inputs_are_type_errors():
    with pytest.raises(TypeError, match="must be real"):
        sp.fit_plane(P + 1j)
    torch = pytest.importorskip("torch")
    with pytest.raises(TypeError, match="mix numpy arrays and torch tensors"):
        sp.fit_plane_to_sdf(torch.as_tensor(P), S)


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
