"""Which symmetry planes an image can see: the ArchSym visibility heuristic.

A plane is *visible* in an image if, inside the central crop (80 % of the width and height), at
least ``min_pixels`` (1000) pixels have valid geometry and at least ``min_fraction`` (5 %) of those
pixels lie strictly on each side of the plane. The geometry comes either from a depth map with
intrinsics and an OpenCV ``cam_from_world`` pose, or from a point map in world coordinates.

Set-level code: numpy or torch input, host computation in float64, numpy output (not
differentiable).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ._internal.checks import check_int, check_real, host_f64
from ._internal.types import BoolArray, FloatArray, IntArray
from .camera._pinhole import pixel_rays
from .errors import DegenerateInputError, InvalidArgumentError, NonFiniteInputError, ShapeError
from .plane._sets import bool_mask, plane_set

__all__ = ["SideCounts", "plane_side_counts", "visible_planes"]


@dataclass(frozen=True, eq=False, slots=True)
class SideCounts:
    """Pixel counts behind the visibility decision.

    Attributes
    ----------
    n_valid : int
        Valid pixels in the central crop.
    n_positive, n_negative : ndarray of int64
        Valid crop pixels strictly on the positive / negative side of each plane.

    Shapes
    ------
    - ``n_positive``, ``n_negative``: ``(M,)``

    Examples
    --------
    >>> from symplane import Plane
    >>> pm = np.zeros((10, 10, 3)); pm[..., 0] = np.linspace(-1, 1, 10)[None, :]
    >>> c = plane_side_counts(Plane([1.0, 0, 0], 0.0), point_map=pm)
    >>> c.n_valid, c.n_positive, c.n_negative
    (64, array([32]), array([32]))
    """

    n_valid: int
    n_positive: IntArray
    n_negative: IntArray


def _crop_slices(h: int, w: int, crop: float) -> tuple[slice, slice]:
    """The central crop: rows ``[floor(h (1 - crop) / 2), h - that)``, same for columns."""
    r0 = math.floor(h * (1.0 - crop) / 2.0 + 1e-9)
    c0 = math.floor(w * (1.0 - crop) / 2.0 + 1e-9)
    return slice(r0, h - r0), slice(c0, w - c0)


def _valid_mask(valid: Any, shape: tuple[int, ...], func: str, geometry: str) -> BoolArray:
    v = bool_mask(valid, func, "valid")
    if v.shape != shape:
        raise ShapeError(
            f"{func}: `valid` must have the shape of the map (`{geometry}`) {shape}; got {v.shape}"
        )
    return v


def _check_intrinsics(intrinsics: Any, func: str) -> FloatArray:
    k = host_f64(intrinsics, func, "intrinsics")
    if k.shape != (3, 3):
        raise ShapeError(f"{func}: `intrinsics` must have shape (3, 3); got {k.shape}")
    if not np.isfinite(k).all():
        raise NonFiniteInputError(f"{func}: `intrinsics` must be finite")
    return k


def _camera_points(
    depth: Any, intrinsics: Any, cam_from_world: Any, crop: float, valid: Any, func: str
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Camera-frame points of the valid crop pixels and the world→camera ``(R, t)``."""
    z = host_f64(depth, func, "depth")
    if z.ndim != 2:
        raise ShapeError(f"{func}: `depth` must have shape (H, W); got {z.shape}")
    k = _check_intrinsics(intrinsics, func)
    pose = host_f64(cam_from_world, func, "cam_from_world")
    if pose.shape not in ((4, 4), (3, 4)):
        raise ShapeError(
            f"{func}: `cam_from_world` must have shape (4, 4) or (3, 4); got {pose.shape}"
        )
    if not np.isfinite(pose).all():
        raise NonFiniteInputError(f"{func}: `cam_from_world` must be finite")
    rows, cols = _crop_slices(z.shape[0], z.shape[1], crop)
    zc = z[rows, cols]
    ok = np.isfinite(zc) & (zc > 0)
    if valid is not None:
        ok &= _valid_mask(valid, z.shape, func, geometry="depth")[rows, cols]
    vv, uu = np.nonzero(ok)
    u = uu + cols.start
    v_ = vv + rows.start
    zz = zc[ok]
    # OpenCV pinhole: pixel (u, v) = column, row of the pixel centre; x_cam = z K^-1 [u, v, 1].
    try:
        rays = pixel_rays(u.astype(np.float64), v_.astype(np.float64), k)
    except np.linalg.LinAlgError:  # a singular K (zero focal lengths, repeated rows) has no rays
        raise DegenerateInputError(
            f"{func}: `intrinsics` must be an invertible pinhole matrix; got {k.tolist()}"
        ) from None
    return rays * zz[:, None], pose[:3, :3], pose[:3, 3]


def plane_side_counts(
    planes: Any,
    *,
    depth: Any = None,
    intrinsics: Any = None,
    cam_from_world: Any = None,
    point_map: Any = None,
    valid: Any = None,
    crop: float = 0.8,
) -> SideCounts:
    """Count the valid central-crop pixels on each side of each plane.

    Give either ``depth`` with ``intrinsics`` and ``cam_from_world``, or ``point_map``. A pixel is
    valid when its depth is finite and positive (or its point finite) and ``valid`` (if given) is
    true there. Pixels exactly on a plane count for neither side.

    Parameters
    ----------
    planes : Plane or array_like or Tensor
        Planes in world coordinates, shape ``()``/``(M,)`` or equations ``(M, 4)``.
    depth : array_like, optional
        Depth map (z along the optical axis).
    intrinsics : array_like, optional
        Pinhole matrix ``K``; pixel ``(u, v)`` is column ``u``, row ``v`` (OpenCV, integer pixel
        centres).
    cam_from_world : array_like, optional
        OpenCV world→camera pose (x right, y down, z forward): ``x_cam = R x_world + t``.
    point_map : array_like, optional
        World points per pixel.
    valid : array_like of bool, optional
        Extra validity mask.
    crop : float
        Fraction of the width and height kept, centred; in ``(0, 1]``.

    Returns
    -------
    SideCounts
        The counts.

    Raises
    ------
    ShapeError
        On wrong shapes.
    ValueError
        If neither or both geometry sources are given, or ``crop`` is outside ``(0, 1]``.

    Shapes
    ------
    - ``depth``, ``valid``: ``(H, W)``; ``point_map``: ``(H, W, 3)``; ``intrinsics``: ``(3, 3)``;
      ``cam_from_world``: ``(4, 4)`` or ``(3, 4)``; ``planes``: ``(M,)``

    Examples
    --------
    >>> from symplane import Plane
    >>> K = np.array([[50.0, 0, 49.5], [0, 50.0, 49.5], [0, 0, 1]])
    >>> c = plane_side_counts(Plane([1.0, 0, 0], 0.0), depth=np.full((100, 100), 2.0),
    ...                       intrinsics=K, cam_from_world=np.eye(4))
    >>> c.n_valid, c.n_positive, c.n_negative
    (6400, array([3200]), array([3200]))
    """
    return _side_counts(
        planes,
        depth,
        intrinsics,
        cam_from_world=cam_from_world,
        point_map=point_map,
        valid=valid,
        crop=crop,
        func="plane_side_counts",
    )


def _side_counts(
    planes: Any,
    depth: Any,
    intrinsics: Any,
    cam_from_world: Any,
    point_map: Any,
    valid: Any,
    crop: Any,
    func: str,
) -> SideCounts:
    crop = check_real(crop, func, "crop", low=0.0, high=1.0, low_open=True)
    n, d = plane_set(planes, func, "planes", need_offset=True)
    if (point_map is None) == (depth is None):
        raise InvalidArgumentError(
            f"{func}: give either `depth` (with `intrinsics` and `cam_from_world`) or "
            "`point_map`, not both or neither"
        )
    if point_map is not None:
        pm = host_f64(point_map, func, "point_map")
        if pm.ndim != 3 or pm.shape[2] != 3:
            raise ShapeError(f"{func}: `point_map` must have shape (H, W, 3); got {pm.shape}")
        rows, cols = _crop_slices(pm.shape[0], pm.shape[1], crop)
        pc = pm[rows, cols]
        ok = np.isfinite(pc).all(axis=2)
        if valid is not None:
            ok &= _valid_mask(valid, pm.shape[:2], func, geometry="point_map")[rows, cols]
        pts = pc[ok]
    else:
        if intrinsics is None or cam_from_world is None:
            raise InvalidArgumentError(f"{func}: `depth` needs `intrinsics` and `cam_from_world`")
        pts, rot, trans = _camera_points(
            depth, intrinsics, cam_from_world, crop=crop, valid=valid, func=func
        )
        # Move the planes into the camera frame instead of the points into the world frame.
        with np.errstate(over="ignore", invalid="ignore"):
            n_cam = n @ rot.T
            d = d - n_cam @ trans
        n = n_cam
    with np.errstate(over="ignore", invalid="ignore"):
        s = pts @ n.T + d  # (P, M)
    if not np.isfinite(s).all():
        source = "`point_map`" if point_map is not None else "`depth` or `cam_from_world`"
        raise NonFiniteInputError(
            f"{func}: the signed distances overflow float64; {source} or the offsets of "
            "`planes` are too large"
        )
    return SideCounts(
        len(pts),
        (s > 0).sum(axis=0).astype(np.int64),
        (s < 0).sum(axis=0).astype(np.int64),
    )


def visible_planes(
    planes: Any,
    *,
    depth: Any = None,
    intrinsics: Any = None,
    cam_from_world: Any = None,
    point_map: Any = None,
    valid: Any = None,
    crop: float = 0.8,
    min_pixels: int = 1000,
    min_fraction: float = 0.05,
) -> npt.NDArray[np.bool_]:
    """The ArchSym visibility of each plane in one image.

    A plane is visible iff the central crop has at least ``min_pixels`` valid pixels and at
    least ``min_fraction`` of them lie strictly on each side of the plane (both comparisons
    non-strict, ``>=``). See :func:`plane_side_counts` for the geometry inputs.

    Parameters
    ----------
    planes : Plane or array_like or Tensor
        Planes in world coordinates.
    depth, intrinsics, cam_from_world, point_map, valid, crop
        As in :func:`plane_side_counts`.
    min_pixels : int
        Minimum number of valid crop pixels (paper: 1000).
    min_fraction : float
        Minimum fraction of valid pixels on each side (paper: 0.05), in ``[0, 0.5]``.

    Returns
    -------
    ndarray of bool
        Visibility per plane.

    Raises
    ------
    ShapeError
        On wrong shapes.
    ValueError
        On a negative ``min_pixels``, a ``min_fraction`` outside ``[0, 0.5]`` or a bad geometry
        specification.

    Shapes
    ------
    - ``planes``: ``(M,)``; return: ``(M,)``

    Examples
    --------
    >>> from symplane import Plane
    >>> K = np.array([[50.0, 0, 49.5], [0, 50.0, 49.5], [0, 0, 1]])
    >>> planes = Plane([[1.0, 0, 0], [1.0, 0, 0]], [0.0, -1.5])   # x = 0 and x = 1.5
    >>> visible_planes(planes, depth=np.full((100, 100), 2.0), intrinsics=K,
    ...                cam_from_world=np.eye(4))
    array([ True, False])
    """
    func = "visible_planes"
    min_pixels = check_int(min_pixels, func, "min_pixels", low=0)
    frac = check_real(min_fraction, func, "min_fraction", low=0.0, high=0.5)
    c = _side_counts(
        planes,
        depth,
        intrinsics,
        cam_from_world=cam_from_world,
        point_map=point_map,
        valid=valid,
        crop=crop,
        func=func,
    )
    need = frac * c.n_valid
    enough = c.n_valid >= int(min_pixels) and c.n_valid > 0
    return np.asarray(enough & (c.n_positive >= need) & (c.n_negative >= need), dtype=bool)
