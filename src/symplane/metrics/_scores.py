"""Per-image scores: geodesic distance, F-score (with its counts) and dense symmetry error.

Private module of :mod:`symplane.metrics` (import from there). It also holds the validation and
matching helpers that :mod:`symplane.metrics._evaluate` shares; their names have no leading
underscore because another module imports them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from scipy.optimize import linear_sum_assignment

from .._internal.angles import reflect3d_angle_deg
from .._internal.checks import check_bool, check_iterable, check_real, host_f64
from .._internal.types import BoolArray, FloatArray, IntArray
from ..errors import ArgumentTypeError, InvalidArgumentError, ShapeError
from ..plane._sets import Rho, angles_deg, bool_mask, check_rho, checked_dense, plane_set, points_np

__all__ = [
    "ARCHSYM_THRESHOLDS_DEG",
    "REFLECT3D_THRESHOLDS_DEG",
    "DistanceRecord",
    "FScoreCounts",
    "Matching",
    "Mode",
    "check_matching",
    "check_mode",
    "check_thresholds",
    "check_visible",
    "count_duplicates",
    "dense_symmetry_error",
    "distance_record",
    "f_score",
    "f_score_counts",
    "geodesic_distance",
    "reflect3d_angles",
    "threshold_counts",
]

Mode = Literal["archsym", "reflect3d"]
#: The ``"archsym"`` F-score assignment of predictions to GT planes (see :func:`f_score_counts`).
Matching = Literal["max_under_threshold", "hungarian"]

#: The 14 thresholds (degrees) of Reflect3D's evaluation code.
REFLECT3D_THRESHOLDS_DEG: tuple[float, ...] = (
    0.5, 1.0, 2.0, 3.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0,
)  # fmt: skip
#: symplane's default angle thresholds (degrees) for ``mode="archsym"``.
ARCHSYM_THRESHOLDS_DEG: tuple[float, ...] = (1.0, 5.0, 15.0)


# --------------------------------------------------------------------------- records
@dataclass(frozen=True, slots=True)
class DistanceRecord:
    """Exactness, completeness and their mean (NaN when undefined).

    Attributes
    ----------
    exactness : float
        Mean over predictions of the distance to the closest GT plane (all GT).
    completeness : float
        Mean over visible GT planes (all GT in ``"reflect3d"`` mode) of the distance to the
        closest prediction.
    value : float
        ``(exactness + completeness) / 2``; NaN if either is NaN.

    Shapes
    ------
    - scalars

    Examples
    --------
    >>> DistanceRecord(1.0, 3.0, 2.0).value
    2.0
    """

    exactness: float
    completeness: float
    value: float


@dataclass(frozen=True, slots=True)
class FScoreCounts:
    """Counts behind an F-score at one threshold.

    In ``"archsym"`` mode ``tp``/``fp``/``fn``/``ignored`` come from the one-to-one matching. In
    ``"reflect3d"`` mode ``tp`` is the number of predictions whose nearest GT is under the
    threshold, ``fp = |pred| - tp``, ``fn`` the number of GT whose nearest prediction is not,
    and ``ignored = 0``; ``fscore`` is then ``2PR / (P + R)``, not ``2tp / (2tp + fp + fn)``.

    Attributes
    ----------
    tp, fp, fn, ignored : int
        The counts.
    fscore : float
        The F-score.

    Shapes
    ------
    - scalars

    Examples
    --------
    >>> f_score_counts([[1.0, 0, 0]], [[1.0, 0, 0], [0, 1.0, 0]], threshold_deg=5.0)
    FScoreCounts(tp=1, fp=0, fn=1, ignored=0, fscore=0.6666666666666666)
    """

    tp: int
    fp: int
    fn: int
    ignored: int
    fscore: float


# --------------------------------------------------------------------------- validation
def check_mode(mode: Any, func: str) -> Mode:
    """``mode`` if it is ``"archsym"`` or ``"reflect3d"``; raises for anything else."""
    if mode not in ("archsym", "reflect3d"):
        raise InvalidArgumentError(f"{func}: `mode` must be 'archsym' or 'reflect3d'; got {mode!r}")
    return mode  # type: ignore[no-any-return]


def check_matching(matching: Any, func: str) -> Matching:
    """``matching`` if it is a known ``"archsym"`` assignment; raises for anything else."""
    if matching not in ("max_under_threshold", "hungarian"):
        raise InvalidArgumentError(
            f"{func}: `matching` must be 'max_under_threshold' or 'hungarian'; got {matching!r}"
        )
    return matching  # type: ignore[no-any-return]


def check_visible(visible: Any, n_gt: int, func: str, gt_name: str = "gt") -> BoolArray:
    """The GT visibility mask ``(Ng,)`` (all True for None), checked for dtype, shape and NaN."""
    if visible is None:
        return np.ones(n_gt, bool)
    v = bool_mask(visible, func, "visible")
    if v.ndim == 0 or v.reshape(-1).shape != (n_gt,):
        raise ShapeError(
            f"{func}: `visible` must have shape (Ng,) with Ng = {n_gt}, the number of planes in "
            f"`{gt_name}`; got {v.shape}"
        )
    return v.reshape(-1)


def check_thresholds(values: Any, func: str, name: str = "threshold_deg") -> FloatArray:
    """Angle thresholds as a flat float64 array, checked finite and non-negative."""
    if isinstance(values, str | bytes | dict | bool | np.bool_):
        raise ArgumentTypeError(f"{func}: `{name}` must be numbers; got {type(values).__name__}")
    t = np.atleast_1d(host_f64(values, func, name)).reshape(-1)
    if not np.isfinite(t).all() or (t < 0).any():
        raise InvalidArgumentError(
            f"{func}: `{name}` must be finite and non-negative; got {values!r}"
        )
    return t


def threshold_tuple(values: Any, mode: Mode, func: str) -> tuple[float, ...]:
    """``thresholds_deg``: a sequence of numbers ``>= 0``; None or empty gives the defaults."""
    given: Sequence[Any] = ()
    if values is not None:
        given = check_iterable(values, func, "thresholds_deg", expected="a sequence of numbers")
    if not given:
        given = REFLECT3D_THRESHOLDS_DEG if mode == "reflect3d" else ARCHSYM_THRESHOLDS_DEG
    return tuple(check_real(t, func, "thresholds_deg", low=0.0) for t in given)


def check_empty_fscore(value: Any, func: str) -> float:
    """``empty_fscore``: a number in ``[0, 1]``, or NaN (leave the image out of F means)."""
    if isinstance(value, float | np.floating) and math.isnan(value):
        return math.nan
    return check_real(value, func, "empty_fscore", low=0.0, high=1.0)


def check_strict(value: Any, func: str) -> bool:
    """``strict``: a bool (numpy bools too)."""
    return check_bool(value, func, "strict")


def count_duplicates(pn: FloatArray, pd: FloatArray, angle_deg: float, offset: float) -> int:
    """Unordered pairs of planes within ``angle_deg`` and ``offset`` of each other.

    The angle is sign-invariant; offsets are compared with the signs of the normals aligned.
    Both tests are non-strict. ``pn``: unit normals ``(N, 3)``; ``pd``: offsets ``(N,)``.
    """
    n = len(pn)
    if n < 2:
        return 0
    ang = angles_deg(pn, pn)
    sign = np.where((pn @ pn.T) < 0, -1.0, 1.0)
    gap = np.abs(pd[:, None] - sign * pd[None, :])
    close = (ang <= angle_deg) & (gap <= offset)
    return int(np.triu(close, k=1).sum())


def _record(ex: float, co: float) -> DistanceRecord:
    return DistanceRecord(ex, co, 0.5 * (ex + co))


# --------------------------------------------------------------------------- core
def reflect3d_angles(pn: FloatArray, gn: FloatArray) -> FloatArray:
    """Reflect3D's angles ``arccos(clip(|a · b|, 0, 1))`` in degrees, ``(Np, Ng)``."""
    out: FloatArray = reflect3d_angle_deg(pn[:, None, :], gn[None, :, :])
    return out


def distance_record(mat: FloatArray, vis: BoolArray, mode: Mode) -> DistanceRecord:
    """Exactness/completeness from a (Np, Ng) distance matrix."""
    n_p, n_g = mat.shape
    if n_p == 0 or n_g == 0:
        return DistanceRecord(math.nan, math.nan, math.nan)
    ex = float(mat.min(axis=1).mean())
    cols = mat if mode == "reflect3d" else mat[:, vis]
    co = float(cols.min(axis=0).mean()) if cols.shape[1] else math.nan
    return _record(ex, co)


def threshold_counts(
    ang: FloatArray,
    vis: BoolArray,
    thr: FloatArray,
    mode: Mode,
    strict: bool,
    empty_fscore: float,
    matching: Matching = "hungarian",
) -> tuple[FloatArray, IntArray, IntArray, IntArray, IntArray]:
    """F-scores and counts ``(T,)`` at every threshold from a (Np, Ng) angle matrix."""
    n_p, n_g = ang.shape
    nt = len(thr)
    zero = np.zeros(nt, np.int64)
    if mode == "reflect3d":
        if n_p == 0 or n_g == 0:
            return np.zeros(nt), zero, np.full(nt, n_p, np.int64), np.full(nt, n_g, np.int64), zero
        near_p = ang.min(axis=1)
        near_g = ang.min(axis=0)
        if strict:
            hit_p = (near_p[None, :] < thr[:, None]).sum(1)
            hit_g = (near_g[None, :] < thr[:, None]).sum(1)
        else:
            hit_p = (near_p[None, :] <= thr[:, None]).sum(1)
            hit_g = (near_g[None, :] <= thr[:, None]).sum(1)
        prec, rec = hit_g / n_g, hit_p / n_p
        den = prec + rec
        f = np.where(den > 0, 2 * prec * rec / np.where(den > 0, den, 1.0), 0.0)
        return f, hit_p.astype(np.int64), (n_p - hit_p).astype(np.int64), (n_g - hit_g), zero
    n_vis = int(vis.sum())
    if n_p and n_g:
        tp = np.zeros(nt, np.int64)
        ign = np.zeros(nt, np.int64)
        r, c = linear_sum_assignment(ang)
        for t, limit in enumerate(thr):
            hit = ang < limit if strict else ang <= limit
            if matching == "max_under_threshold" and hit.any() and not hit.all():
                # Hungarian on a saturated cost: every pair under the threshold is cheaper than
                # any pair above it, so the assignment maximises the pairs under the threshold
                # (total angle breaks ties).
                big = 90.0 * (min(n_p, n_g) + 1.0) + 1.0
                r, c = linear_sum_assignment(np.where(hit, ang, big + ang))
            under = hit[r, c]
            vc = vis[c]
            tp[t] = int((under & vc).sum())
            ign[t] = int((under & ~vc).sum())
    else:
        tp, ign = zero, zero
    fp = n_p - tp - ign
    fn = n_vis - tp
    den = 2 * tp + fp + fn
    f = np.where(den > 0, 2 * tp / np.where(den > 0, den, 1), empty_fscore)
    return f.astype(np.float64), tp, fp, fn, ign


def _angle_matrix(
    pred: Any, gt: Any, func: str, mode: Mode, names: tuple[str, str] = ("pred", "gt")
) -> FloatArray:
    pn, _ = plane_set(pred, func, names[0])
    gn, _ = plane_set(gt, func, names[1])
    return reflect3d_angles(pn, gn) if mode == "reflect3d" else angles_deg(pn, gn)


# --------------------------------------------------------------------------- public scores
def geodesic_distance(
    pred_normals: Any, gt_normals: Any, *, visible: Any = None, mode: Mode = "archsym"
) -> DistanceRecord:
    """Angular exactness and completeness between predicted and GT normals, in degrees.

    Sign-invariant: ``n`` and ``-n`` are the same plane. Exactness: mean over predictions of the
    angle to the closest GT (all GT). Completeness: mean over visible GT (all GT in
    ``"reflect3d"`` mode) of the angle to the closest prediction. ``value`` is their mean.

    Parameters
    ----------
    pred_normals, gt_normals : Plane or array_like or Tensor
        Normals ``(N, 3)``, planes ``(N,)`` or equations ``(N, 4)`` (offsets unused).
    visible : array_like of bool, optional
        Visibility of each GT plane (default all visible; ignored in ``"reflect3d"`` mode).
    mode : {"archsym", "reflect3d"}
        ``"archsym"`` uses ``atan2`` angles, ``"reflect3d"`` the clipped ``arccos``.

    Returns
    -------
    DistanceRecord
        NaN halves when undefined: no predictions or no GT gives NaN for both, no visible GT a
        NaN completeness; ``value`` is NaN when either half is.

    Raises
    ------
    ShapeError
        On wrong shapes.
    NonFiniteInputError
        On NaN input.
    ValueError
        On an unknown mode.

    Shapes
    ------
    - ``pred_normals``: ``(Np, 3)``; ``gt_normals``: ``(Ng, 3)``; ``visible``: ``(Ng,)``

    Examples
    --------
    >>> x, y = [1.0, 0, 0], [0, 1.0, 0]
    >>> geodesic_distance([x], [x, y])
    DistanceRecord(exactness=0.0, completeness=45.0, value=22.5)
    >>> geodesic_distance([x], [x, y], visible=[True, False])
    DistanceRecord(exactness=0.0, completeness=0.0, value=0.0)
    """
    func = "geodesic_distance"
    mode = check_mode(mode, func)
    ang = _angle_matrix(
        pred_normals, gt_normals, func, mode=mode, names=("pred_normals", "gt_normals")
    )
    return distance_record(
        ang, check_visible(visible, ang.shape[1], func, gt_name="gt_normals"), mode
    )


def f_score_counts(
    pred: Any,
    gt: Any,
    *,
    visible: Any = None,
    threshold_deg: float,
    mode: Mode = "archsym",
    strict: bool = True,
    empty_fscore: float = 1.0,
    matching: Matching = "hungarian",
) -> FScoreCounts:
    """The F-score of predicted normals against GT normals at one threshold, with its counts.

    See the module docstring for both modes. Empty-set rules (``"archsym"``): no predictions
    gives ``tp = 0``, ``fn = |visible|``, F = 0 when some GT is visible; predictions without GT
    give ``fp = |pred|``, F = 0; when ``2tp + fp + fn = 0`` (nothing predicted or everything
    ignored, and nothing visible to find) F is ``empty_fscore`` (default 1; pass NaN to leave the
    image out of F means). ``"reflect3d"``: F = 0 whenever either set is empty.

    Parameters
    ----------
    pred, gt : Plane or array_like or Tensor
        Normals ``(N, 3)``, planes ``(N,)`` or equations ``(N, 4)``.
    visible : array_like of bool, optional
        GT visibility (``"archsym"`` only; default all visible).
    threshold_deg : float
        Angle threshold in degrees, non-negative.
    mode : {"archsym", "reflect3d"}
        Which definition.
    strict : bool
        ``<`` (True, default, as Reflect3D and NeRD) or ``<=``.
    empty_fscore : float
        F when there is nothing to count (``"archsym"``).
    matching : {"hungarian", "max_under_threshold"}
        ``"archsym"`` assignment of predictions to GT planes, both one-to-one by the Hungarian
        algorithm. ``"hungarian"`` (default) minimises the total angle and thresholds
        afterwards: the paper's Alg. 2 as written, so scores are comparable with its tables. It
        can trade a pair under the threshold for a cheaper total (a pinned case: adding an
        accurate prediction of an invisible plane lowers F from 0.75 to 0.5).
        ``"max_under_threshold"`` saturates the cost above the threshold, so the matching has
        the most pairs under the threshold (smallest total angle among those): adding an
        accurate prediction then never lowers F.

    Returns
    -------
    FScoreCounts
        ``tp``, ``fp``, ``fn``, ``ignored`` and ``fscore``.

    Raises
    ------
    ShapeError
        On wrong shapes.
    NonFiniteInputError
        On NaN input.
    ValueError
        On a negative or non-finite threshold or an unknown mode.

    Shapes
    ------
    - ``pred``: ``(Np, 3)``; ``gt``: ``(Ng, 3)``; ``visible``: ``(Ng,)``

    Examples
    --------
    >>> x, y, x2 = [1.0, 0, 0], [0, 1.0, 0], [1.0, 0.01, 0]
    >>> f_score_counts([x, x2], [x, y], threshold_deg=5.0)
    FScoreCounts(tp=1, fp=1, fn=1, ignored=0, fscore=0.5)
    >>> f_score_counts([x, x2], [x, y], threshold_deg=5.0, mode="reflect3d").fscore
    0.6666666666666666
    """
    func = "f_score_counts"
    mode = check_mode(mode, func)
    thr = check_thresholds(threshold_deg, func)
    if thr.shape != (1,):
        raise InvalidArgumentError(
            f"{func}: `threshold_deg` must be a single number; got {threshold_deg!r}"
        )
    ang = _angle_matrix(pred, gt, func, mode=mode)
    vis = check_visible(visible, ang.shape[1], func)
    matching = check_matching(matching, func)
    f, tp, fp, fn, ign = threshold_counts(
        ang,
        vis,
        thr,
        mode=mode,
        strict=check_strict(strict, func),
        empty_fscore=check_empty_fscore(empty_fscore, func),
        matching=matching,
    )
    return FScoreCounts(int(tp[0]), int(fp[0]), int(fn[0]), int(ign[0]), float(f[0]))


def f_score(
    pred: Any,
    gt: Any,
    *,
    visible: Any = None,
    threshold_deg: float,
    mode: Mode = "archsym",
    strict: bool = True,
    empty_fscore: float = 1.0,
    matching: Matching = "hungarian",
) -> float:
    """The F-score of predicted against GT normals at one threshold (see :func:`f_score_counts`).

    Parameters
    ----------
    pred, gt : Plane or array_like or Tensor
        Normals ``(N, 3)``, planes ``(N,)`` or equations ``(N, 4)``.
    visible : array_like of bool, optional
        GT visibility (``"archsym"`` only).
    threshold_deg : float
        Angle threshold in degrees.
    mode : {"archsym", "reflect3d"}
        Which definition.
    strict : bool
        ``<`` (default) or ``<=``.
    empty_fscore : float
        F when there is nothing to count.
    matching : {"hungarian", "max_under_threshold"}
        See :func:`f_score_counts`.

    Returns
    -------
    float
        The F-score in ``[0, 1]`` (or ``empty_fscore``).

    Raises
    ------
    ShapeError
        On wrong shapes.
    ValueError
        On a negative threshold or unknown mode.

    Shapes
    ------
    - ``pred``: ``(Np, 3)``; ``gt``: ``(Ng, 3)``; ``visible``: ``(Ng,)``

    Examples
    --------
    >>> x, y = [1.0, 0, 0], [0, 1.0, 0]
    >>> f_score([x], [x, y], visible=[True, False], threshold_deg=5.0)
    1.0
    >>> f_score([x], [x, y], visible=[True, False], threshold_deg=5.0, mode="reflect3d")
    0.6666666666666666
    """
    return f_score_counts(
        pred,
        gt,
        visible=visible,
        threshold_deg=threshold_deg,
        mode=mode,
        strict=strict,
        empty_fscore=empty_fscore,
        matching=matching,
    ).fscore


def dense_symmetry_error(
    pred_planes: Any,
    gt_planes: Any,
    points: Any,
    *,
    visible: Any = None,
    rho: Rho,
    mode: Mode = "archsym",
) -> DistanceRecord:
    r"""Dense (full-plane) symmetry error with exactness and completeness.

    For GT :math:`a` and prediction :math:`b`,
    :math:`E_{ba} = \frac{1}{N}\sum_p \lVert R_b(p) - R_a(p)\rVert / \rho_a` with
    :math:`\rho_a = \max_p |n_a\cdot p + d_a|` (``rho="max_distance"``, the ArchSym text) or
    :math:`\max_p \lVert R_a(p) - p\rVert = 2\max_p |n_a\cdot p + d_a|`
    (``rho="max_displacement"``, SymmetryNet; errors are then half as large, so SymmetryNet's
    ``tan 15°`` hit rule corresponds to ``2 tan 15° ≈ 0.536`` on the ArchSym scale).
    Exactness: mean over predictions of the smallest error to any GT; completeness: mean over
    visible GT (all GT in ``"reflect3d"`` mode) of the smallest error to any prediction.

    Parameters
    ----------
    pred_planes, gt_planes : Plane or array_like or Tensor
        Planes ``(N,)`` or equations ``(N, 4)``.
    points : array_like or Tensor
        Points of the scene over which the error is averaged.
    visible : array_like of bool, optional
        GT visibility.
    rho : {"max_distance", "max_displacement"}
        The normaliser; required.
    mode : {"archsym", "reflect3d"}
        Whether completeness uses visible GT only.

    Returns
    -------
    DistanceRecord
        Same NaN rules as :func:`geodesic_distance`; NaN everywhere when ``points`` is empty.

    Raises
    ------
    ShapeError
        On wrong shapes.
    DegenerateInputError
        If all points lie on a GT plane (``rho = 0``).
    ValueError
        On an unknown ``rho`` or ``mode``.

    Shapes
    ------
    - ``pred_planes``: ``(Np,)``; ``gt_planes``: ``(Ng,)``; ``points``: ``(N, 3)``;
      ``visible``: ``(Ng,)``

    Examples
    --------
    >>> from symplane import Plane
    >>> pts = np.stack([np.zeros(3), np.zeros(3), np.linspace(-1, 1, 3)], axis=1)
    >>> dense_symmetry_error(Plane([0, 0, 1.0], -0.1), Plane([0, 0, 1.0], 0.0), pts,
    ...                      rho="max_distance")
    DistanceRecord(exactness=0.2, completeness=0.2, value=0.2)
    """
    func = "dense_symmetry_error"
    mode = check_mode(mode, func)
    rho = check_rho(rho, func)
    pn, pd = plane_set(pred_planes, func, "pred_planes", need_offset=True)
    gn, gd = plane_set(gt_planes, func, "gt_planes", need_offset=True)
    pts = points_np(points, func)
    vis = check_visible(visible, len(gn), func, gt_name="gt_planes")
    if len(pts) == 0:
        return DistanceRecord(math.nan, math.nan, math.nan)
    mat, _ = checked_dense(
        (pn, pd, gn, gd), pts, rho, func=func, names=("pred_planes", "gt_planes")
    )
    return distance_record(mat, vis, mode)
