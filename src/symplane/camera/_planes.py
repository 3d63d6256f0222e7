"""Planes seen by a camera: an in-plane basis, the part of a plane a scene covers, its image.

The plane geometry used for drawing: an in-plane basis (:func:`symplane.viz.plane_basis`), the
part of a plane a scene covers (:func:`symplane.camera.plane_extent`) and its near-clipped
projection into an image (:func:`symplane.camera.project_plane`). Host float64 numpy.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._internal.backend import to_numpy64
from .._internal.checks import check_real, host_points
from .._internal.types import FloatArray
from ..errors import DegenerateInputError, InvalidArgumentError, ShapeError
from ..plane import Plane
from ..plane._sets import check_plane
from ._pinhole import cam_to_pixels, check_k, check_overflow, check_pose, transform_points


def plane_basis(plane: Plane[Any]) -> tuple[FloatArray, FloatArray]:
    """``(e1, e2)``, two unit vectors spanning each plane (documented at :func:`viz.plane_basis`).

    Checks only that ``plane`` is a Plane: callers pass validated planes (``viz.plane_basis``
    checks a user's).
    """
    n = to_numpy64(check_plane(plane, "plane_basis").normal)
    axis = np.eye(3)[np.abs(n).argmin(axis=-1)]
    e1 = axis - (axis * n).sum(-1, keepdims=True) * n
    e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
    e2 = np.cross(n, e1)
    return e1, e2


def clip_polygon_near(polygon_cam: FloatArray, near: float, *, keep_on_plane: bool) -> FloatArray:
    """Sutherland–Hodgman clip of a camera-frame polygon ``(M, 3)`` to the half-space ``z > near``.

    With ``keep_on_plane`` a corner exactly at ``z = near`` counts as inside (``z >= near``).
    Returns the clipped corners in order, ``(M', 3)`` with ``M' <= 2 M`` (``(0, 3)`` when none).
    """
    out: list[FloatArray] = []
    m = len(polygon_cam)
    for i in range(m):
        a, b = polygon_cam[i], polygon_cam[(i + 1) % m]
        ina = a[2] >= near if keep_on_plane else a[2] > near
        inb = b[2] >= near if keep_on_plane else b[2] > near
        if ina:
            out.append(a)
        if ina != inb:
            s = (near - a[2]) / (b[2] - a[2])
            out.append(a + s * (b - a))
    return np.stack(out) if out else np.zeros((0, 3))


def plane_extent(
    plane: Plane[Any], points: Any, *, band: float, quantiles: tuple[float, float] = (0.02, 0.98)
) -> FloatArray:
    """The part of a plane that the scene covers: a rectangle over the points near it.

    Points within ``band`` of the plane are projected onto it; the rectangle spans the given
    quantiles of their in-plane coordinates (in the basis of :func:`symplane.viz.plane_basis`).
    When fewer than 3 points are that close, all points are used.

    Parameters
    ----------
    plane : Plane
        One plane (batch shape ``()``).
    points : array_like
        Scene points, world frame.
    band : float
        Distance to the plane within which a point counts as on it.
    quantiles : (float, float)
        Lower and upper quantiles of the in-plane coordinates.

    Returns
    -------
    ndarray
        The rectangle's corners, in order around it, on the plane.

    Raises
    ------
    ShapeError
        If ``plane`` is batched or ``points`` is not ``(N, 3)``.
    DegenerateInputError
        If ``points`` is empty.

    Shapes
    ------
    - ``points``: ``(N, 3)``; return: ``(4, 3)``

    Examples
    --------
    >>> from symplane import Plane
    >>> pts = np.array([[0.0, y, z] for y in (-1, 1) for z in (0, 2)] + [[5.0, 0, 0]])
    >>> plane_extent(Plane([1.0, 0, 0], 0.0), pts, band=0.1, quantiles=(0.0, 1.0))
    array([[ 0., -1.,  0.],
           [ 0.,  1.,  0.],
           [ 0.,  1.,  2.],
           [ 0., -1.,  2.]])
    """
    func = "plane_extent"
    pl = check_plane(plane, func).as_numpy().to(dtype=np.float64)
    if pl.shape != ():
        raise ShapeError(f"{func}: `plane` must be a single plane; got batch shape {pl.shape}")
    band = check_real(band, func, "band", low=0.0)
    q = quantiles if isinstance(quantiles, tuple | list) and len(quantiles) == 2 else None
    if q is None:
        raise InvalidArgumentError(
            f"{func}: `quantiles` must be a pair (low, high); got {quantiles!r}"
        )
    lo_q = check_real(q[0], func, "quantiles", low=0.0, high=1.0)
    hi_q = check_real(q[1], func, "quantiles", low=0.0, high=1.0)
    if not lo_q < hi_q:
        raise InvalidArgumentError(
            f"{func}: `quantiles` must satisfy low < high; got {quantiles!r}"
        )
    x = host_points(points, func, "points", width=3).reshape(-1, 3)
    if len(x) == 0:
        raise DegenerateInputError(f"{func}: `points` is empty")
    n, d = np.asarray(pl.normal), float(pl.offset)
    sd = x @ n + d
    near = np.abs(sd) <= band
    sel = x[near] if near.sum() >= 3 else x
    proj = sel - (sel @ n + d)[:, None] * n
    e1, e2 = plane_basis(pl)
    a, b = proj @ e1, proj @ e2
    a0, a1 = np.quantile(a, [lo_q, hi_q])
    b0, b1 = np.quantile(b, [lo_q, hi_q])
    base = -d * n
    corners = [base + ca * e1 + cb * e2 for ca, cb in ((a0, b0), (a1, b0), (a1, b1), (a0, b1))]
    return np.asarray(np.stack(corners) + 0.0)


def project_plane(polygon: Any, K: Any, cam_from_world: Any, *, near: float = 1e-3) -> FloatArray:
    """Project a planar polygon (e.g. from :func:`plane_extent`) into an image, for drawing.

    The polygon is clipped against the camera's near plane ``z = near`` (Sutherland–Hodgman)
    before projection, so parts behind the camera never wrap around. The result may extend
    beyond the image; drawing code clips it.

    Parameters
    ----------
    polygon : array_like
        Polygon corners in world coordinates, in order.
    K : array_like
        Intrinsics.
    cam_from_world : array_like
        Pose.
    near : float
        Near-plane depth.

    Returns
    -------
    ndarray
        Pixel coordinates of the clipped polygon's corners (OpenCV centres); ``(0, 2)`` when
        it lies entirely behind the camera.

    Raises
    ------
    ShapeError
        If ``polygon`` is not ``(M, 3)``.

    Shapes
    ------
    - ``polygon``: ``(M, 3)``; return: ``(M', 2)`` with ``M' <= 2 M``

    Examples
    --------
    >>> from symplane.camera import intrinsics_matrix
    >>> K = intrinsics_matrix(100.0, 100.0, 50.0, 50.0)
    >>> quad = np.array([[-1.0, -1, 4], [1, -1, 4], [1, 1, 4], [-1, 1, 4]])
    >>> project_plane(quad, K, np.eye(4))
    array([[25., 25.],
           [75., 25.],
           [75., 75.],
           [25., 75.]])
    >>> project_plane(quad - [0, 0, 8], K, np.eye(4)).shape
    (0, 2)
    """
    func = "project_plane"
    near = check_real(near, func, "near", low=0.0, low_open=True)
    poly = host_points(polygon, func, "polygon", width=3)
    if poly.ndim != 2:
        raise ShapeError(f"{func}: `polygon` must have shape (M, 3); got {poly.shape}")
    k = check_k(K, func)
    p = check_pose(cam_from_world, func)
    return project_polygon(poly, k, p, near=near, func=func, name="polygon")


def project_polygon(
    poly: FloatArray, k: FloatArray, pose: FloatArray, near: float, func: str, name: str
) -> FloatArray:
    """:func:`project_plane` of checked arguments; overflow named for ``func`` and ``name``."""
    moved = transform_points(poly, pose)
    what = f"`{name}` holds values too large for `cam_from_world`"
    check_overflow(moved, func, f"the transformed corners ({what})")
    cam = clip_polygon_near(moved, near, keep_on_plane=True)
    if len(cam) == 0:
        return np.zeros((0, 2))
    uv = cam_to_pixels(cam, k)  # every corner has z >= near > 0
    check_overflow(uv, func, f"the pixel coordinates ({what} and `K`)")
    return uv
