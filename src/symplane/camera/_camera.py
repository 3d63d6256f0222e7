"""The camera model, poses and (un)projection (documented in :mod:`symplane.camera`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from .._internal.checks import as_f64, host_f64, host_points
from .._internal.types import BoolArray, FloatArray
from ..errors import DegenerateInputError, InvalidArgumentError, ShapeError
from ._flips import (
    flip_camera,
)
from ._pinhole import (
    cam_to_pixels,
    check_dimension,
    check_k,
    check_mask,
    check_overflow,
    check_pose,
    check_rigid_pose,
    intrinsics_args,
    invert_rigid,
    pixel_grid,
    pixel_rays,
    transform_points,
)

__all__ = [
    "Camera",
    "PointMap",
    "Projection",
    "camera_center",
    "intrinsics_matrix",
    "invert_pose",
    "project_points",
    "scale_intrinsics",
    "unproject_depth",
    "unproject_pixels",
]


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
    ArgumentTypeError
        If an argument is not a real number.
    InvalidArgumentError
        If an argument is NaN or infinite.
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
    func = "intrinsics_matrix"
    v = intrinsics_args(func, fx=fx, fy=fy, cx=cx, cy=cy, skew=skew)
    k = np.array(
        [[v["fx"], v["skew"], v["cx"]], [0.0, v["fy"], v["cy"]], [0.0, 0.0, 1.0]], dtype=np.float64
    )
    return check_k(k, func)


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
    k = check_k(K, func)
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
    DegenerateInputError
        If ``R`` is not orthogonal (to 1e-5) or the last row is not ``[0, 0, 0, 1]``: the
        inverse of a scaled or sheared matrix is not ``(R^T, -R^T t)``.

    Shapes
    ------
    - ``cam_from_world``: ``(4, 4)`` or ``(3, 4)``; return: ``(4, 4)``

    Examples
    --------
    >>> pose = np.eye(4); pose[:3, 3] = [1.0, 2.0, 3.0]
    >>> invert_pose(pose)[:3, 3]
    array([-1., -2., -3.])
    """
    return invert_rigid(check_rigid_pose(cam_from_world, "invert_pose"))


def camera_center(cam_from_world: Any) -> FloatArray:
    """The camera centre in world coordinates, ``-R^T t``: the translation of :func:`invert_pose`.

    Parameters
    ----------
    cam_from_world : array_like
        The pose, as for :func:`invert_pose`.

    Returns
    -------
    ndarray
        The world point at the origin of the camera frame.

    Raises
    ------
    ShapeError, DegenerateInputError
        As :func:`invert_pose`: a pose of another shape, or one that is not rigid.

    Shapes
    ------
    - ``cam_from_world`` as for :func:`invert_pose`; return: ``(3,)``

    Examples
    --------
    >>> pose = np.eye(4); pose[:3, 3] = [0.0, 0.0, 5.0]
    >>> camera_center(pose)
    array([ 0.,  0., -5.])
    """
    return invert_rigid(check_rigid_pose(cam_from_world, "camera_center"))[:3, 3].copy()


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
    DegenerateInputError
        If the pose's 3x3 part is singular (every point would project to one line).
    NonFiniteInputError
        If the camera-frame points overflow float64 (huge inputs).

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
    x = host_points(points, func, "points", width=3)
    k = check_k(K, func)
    p = check_pose(cam_from_world, func, invertible=True)
    with np.errstate(over="ignore", invalid="ignore"):  # huge values: reported just below
        xc = transform_points(x, p)
    check_overflow(xc, func)
    z = xc[..., 2]
    uv = cam_to_pixels(xc, k)
    # pixels of points at z = 0 are not finite by definition; beyond that, K x overflowed
    check_overflow(
        uv[z != 0], func, "the pixel coordinates (`K` or the points hold values too large)"
    )
    return Projection(uv, z.copy(), np.asarray(z > 0))


def unproject_pixels(uv: Any, depth: Any, K: Any, cam_from_world: Any) -> FloatArray:
    """World points seen at pixels ``uv`` with z-depths ``depth``.

    Parameters
    ----------
    uv : array_like
        Pixel coordinates (OpenCV centres).
    depth : array_like
        z-depth of each pixel in the camera frame.
    K, cam_from_world : array_like
        Intrinsics and pose, as for :func:`project_points`.

    Returns
    -------
    ndarray
        ``R^T (depth K^{-1} [u, v, 1] - t)``.

    Raises
    ------
    ShapeError
        On wrong or mismatched shapes.
    NonFiniteInputError
        If an input is not finite, or the result overflows float64 (huge inputs).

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
    pix = host_points(uv, func, "uv", width=2)
    z = as_f64(depth, func, "depth")
    if z.shape != pix.shape[:-1]:
        raise ShapeError(
            f"{func}: `depth` must have shape {pix.shape[:-1]} (that of `uv` without its last "
            f"axis); got {z.shape}"
        )
    k = check_k(K, func)
    pose = check_pose(cam_from_world, func)
    with np.errstate(over="ignore", invalid="ignore"):  # huge values: reported just below
        wfc = invert_rigid(pose)
        xc = pixel_rays(pix[..., 0], pix[..., 1], k) * z[..., None]
        out = transform_points(xc, wfc)
    check_overflow(out, func)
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
    z = host_f64(depth, func, "depth")
    if z.ndim != 2:
        raise ShapeError(f"{func}: `depth` must have shape (H, W); got {z.shape}")
    ok = np.isfinite(z) & (z > 0)
    if valid is not None:
        ok &= check_mask(valid, func, "valid", shape=z.shape, like="depth")
    u, v_ = pixel_grid(*z.shape)
    zz = np.where(ok, z, 0.0)
    pts = unproject_pixels(np.stack([u, v_], axis=-1), zz, K, cam_from_world=cam_from_world)
    return PointMap(pts, ok)


@dataclass(frozen=True, eq=False)
class Camera:
    r"""A pinhole camera: intrinsics, pose and image size (conventions of :mod:`symplane.camera`).

    The one camera model of symplane: :class:`symplane.synthetic.View` and
    :class:`symplane.annotate.Frame` expose theirs as ``.camera``, and the methods here are the
    module's functions (:func:`project_points`, :func:`unproject_depth`, ...) applied to it.
    The fields are checked and copied on construction and stored read-only.

    Attributes
    ----------
    K : ndarray
        Intrinsics ``[[fx, skew, cx], [0, fy, cy], [0, 0, 1]]`` with ``fx, fy > 0``.
    cam_from_world : ndarray
        The pose, :math:`x_{cam} = R\,x_{world} + t`; ``R`` orthogonal: a rotation, or an
        improper one for a flipped camera (:meth:`flipped`). A ``(3, 4)`` input is stored
        ``(4, 4)``.
    height, width : int
        Image size in pixels.

    Raises
    ------
    ShapeError
        If ``K`` is not ``(3, 3)`` or the pose not ``(4, 4)``/``(3, 4)``.
    NonFiniteInputError
        If ``K`` or the pose is not finite.
    DegenerateInputError
        If ``fx`` or ``fy`` is not positive, the last row of ``K`` is not ``[0, 0, 1]`` or the
        pose is not rigid (``R`` orthogonal, last row ``[0, 0, 0, 1]``).
    InvalidArgumentError
        If ``height`` or ``width`` is not a positive integer.

    Shapes
    ------
    - ``K``: ``(3, 3)``; ``cam_from_world``: ``(4, 4)`` (``(3, 4)`` accepted)

    Examples
    --------
    >>> cam = Camera(intrinsics_matrix(100.0, 100.0, 31.5, 23.5), np.eye(4), 48, 64)
    >>> cam.center
    array([0., 0., 0.])
    >>> cam.project([[0.1, -0.2, 2.0]]).uv
    array([[36.5, 13.5]])
    >>> cam.unproject(np.full((48, 64), 2.0)).points[13, 36]
    array([ 0.1, -0.2,  2. ])
    >>> float(cam.flipped().K[0, 2]), float(cam.resized(24, 32).K[0, 2])
    (31.5, 15.5)
    >>> Camera(np.eye(3), 2.0 * np.eye(4), 8, 8)
    Traceback (most recent call last):
    ...
    symplane.errors.DegenerateInputError: Camera: `cam_from_world` must be rigid ...
    """

    K: FloatArray
    cam_from_world: FloatArray
    height: int
    width: int

    def __post_init__(self) -> None:
        func = "Camera"
        k = check_k(self.K, func)
        if not (k[0, 0] > 0 and k[1, 1] > 0):
            raise DegenerateInputError(
                f"{func}: `K` must have positive focal lengths; got fx={k[0, 0]!r}, fy={k[1, 1]!r}"
            )
        pose = check_rigid_pose(self.cam_from_world, func)
        k = k.copy()  # check_k may hand back the caller's array; check_pose makes a new one
        k.setflags(write=False)
        pose.setflags(write=False)
        object.__setattr__(self, "K", k)
        object.__setattr__(self, "cam_from_world", pose)
        object.__setattr__(self, "height", check_dimension(self.height, "height"))
        object.__setattr__(self, "width", check_dimension(self.width, "width"))

    @property
    def world_from_cam(self) -> FloatArray:
        """The inverse pose (:func:`invert_pose`), ``(4, 4)``."""
        return invert_rigid(self.cam_from_world)

    @property
    def center(self) -> FloatArray:
        """The camera centre in world coordinates (:func:`camera_center`), ``(3,)``."""
        return invert_rigid(self.cam_from_world)[:3, 3].copy()

    def project(self, points: Any) -> Projection:
        """Project world points into the image (:func:`project_points`).

        Parameters
        ----------
        points : array_like
            World points.

        Returns
        -------
        Projection
            ``uv``, ``depth`` and ``in_front``; ``uv`` may lie outside the image.

        Raises
        ------
        ShapeError
            If ``points`` does not end in an axis of size 3.

        Shapes
        ------
        - ``points``: ``(..., 3)``; ``uv``: ``(..., 2)``; ``depth``, ``in_front``: ``(...)``

        Examples
        --------
        >>> cam = Camera(intrinsics_matrix(100.0, 100.0, 50.0, 40.0), np.eye(4), 80, 100)
        >>> cam.project([[0.1, -0.2, 2.0]]).uv
        array([[55., 30.]])
        """
        return project_points(points, self.K, self.cam_from_world)

    def _depth(self, depth: Any, func: str) -> FloatArray:
        z = host_f64(depth, func, "depth")
        if z.shape != (hw := (self.height, self.width)):
            raise ShapeError(f"{func}: `depth` must have the image's shape {hw}; got {z.shape}")
        return z

    def unproject(self, depth: Any, *, valid: Any = None) -> PointMap:
        """The world point of every pixel of a z-depth map (:func:`unproject_depth`).

        Parameters
        ----------
        depth : array_like
            z-depth per pixel; non-finite or non-positive values are invalid.
        valid : array_like of bool, optional
            Extra mask of usable pixels.

        Returns
        -------
        PointMap
            ``points`` and ``valid``; invalid pixels hold the camera centre.

        Raises
        ------
        ShapeError
            If ``depth`` or ``valid`` is not ``(height, width)``.

        Shapes
        ------
        - ``depth``, ``valid``: ``(height, width)``; ``points``: ``(height, width, 3)``

        Examples
        --------
        >>> pose = np.eye(4); pose[:3, 3] = [0.0, 0.0, 1.0]
        >>> cam = Camera(intrinsics_matrix(10.0, 10.0, 1.0, 1.0), pose, 3, 3)
        >>> cam.unproject(np.full((3, 3), 2.0)).points[1, 1]
        array([0., 0., 1.])
        """
        z = self._depth(depth, "Camera.unproject")
        return unproject_depth(z, self.K, self.cam_from_world, valid=valid)

    def unproject_cam(self, depth: Any) -> FloatArray:
        """The camera-frame point ``depth K^-1 [u, v, 1]`` of every pixel.

        Pixels whose depth is not finite and positive give the camera centre (zeros).

        Parameters
        ----------
        depth : array_like
            z-depth per pixel.

        Returns
        -------
        ndarray
            One point per pixel, camera frame (``points[..., 2]`` is the valid depth).

        Raises
        ------
        ShapeError
            If ``depth`` is not ``(height, width)``.

        Shapes
        ------
        - ``depth``: ``(height, width)``; return: ``(height, width, 3)``

        Examples
        --------
        >>> cam = Camera(intrinsics_matrix(10.0, 10.0, 1.0, 1.0), np.eye(4), 3, 3)
        >>> cam.unproject_cam(np.full((3, 3), 2.0))[0, 2]
        array([ 0.2, -0.2,  2. ])
        """
        z = self._depth(depth, "Camera.unproject_cam")
        zz = np.where(np.isfinite(z) & (z > 0), z, 0.0)
        rays = pixel_rays(*pixel_grid(self.height, self.width), self.K)
        out: FloatArray = rays * zz[..., None]
        return out

    def flipped(self) -> Camera:
        """The camera of the horizontally flipped image (:func:`flip_camera`; improper pose).

        Returns
        -------
        Camera
            ``K' = F K D``, ``cam_from_world' = diag(-1, 1, 1, 1) @ cam_from_world``, same size.

        Shapes
        ------
        - ``K``: ``(3, 3)``; ``cam_from_world``: ``(4, 4)``; ``height`` and ``width`` unchanged

        Examples
        --------
        >>> cam = Camera(intrinsics_matrix(100.0, 100.0, 30.0, 20.0), np.eye(4), 48, 64)
        >>> float(cam.flipped().K[0, 2]), float(np.linalg.det(cam.flipped().cam_from_world))
        (33.0, -1.0)
        """
        k, pose = flip_camera(self.K, self.cam_from_world, self.width)
        return Camera(k, pose, self.height, self.width)

    def resized(self, height: int, width: int) -> Camera:
        """The same camera for its image resampled to ``height x width`` (:func:`scale_intrinsics`).

        Parameters
        ----------
        height, width : int
            The new image size.

        Returns
        -------
        Camera
            Intrinsics scaled by ``width / self.width`` and ``height / self.height``; same pose.

        Raises
        ------
        InvalidArgumentError
            If a size is not a positive integer.

        Shapes
        ------
        - ``K``: ``(3, 3)``; the image size becomes ``(height, width)``

        Examples
        --------
        >>> cam = Camera(intrinsics_matrix(100.0, 100.0, 31.5, 23.5), np.eye(4), 48, 64)
        >>> cam.resized(24, 32).K[:2]
        array([[50. ,  0. , 15.5],
               [ 0. , 50. , 11.5]])
        """
        h, w = check_dimension(height, "height"), check_dimension(width, "width")
        k = scale_intrinsics(self.K, (w / self.width, h / self.height))
        return Camera(k, self.cam_from_world, h, w)
