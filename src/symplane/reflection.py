"""Reflections across planes: the point map, its 4×4 matrix and the inverse construction."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ._internal.backend import (
    as_float64,
    astype,
    cat,
    eigh64,
    eye_like,
    is_float32,
    namespace,
    zeros,
)
from ._internal.checks import as_float, check_finite, check_real, check_shape
from .errors import ArgumentTypeError, DegenerateInputError, ShapeError
from .plane import Plane
from .plane._sets import check_plane

__all__ = ["plane_from_reflection", "reflect", "reflection_matrix"]


def reflect(points: Any, plane: Plane[Any]) -> Any:
    r"""Mirror points across planes: :math:`R(x) = x - 2 (n \cdot x + d)\, n`.

    The reflection is an involution (``reflect(reflect(x)) == x``), an isometry, and fixes the
    points of the plane. It does not depend on the plane's orientation: ``plane`` and
    ``plane.flipped()`` give the same result.

    Parameters
    ----------
    points : array_like or Tensor
        Points to reflect.
    plane : Plane
        Mirror planes; their batch dims broadcast against the points' batch dims.

    Returns
    -------
    ndarray or Tensor
        Reflected points, of the points' kind (numpy or torch, device and dtype kept).

    Shapes
    ------
    - ``points``: ``(..., N, 3)`` (a single plane also takes any ``(..., 3)``)
    - ``plane``: ``(...)``
    - return: ``(..., N, 3)``

    Examples
    --------
    >>> from symplane import Plane, reflect
    >>> reflect([[1.0, 2.0, 3.0]], Plane([0.0, 0.0, 1.0], -1.0))   # mirror z = 1
    array([[ 1.,  2., -1.]])
    """
    func = "reflect"
    if isinstance(points, Plane) and not isinstance(plane, Plane):
        raise ArgumentTypeError(
            f"{func}: the arguments are swapped: `points` got a Plane and `plane` got "
            f"{type(plane).__name__}; the signature is reflect(points, plane)"
        )
    pl = check_plane(plane, func)
    xp = namespace(func, pl.normal, points, names=("plane", "points"))
    p = as_float(points, func, "points", xp=xp, like=pl.normal)
    check_shape(p, func, "points", spec="(..., N, 3)", trailing=(3,))
    if pl.ndim and p.ndim >= 2:
        try:
            np.broadcast_shapes(tuple(p.shape[:-2]), tuple(pl.shape))
        except ValueError:
            raise ShapeError(
                f"{func}: the batch shape {tuple(pl.shape)} of `plane` does not broadcast "
                f"against the batch shape {tuple(p.shape[:-2])} of `points` (shape "
                f"{tuple(p.shape)}, (..., N, 3))"
            ) from None
    check_finite(p, func, "points")
    return pl.reflect(p)


def reflection_matrix(plane: Plane[Any]) -> Any:
    r"""The 4×4 homogeneous matrix of the reflection across ``plane`` (column vectors).

    .. math::

        M = \begin{pmatrix} I - 2 n n^\top & -2 d\, n \\ 0 & 1 \end{pmatrix},
        \qquad M \begin{pmatrix} x \\ 1 \end{pmatrix} = \begin{pmatrix} R(x) \\ 1 \end{pmatrix}.

    Convention: column vectors, ``x' = A x + t`` (pytorch3d uses row vectors: transpose there).

    Parameters
    ----------
    plane : Plane
        Mirror planes.

    Returns
    -------
    ndarray or Tensor
        Reflection matrices, symmetric, orthogonal in the upper-left block, det = -1.

    Shapes
    ------
    - ``plane``: ``(...)``; return: ``(..., 4, 4)``

    Examples
    --------
    >>> from symplane import Plane, reflection_matrix
    >>> reflection_matrix(Plane([1.0, 0.0, 0.0], -2.0))     # x = 2
    array([[-1.,  0.,  0.,  4.],
           [ 0.,  1.,  0.,  0.],
           [ 0.,  0.,  1.,  0.],
           [ 0.,  0.,  0.,  1.]])
    """
    n, d = check_plane(plane, "reflection_matrix").normal, plane.offset
    lin = eye_like(3, n) - 2.0 * n[..., :, None] * n[..., None, :]
    trans = -2.0 * d[..., None] * n
    row = zeros((*plane.shape, 1, 4), like=n)
    row[..., 0, 3] = 1.0
    # Assembled by concatenation, not by writing into zeros, so that torch gradients flow.
    return cat([cat([lin, trans[..., None]], -1), row], -2)


def plane_from_reflection(matrix: Any, *, atol: float | None = None) -> Plane[Any]:
    """Recover the mirror plane from a 4×4 reflection matrix.

    The matrix is validated: its last row must be ``(0, 0, 0, 1)``; its linear part ``A`` must be
    orthogonal, symmetric, with det = -1 and exactly one eigenvalue -1 (trace 1, which excludes
    the point reflection ``-I``); and its translation must be parallel to the normal (no glide).
    The returned normal is canonical (largest-magnitude component positive).

    Parameters
    ----------
    matrix : array_like or Tensor
        Homogeneous reflection matrices (column-vector convention).
    atol : float, optional
        Absolute tolerance of every check on the linear part; the translation check is relative to
        the translation's size. Default ``1e-8`` for float64 and ``1e-4`` for float32.

    Returns
    -------
    Plane
        The mirror planes, of the matrix's kind.

    Shapes
    ------
    - ``matrix``: ``(..., 4, 4)``; return: ``Plane`` of shape ``(...)``

    Raises
    ------
    ShapeError
        If ``matrix`` is not ``(..., 4, 4)``.
    DegenerateInputError
        If a matrix is not a reflection across a plane (the message says which check failed and
        by how much).

    Examples
    --------
    >>> from symplane import Plane, plane_from_reflection, reflection_matrix
    >>> plane_from_reflection(reflection_matrix(Plane([0.0, 3.0, 4.0], 10.0)))
    Plane(normal=[0.  0.6 0.8], offset=2.0)
    >>> import numpy as np
    >>> plane_from_reflection(np.eye(4))
    Traceback (most recent call last):
    ...
    symplane.errors.DegenerateInputError: plane_from_reflection: `matrix` is not a reflection: ...
    """
    func = "plane_from_reflection"
    m = as_float(matrix, func, "matrix")
    check_shape(m, func, "matrix", spec="(..., 4, 4)", trailing=(4, 4))
    check_finite(m, func, "matrix")
    xp = namespace(func, m)
    tol = check_real(atol, func, "atol", low=0.0) if atol is not None else None
    if tol is None:
        tol = 1e-4 if is_float32(m) else 1e-8
    m64 = as_float64(m)
    if math.prod(m.shape[:-2]) == 0:  # an empty batch of matrices: an empty batch of planes
        return Plane.from_unit(
            astype(m64[..., 0, :3], m.dtype), astype(m64[..., 0, 0], m.dtype), validate=False
        )
    lin = m64[..., :3, :3]
    trans = m64[..., :3, 3]
    last = m64[..., 3, :]
    expected_last = xp.zeros_like(last)
    expected_last[..., 3] = 1.0

    def _fail(what: str, value: float, limit: str) -> DegenerateInputError:
        return DegenerateInputError(
            f"{func}: `matrix` is not a reflection: {what} = {value:.3g} ({limit})"
        )

    err = float(xp.abs(last - expected_last).max())
    if err > tol:
        raise _fail("max |last row - (0, 0, 0, 1)|", err, f"tolerance `atol` = {tol:g}")
    lin_t = lin.swapaxes(-1, -2)
    err = float(xp.abs(lin - lin_t).max())
    if err > tol:
        raise _fail("max |A - A^T|", err, f"tolerance `atol` = {tol:g}; a reflection is symmetric")
    eye = eye_like(3, lin)
    err = float(xp.abs(lin_t @ lin - eye).max())
    if err > tol:
        raise _fail(
            "max |A^T A - I|", err, f"tolerance `atol` = {tol:g}; a reflection is orthogonal"
        )
    det = xp.linalg.det(lin)
    if bool((xp.abs(det + 1.0) > tol).any()):
        bad = det[xp.abs(det + 1.0) > tol].reshape(-1)[0]
        raise DegenerateInputError(
            f"{func}: `matrix` is not a reflection: det(A) = {float(bad):.6g} (expected -1)"
        )
    tr = lin[..., 0, 0] + lin[..., 1, 1] + lin[..., 2, 2]
    if bool((xp.abs(tr - 1.0) > 4 * tol).any()):
        bad = tr[xp.abs(tr - 1.0) > 4 * tol].reshape(-1)[0]
        raise _fail("trace(A)", float(bad), "expected 1; -I is a point reflection, not a plane")
    # I - A = 2 n n^T: the normal is its top eigenvector.
    _, vecs = eigh64(0.5 * (eye - lin))
    n = vecs[..., :, 2]
    # t = -2 d n: the offset from the component along n; the rest must vanish (no glide).
    along = (trans * n).sum(axis=-1)
    rest = trans - along[..., None] * n
    rest_norm = xp.sqrt((rest * rest).sum(axis=-1))
    scale = 1.0 + xp.sqrt((trans * trans).sum(axis=-1))
    rel = rest_norm / scale
    if bool((rel > tol).any()):
        raise _fail(
            "|t - (t·n) n| / (1 + |t|)",
            float(rel.max()),
            f"tolerance `atol` = {tol:g}; the translation of a reflection is along its normal",
        )
    return Plane(astype(n, m.dtype), astype(-0.5 * along, m.dtype)).canonical()
