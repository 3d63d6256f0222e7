"""Image flips and pixel conventions (re-exported by :mod:`symplane.camera`, documented there).

A horizontal flip of an image of width ``W`` moves the pixel with centre ``u`` to ``W - 1 - u``
(OpenCV centres) or ``W - u`` (COLMAP centres); the flipped image is an ordinary pinhole image
with intrinsics ``F K D`` and the improper pose ``D [R | t]``, ``D = diag(-1, 1, 1)``.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from .._internal.backend import is_torch
from .._internal.checks import as_float, host_points
from .._internal.types import FloatArray
from ..errors import ArgumentTypeError, InvalidArgumentError, ShapeError
from ._pinhole import check_k, check_pose

__all__ = [
    "PixelConvention",
    "colmap_to_opencv_pixels",
    "flip_camera",
    "flip_image",
    "flip_intrinsics",
    "flip_pixels",
    "opencv_to_colmap_pixels",
]

PixelConvention = Literal["opencv", "colmap"]

# The mirror of the camera frame's x axis (D in the module docstring).
_FLIP = np.diag([-1.0, 1.0, 1.0])


def _check_width(width: Any, func: str) -> int:
    """A positive integral width (``10`` or ``10.0``), else a typed error naming `width`."""
    if isinstance(width, bool | np.bool_) or not isinstance(
        width, int | np.integer | float | np.floating
    ):
        raise ArgumentTypeError(
            f"{func}: `width` must be a positive integer; got {type(width).__name__} {width!r}"
        )
    if not np.isfinite(width) or int(width) != width or width < 1:
        raise InvalidArgumentError(f"{func}: `width` must be a positive integer; got {width!r}")
    return int(width)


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
    width = _check_width(width, func)
    shift = float(width) - (1.0 if convention == "opencv" else 0.0)
    if is_torch(uv):
        if uv.is_complex():
            raise ArgumentTypeError(f"{func}: `uv` must be real; got dtype {uv.dtype}")
        out_t = uv.clone() if uv.is_floating_point() else uv.to(float)
        if out_t.ndim < 1 or out_t.shape[-1] != 2:
            raise ShapeError(f"{func}: `uv` must have shape (..., 2); got {tuple(uv.shape)}")
        out_t[..., 0] = shift - out_t[..., 0]
        return out_t
    host = as_float(uv, func, "uv", xp=np)
    a = np.array(host, dtype=np.result_type(host.dtype, np.float64))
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
    try:
        a = np.asarray(image)
    except ValueError as err:  # ragged nested lists
        raise ShapeError(f"flip_image: `image` must be a rectangular array; {err}") from None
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
    return host_points(uv, "colmap_to_opencv_pixels", "uv", width=2) - 0.5


def opencv_to_colmap_pixels(uv: Any) -> FloatArray:
    """Convert OpenCV pixel coordinates to COLMAP's, the inverse of :func:`colmap_to_opencv_pixels`.

    Parameters
    ----------
    uv : array_like
        OpenCV coordinates (top-left pixel centre at 0).

    Returns
    -------
    ndarray
        ``uv + 0.5``.

    Raises
    ------
    ShapeError
        As :func:`colmap_to_opencv_pixels`.

    Shapes
    ------
    - as :func:`colmap_to_opencv_pixels`

    Examples
    --------
    >>> opencv_to_colmap_pixels([[0.0, 0.0]])
    array([[0.5, 0.5]])
    >>> opencv_to_colmap_pixels(colmap_to_opencv_pixels([[3.5, 0.5]]))
    array([[3.5, 0.5]])
    """
    return host_points(uv, "opencv_to_colmap_pixels", "uv", width=2) + 0.5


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
    >>> from symplane.camera import intrinsics_matrix
    >>> flip_intrinsics(intrinsics_matrix(100.0, 90.0, 30.0, 20.0), 64)[0]
    array([100.,  -0.,  33.])
    """
    k = check_k(K, "flip_intrinsics")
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
        If ``K`` is not ``(3, 3)`` or the pose not ``(4, 4)`` or ``(3, 4)``.
    InvalidArgumentError
        If ``width`` is not a positive integer (as :func:`flip_intrinsics`).

    Shapes
    ------
    - ``K``: ``(3, 3)``; ``cam_from_world``: ``(4, 4)`` or ``(3, 4)``; returns ``(3, 3)``,
      ``(4, 4)``

    Examples
    --------
    >>> from symplane.camera import intrinsics_matrix, project_points
    >>> K = intrinsics_matrix(100.0, 100.0, 31.5, 23.5)
    >>> Kf, Pf = flip_camera(K, np.eye(4), 64)
    >>> x = np.array([[0.3, 0.1, 2.0]])
    >>> uv = project_points(x, K, np.eye(4)).uv
    >>> np.allclose(project_points(x, Kf, Pf).uv, flip_pixels(uv, 64))
    True
    """
    func = "flip_camera"
    pose = check_pose(cam_from_world, func)
    d4 = np.diag([-1.0, 1.0, 1.0, 1.0])
    return flip_intrinsics(K, width), d4 @ pose
