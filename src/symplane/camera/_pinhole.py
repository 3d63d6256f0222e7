"""The pinhole maths behind :mod:`symplane.camera`, written once (host numpy, float64).

Argument checks with typed errors, and the unchecked kernels that every camera model in the
package uses: pose inversion, rigid transforms, projection of camera-frame points and pixel rays.
:mod:`symplane.camera` (the functions and :class:`~symplane.camera.Camera`), the image-flip
helpers, the plane drawing helpers, :mod:`symplane.visibility` and the synthetic renderer all call
these, so a convention is fixed in exactly one place. Conventions are those of
:mod:`symplane.camera` (OpenCV camera frame and pixel centres, column vectors).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._internal.backend import to_host
from .._internal.checks import as_f64, check_real
from .._internal.types import BoolArray, FloatArray
from ..errors import (
    ArgumentTypeError,
    DegenerateInputError,
    InvalidArgumentError,
    NonFiniteInputError,
    ShapeError,
)


def intrinsics_args(func: str, **values: Any) -> dict[str, float]:
    """The scalar arguments of ``K`` (``fx``, ``fy``, ...) as floats; ``fx``, ``fy`` non-zero.

    0-d numeric arrays (``K[0, 0]`` of a matrix read back) count as numbers.
    """
    out = {}
    for name, value in values.items():
        if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
            value = value.item()
        out[name] = check_real(value, func, name)
        if name in ("fx", "fy") and out[name] == 0.0:
            raise DegenerateInputError(f"{func}: `{name}` (a focal length) must be non-zero")
    return out


def check_overflow(
    x: FloatArray,
    func: str,
    what: str = "the transformed points (`cam_from_world`, `K` or the points hold values too "
    "large)",
) -> None:
    """Finite inputs whose transform is not finite overflowed float64: say so by name."""
    if not np.isfinite(x).all():
        raise NonFiniteInputError(f"{func}: {what} overflow float64")


def check_dimension(value: Any, name: str, func: str = "Camera") -> int:
    """A positive integer image height or width (not a bool, not ``2.0``)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise InvalidArgumentError(f"{func}: `{name}` must be a positive integer; got {value!r}")
    return int(value)


def check_k(k: Any, func: str) -> FloatArray:
    """A finite ``(3, 3)`` intrinsic matrix with non-zero focal lengths and last row [0, 0, 1]."""
    a = as_f64(k, func, "K")
    if a.shape != (3, 3):
        raise ShapeError(f"{func}: `K` must have shape (3, 3); got {a.shape}")
    if a[0, 0] == 0 or a[1, 1] == 0 or not np.allclose(a[2], [0.0, 0.0, 1.0]):
        raise DegenerateInputError(
            f"{func}: `K` must have non-zero focal lengths and last row [0, 0, 1]; got {a.tolist()}"
        )
    return a


def check_pose(
    pose: Any, func: str, name: str = "cam_from_world", *, invertible: bool = False
) -> FloatArray:
    """A finite ``(4, 4)`` or ``(3, 4)`` pose as ``(4, 4)`` (last row set to [0, 0, 0, 1]).

    With ``invertible``, a singular 3x3 part (a zero matrix, a projection) is a
    :class:`DegenerateInputError` naming ``name``.
    """
    a = as_f64(pose, func, name)
    if a.shape not in ((4, 4), (3, 4)):
        raise ShapeError(f"{func}: `{name}` must have shape (4, 4) or (3, 4); got {a.shape}")
    out = np.eye(4)
    out[:3] = a[:3]
    if invertible:
        with np.errstate(over="ignore", invalid="ignore", under="ignore"):
            det = float(np.linalg.det(out[:3, :3]))
        if det == 0.0:
            raise DegenerateInputError(
                f"{func}: `{name}` must have an invertible 3x3 part R; got det(R) = 0"
            )
    return out


def check_mask(x: Any, func: str, name: str, shape: tuple[int, ...], *, like: str) -> BoolArray:
    """A boolean array of ``shape`` (that of the argument ``like``); numbers are cast to bool."""
    try:
        a = to_host(x)
    except (TypeError, ValueError):  # ragged nested lists
        raise ShapeError(f"{func}: `{name}` must be a rectangular boolean array") from None
    if a.dtype.kind not in "biuf":
        raise ArgumentTypeError(f"{func}: `{name}` must be a boolean array; got dtype {a.dtype}")
    if a.shape != shape:
        raise ShapeError(
            f"{func}: `{name}` must have the shape of `{like}`, {shape}; got {a.shape}"
        )
    return np.asarray(a, dtype=bool)


# Orthogonality tolerance of a pose's rotation: loose enough for poses stored in float32 or
# composed from several float64 transforms, tight enough to refuse a scaled or sheared matrix.
RIGID_TOL = 1e-5


def check_rigid_pose(pose: Any, func: str, name: str = "cam_from_world") -> FloatArray:
    """:func:`check_pose`, with ``R`` orthogonal and last row ``[0, 0, 0, 1]``.

    ``R`` may be a rotation or a mirrored one; the inverse ``(R^T, -R^T t)`` is then exact.
    """
    raw = as_f64(pose, func, name)
    out = check_pose(raw, func, name)
    r = out[:3, :3]
    with np.errstate(over="ignore", invalid="ignore"):  # a huge matrix: reported as not rigid
        off = float(np.abs(r @ r.T - np.eye(3)).max())
    if not off <= RIGID_TOL or (raw.shape == (4, 4) and not np.allclose(raw[3], [0, 0, 0, 1])):
        raise DegenerateInputError(
            f"{func}: `{name}` must be rigid (orthogonal R, last row [0, 0, 0, 1]); "
            f"|R R^T - I| = {off:.3g}"
        )
    return out


def invert_rigid(pose: FloatArray) -> FloatArray:
    """``(R^T, -R^T t)`` of a ``(4, 4)`` (or ``(3, 4)``) pose, as ``(4, 4)``; no checks."""
    r, t = pose[:3, :3], pose[:3, 3]
    out = np.eye(4)
    out[:3, :3] = r.T
    out[:3, 3] = -r.T @ t
    return out


def transform_points(points: FloatArray, m: FloatArray) -> FloatArray:
    """``A x + b`` for every point ``(..., 3)``, with ``m = [A | b]`` ``(3, 4)`` or ``(4, 4)``.

    Overflow gives infinities, without a warning: callers that take user input report it
    (:func:`check_overflow`).
    """
    with np.errstate(over="ignore", invalid="ignore"):
        out: FloatArray = points @ m[:3, :3].T + m[:3, 3]
    return out


def cam_to_pixels(points_cam: FloatArray, k: FloatArray) -> FloatArray:
    """Pixels ``(..., 2)`` of camera-frame points: ``K x`` divided by its last coordinate.

    Points with ``z = 0`` give non-finite pixels; the caller decides what is meaningful.
    """
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        hom = points_cam @ k.T
        out: FloatArray = hom[..., :2] / hom[..., 2:3]
    return out


def pixel_grid(height: int, width: int) -> tuple[FloatArray, FloatArray]:
    """Column ``u`` and row ``v`` of every pixel centre, each ``(height, width)``."""
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    return u, v


def pixel_rays(u: FloatArray, v: FloatArray, k: FloatArray) -> FloatArray:
    """``K^-1 [u, v, 1]``: the camera-frame ray with ``z = 1`` through each pixel ``(..., 3)``.

    A pinhole ``K`` (upper triangular, last row exactly [0, 0, 1]) is inverted in closed form,
    which is exact to rounding and keeps the renders' bits; any other invertible ``K`` goes
    through a linear solve.
    """
    if k[1, 0] == 0 and k[2, 0] == 0 and k[2, 1] == 0 and k[2, 2] == 1 and k[0, 0] and k[1, 1]:
        x = (u - k[0, 2] - k[0, 1] * (v - k[1, 2]) / k[1, 1]) / k[0, 0]
        y = (v - k[1, 2]) / k[1, 1]
        out: FloatArray = np.stack([x, y, np.ones_like(x)], axis=-1)
        return out
    hom = np.stack([u, v, np.ones_like(u)], axis=-1)
    rays = np.linalg.solve(k, hom.reshape(-1, 3).T).T.reshape(hom.shape)
    return np.asarray(rays, dtype=np.float64)
