"""Lifting pixel matches to 3D: from dense depth maps or from sparse SfM points.

Both lifters return a :class:`Lifted` with a point per pixel, a validity mask (never dropping
rows) and the provenance of each point: the frame it came from and, for sparse geometry, the id of
the 3D point it was taken from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from .._internal.checks import check_instance, check_real, real_array
from .._internal.types import BoolArray, FloatArray, IntArray
from ..camera import unproject_pixels
from ..errors import ArgumentTypeError, InvalidArgumentError, ShapeError
from ._distortion import pixel_rays
from .scene import AnnotationInputError, Frame

__all__ = ["MAX_DEPTH_WINDOW", "Lifted", "lift", "lift_depth", "lift_sparse"]

#: Largest ``window`` of :func:`lift_depth`: the check visits ``(2 window + 1)**2`` offsets, so an
#: unbounded window is an unbounded loop; 64 (a 129-pixel square) is far beyond any useful
#: consistency check around a keypoint.
MAX_DEPTH_WINDOW = 64


@dataclass(frozen=True, eq=False)
class Lifted:
    """3D points of pixels of one frame.

    Attributes
    ----------
    points : ndarray
        World point of each pixel (zeros where ``ok`` is False).
    ok : ndarray of bool
        Whether the pixel could be lifted.
    point_ids : ndarray of int64
        Id of the sparse 3D point used, ``-1`` for depth-map lifting or failures.
    frame : str
        Name of the frame the points came from.

    Shapes
    ------
    - ``points``: ``(N, 3)``; ``ok``, ``point_ids``: ``(N,)``

    Examples
    --------
    >>> Lifted(np.zeros((1, 3)), np.array([False]), np.array([-1]), "a").ok
    array([False])
    """

    points: FloatArray
    ok: BoolArray
    point_ids: IntArray
    frame: str


def _check_uv(uv: npt.ArrayLike, func: str) -> FloatArray:
    a = real_array(uv, func, "uv")
    if a.ndim != 2 or a.shape[1] != 2:
        raise ShapeError(f"{func}: `uv` must have shape (N, 2); got {a.shape}")
    return a


def _check_window(window: object, func: str) -> int:
    if isinstance(window, bool) or not isinstance(window, (int, np.integer)):
        raise ArgumentTypeError(
            f"{func}: `window` must be an integer; got {type(window).__name__} {window!r}"
        )
    if not 0 <= window <= MAX_DEPTH_WINDOW:
        raise InvalidArgumentError(
            f"{func}: `window` must be in [0, {MAX_DEPTH_WINDOW}]; got {window}"
        )
    return int(window)


def lift_depth(
    frame: Frame, uv: npt.ArrayLike, *, max_relative_step: float = 0.02, window: int = 1
) -> Lifted:
    """Lift pixels with the frame's depth map (bilinear depth at the sub-pixel position).

    A pixel is lifted only if every depth in the ``(2 window + 1)``-square around its nearest
    pixel is valid and the depths agree to ``max_relative_step`` (max/min - 1): features on
    depth discontinuities (silhouettes, which SIFT likes) would otherwise get the depth of the
    background or an average of both sides.

    A depth map smaller than the image (a uniform downscale, such as the maps of
    :func:`~symplane.annotate.stereo_depth`) is read at the pixel's position in the map,
    ``(u + 0.5) w / W - 0.5``; the window is in map pixels. With ``frame.distortion`` the
    pixel's ray is that of its undistorted position (:mod:`symplane.annotate.scene`).

    Parameters
    ----------
    frame : Frame
        A frame with ``depth``.
    uv : array_like
        Pixels (OpenCV centres, full image resolution).
    max_relative_step : float
        Largest relative depth spread accepted in the window.
    window : int
        Half-size of the consistency window, from 0 (the pixel alone) to
        :data:`MAX_DEPTH_WINDOW` (64). No pixel is lifted when the window is larger than the
        depth map.

    Returns
    -------
    Lifted
        World points from the interpolated depth, the mask of lifted pixels, and
        ``point_ids`` all ``-1`` (a depth map carries no point identities).

    Raises
    ------
    AnnotationInputError
        If the frame has no depth map.
    ShapeError
        If ``uv`` is not ``(N, 2)``.
    InvalidArgumentError
        If ``window`` is not in ``[0, MAX_DEPTH_WINDOW]`` (:class:`ArgumentTypeError`, also a
        :class:`TypeError`, if it is not an integer), ``max_relative_step`` is negative or NaN,
        ``frame`` is not a Frame or ``uv`` is complex or not numeric.

    Shapes
    ------
    - ``uv``: ``(N, 2)``; ``frame.depth``: ``(H, W)`` or a uniform downscale ``(h, w)``
    - result: ``points`` ``(N, 3)``, ``ok`` and ``point_ids`` ``(N,)``

    Examples
    --------
    >>> from symplane.camera import intrinsics_matrix
    >>> depth = np.full((5, 5), 2.0); depth[:, 4] = 9.0
    >>> f = Frame("a", intrinsics_matrix(10, 10, 2, 2), np.eye(4), 5, 5, depth=depth)
    >>> r = lift_depth(f, [[2.0, 2.0], [3.5, 2.0]])
    >>> r.points[0], r.ok
    (array([0., 0., 2.]), array([ True, False]))
    >>> lift_depth(f, np.zeros((0, 2)), window=10**6)
    Traceback (most recent call last):
    ...
    symplane.errors.InvalidArgumentError: lift_depth: `window` must be in [0, 64]; got 1000000
    """
    func = "lift_depth"
    check_instance(frame, Frame, func, name="frame")
    if frame.depth is None:
        raise AnnotationInputError(f"{func}: frame {frame.name!r} has no depth map")
    window = _check_window(window, func)
    # inf: no consistency check at all
    step = check_real(max_relative_step, func, "max_relative_step", low=0.0, allow_inf=True)
    pix = _check_uv(uv, func)
    depth = np.asarray(frame.depth, dtype=np.float64)
    h, w = depth.shape
    good = np.isfinite(depth) & (depth > 0)
    if frame.valid is not None:
        good &= frame.valid
    z = np.where(good, depth, np.nan)
    n = len(pix)
    if 2 * window + 1 > min(h, w):  # no window fits in the map: nothing can be checked
        return Lifted(np.zeros((n, 3)), np.zeros(n, bool), np.full(n, -1, np.int64), frame.name)
    sx, sy = frame.depth_scale
    # The pixel's position in the depth map (the identity for a map of the image's size).
    with np.errstate(over="ignore", invalid="ignore"):
        pm = pix if (sx, sy) == (1.0, 1.0) else (pix + 0.5) * np.array([sx, sy]) - 0.5
    # The window's pixels must lie in the map; compared in float before rounding, so that
    # a far-off (or 1e300) pixel is rejected instead of overflowing the integer cast.
    ok: BoolArray = np.asarray(np.isfinite(pm).all(axis=1))
    ok &= (pm[:, 0] > window - 1) & (pm[:, 0] < w - window) & (pm[:, 1] > window - 1)
    ok &= pm[:, 1] < h - window
    r = np.rint(np.where(ok[:, None], pm, 0.0)).astype(np.int64)
    ok &= (
        (r[:, 0] >= window) & (r[:, 0] < w - window) & (r[:, 1] >= window) & (r[:, 1] < h - window)
    )
    zmin = np.full(n, np.inf)
    zmax = np.full(n, -np.inf)
    rc = np.where(ok[:, None], r, window)
    for dv in range(-window, window + 1):
        for du in range(-window, window + 1):
            vals = z[rc[:, 1] + dv, rc[:, 0] + du]
            bad = ~np.isfinite(vals)
            ok &= ~bad
            zmin = np.fmin(zmin, vals)
            zmax = np.fmax(zmax, vals)
    with np.errstate(invalid="ignore", divide="ignore"):
        ok &= zmax <= zmin * (1.0 + step)
    # Bilinear interpolation inside the (consistent, valid) window.
    p = np.where(ok[:, None], pm, rc.astype(np.float64))
    u0 = np.clip(np.floor(p[:, 0]).astype(np.int64), 0, w - 2)
    v0 = np.clip(np.floor(p[:, 1]).astype(np.int64), 0, h - 2)
    fu = np.clip(p[:, 0] - u0, 0.0, 1.0)
    fv = np.clip(p[:, 1] - v0, 0.0, 1.0)
    zz = np.where(good, depth, 0.0)
    zi = (
        zz[v0, u0] * (1 - fu) * (1 - fv)
        + zz[v0, u0 + 1] * fu * (1 - fv)
        + zz[v0 + 1, u0] * (1 - fu) * fv
        + zz[v0 + 1, u0 + 1] * fu * fv
    )
    corners_ok = good[v0, u0] & good[v0, u0 + 1] & good[v0 + 1, u0] & good[v0 + 1, u0 + 1]
    zi = np.where(corners_ok, zi, np.nan_to_num(z[rc[:, 1], rc[:, 0]]))
    ok &= zi > 0
    src = np.where(ok[:, None], pix, 0.0)
    pts = _unproject(frame, src, np.where(ok, zi, 1.0), ok=ok)
    pts[~ok] = 0.0
    return Lifted(pts, ok, np.full(n, -1, np.int64), frame.name)


def _unproject(frame: Frame, uv: FloatArray, z: FloatArray, ok: BoolArray) -> FloatArray:
    """World points of pixels ``uv`` at z-depths ``z``; ``ok`` is cleared where no ray exists."""
    if frame.distortion is None:
        return unproject_pixels(uv, z, frame.K, cam_from_world=frame.cam_from_world)
    rays, defined = pixel_rays(uv, frame.K, frame.distortion)
    ok &= defined
    pose = np.asarray(frame.cam_from_world, dtype=np.float64)
    xc = rays * z[:, None] - pose[:3, 3]
    out: FloatArray = xc @ pose[:3, :3]  # R^T (x_cam - t), row-wise
    return out


def lift_sparse(frame: Frame, uv: npt.ArrayLike, *, radius: float = 3.0) -> Lifted:
    """Lift pixels with the nearest triangulated keypoint of the frame within ``radius`` pixels.

    Parameters
    ----------
    frame : Frame
        A frame with ``sparse`` geometry.
    uv : array_like
        Pixels (OpenCV centres, full resolution).
    radius : float
        Largest pixel distance to the keypoint.

    Returns
    -------
    Lifted
        The nearest keypoint's 3D point and its id (``-1`` where no keypoint is that close).

    Raises
    ------
    ShapeError
        If ``uv`` is not ``(N, 2)``.
    AnnotationInputError
        If the frame has no sparse geometry (``frame.sparse`` is None).
    InvalidArgumentError
        If ``radius`` is negative or NaN; :class:`ArgumentTypeError` if ``frame`` is not a
        Frame or ``uv`` is complex or not numeric.

    Shapes
    ------
    - ``uv``: ``(N, 2)`` queries against the ``(M, 2)`` keypoints of ``frame.sparse``
    - result: ``points`` ``(N, 3)``, ``ok`` and ``point_ids`` ``(N,)``

    Examples
    --------
    >>> from symplane.annotate.scene import SparseGeometry
    >>> g = SparseGeometry(np.array([[10.0, 10.0]]), np.array([[1.0, 2.0, 3.0]]), np.array([7]))
    >>> f = Frame("a", np.eye(3), np.eye(4), 20, 20, sparse=g)
    >>> r = lift_sparse(f, [[11.0, 10.0], [15.0, 15.0]])
    >>> r.points[0], r.ok, r.point_ids
    (array([1., 2., 3.]), array([ True, False]), array([ 7, -1]))
    """
    func = "lift_sparse"
    check_instance(frame, Frame, func, name="frame")
    if frame.sparse is None:
        raise AnnotationInputError(f"{func}: frame {frame.name!r} has no sparse geometry")
    # inf: the nearest keypoint however far (the k-d tree's own default bound)
    radius = check_real(radius, func, "radius", low=0.0, allow_inf=True)
    pix = _check_uv(uv, func)
    n = len(pix)
    g = frame.sparse
    if len(g) == 0 or n == 0:
        return Lifted(np.zeros((n, 3)), np.zeros(n, bool), np.full(n, -1, np.int64), frame.name)
    tree = cKDTree(g.uv)
    finite: BoolArray = np.asarray(np.isfinite(pix).all(axis=1))
    dist, idx = tree.query(np.where(finite[:, None], pix, 0.0), k=1, distance_upper_bound=radius)
    ok = finite & np.isfinite(dist) & (idx < len(g))
    safe = np.where(ok, idx, 0)
    pts = np.where(ok[:, None], g.xyz[safe], 0.0)
    ids = np.where(ok, g.point_ids[safe], -1).astype(np.int64)
    return Lifted(pts, ok, ids, frame.name)


def lift(frame: Frame, uv: npt.ArrayLike, *, sparse_radius: float = 3.0) -> Lifted:
    """Lift with the depth map when the frame has one, with its sparse points where it fails.

    A frame with both (a photo with SfM points and a dense depth map) lifts each pixel from the
    depth map, and the pixels the map cannot lift (a hole, a depth edge) from the nearest
    triangulated keypoint, so dense depth never lifts fewer matches than the points alone.

    Parameters
    ----------
    frame : Frame
        The frame.
    uv : array_like
        Pixels.
    sparse_radius : float
        See :func:`lift_sparse`.

    Returns
    -------
    Lifted
        The points; ``point_ids`` are those of the pixels lifted from sparse points.

    Raises
    ------
    AnnotationInputError
        If the frame has neither depth nor sparse geometry.
    ShapeError, InvalidArgumentError
        As :func:`lift_depth` and :func:`lift_sparse` (``sparse_radius`` as their ``radius``).

    Shapes
    ------
    - ``uv``: ``(N, 2)``; result ``(N, 3)``

    Examples
    --------
    >>> f = Frame("a", np.eye(3), np.eye(4), 4, 4)
    >>> lift(f, np.zeros((1, 2)))
    Traceback (most recent call last):
    ...
    symplane.errors.AnnotationInputError: lift: frame 'a' has neither a depth map nor ...
    """
    func = "lift"
    check_instance(frame, Frame, func, name="frame")
    check_real(sparse_radius, func, "sparse_radius", low=0.0, allow_inf=True)
    _check_uv(uv, func)
    if frame.depth is not None:
        dense = lift_depth(frame, uv)
        if frame.sparse is None or dense.ok.all():
            return dense
        rest = lift_sparse(frame, uv, radius=sparse_radius)
        use = ~dense.ok & rest.ok
        return Lifted(
            np.where(use[:, None], rest.points, dense.points),
            dense.ok | use,
            np.where(use, rest.point_ids, -1).astype(np.int64),
            frame.name,
        )
    if frame.sparse is not None:
        return lift_sparse(frame, uv, radius=sparse_radius)
    raise AnnotationInputError(
        f"lift: frame {frame.name!r} has neither a depth map nor sparse 3D points to lift with"
    )
