"""The sign-choosing methods of :class:`~symplane.Plane` (kept out of ``plane.py`` for size).

``canonical`` and ``oriented_toward`` are defined here and bound in the class body of
:class:`~symplane.Plane`, where they are documented (their ``__module__`` and ``__qualname__``
are set to the class's).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ._internal.backend import argmax, astype, namespace, take_along
from ._internal.checks import check_real
from .errors import ShapeError

if TYPE_CHECKING:
    from .plane import Plane

__all__ = ["canonical", "canonical_by", "oriented_toward"]


def _dot(a: Any, b: Any) -> Any:
    return (a * b).sum(axis=-1)


def canonical(self: Plane[Any], *, reference: Any = None) -> Plane[Any]:
    """The same planes, oriented by a deterministic sign rule.

    Without ``reference``, the largest-magnitude component of each normal is made positive
    (ties broken by the lowest index). With ``reference`` (a direction, ``(..., 3)``), each
    normal is oriented so that ``n·reference > 0``; normals orthogonal to the reference
    fall back to the component rule.

    Examples
    --------
    >>> from symplane import Plane
    >>> Plane([0.0, -1.0, 0.5], 3.0).canonical()
    Plane(normal=[ 0.         0.89442719 -0.4472136 ], offset=-2.6832815729997477)
    >>> Plane([0.0, -1.0, 0.5], 3.0).canonical(reference=[0, 0, 1])
    Plane(normal=[ 0.         -0.89442719  0.4472136 ], offset=2.6832815729997477)
    """
    func = "Plane.canonical"
    ref = None if reference is None else self._coerce_points(reference, func, "reference")
    return canonical_by(self, ref, func, "reference")


def _check_to_batch(x: Any, batch: tuple[int, ...], func: str, name: str) -> None:
    """Vectors ``(..., 3)`` whose batch broadcasts *to* the planes' (it must not grow it)."""
    try:
        ok = tuple(np.broadcast_shapes(tuple(x.shape[:-1]), batch)) == batch
    except ValueError:
        ok = False
    if not ok:
        raise ShapeError(
            f"{func}: `{name}` of shape {tuple(x.shape)} does not broadcast to the batch shape "
            f"{batch} of the planes"
        )


def canonical_by(self: Plane[Any], ref: Any, func: str, name: str) -> Plane[Any]:
    """:meth:`Plane.canonical` with a checked reference array (or None)."""
    n = self.normal
    xp = namespace(func, n)
    comp = take_along(n, argmax(xp.abs(n), -1)[..., None], -1)[..., 0]
    sign = astype(xp.where(comp < 0, -1.0, 1.0), n.dtype)
    if ref is not None:
        _check_to_batch(ref, self.shape, func, name)
        proj = _dot(n, astype(ref, n.dtype))
        sign = astype(xp.where(proj > 0, 1.0, xp.where(proj < 0, -1.0, sign)), n.dtype)
        sign = xp.broadcast_to(sign, self.shape) if sign.shape != self.shape else sign
    return self.from_unit(n * sign[..., None], self.offset * sign, validate=False)


def oriented_toward(
    self: Plane[Any], point: Any, *, atol: float = 0.0, tie_direction: Any = (1.0, 0.0, 0.0)
) -> Plane[Any]:
    """The same planes, each oriented so that ``point`` lies on its positive side.

    A plane and its flip ``(-n, -d)`` are the same set of points; a signed-distance map is
    defined only once a sign is chosen. This rule picks the sign a *viewer at* ``point``
    can determine: ``n·point + d > 0``. For SDF targets in a camera frame (``point`` the
    camera centre, the origin), the signed distance of every pixel then measures how far it
    is from the plane *towards the camera's side*, whatever sign the annotation stored.

    A plane that passes within ``atol`` of ``point`` (for example a facade's symmetry plane
    seen exactly head-on) has no viewer side; it is oriented by ``tie_direction`` instead:
    ``n·tie_direction > 0`` (default the camera's x axis, so the normal points to the
    image's right), with :meth:`canonical`'s largest-component rule when ``n`` is also
    orthogonal to ``tie_direction``.

    Parameters
    ----------
    point : array_like or Tensor
        The viewpoint; broadcasts against the plane batch.
    atol : float
        Distance below which ``point`` counts as on the plane (in the points' unit).
    tie_direction : array_like or Tensor
        Direction used for planes through ``point``.

    Returns
    -------
    Plane
        The same planes, signs chosen; ``signed_distance(point) >= -atol`` everywhere.

    Shapes
    ------
    - ``point``: ``(..., 3)`` broadcasting against the batch; ``tie_direction``: ``(3,)``
      or ``(..., 3)``; return: the batch shape

    Raises
    ------
    InvalidArgumentError
        If ``atol`` is negative or not finite.
    ShapeError
        If ``point`` or ``tie_direction`` is not ``(..., 3)`` or does not broadcast to the
        batch shape.

    Examples
    --------
    >>> from symplane import Plane
    >>> p = Plane([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]], [-2.0, 0.0])
    >>> p = p.oriented_toward([0.0, 0.0, 0.0])
    >>> p.normal.tolist(), p.offset.tolist()
    ([[-0.0, -0.0, -1.0], [1.0, 0.0, 0.0]], [2.0, 0.0])
    """
    func = "Plane.oriented_toward"
    atol = check_real(atol, func, "atol", low=0.0)
    n = self.normal
    xp = namespace(func, n, point, tie_direction, names=("self", "point", "tie_direction"))
    p = self._coerce_points(point, func, "point")
    tie_ref = self._coerce_points(tie_direction, func, "tie_direction")
    _check_to_batch(p, self.shape, func, "point")
    sd = _dot(n, astype(p, n.dtype)) + self.offset
    tie = canonical_by(self, tie_ref, func, "tie_direction")
    on_plane = xp.abs(sd) <= atol
    tie_sign = (tie.normal * n).sum(-1)  # ±1: the tie rule's sign relative to n
    side = 1.0 - 2.0 * astype(sd < 0, n.dtype)
    sign = xp.where(on_plane, tie_sign, side)
    sign = xp.broadcast_to(sign, self.shape)
    return self.from_unit(n * sign[..., None], self.offset * sign, validate=False)
