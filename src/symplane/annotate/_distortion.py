r"""Lens distortion of a frame: OpenCV's radial-tangential model, forward and inverse.

A :class:`~symplane.annotate.Frame` may carry the distortion coefficients of its camera
(``Frame.distortion``, OpenCV order ``(k1, k2, p1, p2[, k3[, k4, k5, k6]])``, as COLMAP's
``SIMPLE_RADIAL``, ``RADIAL``, ``OPENCV`` and ``FULL_OPENCV`` models give them). A pixel
``(u, v)`` then sees the ray through the *undistorted* normalised point ``(x, y, 1)`` with

.. math::

    (x_d, y_d, 1)^T = K^{-1} (u, v, 1)^T, \qquad
    x_d = x\,\rho(r^2) + 2 p_1 x y + p_2 (r^2 + 2 x^2), \qquad
    y_d = y\,\rho(r^2) + p_1 (r^2 + 2 y^2) + 2 p_2 x y,

    \rho(r^2) = \frac{1 + k_1 r^2 + k_2 r^4 + k_3 r^6}{1 + k_4 r^2 + k_5 r^4 + k_6 r^6},
    \qquad r^2 = x^2 + y^2.

The inverse has no closed form; :func:`undistort` solves it by the fixed-point iteration
``x <- (x_d - tangential(x)) / rho(r^2)`` (OpenCV's, run to convergence rather than for a fixed
five steps: five leave tenths of a pixel at the corners of the Berlin photos, whose
``SIMPLE_RADIAL`` coefficient reaches 0.44) and reports the points where it did not converge.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._internal.checks import real_array
from .._internal.types import BoolArray, FloatArray
from ..errors import InvalidArgumentError, ShapeError

__all__ = ["check_distortion", "distort", "pixel_rays", "undistort"]

#: The coefficient counts of OpenCV's model: (k1, k2, p1, p2), + k3, + (k4, k5, k6).
_LENGTHS = (4, 5, 8)
# Fixed-point iterations and the normalised residual accepted as converged (1e-12 of the focal
# length: far below a pixel at any image size).
_ITERATIONS = 50
_CONVERGED = 1e-12


def check_distortion(value: Any, func: str, name: str = "distortion") -> FloatArray | None:
    """None, or the coefficients as ``(8,)`` float64 (zeros appended), finite.

    Examples
    --------
    >>> check_distortion([0.1, 0, 0, 0], "f")
    array([0.1, 0. , 0. , 0. , 0. , 0. , 0. , 0. ])
    """
    if value is None:
        return None
    d = real_array(value, func, name)
    if d.ndim != 1 or d.shape[0] not in _LENGTHS:
        raise ShapeError(
            f"{func}: `{name}` must hold 4, 5 or 8 OpenCV coefficients (k1, k2, p1, p2[, k3[, "
            f"k4, k5, k6]]); got shape {d.shape}"
        )
    if not np.isfinite(d).all():
        raise InvalidArgumentError(f"{func}: `{name}` must be finite; got {d.tolist()}")
    out = np.zeros(8)
    out[: d.shape[0]] = d
    return out


def _terms(
    x: FloatArray, y: FloatArray, d: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``rho(r^2)`` and the tangential offsets of undistorted normalised points."""
    k1, k2, p1, p2, k3, k4, k5, k6 = d
    r2 = x * x + y * y
    rho = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
    tx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    ty = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return rho, tx, ty


def distort(xy: FloatArray, d: FloatArray) -> FloatArray:
    """Distorted normalised points of undistorted ones ``(..., 2)`` (coefficients ``(8,)``)."""
    x, y = xy[..., 0], xy[..., 1]
    rho, tx, ty = _terms(x, y, d)
    return np.stack([x * rho + tx, y * rho + ty], axis=-1)


def undistort(xy_d: FloatArray, d: FloatArray) -> tuple[FloatArray, BoolArray]:
    """Undistorted normalised points of distorted ones, and where the iteration converged.

    Examples
    --------
    >>> d = check_distortion([0.44, 0.0, 0.0, 0.0], "f")
    >>> xy = np.array([[0.4, -0.3], [0.0, 0.0]])
    >>> back, ok = undistort(distort(xy, d), d)
    >>> bool(np.abs(back - xy).max() < 1e-10), ok
    (True, array([ True,  True]))
    """
    xd, yd = xy_d[..., 0], xy_d[..., 1]
    x, y = xd.copy(), yd.copy()
    tol = _CONVERGED * (1 + np.maximum(np.abs(xd), np.abs(yd)))
    ok: BoolArray = np.zeros(xd.shape, dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for it in range(_ITERATIONS):
            rho, tx, ty = _terms(x, y, d)
            x = (xd - tx) / rho
            y = (yd - ty) / rho
            if it % 5 == 4 or it == _ITERATIONS - 1:
                rho, tx, ty = _terms(x, y, d)
                err = np.maximum(np.abs(x * rho + tx - xd), np.abs(y * rho + ty - yd))
                ok = np.asarray(err <= tol)
                if ok.all():
                    break
    out = np.stack([x, y], axis=-1)
    out[~ok] = 0.0
    return out, ok


def pixel_rays(uv: FloatArray, K: FloatArray, d: FloatArray | None) -> tuple[FloatArray, BoolArray]:
    """The camera-frame rays ``(x, y, 1)`` of pixels ``(..., 2)`` and where they are defined.

    Without distortion every finite pixel has a ray, ``K^{-1} (u, v, 1)``.

    Examples
    --------
    >>> K = np.array([[100.0, 0, 50], [0, 100, 40], [0, 0, 1]])
    >>> pixel_rays(np.array([[150.0, 40.0]]), K, None)[0]
    array([[1., 0., 1.]])
    """
    kinv = np.linalg.inv(K)
    xh = uv[..., 0:1] * kinv[:2, 0] + uv[..., 1:2] * kinv[:2, 1] + kinv[:2, 2]
    ok: BoolArray = np.asarray(np.isfinite(uv).all(axis=-1))
    if d is not None:
        xh, conv = undistort(np.where(ok[..., None], xh, 0.0), d)
        ok &= conv
    rays = np.concatenate([xh, np.ones((*xh.shape[:-1], 1))], axis=-1)
    return rays, ok
