r"""Pinhole cameras in one place: intrinsics, OpenCV poses, (un)projection and image flips.

Conventions
-----------
- **Camera frame** (OpenCV): x right, y down, z forward.
- **Pose**: ``cam_from_world`` is a rigid ``(4, 4)`` (or ``(3, 4)``) matrix with
  :math:`x_{cam} = R\,x_{world} + t` (column vectors). The camera centre is :math:`-R^\top t`.
- **Pixels** (OpenCV): pixel ``(u, v)`` is column ``u``, row ``v``, and the *centre* of the
  top-left pixel is ``(0, 0)``; ``K`` maps camera points to these coordinates,
  :math:`[u, v, 1]^\top \propto K x_{cam}`.
- **COLMAP** puts the centre of the top-left pixel at ``(0.5, 0.5)``: a COLMAP keypoint or
  principal point is converted to OpenCV by subtracting 0.5 (:func:`colmap_to_opencv_pixels`).
- **Depth** is the z coordinate in the camera frame (not the distance along the ray); a depth
  that is not finite or not positive is invalid.
- **Horizontal flip** of an image of width ``W``: the pixel with centre ``u`` moves to
  ``W - 1 - u`` in OpenCV's convention (``W - u`` in COLMAP's), ``v`` is unchanged. The flipped
  image is an ordinary pinhole image with intrinsics :math:`K' = F K D` and the improper pose
  :math:`D\,[R \mid t]`, where :math:`F` is the pixel flip and :math:`D = \mathrm{diag}(-1, 1, 1)`
  (:func:`flip_camera`).

Everything here is host numpy in float64, except :func:`flip_pixels`, which also maps torch
tensors to tensors.
"""

from __future__ import annotations

import math
from typing import Any, Literal, NamedTuple

import numpy as np
import numpy.typing as npt

from ._backend import is_torch
from ._types import BoolArray, FloatArray
from .errors import DegenerateInputError, InvalidArgumentError, NonFiniteInputError, ShapeError
from .plane import Plane

__all__ = [
    "PixelConvention",
    "PointMap",
    "Projection",
    "camera_center",
    "colmap_to_opencv_pixels",
    "flip_camera",
    "flip_image",
    "flip_intrinsics",
    "flip_pixels",
    "intrinsics_matrix",
    "invert_pose",
    "opencv_to_colmap_pixels",
    "plane_extent",
    "project_plane",
    "project_points",
    "scale_intrinsics",
    "unproject_depth",
    "unproject_pixels",
]

PixelConvention = Literal["opencv", "colmap"]

_FLIP = np.diag([-1.0, 1.0, 1.0])


def _f64(x: Any, func: str, name: str) -> FloatArray:
    a = np.asarray(x.detach().cpu().numpy() if is_torch(x) else x, dtype=np.float64)
    if not np.isfinite(a).all():
        raise NonFiniteInputError(f"{func}: `{name}` must be finite")
    return a


def _check_k(k: Any, func: str) -> FloatArray:
    a = _f64(k, func, "K")
    if a.shape != (3, 3):
        raise ShapeError(f"{func}: `K` must have shape (3, 3); got {a.shape}")
    if a[0, 0] == 0 or a[1, 1] == 0 or not np.allclose(a[2], [0.0, 0.0, 1.0]):
        raise DegenerateInputError(
            f"{func}: `K` must have non-zero focal lengths and last row [0, 0, 1]; got {a.tolist()}"
        )
    return a


def _check_pose(pose: Any, func: str, name: str = "cam_from_world") -> FloatArray:
    a = _f64(pose, func, name)
    if a.shape not in ((4, 4), (3, 4)):
        raise ShapeError(f"{func}: `{name}` must have shape (4, 4) or (3, 4); got {a.shape}")
    out = np.eye(4)
    out[:3] = a[:3]
    return out


def _check_points(x: Any, func: str, name: str, width: int) -> FloatArray:
    a = _f64(x, func, name)
    if a.ndim < 1 or a.shape[-1] != width:
        raise ShapeError(f"{func}: `{name}` must have shape (..., {width}); got {a.shape}")
    return a


def intrinsics_matrix(fx: float, fy: float, cx: float, cy: float, skew: float = 0.0) -> FloatArray:
    """The pinhole matrix ``K`` (OpenCV pixel centres).

    Parameters
    ----------
    fx, fy : float
        Focal lengths in pixels (non-zero).
    cx, cy : float
        Principal point in OpenCV pixel coordinates (the image centre is ``((W-1)/2, (H-1)/2)``).
    skew : float
        Skew ``K[0, 1]``.

    Returns
    -------
    ndarray
        ``[[fx, skew, cx], [0, fy, cy], [0, 0, 1]]``.

    Raises
    ------
    DegenerateInputError
        If a focal length is zero.

    Shapes
    ------
    - return: ``(3, 3)``

    Examples
    --------
    >>> intrinsics_matrix(100.0, 100.0, 31.5, 23.5)
    array([[100. ,   0. ,  31.5],
           [  0. , 100. ,  23.5],
           [  0. ,   0. ,   1. ]])
    """
    k = np.array([[fx, skew, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]], dtype=np.float64)
    return _check_k(k, "intrinsics_matrix")


def scale_intrinsics(K: Any, factor: float | tuple[float, float]) -> FloatArray:
    """Intrinsics of the same camera after resizing its image by ``factor`` (OpenCV centres).

    Resizing maps pixel centres as ``u' = (u + 0.5) s_x - 0.5`` and ``v' = (v + 0.5) s_y - 0.5``,
    so the first row of ``K`` (``fx``, skew) scales by ``s_x``, the second (``fy``) by ``s_y``,
    and the principal point follows the same affine maps.

    Parameters
    ----------
    K : array_like
        Intrinsics.
    factor : float or (float, float)
        New size over old size (``0.5`` halves the image), or ``(s_x, s_y)``: the width's and
        the height's factors.

    Returns
    -------
    ndarray
        The new ``K``.

    Raises
    ------
    InvalidArgumentError
        If a factor is not a positive finite number.

    Shapes
    ------
    - ``K``, return: ``(3, 3)``

    Examples
    --------
    >>> scale_intrinsics(intrinsics_matrix(100.0, 100.0, 31.5, 23.5), 0.5)[:2]
    array([[50. ,  0. , 15.5],
           [ 0. , 50. , 11.5]])
    """
    func = "scale_intrinsics"
    k = _check_k(K, func)
    pair = factor if isinstance(factor, (tuple, list)) and len(factor) == 2 else (factor, factor)
    for f in pair:
        if isinstance(f, bool) or not isinstance(f, (int, float, np.number)):
            raise InvalidArgumentError(
                f"{func}: `factor` must be a positive number or a pair of them; got {factor!r}"
            )
        if not (math.isfinite(f) and f > 0):
            raise InvalidArgumentError(f"{func}: `factor` must be positive; got {factor!r}")
    out = k.copy()
    for row, f in ((0, float(pair[0])), (1, float(pair[1]))):
        out[row, :2] *= f
        out[row, 2] = (k[row, 2] + 0.5) * f - 0.5
    return out


def invert_pose(cam_from_world: Any) -> FloatArray:
    """The inverse rigid motion ``world_from_cam`` (``R^T``, ``-R^T t``).

    Parameters
    ----------
    cam_from_world : array_like
        A rigid (or improper orthogonal) pose.

    Returns
    -------
    ndarray
        The inverse as a ``(4, 4)`` matrix.

    Raises
    ------
    ShapeError
        If the pose is not ``(4, 4)`` or ``(3, 4)``.

    Shapes
    ------
    - ``cam_from_world``: ``(4, 4)`` or ``(3, 4)``; return: ``(4, 4)``

    Examples
    --------
    >>> pose = np.eye(4); pose[:3, 3] = [1.0, 2.0, 3.0]
    >>> invert_pose(pose)[:3, 3]
    array([-1., -2., -3.])
    """
    p = _check_pose(cam_from_world, "invert_pose")
    out = np.eye(4)
    out[:3, :3] = p[:3, :3].T
    out[:3, 3] = -p[:3, :3].T @ p[:3, 3]
    return out


def camera_center(cam_from_world: Any) -> FloatArray:
    """The camera centre in world coordinates, ``-R^T t``.

    Parameters
    ----------
    cam_from_world : array_like
        The pose.

    Returns
    -------
    ndarray
        The centre.

    Raises
    ------
    ShapeError
        If the pose is not ``(4, 4)`` or ``(3, 4)``.

    Shapes
    ------
    - ``cam_from_world``: ``(4, 4)`` or ``(3, 4)``; return: ``(3,)``

    Examples
    --------
    >>> pose = np.eye(4); pose[:3, 3] = [0.0, 0.0, 5.0]
    >>> camera_center(pose)
    array([ 0.,  0., -5.])
    """
    return invert_pose(cam_from_world)[:3, 3].copy()


class Projection(NamedTuple):
    """Pixels and depths of projected points (:func:`project_points`).

    Attributes
    ----------
    uv : ndarray
        Pixel coordinates (OpenCV centres); meaningless where ``in_front`` is False.
    depth : ndarray
        z in the camera frame.
    in_front : ndarray of bool
        ``depth > 0``.

    Shapes
    ------
    - ``uv``: ``(..., 2)``; ``depth``, ``in_front``: ``(...)``

    Examples
    --------
    >>> Projection._fields
    ('uv', 'depth', 'in_front')
    """

    uv: FloatArray
    depth: FloatArray
    in_front: BoolArray


def project_points(points: Any, K: Any, cam_from_world: Any) -> Projection:
    """Project world points into an image.

    Parameters
    ----------
    points : array_like
        World points.
    K : array_like
        Intrinsics.
    cam_from_world : array_like
        Pose.

    Returns
    -------
    Projection
        ``uv``, ``depth`` and the ``in_front`` mask. For points behind the camera the algebraic
        projection is returned (non-finite at depth exactly 0); ``in_front`` says where ``uv``
        is meaningful.

    Raises
    ------
    ShapeError
        On wrong shapes.

    Shapes
    ------
    - ``points``: ``(..., 3)``; ``uv``: ``(..., 2)``; ``depth``, ``in_front``: ``(...)``

    Examples
    --------
    >>> K = intrinsics_matrix(100.0, 100.0, 50.0, 40.0)
    >>> project_points([[0.1, -0.2, 2.0]], K, np.eye(4)).uv
    array([[55., 30.]])
    """
    func = "project_points"
    x = _check_points(points, func, "points", 3)
    k = _check_k(K, func)
    p = _check_pose(cam_from_world, func)
    xc = x @ p[:3, :3].T + p[:3, 3]
    z = xc[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        hom = xc @ k.T
        uv = hom[..., :2] / hom[..., 2:3]
    return Projection(uv, z.copy(), np.asarray(z > 0))


def unproject_pixels(uv: Any, depth: Any, K: Any, cam_from_world: Any) -> FloatArray:
    """World points seen at pixels ``uv`` with z-depths ``depth``.

    Parameters
    ----------
    uv : array_like
        Pixel coordinates (OpenCV centres).
    depth : array_like
        z-depth of each pixel in the camera frame.
    K : array_like
        Intrinsics.
    cam_from_world : array_like
        Pose.

    Returns
    -------
    ndarray
        ``R^T (depth K^{-1} [u, v, 1] - t)``.

    Raises
    ------
    ShapeError
        On wrong or mismatched shapes.

    Shapes
    ------
    - ``uv``: ``(..., 2)``; ``depth``: ``(...)``; return: ``(..., 3)``

    Examples
    --------
    >>> K = intrinsics_matrix(100.0, 100.0, 50.0, 40.0)
    >>> unproject_pixels([[55.0, 30.0]], [2.0], K, np.eye(4))
    array([[ 0.1, -0.2,  2. ]])
    """
    func = "unproject_pixels"
    pix = _check_points(uv, func, "uv", 2)
    z = _f64(depth, func, "depth")
    if z.shape != pix.shape[:-1]:
        raise ShapeError(
            f"{func}: `depth` must have shape {pix.shape[:-1]} (that of `uv` without its last "
            f"axis); got {z.shape}"
        )
    k = _check_k(K, func)
    wfc = invert_pose(_check_pose(cam_from_world, func))
    hom = np.concatenate([pix, np.ones((*pix.shape[:-1], 1))], axis=-1)
    rays = np.linalg.solve(k, hom.reshape(-1, 3).T).T.reshape(hom.shape)
    xc = rays * z[..., None]
    out: FloatArray = xc @ wfc[:3, :3].T + wfc[:3, 3]
    return out


class PointMap(NamedTuple):
    """World points of every pixel of a depth map (:func:`unproject_depth`).

    Attributes
    ----------
    points : ndarray
        World point per pixel; the camera centre where ``valid`` is False.
    valid : ndarray of bool
        Pixels with a finite, positive depth (and true in the optional input mask).

    Shapes
    ------
    - ``points``: ``(H, W, 3)``; ``valid``: ``(H, W)``

    Examples
    --------
    >>> PointMap._fields
    ('points', 'valid')
    """

    points: FloatArray
    valid: BoolArray


def unproject_depth(depth: Any, K: Any, cam_from_world: Any, *, valid: Any = None) -> PointMap:
    """Unproject a z-depth map to world points (channels-last point map plus a validity mask).

    Parameters
    ----------
    depth : array_like
        z-depth per pixel (OpenCV camera frame); non-finite or non-positive values are invalid.
    K : array_like
        Intrinsics.
    cam_from_world : array_like
        Pose.
    valid : array_like of bool, optional
        Extra mask of usable pixels.

    Returns
    -------
    PointMap
        ``points`` and ``valid``; invalid pixels hold the camera centre (never NaN).

    Raises
    ------
    ShapeError
        If ``depth`` is not 2-D or ``valid`` has another shape.

    Shapes
    ------
    - ``depth``, ``valid``: ``(H, W)``; ``points``: ``(H, W, 3)``

    Examples
    --------
    >>> K = intrinsics_matrix(10.0, 10.0, 1.0, 1.0)
    >>> pm = unproject_depth(np.full((3, 3), 2.0), K, np.eye(4))
    >>> pm.points[1, 1], pm.points[0, 2], bool(pm.valid.all())
    (array([0., 0., 2.]), array([ 0.2, -0.2,  2. ]), True)
    """
    func = "unproject_depth"
    z = np.asarray(depth.detach().cpu().numpy() if is_torch(depth) else depth, dtype=np.float64)
    if z.ndim != 2:
        raise ShapeError(f"{func}: `depth` must have shape (H, W); got {z.shape}")
    ok = np.isfinite(z) & (z > 0)
    if valid is not None:
        v = np.asarray(valid, dtype=bool)
        if v.shape != z.shape:
            raise ShapeError(f"{func}: `valid` must have shape {z.shape}; got {v.shape}")
        ok &= v
    h, w = z.shape
    u, v_ = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    zz = np.where(ok, z, 0.0)
    pts = unproject_pixels(np.stack([u, v_], axis=-1), zz, K, cam_from_world)
    return PointMap(pts, ok)


def flip_pixels(uv: Any, width: int, *, convention: PixelConvention = "opencv") -> Any:
    """Pixel coordinates after a horizontal flip of an image of width ``width``.

    ``u -> W - 1 - u`` with OpenCV's integer pixel centres, ``u -> W - u`` with COLMAP's centres
    at ``+0.5``; ``v`` is unchanged. The map is an involution. numpy in, numpy out; a torch
    tensor in gives a tensor out.

    Parameters
    ----------
    uv : array_like or Tensor
        Pixel coordinates.
    width : int
        Image width in pixels.
    convention : {"opencv", "colmap"}
        Where pixel centres are.

    Returns
    -------
    ndarray or Tensor
        The flipped coordinates.

    Raises
    ------
    ShapeError
        If ``uv`` does not end in an axis of size 2.
    ValueError
        On an unknown convention or a non-positive width.

    Shapes
    ------
    - ``uv``, return: ``(..., 2)``

    Examples
    --------
    >>> flip_pixels(np.array([[0.0, 5.0], [9.0, 1.0]]), 10)
    array([[9., 5.],
           [0., 1.]])
    >>> flip_pixels(np.array([0.5, 5.0]), 10, convention="colmap")
    array([9.5, 5. ])
    """
    func = "flip_pixels"
    if convention not in ("opencv", "colmap"):
        raise InvalidArgumentError(
            f"{func}: `convention` must be 'opencv' or 'colmap'; got {convention!r}"
        )
    if int(width) != width or width < 1:
        raise InvalidArgumentError(f"{func}: `width` must be a positive integer; got {width!r}")
    shift = float(width) - (1.0 if convention == "opencv" else 0.0)
    if is_torch(uv):
        out_t = uv.clone() if uv.is_floating_point() else uv.to(float)
        if out_t.ndim < 1 or out_t.shape[-1] != 2:
            raise ShapeError(f"{func}: `uv` must have shape (..., 2); got {tuple(uv.shape)}")
        out_t[..., 0] = shift - out_t[..., 0]
        return out_t
    a = np.array(uv, dtype=np.result_type(np.asarray(uv).dtype, np.float64))
    if a.ndim < 1 or a.shape[-1] != 2:
        raise ShapeError(f"{func}: `uv` must have shape (..., 2); got {a.shape}")
    a[..., 0] = shift - a[..., 0]
    return a


def flip_image(image: Any) -> npt.NDArray[Any]:
    """The horizontally flipped image (columns reversed), as a contiguous copy.

    Parameters
    ----------
    image : array_like
        An image, grayscale or with channels last.

    Returns
    -------
    ndarray
        ``image[:, ::-1]``; pixel ``(u, v)`` of the result is pixel ``(W - 1 - u, v)`` of the
        input (see :func:`flip_pixels`).

    Raises
    ------
    ShapeError
        If ``image`` has fewer than 2 dimensions.

    Shapes
    ------
    - ``image``, return: ``(H, W)`` or ``(H, W, C)``

    Examples
    --------
    >>> flip_image(np.array([[1, 2, 3]]))
    array([[3, 2, 1]])
    """
    a = np.asarray(image)
    if a.ndim < 2:
        raise ShapeError(f"flip_image: `image` must be (H, W) or (H, W, C); got {a.shape}")
    return np.ascontiguousarray(a[:, ::-1])


def colmap_to_opencv_pixels(uv: Any) -> FloatArray:
    """Convert COLMAP pixel coordinates (top-left centre at 0.5) to OpenCV's (at 0).

    Parameters
    ----------
    uv : array_like
        COLMAP coordinates.

    Returns
    -------
    ndarray
        ``uv - 0.5``.

    Raises
    ------
    ShapeError
        If ``uv`` does not end in an axis of size 2.

    Shapes
    ------
    - ``uv``, return: ``(..., 2)``

    Examples
    --------
    >>> colmap_to_opencv_pixels([[0.5, 0.5]])
    array([[0., 0.]])
    """
    return _check_points(uv, "colmap_to_opencv_pixels", "uv", 2) - 0.5


def opencv_to_colmap_pixels(uv: Any) -> FloatArray:
    """Convert OpenCV pixel coordinates to COLMAP's (the inverse of the function above).

    Parameters
    ----------
    uv : array_like
        OpenCV coordinates.

    Returns
    -------
    ndarray
        ``uv + 0.5``.

    Raises
    ------
    ShapeError
        If ``uv`` does not end in an axis of size 2.

    Shapes
    ------
    - ``uv``, return: ``(..., 2)``

    Examples
    --------
    >>> opencv_to_colmap_pixels([[0.0, 0.0]])
    array([[0.5, 0.5]])
    """
    return _check_points(uv, "opencv_to_colmap_pixels", "uv", 2) + 0.5


def flip_intrinsics(K: Any, width: int) -> FloatArray:
    """Intrinsics ``F K D`` of the flipped image (``D = diag(-1, 1, 1)``, ``F`` the pixel flip).

    ``fx`` and ``fy`` are unchanged, the skew changes sign and ``cx -> W - 1 - cx``.

    Parameters
    ----------
    K : array_like
        Intrinsics of the original image.
    width : int
        Image width.

    Returns
    -------
    ndarray
        Intrinsics of the flipped image, used with the pose of :func:`flip_camera`.

    Raises
    ------
    ShapeError
        If ``K`` is not ``(3, 3)``.
    InvalidArgumentError
        If ``width`` is not a positive integer.

    Shapes
    ------
    - ``K``, return: ``(3, 3)``

    Examples
    --------
    >>> flip_intrinsics(intrinsics_matrix(100.0, 90.0, 30.0, 20.0), 64)[0]
    array([100.,  -0.,  33.])
    """
    k = _check_k(K, "flip_intrinsics")
    if isinstance(width, bool) or not isinstance(width, (int, np.integer)) or width < 1:
        raise InvalidArgumentError(
            f"flip_intrinsics: `width` must be a positive integer; got {width!r}"
        )
    fl = np.array([[-1.0, 0.0, width - 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    out: FloatArray = fl @ k @ _FLIP
    return out


def flip_camera(K: Any, cam_from_world: Any, width: int) -> tuple[FloatArray, FloatArray]:
    r"""A camera ``(K', P')`` that sees the world as the horizontally flipped image shows it.

    Projecting a world point with ``(K', P')`` gives the pixel of :func:`flip_pixels` applied to
    its projection with ``(K, P)``. ``K' = F K D`` is a valid pinhole matrix; ``P' = D P`` is an
    *improper* pose (``det R' = -1``): the flipped image is the image of the mirrored world. For
    a world invariant under a reflection ``M`` (linear part ``A``), ``D P`` may be replaced by the
    proper pose ``D P M`` (rotation ``D R A``), so the flipped image is an ordinary image of the
    same scene from a real camera, the mirror of the original one.

    Parameters
    ----------
    K : array_like
        Intrinsics.
    cam_from_world : array_like
        Pose.
    width : int
        Image width.

    Returns
    -------
    tuple of ndarray
        ``(K', cam_from_world')`` with ``cam_from_world' = diag(-1, 1, 1, 1) @ cam_from_world``.

    Raises
    ------
    ShapeError
        On wrong shapes.

    Shapes
    ------
    - ``K``: ``(3, 3)``; ``cam_from_world``: ``(4, 4)`` or ``(3, 4)``; returns ``(3, 3)``,
      ``(4, 4)``

    Examples
    --------
    >>> K = intrinsics_matrix(100.0, 100.0, 31.5, 23.5)
    >>> Kf, Pf = flip_camera(K, np.eye(4), 64)
    >>> x = np.array([[0.3, 0.1, 2.0]])
    >>> uv = project_points(x, K, np.eye(4)).uv
    >>> np.allclose(project_points(x, Kf, Pf).uv, flip_pixels(uv, 64))
    True
    """
    func = "flip_camera"
    pose = _check_pose(cam_from_world, func)
    d4 = np.diag([-1.0, 1.0, 1.0, 1.0])
    return flip_intrinsics(K, width), d4 @ pose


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
    >>> pts = np.array([[0.0, y, z] for y in (-1, 1) for z in (0, 2)] + [[5.0, 0, 0]])
    >>> plane_extent(Plane([1.0, 0, 0], 0.0), pts, band=0.1, quantiles=(0.0, 1.0))
    array([[ 0., -1.,  0.],
           [ 0.,  1.,  0.],
           [ 0.,  1.,  2.],
           [ 0., -1.,  2.]])
    """
    func = "plane_extent"
    from .viz import plane_basis

    pl = plane.as_numpy().to(dtype=np.float64)
    if pl.shape != ():
        raise ShapeError(f"{func}: `plane` must be a single plane; got batch shape {pl.shape}")
    x = _check_points(points, func, "points", 3).reshape(-1, 3)
    if len(x) == 0:
        raise DegenerateInputError(f"{func}: `points` is empty")
    n, d = np.asarray(pl.normal), float(pl.offset)
    sd = x @ n + d
    near = np.abs(sd) <= band
    sel = x[near] if near.sum() >= 3 else x
    proj = sel - (sel @ n + d)[:, None] * n
    e1, e2 = plane_basis(pl)
    a, b = proj @ e1, proj @ e2
    lo, hi = quantiles
    a0, a1 = np.quantile(a, [lo, hi])
    b0, b1 = np.quantile(b, [lo, hi])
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
    poly = _check_points(polygon, func, "polygon", 3)
    if poly.ndim != 2:
        raise ShapeError(f"{func}: `polygon` must have shape (M, 3); got {poly.shape}")
    k = _check_k(K, func)
    p = _check_pose(cam_from_world, func)
    xc = poly @ p[:3, :3].T + p[:3, 3]
    out: list[FloatArray] = []
    m = len(xc)
    for i in range(m):
        a, b = xc[i], xc[(i + 1) % m]
        ina, inb = a[2] >= near, b[2] >= near
        if ina:
            out.append(a)
        if ina != inb:
            s = (near - a[2]) / (b[2] - a[2])
            out.append(a + s * (b - a))
    if not out:
        return np.zeros((0, 2))
    cam = np.stack(out)
    hom = cam @ k.T
    return np.asarray(hom[:, :2] / hom[:, 2:3])
