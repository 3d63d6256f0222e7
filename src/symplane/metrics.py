r"""Evaluation metrics for predicted symmetry planes: ArchSym's and Reflect3D's.

Two behaviours share one code path, chosen with ``mode``:

``"archsym"`` (the paper's text)
    Angles ``atan2(|a × b|, |a · b|)`` in degrees (sign-invariant). Exactness averages, over
    predictions, the distance to the closest of **all** GT planes; completeness averages, over
    **visible** GT planes, the distance to the closest prediction. The F-score matches
    predictions to all GT one-to-one (Hungarian on the angle), then a matched pair under the
    threshold is a true positive if its GT is visible and *ignored* if not;
    ``fp = |pred| - tp - ignored``, ``fn = |visible| - tp``, ``F = 2tp / (2tp + fp + fn)``.
    Aggregation: per scene the median of the distances and the mean of F; overall the mean over
    scenes.

``"reflect3d"`` (Reflect3D's ``example_eval.py``)
    Angles ``arccos(clip(|a · b|, 0, 1))``; visibility is not modelled. Nearest-neighbour
    precision/recall: ``P = #{GT with nearest prediction < t} / |GT|``,
    ``R = #{predictions with nearest GT < t} / |pred|``, ``F = 2PR / (P + R)`` (0 when
    ``P + R = 0``). An image without predictions or without GT gets ``F = 0`` and is left out of
    the angle means. Aggregation: plain means over images. Reflect3D computes in float32, which
    resolves angles only to about 0.02° near 0°; symplane uses float64.

Thresholds are strict (``<``) by default in both modes (``strict=False`` gives ``<=``). All
functions accept numpy or torch input, compute on the host in float64 and return numpy or Python
floats; they are not differentiable.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from scipy.optimize import linear_sum_assignment

from ._backend import to_numpy64
from ._planes import Rho, angles_deg, check_rho, dense_matrix, planes_np, points_np
from ._types import BoolArray, FloatArray, IntArray
from .errors import InvalidArgumentError, NonFiniteInputError, ShapeError

__all__ = [
    "ARCHSYM_THRESHOLDS_DEG",
    "REFLECT3D_THRESHOLDS_DEG",
    "DistanceRecord",
    "FScoreCounts",
    "ImageRecord",
    "SceneSummary",
    "Summary",
    "dense_symmetry_error",
    "evaluate",
    "evaluate_batch",
    "f_score",
    "f_score_counts",
    "geodesic_distance",
    "summarize",
    "table1_markdown",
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
def _check_mode(mode: Any, func: str) -> Mode:
    if mode not in ("archsym", "reflect3d"):
        raise InvalidArgumentError(f"{func}: `mode` must be 'archsym' or 'reflect3d'; got {mode!r}")
    return mode  # type: ignore[no-any-return]


def _visible(visible: Any, n_gt: int, func: str) -> BoolArray:
    if visible is None:
        return np.ones(n_gt, bool)
    v = to_numpy64(visible).reshape(-1) if np.ndim(to_numpy64(visible)) else None
    if v is None or v.shape != (n_gt,):
        raise ShapeError(
            f"{func}: `visible` must have shape (Ng,) = ({n_gt},); "
            f"got {np.shape(to_numpy64(visible))}"
        )
    if not np.isfinite(v).all():
        raise NonFiniteInputError(f"{func}: `visible` must be finite booleans")
    return np.asarray(v != 0)


def _thresholds(values: Any, func: str, name: str = "threshold_deg") -> FloatArray:
    t = np.atleast_1d(np.asarray(to_numpy64(values), dtype=np.float64)).reshape(-1)
    if not np.isfinite(t).all() or (t < 0).any():
        raise InvalidArgumentError(
            f"{func}: `{name}` must be finite and non-negative; got {values!r}"
        )
    return t


def _record(ex: float, co: float) -> DistanceRecord:
    return DistanceRecord(ex, co, 0.5 * (ex + co))


# --------------------------------------------------------------------------- core
def _reflect3d_angles(pn: FloatArray, gn: FloatArray) -> FloatArray:
    out: FloatArray = np.degrees(np.arccos(np.clip(np.abs(pn @ gn.T), 0.0, 1.0)))
    return out


def _distances(mat: FloatArray, vis: BoolArray, mode: Mode) -> DistanceRecord:
    """Exactness/completeness from a (Np, Ng) distance matrix."""
    n_p, n_g = mat.shape
    if n_p == 0 or n_g == 0:
        return DistanceRecord(math.nan, math.nan, math.nan)
    ex = float(mat.min(axis=1).mean())
    cols = mat if mode == "reflect3d" else mat[:, vis]
    co = float(cols.min(axis=0).mean()) if cols.shape[1] else math.nan
    return _record(ex, co)


def _counts(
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


def _angle_matrix(pred: Any, gt: Any, func: str, mode: Mode) -> FloatArray:
    pn, _ = planes_np(pred, func, "pred")
    gn, _ = planes_np(gt, func, "gt")
    return _reflect3d_angles(pn, gn) if mode == "reflect3d" else angles_deg(pn, gn)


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
    mode = _check_mode(mode, func)
    ang = _angle_matrix(pred_normals, gt_normals, func, mode)
    return _distances(ang, _visible(visible, ang.shape[1], func), mode)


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
    mode = _check_mode(mode, func)
    thr = _thresholds(threshold_deg, func)
    if thr.shape != (1,):
        raise InvalidArgumentError(
            f"{func}: `threshold_deg` must be a single number; got {threshold_deg!r}"
        )
    ang = _angle_matrix(pred, gt, func, mode)
    vis = _visible(visible, ang.shape[1], func)
    matching = _check_matching(matching, func)
    f, tp, fp, fn, ign = _counts(ang, vis, thr, mode, bool(strict), float(empty_fscore), matching)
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
    mode = _check_mode(mode, func)
    rho = check_rho(rho, func)
    pn, pd = planes_np(pred_planes, func, "pred_planes", need_offset=True)
    gn, gd = planes_np(gt_planes, func, "gt_planes", need_offset=True)
    pts = points_np(points, func)
    vis = _visible(visible, len(gn), func)
    if len(pts) == 0:
        return DistanceRecord(math.nan, math.nan, math.nan)
    mat, _ = dense_matrix(pn, pd, gn, gd, pts, rho)
    return _distances(mat, vis, mode)


# --------------------------------------------------------------------------- per image
@dataclass(frozen=True, eq=False, slots=True)
class ImageRecord:
    """Scores of one image.

    Attributes
    ----------
    scene, image : str
        Identifiers (``summarize`` groups by ``scene``).
    mode : {"archsym", "reflect3d"}
        The definition used.
    n_pred, n_gt, n_visible : int
        Set sizes.
    geodesic : DistanceRecord
        Angular exactness/completeness in degrees.
    dense : DistanceRecord or None
        Dense error (None when no points were given).
    thresholds_deg : tuple of float
        The F-score thresholds.
    fscore : ndarray
        F at each threshold.
    tp, fp, fn, ignored : ndarray of int64
        Counts at each threshold.

    Shapes
    ------
    - ``fscore``, ``tp``, ``fp``, ``fn``, ``ignored``: ``(T,)``

    Examples
    --------
    >>> rec = evaluate([[1.0, 0, 0]], [[1.0, 0, 0]], scene="s", image="a")
    >>> rec.fscore, rec.geodesic.value
    (array([1., 1., 1.]), 0.0)
    """

    scene: str
    image: str
    mode: Mode
    n_pred: int
    n_gt: int
    n_visible: int
    geodesic: DistanceRecord
    dense: DistanceRecord | None
    thresholds_deg: tuple[float, ...]
    fscore: FloatArray
    tp: IntArray
    fp: IntArray
    fn: IntArray
    ignored: IntArray


def _check_matching(matching: Any, func: str) -> Matching:
    if matching not in ("max_under_threshold", "hungarian"):
        raise InvalidArgumentError(
            f"{func}: `matching` must be 'max_under_threshold' or 'hungarian'; got {matching!r}"
        )
    return matching  # type: ignore[no-any-return]


def _default_thresholds(mode: Mode) -> tuple[float, ...]:
    return REFLECT3D_THRESHOLDS_DEG if mode == "reflect3d" else ARCHSYM_THRESHOLDS_DEG


def _image_record(
    ang: FloatArray,
    vis: BoolArray,
    thr: FloatArray,
    thr_t: tuple[float, ...],
    mode: Mode,
    strict: bool,
    empty_fscore: float,
    scene: str,
    image: str,
    dense: DistanceRecord | None,
    matching: Matching = "hungarian",
) -> ImageRecord:
    f, tp, fp, fn, ign = _counts(ang, vis, thr, mode, strict, empty_fscore, matching)
    n_p, n_g = ang.shape
    geo = _distances(ang, vis, mode)
    return ImageRecord(
        scene, image, mode, n_p, n_g, int(vis.sum()), geo, dense, thr_t, f, tp, fp, fn, ign
    )


def evaluate(
    pred: Any,
    gt: Any,
    *,
    visible: Any = None,
    points: Any = None,
    scene: str = "",
    image: str = "",
    thresholds_deg: Sequence[float] | None = None,
    mode: Mode = "archsym",
    strict: bool = True,
    rho: Rho = "max_distance",
    empty_fscore: float = 1.0,
    matching: Matching = "hungarian",
) -> ImageRecord:
    """Score one image: geodesic distance, F-scores at several thresholds and dense error.

    Parameters
    ----------
    pred, gt : Plane or array_like or Tensor
        Predicted and GT planes ``(N,)``, equations ``(N, 4)`` or normals ``(N, 3)`` (normals
        only without ``points``).
    visible : array_like of bool, optional
        GT visibility (default all visible; ignored in ``"reflect3d"`` mode).
    points : array_like, optional
        Points for the dense error (skipped when None).
    scene, image : str
        Identifiers stored in the record.
    thresholds_deg : sequence of float, optional
        F-score thresholds; default :data:`ARCHSYM_THRESHOLDS_DEG` or
        :data:`REFLECT3D_THRESHOLDS_DEG` by mode.
    mode : {"archsym", "reflect3d"}
        Which definitions.
    strict : bool
        ``<`` (default) or ``<=`` for the thresholds.
    rho : {"max_distance", "max_displacement"}
        Dense-error normaliser.
    empty_fscore : float
        F when there is nothing to count (see :func:`f_score_counts`).
    matching : {"hungarian", "max_under_threshold"}
        ``"archsym"`` assignment (see :func:`f_score_counts`).

    Returns
    -------
    ImageRecord
        The image's scores.

    Raises
    ------
    ShapeError
        On wrong shapes.
    ValueError
        On negative thresholds or unknown options.

    Shapes
    ------
    - ``pred``: ``(Np,)``; ``gt``: ``(Ng,)``; ``visible``: ``(Ng,)``; ``points``: ``(N, 3)``

    Examples
    --------
    >>> rec = evaluate(np.zeros((0, 3)), [[1.0, 0, 0]], thresholds_deg=[5.0])
    >>> rec.fscore, rec.fn, rec.geodesic.value
    (array([0.]), array([1]), nan)
    """
    func = "evaluate"
    mode = _check_mode(mode, func)
    thr_t = tuple(float(t) for t in (thresholds_deg or _default_thresholds(mode)))
    thr = _thresholds(thr_t, func, "thresholds_deg")
    dense_mode = points is not None
    pn, pd = planes_np(pred, func, "pred", need_offset=dense_mode)
    gn, gd = planes_np(gt, func, "gt", need_offset=dense_mode)
    vis = _visible(visible, len(gn), func)
    ang = _reflect3d_angles(pn, gn) if mode == "reflect3d" else angles_deg(pn, gn)
    dense = None
    if dense_mode:
        pts = points_np(points, func)
        rho = check_rho(rho, func)
        if len(pts) == 0:
            dense = DistanceRecord(math.nan, math.nan, math.nan)
        else:
            dense = _distances(dense_matrix(pn, pd, gn, gd, pts, rho)[0], vis, mode)
    matching = _check_matching(matching, func)
    return _image_record(
        ang,
        vis,
        thr,
        thr_t,
        mode,
        bool(strict),
        float(empty_fscore),
        scene,
        image,
        dense,
        matching,
    )


def evaluate_batch(
    pred: Any,
    gt: Any,
    *,
    visible: Any = None,
    pred_mask: Any = None,
    gt_mask: Any = None,
    scenes: Sequence[str] | None = None,
    images: Sequence[str] | None = None,
    thresholds_deg: Sequence[float] | None = None,
    mode: Mode = "archsym",
    strict: bool = True,
    empty_fscore: float = 1.0,
    matching: Matching = "hungarian",
) -> list[ImageRecord]:
    """Score many images at once from padded normal arrays (angles only, vectorised).

    Equivalent to calling :func:`evaluate` on each image with the unmasked rows; the angle
    matrices are computed in one vectorised pass, the matching per image.

    Parameters
    ----------
    pred, gt : array_like or Tensor
        Predicted and GT normals (or equations; offsets unused), padded.
    visible : array_like of bool, optional
        GT visibility per image.
    pred_mask, gt_mask : array_like of bool, optional
        Which padded rows are real (default all).
    scenes, images : sequence of str, optional
        Identifiers per image (default ``""`` and the image's index).
    thresholds_deg, mode, strict, empty_fscore, matching
        As in :func:`evaluate`.

    Returns
    -------
    list of ImageRecord
        One record per image.

    Raises
    ------
    ShapeError
        On inconsistent shapes.
    NonFiniteInputError
        On NaN in unmasked rows.
    ValueError
        On negative thresholds or unknown options.

    Shapes
    ------
    - ``pred``: ``(B, P, 3)``; ``gt``: ``(B, G, 3)``; ``visible``, ``gt_mask``: ``(B, G)``;
      ``pred_mask``: ``(B, P)``; ``scenes``, ``images``: ``(B,)``

    Examples
    --------
    >>> pred = np.array([[[1.0, 0, 0], [0, 0, 1.0]], [[0, 1.0, 0], [0, 0, 1.0]]])
    >>> gt = np.array([[[1.0, 0, 0]], [[0, 1.0, 0]]])
    >>> recs = evaluate_batch(pred, gt, pred_mask=[[True, False], [True, True]],
    ...                       thresholds_deg=[5.0])
    >>> [float(r.fscore[0]) for r in recs]
    [1.0, 0.6666666666666666]
    """
    func = "evaluate_batch"
    mode = _check_mode(mode, func)
    matching = _check_matching(matching, func)
    thr_t = tuple(float(t) for t in (thresholds_deg or _default_thresholds(mode)))
    thr = _thresholds(thr_t, func, "thresholds_deg")
    p = to_numpy64(pred)
    g = to_numpy64(gt)
    if p.ndim != 3 or p.shape[2] not in (3, 4) or g.ndim != 3 or g.shape[2] not in (3, 4):
        raise ShapeError(
            f"{func}: `pred` and `gt` must have shapes (B, P, 3) and (B, G, 3); "
            f"got {p.shape} and {g.shape}"
        )
    if p.shape[0] != g.shape[0]:
        raise ShapeError(
            f"{func}: `pred` and `gt` must have the same B; got {p.shape[0]}, {g.shape[0]}"
        )
    b, n_p, n_g = p.shape[0], p.shape[1], g.shape[1]

    def mask(m: Any, shape: tuple[int, int], name: str) -> BoolArray:
        if m is None:
            return np.ones(shape, bool)
        arr = np.asarray(to_numpy64(m) != 0)
        if arr.shape != shape:
            raise ShapeError(f"{func}: `{name}` must have shape {shape}; got {arr.shape}")
        return arr

    pm = mask(pred_mask, (b, n_p), "pred_mask")
    gm = mask(gt_mask, (b, n_g), "gt_mask")
    vis = mask(visible, (b, n_g), "visible")
    pn, gn = p[..., :3], g[..., :3]
    for arr, m, name in ((pn, pm, "pred"), (gn, gm, "gt")):
        if not np.isfinite(arr[m]).all():
            raise NonFiniteInputError(f"{func}: `{name}` must be finite in unmasked rows")
    with np.errstate(invalid="ignore", divide="ignore"):
        pn = pn / np.linalg.norm(pn, axis=-1, keepdims=True)
        gn = gn / np.linalg.norm(gn, axis=-1, keepdims=True)
    pn = np.where(pm[..., None], pn, 1.0)
    gn = np.where(gm[..., None], gn, 1.0)
    if not (np.isfinite(pn).all() and np.isfinite(gn).all()):
        raise NonFiniteInputError(f"{func}: a normal in an unmasked row has zero length")
    dots = np.einsum("bpk,bgk->bpg", pn, gn)
    if mode == "reflect3d":
        ang = np.degrees(np.arccos(np.clip(np.abs(dots), 0.0, 1.0)))
    else:
        cross = np.cross(pn[:, :, None, :], gn[:, None, :, :])
        ang = np.degrees(np.arctan2(np.sqrt((cross * cross).sum(-1)), np.abs(dots)))
    scene_ids = list(scenes) if scenes is not None else [""] * b
    image_ids = list(images) if images is not None else [str(k) for k in range(b)]
    if len(scene_ids) != b or len(image_ids) != b:
        raise ShapeError(f"{func}: `scenes` and `images` must have length B = {b}")
    full = bool(pm.all() and gm.all())
    strict_b, empty = bool(strict), float(empty_fscore)
    out: list[ImageRecord] = []
    for k in range(b):
        a = ang[k] if full else ang[k][pm[k]][:, gm[k]]
        v = vis[k] if full else vis[k][gm[k]]
        out.append(
            _image_record(
                a, v, thr, thr_t, mode, strict_b, empty, scene_ids[k], image_ids[k], None, matching
            )
        )
    return out


# --------------------------------------------------------------------------- aggregation
def _median(x: FloatArray, kind: str) -> float:
    x = np.sort(x[np.isfinite(x)])
    if x.size == 0:
        return math.nan
    if kind == "upper":
        return float(x[x.size // 2])
    return float(np.median(x))


def _nanmean(x: FloatArray) -> float:
    x = x[np.isfinite(x)]
    return float(x.mean()) if x.size else math.nan


@dataclass(frozen=True, eq=False, slots=True)
class SceneSummary:
    """Aggregated scores of one scene (or of the whole benchmark).

    Attributes
    ----------
    name : str
        Scene name (``"overall"`` for the benchmark row).
    n_images : int
        Images aggregated.
    n_both : int
        Images with both predictions and GT (those entering the angle statistics).
    geodesic : DistanceRecord
        Aggregated geodesic distance (degrees).
    dense : DistanceRecord or None
        Aggregated dense error, when the records have one.
    fscore : ndarray
        Mean F at each threshold.

    Shapes
    ------
    - ``fscore``: ``(T,)``

    Examples
    --------
    >>> summarize([evaluate([[1.0, 0, 0]], [[1.0, 0, 0]], scene="s")]).scenes[0].n_images
    1
    """

    name: str
    n_images: int
    n_both: int
    geodesic: DistanceRecord
    dense: DistanceRecord | None
    fscore: FloatArray


def _fmt(x: float, digits: int) -> str:
    return "–" if not math.isfinite(x) else f"{x:.{digits}f}"


@dataclass(frozen=True, eq=False, slots=True)
class Summary:
    """The benchmark aggregation of :func:`summarize`, printable as Markdown or CSV.

    Attributes
    ----------
    mode : {"archsym", "reflect3d"}
        The definition used.
    thresholds_deg : tuple of float
        F thresholds.
    scenes : tuple of SceneSummary
        Per-scene rows, in order of first appearance.
    overall : SceneSummary
        The benchmark row.
    median : {"numpy", "upper"}
        The median convention used for ``"archsym"``.

    Shapes
    ------
    - ``len(scenes)``: number of scenes

    Examples
    --------
    >>> s = summarize([evaluate([[1.0, 0, 0]], [[1.0, 0, 0]], scene="s")])
    >>> print(s.to_markdown("ours"))
    | Method | Geodesic (°) ↓ | F@1° ↑ | F@5° ↑ | F@15° ↑ |
    |---|---|---|---|---|
    | ours | 0.00 | 1.000 | 1.000 | 1.000 |
    """

    mode: Mode
    thresholds_deg: tuple[float, ...]
    scenes: tuple[SceneSummary, ...]
    overall: SceneSummary
    median: str

    @property
    def has_dense(self) -> bool:
        """Whether the records carried a dense error."""
        return self.overall.dense is not None

    def _header(self, first: str) -> list[str]:
        cols = [first, "Geodesic (°) ↓"]
        if self.has_dense:
            cols.append("Dense ↓")
        cols += [f"F@{t:g}° ↑" for t in self.thresholds_deg]
        return cols

    def _cells(self, row: SceneSummary) -> list[str]:
        cells = [_fmt(row.geodesic.value, 2)]
        if self.has_dense:
            cells.append(_fmt(row.dense.value if row.dense else math.nan, 4))
        cells += [_fmt(float(f), 3) for f in row.fscore]
        return cells

    def to_markdown(self, method: str = "method") -> str:
        """The overall row as a Markdown table shaped like the paper's Table 1.

        Parameters
        ----------
        method : str
            The row label.

        Returns
        -------
        str
            A Markdown table.

        Examples
        --------
        >>> s = summarize([evaluate([[1.0, 0, 0]], [[0, 1.0, 0]], thresholds_deg=[5.0])])
        >>> print(s.to_markdown("ours").splitlines()[-1])
        | ours | 90.00 | 0.000 |
        """
        return table1_markdown({method: self})

    def per_scene_markdown(self) -> str:
        """Per-scene Markdown table (one row per scene, then the overall row).

        Returns
        -------
        str
            A Markdown table.

        Examples
        --------
        >>> recs = [evaluate([[1.0, 0, 0]], [[1.0, 0, 0]], scene=s, thresholds_deg=[5.0])
        ...         for s in ("a", "b")]
        >>> print(summarize(recs).per_scene_markdown().splitlines()[2])
        | a | 1 | 0.00 | 1.000 |
        """
        head = ["Scene", "Images", *self._header("x")[1:]]
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for row in (*self.scenes, self.overall):
            label = f"**{row.name}**" if row is self.overall else row.name
            lines.append("| " + " | ".join([label, str(row.n_images), *self._cells(row)]) + " |")
        return "\n".join(lines)

    def to_csv(self) -> str:
        """All rows (scenes, then ``overall``) as CSV with full precision.

        Returns
        -------
        str
            CSV text with a header line.

        Examples
        --------
        >>> s = summarize([evaluate([[1.0, 0, 0]], [[1.0, 0, 0]], scene="a", thresholds_deg=[5.0])])
        >>> print(s.to_csv().splitlines()[0])
        scene,n_images,n_both,geodesic,geodesic_exactness,geodesic_completeness,f@5
        """
        head = ["scene", "n_images", "n_both", "geodesic", "geodesic_exactness",
                "geodesic_completeness"]  # fmt: skip
        if self.has_dense:
            head += ["dense", "dense_exactness", "dense_completeness"]
        head += [f"f@{t:g}" for t in self.thresholds_deg]
        lines = [",".join(head)]
        for row in (*self.scenes, self.overall):
            vals: list[float] = [
                row.geodesic.value,
                row.geodesic.exactness,
                row.geodesic.completeness,
            ]
            if self.has_dense:
                dn = row.dense or DistanceRecord(math.nan, math.nan, math.nan)
                vals += [dn.value, dn.exactness, dn.completeness]
            vals += [float(f) for f in row.fscore]
            name = row.name.replace('"', '""')
            name = f'"{name}"' if ("," in name or '"' in name) else name
            lines.append(",".join([name, str(row.n_images), str(row.n_both), *map(repr, vals)]))
        return "\n".join(lines) + "\n"


def table1_markdown(summaries: Mapping[str, Summary]) -> str:
    """A Markdown table like the paper's Table 1: one row per method, overall scores.

    Parameters
    ----------
    summaries : mapping of str to Summary
        Method name → its summary (same thresholds and dense availability for all).

    Returns
    -------
    str
        A Markdown table.

    Raises
    ------
    ValueError
        If the summaries disagree on thresholds or on dense availability, or none is given.

    Shapes
    ------
    - one row per entry of ``summaries``

    Examples
    --------
    >>> a = summarize([evaluate([[1.0, 0, 0]], [[1.0, 0, 0]], thresholds_deg=[5.0])])
    >>> print(table1_markdown({"ours": a, "copy": a}).splitlines()[-1])
    | copy | 0.00 | 1.000 |
    """
    items = list(summaries.items())
    if not items:
        raise InvalidArgumentError("table1_markdown: `summaries` is empty")
    first = items[0][1]
    for _, s in items:
        if s.thresholds_deg != first.thresholds_deg or s.has_dense != first.has_dense:
            raise InvalidArgumentError(
                "table1_markdown: summaries differ in thresholds or dense columns"
            )
    head = first._header("Method")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, s in items:
        lines.append("| " + " | ".join([name, *s._cells(s.overall)]) + " |")
    return "\n".join(lines)


def _aggregate(
    name: str, recs: Sequence[ImageRecord], mode: Mode, median: str, n_t: int, dense: bool
) -> SceneSummary:
    def arr(get: Any) -> FloatArray:
        return np.array([get(r) for r in recs], dtype=np.float64)

    fs = np.array([r.fscore for r in recs], dtype=np.float64).reshape(len(recs), n_t)
    both = np.array([r.n_pred > 0 and r.n_gt > 0 for r in recs], dtype=bool)
    if mode == "reflect3d":
        fmean = fs.mean(axis=0) if len(recs) else np.zeros(n_t)

        def agg(x: FloatArray) -> float:
            x = x[both]
            return float(x.mean()) if x.size else 0.0

    else:
        fmean = np.array([_nanmean(fs[:, t]) for t in range(n_t)])

        def agg(x: FloatArray) -> float:
            return _median(x, median)

    geo = DistanceRecord(
        agg(arr(lambda r: r.geodesic.exactness)),
        agg(arr(lambda r: r.geodesic.completeness)),
        agg(arr(lambda r: r.geodesic.value)),
    )
    dn = None
    if dense:
        nan = DistanceRecord(math.nan, math.nan, math.nan)
        dn = DistanceRecord(
            agg(arr(lambda r: (r.dense or nan).exactness)),
            agg(arr(lambda r: (r.dense or nan).completeness)),
            agg(arr(lambda r: (r.dense or nan).value)),
        )
    return SceneSummary(name, len(recs), int(both.sum()), geo, dn, fmean)


def summarize(records: Iterable[ImageRecord], *, median: str = "numpy") -> Summary:
    """Aggregate image records into per-scene and overall scores, as in the paper.

    ``"archsym"``: per scene, the median over images of the geodesic and dense errors (each of
    value, exactness and completeness separately, NaN images skipped) and the mean of F (NaN F
    skipped); overall, the mean over scenes of the scene values (NaN scenes skipped).
    ``"reflect3d"``: plain means over images, per scene and overall (the overall row pools all
    images, it does not average scenes); angle means use only images with both predictions and
    GT and are 0 when there is none; F means count every image (empty ones as 0).

    Parameters
    ----------
    records : iterable of ImageRecord
        Records of one method, all with the same mode and thresholds.
    median : {"numpy", "upper"}
        ``"numpy"``: the mean of the two middle values for an even count; ``"upper"``: NeRD's
        ``sorted[n // 2]``.

    Returns
    -------
    Summary
        Per-scene rows (first-appearance order) and the overall row. No records give no scenes
        and an overall row of NaN (``"archsym"``) or 0 (``"reflect3d"``) with ``n_images = 0``.

    Raises
    ------
    ValueError
        If the records mix modes or thresholds, or ``median`` is unknown.

    Shapes
    ------
    - ``Summary.scenes``: one entry per scene

    Examples
    --------
    >>> x, y = [1.0, 0, 0], [0, 1.0, 0]
    >>> recs = [evaluate([x], [x, y], scene="s", thresholds_deg=[5.0]),
    ...         evaluate(np.zeros((0, 3)), [x], scene="s", thresholds_deg=[5.0])]
    >>> s = summarize(recs)
    >>> s.overall.fscore, s.overall.geodesic.value, s.overall.n_both
    (array([0.33333333]), 22.5, 1)
    """
    func = "summarize"
    if median not in ("numpy", "upper"):
        raise InvalidArgumentError(f"{func}: `median` must be 'numpy' or 'upper'; got {median!r}")
    recs = list(records)
    if not recs:
        thr = ARCHSYM_THRESHOLDS_DEG
        empty = SceneSummary(
            "overall", 0, 0, DistanceRecord(math.nan, math.nan, math.nan), None,
            np.full(len(thr), math.nan),
        )  # fmt: skip
        return Summary("archsym", thr, (), empty, median)
    mode, thr = recs[0].mode, recs[0].thresholds_deg
    for r in recs:
        if r.mode != mode or r.thresholds_deg != thr:
            raise InvalidArgumentError(
                f"{func}: records mix modes or thresholds ({mode!r}, {thr}) vs "
                f"({r.mode!r}, {r.thresholds_deg})"
            )
    dense = any(r.dense is not None for r in recs)
    groups: dict[str, list[ImageRecord]] = {}
    for r in recs:
        groups.setdefault(r.scene, []).append(r)
    scenes = tuple(_aggregate(k, v, mode, median, len(thr), dense) for k, v in groups.items())
    if mode == "reflect3d":
        overall = _aggregate("overall", recs, mode, median, len(thr), dense)
    else:

        def over(get: Any) -> float:
            return _nanmean(np.array([get(s) for s in scenes], dtype=np.float64))

        geo = DistanceRecord(
            over(lambda s: s.geodesic.exactness),
            over(lambda s: s.geodesic.completeness),
            over(lambda s: s.geodesic.value),
        )
        dn = None
        if dense:
            dn = DistanceRecord(
                over(lambda s: s.dense.exactness),
                over(lambda s: s.dense.completeness),
                over(lambda s: s.dense.value),
            )
        fs = np.array([_nanmean(np.array([s.fscore[t] for s in scenes])) for t in range(len(thr))])
        overall = SceneSummary("overall", len(recs), sum(s.n_both for s in scenes), geo, dn, fs)
    return Summary(mode, thr, scenes, overall, median)
