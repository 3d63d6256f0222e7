"""One-to-one matching of predicted and ground-truth planes (Hungarian assignment).

Set-level code: numpy or torch input is accepted, computed on the host in float64, and numpy
results are returned (not differentiable; tensors are synchronised to the CPU).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from scipy.optimize import linear_sum_assignment

from ._internal.backend import to_numpy64
from ._internal.types import FloatArray, IntArray
from .errors import InvalidArgumentError, NonFiniteInputError, ShapeError
from .plane import Plane
from .plane._sets import Rho, angles_deg, check_rho, checked_dense, plane_set, points_np

__all__ = ["PlaneMatching", "angle_matrix", "dense_error_matrix", "match_planes"]


def angle_matrix(pred: Any, gt: Any) -> FloatArray:
    """Sign-invariant angles between the normals of two plane sets, in degrees.

    Computed as ``atan2(|a × b|, |a · b|)`` in float64, so small angles keep full precision.

    Parameters
    ----------
    pred, gt : Plane or array_like or Tensor
        Planes (shape ``()`` or ``(N,)``), normals ``(N, 3)`` or equations ``(N, 4)``.

    Returns
    -------
    ndarray
        Angles in ``[0, 90]``.

    Raises
    ------
    ShapeError
        On a wrong shape.
    NonFiniteInputError
        On NaN or infinite input.

    Shapes
    ------
    - ``pred``: ``(Np,)`` planes or ``(Np, 3)``; ``gt``: ``(Ng,)`` or ``(Ng, 3)``
    - return: ``(Np, Ng)``

    Examples
    --------
    >>> angle_matrix([[1.0, 0, 0]], [[-1.0, 0, 0], [1.0, 1.0, 0]]).round(6)
    array([[ 0., 45.]])
    """
    n1, _ = plane_set(pred, "angle_matrix", "pred")
    n2, _ = plane_set(gt, "angle_matrix", "gt")
    return angles_deg(n1, n2)


def dense_error_matrix(pred: Plane[Any], gt: Plane[Any], points: Any, *, rho: Rho) -> FloatArray:
    r"""Dense symmetry errors between every predicted and every ground-truth plane.

    For ground truth :math:`a` and prediction :math:`b`,
    :math:`E_{ba} = \frac{1}{N}\sum_p \lVert R_b(p) - R_a(p)\rVert / \rho_a`, where :math:`R` is
    the reflection and :math:`\rho_a = \max_p |n_a \cdot p + d_a|` (``rho="max_distance"``, the
    ArchSym text) or twice that (``rho="max_displacement"``, SymmetryNet's
    :math:`\max_p \lVert R_a(p) - p\rVert`).

    Parameters
    ----------
    pred, gt : Plane or array_like
        Planes of shape ``()`` or ``(N,)``, or equations ``(N, 4)``.
    points : array_like or Tensor
        The points over which the error is averaged.
    rho : {"max_distance", "max_displacement"}
        The normaliser (no default: the factor of 2 between them changes every threshold).

    Returns
    -------
    ndarray
        ``E``, NaN everywhere when ``points`` is empty.

    Raises
    ------
    ShapeError
        On wrong shapes.
    DegenerateInputError
        If every point lies on a ground-truth plane (``rho_a = 0``).

    Shapes
    ------
    - ``pred``: ``(Np,)``; ``gt``: ``(Ng,)``; ``points``: ``(N, 3)``
    - return: ``(Np, Ng)``

    Examples
    --------
    >>> pts = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])
    >>> dense_error_matrix(Plane([0, 0, 1.0], -0.1), Plane([0, 0, 1.0], 0.0), pts,
    ...                    rho="max_distance").round(6)
    array([[0.2]])
    """
    func = "dense_error_matrix"
    rho = check_rho(rho, func)
    pn, pd = plane_set(pred, func, "pred", need_offset=True)
    gn, gd = plane_set(gt, func, "gt", need_offset=True)
    return checked_dense(
        (pn, pd, gn, gd), points_np(points, func), rho, func=func, names=("pred", "gt")
    )[0]


@dataclass(frozen=True, eq=False, slots=True)
class PlaneMatching:
    """A one-to-one assignment between predicted and ground-truth planes.

    Attributes
    ----------
    pred_index, gt_index : ndarray of int64
        Matched pairs ``(pred_index[k], gt_index[k])``, sorted by ``pred_index``.
    cost : ndarray of float64
        The cost of each matched pair.
    cost_matrix : ndarray of float64
        The full cost matrix ``(Np, Ng)``.

    Shapes
    ------
    - ``pred_index``, ``gt_index``, ``cost``: ``(K,)`` with ``K = min(Np, Ng)``
    - ``cost_matrix``: ``(Np, Ng)``

    Examples
    --------
    >>> m = match_planes([[1.0, 0, 0], [0, 1.0, 0]], [[0, 1.0, 0]])
    >>> m.pred_index, m.gt_index, m.cost
    (array([1]), array([0]), array([0.]))
    """

    pred_index: IntArray
    gt_index: IntArray
    cost: FloatArray
    cost_matrix: FloatArray

    def __len__(self) -> int:
        return int(self.pred_index.shape[0])

    @property
    def unmatched_pred(self) -> IntArray:
        """Indices of predictions without a partner, ascending."""
        return np.setdiff1d(np.arange(self.cost_matrix.shape[0]), self.pred_index).astype(np.int64)

    @property
    def unmatched_gt(self) -> IntArray:
        """Indices of ground-truth planes without a partner, ascending."""
        return np.setdiff1d(np.arange(self.cost_matrix.shape[1]), self.gt_index).astype(np.int64)


def _assign(cost: FloatArray) -> tuple[IntArray, IntArray]:
    if cost.shape[0] == 0 or cost.shape[1] == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    r, c = linear_sum_assignment(cost)
    return r.astype(np.int64), c.astype(np.int64)


def match_planes(
    pred: Any,
    gt: Any,
    *,
    cost: Literal["angle", "dense"] | Callable[[Plane[Any], Plane[Any]], Any] = "angle",
    points: Any = None,
    rho: Rho = "max_distance",
) -> PlaneMatching:
    """Match predicted to ground-truth planes one-to-one, minimising the total cost.

    Hungarian assignment (:func:`scipy.optimize.linear_sum_assignment`) on a sign-invariant cost.
    Rectangular problems match ``min(Np, Ng)`` pairs; an empty side gives an empty matching.
    Computed on the host in float64; not differentiable.

    Parameters
    ----------
    pred, gt : Plane or array_like or Tensor
        Planes of shape ``()`` or ``(N,)``, normals ``(N, 3)`` (``cost="angle"`` only) or
        equations ``(N, 4)``.
    cost : {"angle", "dense"} or callable
        ``"angle"``: the angle between normals in degrees (:func:`angle_matrix`). ``"dense"``: the
        dense symmetry error over ``points`` (:func:`dense_error_matrix`). A callable receives the
        two :class:`Plane` batches (numpy, float64) and returns an ``(Np, Ng)`` cost matrix.
    points : array_like, optional
        Points for ``cost="dense"``.
    rho : {"max_distance", "max_displacement"}
        Normaliser of the dense cost.

    Returns
    -------
    PlaneMatching
        The matched index pairs, their costs and the full cost matrix.

    Raises
    ------
    ShapeError
        On wrong input shapes or a callable returning a wrong shape.
    NonFiniteInputError
        On NaN input or a non-finite cost.
    ValueError
        If ``cost`` is unknown or ``cost="dense"`` is used without points.

    Shapes
    ------
    - ``pred``: ``(Np,)``; ``gt``: ``(Ng,)``; ``points``: ``(N, 3)``
    - result arrays: ``(min(Np, Ng),)``; ``cost_matrix``: ``(Np, Ng)``

    Examples
    --------
    >>> pred = [[0.0, 1.0, 0.01], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    >>> m = match_planes(pred, [[1.0, 0, 0], [0, -1.0, 0]])
    >>> m.pred_index, m.gt_index, m.cost.round(3)
    (array([0, 1]), array([1, 0]), array([0.573, 0.   ]))
    >>> len(match_planes(np.zeros((0, 3)), [[1.0, 0, 0]]))
    0
    """
    func = "match_planes"
    if not callable(cost) and cost not in ("angle", "dense"):
        raise InvalidArgumentError(
            f"{func}: `cost` must be 'angle', 'dense' or a callable; got {cost!r}"
        )
    need_offset = cost == "dense"
    pn, pd = plane_set(pred, func, "pred", need_offset=need_offset)
    gn, gd = plane_set(gt, func, "gt", need_offset=need_offset)
    if callable(cost):
        mat = to_numpy64(
            cost(Plane.from_unit(pn, pd, validate=False), Plane.from_unit(gn, gd, validate=False))
        )
        if mat.shape != (len(pn), len(gn)):
            raise ShapeError(
                f"{func}: the `cost` callable must return shape {(len(pn), len(gn))}; "
                f"got {mat.shape}"
            )
    elif cost == "angle":
        mat = angles_deg(pn, gn)
    elif cost == "dense":
        if points is None:
            raise InvalidArgumentError(
                f"{func}: cost='dense' needs `points` of shape (N, 3); got None"
            )
        pts = points_np(points, func)
        if len(pts) == 0 and len(pn) and len(gn):
            raise InvalidArgumentError(
                f"{func}: cost='dense' needs at least one point in `points`; got shape (0, 3)"
            )
        rho = check_rho(rho, func)
        mat = checked_dense((pn, pd, gn, gd), pts, rho, func=func, names=("pred", "gt"))[0]
    else:
        raise InvalidArgumentError(
            f"{func}: `cost` must be 'angle', 'dense' or a callable; got {cost!r}"
        )
    if mat.size and not np.isfinite(mat).all():
        raise NonFiniteInputError(f"{func}: the cost matrix has NaN or infinite entries")
    r, c = _assign(mat)
    return PlaneMatching(r, c, mat[r, c], mat)
