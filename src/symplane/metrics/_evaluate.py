"""Scoring whole images: :class:`ImageRecord`, :func:`evaluate` and :func:`evaluate_batch`.

Private module of :mod:`symplane.metrics` (import from there).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._internal.angles import angle_deg, reflect3d_angle_deg
from .._internal.checks import check_iterable, host_f64
from .._internal.types import BoolArray, FloatArray, IntArray
from ..errors import NonFiniteInputError, ShapeError
from ..plane._sets import (
    Rho,
    angles_deg,
    bool_mask,
    check_duplicate_tol,
    check_rho,
    checked_dense,
    plane_set,
    points_np,
)
from ._scores import (
    DistanceRecord,
    Matching,
    Mode,
    check_empty_fscore,
    check_matching,
    check_mode,
    check_strict,
    check_thresholds,
    check_visible,
    count_duplicates,
    distance_record,
    reflect3d_angles,
    threshold_counts,
    threshold_tuple,
)

__all__ = ["ImageRecord", "evaluate", "evaluate_batch"]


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
    n_duplicates : int or None
        Near-duplicate prediction pairs (see ``duplicate_tol`` of :func:`evaluate`); None when
        they were not counted.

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
    n_duplicates: int | None = None

    @property
    def precision(self) -> FloatArray:
        """Fraction of the predictions that are correct, at each threshold, ``(T,)``.

        ``tp / (tp + fp)``: in ``"archsym"`` mode, predictions matched to an invisible GT plane
        under the threshold (``ignored``) count in neither; NaN without a counted prediction.
        ``F = 2PR / (P + R)`` in both modes.
        """
        den = self.tp + self.fp
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(den > 0, self.tp / np.where(den > 0, den, 1), math.nan)

    @property
    def recall(self) -> FloatArray:
        """Fraction of the GT planes found, at each threshold, ``(T,)``.

        ``"archsym"``: of the visible GT planes, ``tp / n_visible``; ``"reflect3d"``: of all GT
        planes, those whose nearest prediction is under the threshold (what Reflect3D's code
        stores as "precision"). NaN without a GT plane to find.
        """
        ref = self.n_visible if self.mode == "archsym" else self.n_gt
        if ref == 0:
            return np.full(len(self.thresholds_deg), math.nan)
        out: FloatArray = (ref - self.fn) / ref
        return out


def _unit_rows(a: FloatArray) -> FloatArray:
    """Rows of ``a`` divided by their norms; NaN for zero rows (reported by the caller)."""
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        out = a / np.linalg.norm(a, axis=-1, keepdims=True)
        # A huge (finite) row overflows its squared norm: divide by its largest entry first
        # (only there, so ordinary rows keep their exact values).
        over = np.isfinite(a).all(-1) & ~np.isfinite(out).all(-1)
        if over.any():
            big = a[over] / np.abs(a[over]).max(-1, keepdims=True)
            out[over] = big / np.linalg.norm(big, axis=-1, keepdims=True)
    return np.asarray(out)


def _ids(values: Any, default: list[str], b: int, func: str, name: str) -> list[Any]:
    """Scene or image identifiers, one per batch item."""
    if values is None:
        return default
    ids = check_iterable(values, func, name, expected=f"a sequence of B = {b} identifiers")
    if len(ids) != b:
        raise ShapeError(f"{func}: `{name}` must have length B = {b}; got {len(ids)}")
    return ids


def _image_record(
    *,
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
    n_duplicates: int | None = None,
) -> ImageRecord:
    f, tp, fp, fn, ign = threshold_counts(
        ang, vis, thr, mode=mode, strict=strict, empty_fscore=empty_fscore, matching=matching
    )
    n_p, n_g = ang.shape
    geo = distance_record(ang, vis, mode)
    return ImageRecord(
        scene=scene,
        image=image,
        mode=mode,
        n_pred=n_p,
        n_gt=n_g,
        n_visible=int(vis.sum()),
        geodesic=geo,
        dense=dense,
        thresholds_deg=thr_t,
        fscore=f,
        tp=tp,
        fp=fp,
        fn=fn,
        ignored=ign,
        n_duplicates=n_duplicates,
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
    duplicate_tol: tuple[float, float] | None = None,
) -> ImageRecord:
    """Score one image: geodesic distance, F-scores at several thresholds and dense error.

    With ``duplicate_tol = (angle_deg, offset)`` it also counts the near-duplicate pairs of
    predictions (``ImageRecord.n_duplicates``): unordered pairs whose normals are within
    ``angle_deg`` (up to sign) and whose offsets, with the signs aligned, are within ``offset``
    (both non-strict, ``offset`` in the planes' units; ``inf`` compares normals only). The
    record's :attr:`~ImageRecord.precision` and :attr:`~ImageRecord.recall` split the F-score.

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
    duplicate_tol : (float, float), optional
        ``(angle_deg, offset)`` of the near-duplicate count (None: not counted). A finite
        ``offset`` needs plane equations for ``pred``.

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
    >>> x, x2, y = [1.0, 0, 0, 0.5], [0.999, 0.04, 0, 0.5], [0, 1.0, 0, 0]
    >>> rec = evaluate([x, x2], [x, y], thresholds_deg=[5.0], duplicate_tol=(5.0, 0.02))
    >>> rec.precision, rec.recall, rec.fscore, rec.n_duplicates
    (array([0.5]), array([0.5]), array([0.5]), 1)
    """
    func = "evaluate"
    mode = check_mode(mode, func)
    thr_t = threshold_tuple(thresholds_deg, mode, func)
    thr = check_thresholds(thr_t, func, "thresholds_deg")
    dup = check_duplicate_tol(duplicate_tol, func)
    dense_mode = points is not None
    need_pred_offset = dense_mode or (dup is not None and math.isfinite(dup[1]))
    pn, pd = plane_set(pred, func, "pred", need_offset=need_pred_offset)
    gn, gd = plane_set(gt, func, "gt", need_offset=dense_mode)
    vis = check_visible(visible, len(gn), func)
    ang = reflect3d_angles(pn, gn) if mode == "reflect3d" else angles_deg(pn, gn)
    dense = None
    if dense_mode:
        pts = points_np(points, func)
        rho = check_rho(rho, func)
        if len(pts) == 0:
            dense = DistanceRecord(math.nan, math.nan, math.nan)
        else:
            mat = checked_dense((pn, pd, gn, gd), pts, rho, func=func, names=("pred", "gt"))[0]
            dense = distance_record(mat, vis, mode)
    matching = check_matching(matching, func)
    return _image_record(
        ang=ang,
        vis=vis,
        thr=thr,
        thr_t=thr_t,
        mode=mode,
        strict=check_strict(strict, func),
        empty_fscore=check_empty_fscore(empty_fscore, func),
        scene=scene,
        image=image,
        dense=dense,
        matching=matching,
        n_duplicates=None if dup is None else count_duplicates(pn, pd, *dup),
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
    mode = check_mode(mode, func)
    matching = check_matching(matching, func)
    thr_t = threshold_tuple(thresholds_deg, mode, func)
    thr = check_thresholds(thr_t, func, "thresholds_deg")
    p = host_f64(pred, func, "pred")
    g = host_f64(gt, func, "gt")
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
        arr = bool_mask(m, func, name)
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
    pn, gn = _unit_rows(pn), _unit_rows(gn)
    pn = np.where(pm[..., None], pn, 1.0)
    gn = np.where(gm[..., None], gn, 1.0)
    if not (np.isfinite(pn).all() and np.isfinite(gn).all()):
        raise NonFiniteInputError(f"{func}: a normal in an unmasked row has zero length")
    angle = reflect3d_angle_deg if mode == "reflect3d" else angle_deg
    ang = angle(pn[:, :, None, :], gn[:, None, :, :])
    scene_ids = _ids(scenes, [""] * b, b, func=func, name="scenes")
    image_ids = _ids(images, [str(k) for k in range(b)], b, func=func, name="images")
    full = bool(pm.all() and gm.all())
    strict_b, empty = check_strict(strict, func), check_empty_fscore(empty_fscore, func)
    out: list[ImageRecord] = []
    for k in range(b):
        a = ang[k] if full else ang[k][pm[k]][:, gm[k]]
        v = vis[k] if full else vis[k][gm[k]]
        out.append(
            _image_record(
                ang=a,
                vis=v,
                thr=thr,
                thr_t=thr_t,
                mode=mode,
                strict=strict_b,
                empty_fscore=empty,
                scene=scene_ids[k],
                image=image_ids[k],
                dense=None,
                matching=matching,
            )
        )
    return out
