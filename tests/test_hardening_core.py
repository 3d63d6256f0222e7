"""Bad input to the core, metric and geometry callables gets a typed error naming the argument.

Pins the classes of fixes of issue 12 (hardening) outside the fuzz suite: scalar options that
used to reach numpy, plane sets whose contents were never checked, boolean masks, huge values
that overflowed with a RuntimeWarning, shape mismatches whose message did not say which argument
set the expected size, and the swapped-argument trap of ``reflect`` (issue 14).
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
from symplane.augment import DetectionSample, augment
from symplane.cluster import default_scale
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


@pytest.mark.parametrize("value", [2.5, -1, 1e300])
def test_integer_options_reject_non_integers_and_negatives(value: float) -> None:
    planes = Plane(N3, [0.0, 1.0, 2.0])
    _raises_naming("max_order", lambda: sp.complete_dihedral(planes, max_order=value))  # type: ignore[arg-type]
    _raises_naming("min_samples", lambda: sp.cluster_planes(planes, min_samples=value))  # type: ignore[arg-type]


@pytest.mark.parametrize("device", ["x", 2.5, True])
def test_random_planes_bad_device(device: Any) -> None:
    pytest.importorskip("torch")
    _raises_naming("device", lambda: sp.random_planes(3, rng=0, device=device))


def test_negative_seed_is_named() -> None:
    s = DetectionSample(
        np.zeros((8, 8, 3)), np.ones((8, 8, 3)), np.ones((8, 8), bool), Plane(N3[:1], [0.0])
    )
    _raises_naming("rng", lambda: augment(s, -1))
    _raises_naming("flip_probability", lambda: augment(s, 0, flip_probability="x"))  # type: ignore[arg-type]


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


# ------------------------------------------------------------------------ shapes, empties
def test_batch_mismatches_are_shape_errors() -> None:
    planes = Plane(N3, [0.0] * 3)
    _raises_naming("plane", lambda: sp.reflect(np.zeros((4, 5, 3)), planes), ShapeError)
    _raises_naming("points", lambda: sp.reflect(np.zeros((0, 5, 3)), planes), ShapeError)
    sim = Similarity(np.ones(2), np.tile(np.eye(3), (2, 1, 1)), np.zeros((2, 3)))
    _raises_naming("points", lambda: sim.apply(np.zeros((3, 4, 3))), ShapeError)
    _raises_naming("plane", lambda: sim.apply_to_plane(planes), ShapeError)
    assert sp.plane_from_reflection(np.zeros((0, 4, 4))).shape == (0,)


def test_reflect_swapped_arguments() -> None:
    with pytest.raises(ArgumentTypeError, match=r"swapped.*`points`.*Plane.*`plane`"):
        sp.reflect(Plane(N3[0], 0.0), np.zeros((2, 3)))  # type: ignore[arg-type]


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


def test_default_scale_input() -> None:
    _raises_naming("offsets", lambda: default_scale({"a": 1}))
    _raises_naming("offsets", lambda: default_scale([1.0, math.inf]))
    assert default_scale([1.0, -2.0, 3.0]) == 2.0
