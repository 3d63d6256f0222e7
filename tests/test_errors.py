"""The bad-input contract of ``symplane.errors``, across the core, metric and geometry callables:
a typed error (a ``ValueError`` and ``SymplaneError``) naming the argument.

Pins the classes of fixes of issue 12 (hardening) outside the fuzz suite: scalar options that
used to reach numpy, plane sets whose contents were never checked, boolean masks, huge values
that overflowed with a RuntimeWarning, and the points and weights of every fit. The checks of one
module alone are in that module's test file.
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np
import pytest

import symplane as sp
from symplane import Plane, Similarity
from symplane import metrics as M
from symplane.errors import (
    ArgumentTypeError,
    DegenerateInputError,
    NonFiniteInputError,
    ShapeError,
    SymplaneError,
)
from symplane.matching import angle_matrix, dense_error_matrix
from symplane.visibility import plane_side_counts

K = np.array([[20.0, 0, 15.5], [0, 20.0, 11.5], [0, 0, 1]])
N3 = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])


def _pts() -> np.ndarray:
    return np.random.default_rng(0).normal(size=(12, 3))


def _raises_naming(name: str, call: Any, cls: type[Exception] = SymplaneError) -> None:
    with pytest.raises(cls) as info:
        call()
    assert re.search(rf"`{re.escape(name)}`", str(info.value)), str(info.value)


# ------------------------------------------------------------------------- scalar options
BAD_OPTIONS = [None, "x", 1 + 1j, math.nan, True]


def _option_calls() -> list[tuple[str, Any]]:
    planes = Plane(N3, [0.0, 1.0, 2.0])
    pts = _pts()
    mirrored = pts * [-1, 1, 1]
    depth = np.full((24, 32), 2.0)
    return [
        ("angle_eps_deg", lambda v: sp.cluster_planes(planes, angle_eps_deg=v)),
        ("min_samples", lambda v: sp.cluster_planes(planes, min_samples=v)),
        ("angle_tol_deg", lambda v: sp.complete_dihedral(planes, angle_tol_deg=v)),
        ("max_order", lambda v: sp.complete_dihedral(planes, max_order=v)),
        ("parallel_tol_deg", lambda v: sp.rotation_axes(planes, parallel_tol_deg=v)),
        ("rtol", lambda v: sp.fit_plane(pts, rtol=v)),
        ("rtol", lambda v: sp.fit_reflection(pts, pts * [-1, 1, 1], rtol=v)),
        ("rtol", lambda v: sp.align_similarity(pts, pts, rtol=v)),
        ("threshold", lambda v: sp.fit_reflection_ransac(pts, mirrored, threshold=v)),
        ("rng", lambda v: sp.fit_reflection_ransac(pts, mirrored, threshold=0.1, rng=v)),
        (
            "max_trials",
            lambda v: sp.fit_reflection_ransac(pts, mirrored, threshold=0.1, max_trials=v),
        ),
        (
            "confidence",
            lambda v: sp.fit_reflection_ransac(pts, mirrored, threshold=0.1, confidence=v),
        ),
        (
            "crop",
            lambda v: sp.visible_planes(planes, point_map=depth[..., None] + 0 * N3[0], crop=v),
        ),
        (
            "min_pixels",
            lambda v: sp.visible_planes(
                planes, depth=depth, intrinsics=K, cam_from_world=np.eye(4), min_pixels=v
            ),
        ),
        ("empty_fscore", lambda v: M.f_score(N3, N3, threshold_deg=5.0, empty_fscore=v)),
        ("threshold_deg", lambda v: M.f_score(N3, N3, threshold_deg=v)),
        ("thresholds_deg", lambda v: M.evaluate(N3, N3, thresholds_deg=v)),
        ("dtype", lambda v: sp.random_planes(3, rng=0, dtype=v)),
        ("atol", lambda v: sp.plane_from_reflection(sp.reflection_matrix(planes[0]), atol=v)),
    ]


@pytest.mark.parametrize("value", BAD_OPTIONS, ids=repr)
@pytest.mark.parametrize(
    ("name", "call"), _option_calls(), ids=lambda x: x if isinstance(x, str) else ""
)
def test_bad_scalar_option_is_named(name: str, call: Any, value: Any) -> None:
    if value is None and name in ("rng", "atol", "thresholds_deg", "dtype"):
        return  # documented: None is the default
    if name == "empty_fscore" and value is not None and value != value:
        return  # documented: NaN leaves the image out of F means
    _raises_naming(name, lambda: call(value))


# --------------------------------------------------------------------- unchecked plane sets
def _unchecked(normal: Any, offset: Any) -> Plane[Any]:
    return Plane.from_unit(np.asarray(normal), np.asarray(offset), validate=False)


@pytest.mark.parametrize(
    ("plane", "cls"),
    [
        (_unchecked([[np.inf, 0, 0], [0, 1.0, 0]], [0.0, 0.0]), NonFiniteInputError),
        (_unchecked([[1.0, 0, 0], [0, 1.0, 0]], [np.nan, 0.0]), NonFiniteInputError),
        (_unchecked([[0.0, 0, 0], [0, 1.0, 0]], [0.0, 0.0]), DegenerateInputError),
        (_unchecked(np.array([[1, 0, 0], [0, 1, 0]], complex), [0.0, 0.0]), ArgumentTypeError),
    ],
    ids=["inf", "nan_offset", "zero_normal", "complex"],
)
def test_plane_set_contents_are_checked(plane: Plane[Any], cls: type[Exception]) -> None:
    good = Plane(N3, [0.0, 0.0, 0.0])
    _raises_naming("gt", lambda: sp.match_planes(good, plane), cls)
    _raises_naming("pred", lambda: angle_matrix(plane, good), cls)
    _raises_naming("planes", lambda: sp.rotation_axes(plane), cls)
    _raises_naming("planes", lambda: sp.cluster_planes(plane), cls)
    _raises_naming("gt_normals", lambda: M.geodesic_distance(good, plane), cls)


# ------------------------------------------------------------------------------------ masks
@pytest.mark.parametrize(
    "mask",
    [[[True, False], [True]], {"v": 1}, "abc", np.array([1, 0, 1], complex), ["True"] * 3],
    ids=["ragged", "dict", "str", "complex", "unicode"],
)
def test_boolean_masks_are_typed(mask: Any) -> None:
    _raises_naming("visible", lambda: M.geodesic_distance(N3, N3, visible=mask))
    _raises_naming("visible", lambda: M.evaluate(N3, N3, visible=mask))
    pm = np.random.default_rng(0).normal(size=(6, 6, 3))
    _raises_naming("valid", lambda: plane_side_counts(Plane(N3[0], 0.0), point_map=pm, valid=mask))


def test_mask_size_mismatch_names_the_planes() -> None:
    _raises_naming("gt", lambda: M.f_score(N3, N3[:2], visible=[True] * 3, threshold_deg=5.0))
    _raises_naming("gt_planes", lambda: M.dense_symmetry_error(
        Plane(N3, [0.0] * 3), Plane(N3[:2], [0.0] * 2), _pts(), visible=[1, 1, 1],
        rho="max_distance",
    ))  # fmt: skip
    _raises_naming("planes", lambda: sp.cluster_planes(Plane(N3, [0.0] * 3), weights=[1.0, 1.0]))
    depth = np.full((24, 32), 2.0)
    _raises_naming(
        "depth",
        lambda: sp.visible_planes(
            Plane(N3[0], 0.0), depth=depth[:, :31], intrinsics=K, cam_from_world=np.eye(4),
            valid=np.ones((24, 32), bool),
        ),
    )  # fmt: skip


# ------------------------------------------------------------------------- huge values
@pytest.mark.filterwarnings("error")
def test_huge_values_raise_instead_of_warning() -> None:
    pts = _pts()
    huge = Plane.from_unit(N3, np.full(3, 1e300), validate=False)
    good = Plane(N3, [0.0, 0.0, 0.0])
    with pytest.raises(NonFiniteInputError, match="dense_error_matrix"):
        dense_error_matrix(huge, good, pts, rho="max_distance")
    with pytest.raises(NonFiniteInputError, match="evaluate"):
        M.evaluate(good, huge, points=pts)
    with pytest.raises(NonFiniteInputError, match="fit_reflection"):
        sp.fit_reflection(pts * 1e300, pts * [-1e300, 1e300, 1e300])
    with pytest.raises(NonFiniteInputError, match="reflection_objective"):
        sp.reflection_objective(pts * 1e300, pts, good[0])
    pose = np.eye(4) * 1e300
    pose[:3, 3] = 1e300
    with pytest.raises(NonFiniteInputError, match="cam_from_world"):
        sp.visible_planes(good, depth=np.full((24, 32), 2.0), intrinsics=K, cam_from_world=pose)
    recs = M.evaluate_batch(N3[None] * 1e300, N3[None])  # normalised without overflow
    assert recs[0].geodesic.value == 0.0


@pytest.mark.filterwarnings("error")
def test_non_finite_and_singular_geometry() -> None:
    with pytest.raises(NonFiniteInputError, match="`points`"):
        sp.reflect([[np.inf, 0.0, 0.0]], Plane(N3[0], 0.0))
    with pytest.raises(DegenerateInputError, match="`intrinsics`"):
        sp.visible_planes(
            Plane(N3[0], 0.0), depth=np.full((24, 32), 2.0), intrinsics=np.zeros((3, 3)),
            cam_from_world=np.eye(4),
        )  # fmt: skip
    with pytest.raises(NonFiniteInputError, match="`plane`"):
        Similarity(np.float64(1.0), np.eye(3), np.zeros(3)).apply_to_plane(  # type: ignore[type-var]
            _unchecked([np.inf, 0, 0], 0.0)
        )


rng = np.random.default_rng(0)
P = rng.normal(size=(12, 3))
Q = P * [-1.0, 1.0, 1.0] + 0.01 * rng.normal(size=(12, 3))
S = rng.normal(size=12)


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
