"""Host-side helpers for sets of planes, shared by matching, metrics, clustering and visibility.

A checked plane set (:func:`plane_set`), a checked boolean mask (:func:`bool_mask`), the dense
error matrix with its overflow reported by name (:func:`checked_dense`) and read-only copies
(:func:`readonly`) sit on top of the primitives below.

One parser for plane sets (a :class:`~symplane.Plane`, normals or equations, numpy or torch)
with the normalisation rule of :class:`~symplane.Plane` (scale by the largest component first,
so that tiny or huge normals neither underflow nor overflow), the one sign-invariant angle
between normals (``atan2(|a × b|, |a · b|)``, full precision near 0°) and the dense symmetry
error matrix. Everything here is float64 numpy on the host.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from .._internal.angles import angle_deg
from .._internal.backend import is_torch, to_numpy64
from .._internal.checks import check_iterable, check_real, host_f64
from .._internal.types import BoolArray, FloatArray
from ..errors import (
    ArgumentTypeError,
    DegenerateInputError,
    InvalidArgumentError,
    NonFiniteInputError,
    ShapeError,
)
from ._plane import Plane, check_plane_dtype

Rho = Literal["max_distance", "max_displacement"]


def check_plane(x: Any, func: str, name: str = "plane") -> Plane[Any]:
    """``x`` itself if it is a :class:`Plane`, else an :class:`ArgumentTypeError` naming it."""
    if not isinstance(x, Plane):
        raise ArgumentTypeError(
            f"{func}: `{name}` must be a Plane; got {type(x).__name__} (build one with "
            "Plane(normal, offset) or Plane.from_equation(equation))"
        )
    check_plane_dtype(x, func, name)  # complex planes exist only unchecked (from_unit)
    return x


def planes_np(x: Any, func: str, name: str, *, need_offset: bool = False) -> tuple[Any, Any]:
    """Unit normals ``(N, 3)`` and offsets ``(N,)`` in float64 from a Plane or an array.

    Accepts a :class:`Plane` of shape ``()`` or ``(N,)``, an array of normals ``(N, 3)`` (offsets
    zero, only when ``need_offset`` is False) or plane equations ``(N, 4)``.
    """
    if isinstance(x, Plane):
        check_plane_dtype(x, func, name)
        if x.ndim > 1:
            raise ShapeError(f"{func}: `{name}` must be a Plane of shape () or (N,); got {x.shape}")
        n = to_numpy64(x.normal).reshape(-1, 3)
        d = to_numpy64(x.offset).reshape(-1)
        return n, d
    arr = host_f64(x, func, name)
    if arr.size == 0:
        return np.zeros((0, 3)), np.zeros((0,))
    if arr.ndim == 1:
        arr = arr[None, :]
    spec = "(N, 4)" if need_offset else "(N, 3) or (N, 4)"
    ok_width = (4,) if need_offset else (3, 4)
    if arr.ndim != 2 or arr.shape[1] not in ok_width:
        raise ShapeError(f"{func}: `{name}` must be a Plane or have shape {spec}; got {arr.shape}")
    if not np.isfinite(arr).all():
        bad = int((~np.isfinite(arr)).sum())
        raise NonFiniteInputError(
            f"{func}: `{name}` must be finite; got {bad} NaN or infinite value(s)"
        )
    # Plane's rule: divide by the largest component first, so that the squared norm of a tiny
    # (1e-300) or huge (1e200) normal neither underflows nor overflows
    scale = np.abs(arr[:, :3]).max(axis=1)
    if (scale == 0).any():
        raise DegenerateInputError(
            f"{func}: `{name}` has a zero normal (row {int(np.argmin(scale))})"
        )
    n = arr[:, :3] / scale[:, None]
    norm = np.linalg.norm(n, axis=1)
    with np.errstate(over="ignore"):  # reported just below, by name
        d = (arr[:, 3] / scale) / norm if arr.shape[1] == 4 else np.zeros(len(arr))
    if not np.isfinite(d).all():
        raise NonFiniteInputError(
            f"{func}: `{name}` has an offset that overflows once its normal is made unit "
            f"(row {int(np.argmin(np.isfinite(d)))})"
        )
    return n / norm[:, None], d


def angles_deg(n1: FloatArray, n2: FloatArray) -> FloatArray:
    """Sign-invariant angles ``(N1, N2)`` in degrees via ``atan2(|n1 × n2|, |n1 · n2|)``."""
    out: FloatArray = angle_deg(n1[:, None, :], n2[None, :, :])
    return out


def signed(points: FloatArray, n: FloatArray, d: FloatArray) -> FloatArray:
    return points @ n.T + d  # (N, M)


def dense_matrix(
    pn: FloatArray, pd: FloatArray, gn: FloatArray, gd: FloatArray, points: FloatArray, rho: Rho
) -> tuple[FloatArray, FloatArray]:
    """Dense errors ``E[b, a]`` (pred b, GT a) and the normalisers ``rho_a``."""
    sg = signed(points, gn, gd)  # (N, Ng)
    sp = signed(points, pn, pd)  # (N, Np)
    rho_a = np.abs(sg).max(axis=0) if len(points) else np.zeros(len(gn))
    if rho == "max_displacement":
        rho_a = 2.0 * rho_a
    if len(gn) and len(points) and (rho_a <= 0).any():
        raise DegenerateInputError(
            "dense error: every point lies on a ground-truth plane, so the normaliser "
            f"rho = {rho_a.min():g} <= 0; pass points that are not all coplanar with it"
        )
    # |R_b(p) - R_a(p)| = 2 |s_a n_a - s_b n_b|; with the sign of b aligned (c = n_a.n_b >= 0)
    # its square is (s_a - c s_b)^2 + (1 - c^2) s_b^2, free of cancellation for close planes.
    if len(pn) == 0 or len(gn) == 0 or len(points) == 0:
        shape = (len(pn), len(gn))
        return (np.full(shape, np.nan) if len(points) == 0 else np.zeros(shape)), rho_a
    cos = pn @ gn.T  # (Np, Ng)
    cross = np.cross(pn[:, None, :], gn[None, :, :])
    sin_sq = (cross * cross).sum(-1)
    sign = np.where(cos >= 0, 1.0, -1.0)
    c_al = np.abs(cos)
    spb = sp[:, :, None] * sign[None, :, :]  # aligned s_b, (N, Np, Ng)
    sq = (sg[:, None, :] - c_al[None] * spb) ** 2 + sin_sq[None] * spb**2
    dist = 2.0 * np.sqrt(sq)  # (N, Np, Ng)
    return dist.mean(axis=0) / rho_a[None, :], rho_a


def check_rho(rho: Any, func: str) -> Rho:
    if rho not in ("max_distance", "max_displacement"):
        raise InvalidArgumentError(
            f"{func}: `rho` must be 'max_distance' (ArchSym) or 'max_displacement' "
            f"(SymmetryNet, twice as large); got {rho!r}"
        )
    return rho  # type: ignore[no-any-return]


def points_np(points: Any, func: str) -> FloatArray:
    p = host_f64(points, func, "points")
    if p.ndim != 2 or p.shape[1] != 3:
        if p.size == 0:
            return np.zeros((0, 3))
        raise ShapeError(f"{func}: `points` must have shape (N, 3); got {p.shape}")
    if not np.isfinite(p).all():
        bad = int((~np.isfinite(p)).sum())
        raise NonFiniteInputError(
            f"{func}: `points` must be finite; got {bad} NaN or infinite value(s)"
        )
    return p


def readonly(a: npt.NDArray[Any]) -> npt.NDArray[Any]:
    """A read-only copy of ``a``."""
    a = np.array(a)
    a.flags.writeable = False
    return a


def _is_complex(a: Any) -> bool:
    return bool(a.is_complex()) if is_torch(a) else bool(np.iscomplexobj(a))


def plane_set(
    x: Any, func: str, name: str, *, need_offset: bool = False
) -> tuple[FloatArray, FloatArray]:
    """:func:`symplane.plane._sets.planes_np` plus the checks its ``Plane`` branch lacks.

    A :class:`Plane` built with ``validate=False`` may hold complex, NaN/inf or zero normals;
    they are rejected here by name instead of warning or poisoning the results downstream.
    """
    if not isinstance(x, Plane):
        return planes_np(x, func, name, need_offset=need_offset)
    if _is_complex(x.normal) or _is_complex(x.offset):
        raise ArgumentTypeError(f"{func}: `{name}` must be real; got dtype {x.normal.dtype}")
    n, d = planes_np(x, func, name)
    bad = int((~np.isfinite(n)).sum() + (~np.isfinite(d)).sum())
    if bad:
        raise NonFiniteInputError(
            f"{func}: `{name}` must be finite; got {bad} NaN or infinite value(s)"
        )
    zero = np.abs(n).max(axis=1, initial=0.0) == 0
    if zero.any():
        raise DegenerateInputError(
            f"{func}: `{name}` has a zero normal (row {int(np.argmax(zero))})"
        )
    return n, d


def bool_mask(x: Any, func: str, name: str) -> BoolArray:
    """A boolean mask from bool or numeric input (non-zero is True), checked for dtype and NaN."""
    a = host_f64(x, func, name)  # ragged, complex, string and object input: typed errors
    if not np.isfinite(a).all():
        raise NonFiniteInputError(f"{func}: `{name}` must be finite booleans")
    return np.asarray(a != 0)


def checked_dense(
    planes: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    points: FloatArray,
    rho: Rho,
    func: str,
    names: tuple[str, str],
) -> tuple[FloatArray, FloatArray]:
    """:func:`symplane.plane._sets.dense_matrix` with its failures named for ``func``.

    ``names`` are the arguments holding the predicted and the ground-truth planes. Huge (finite)
    offsets or points overflow the squared distances; that is reported instead of warning.
    """
    pn, pd, gn, gd = planes
    try:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            mat, rho_a = dense_matrix(pn, pd, gn, gd=gd, points=points, rho=rho)
    except DegenerateInputError:
        raise DegenerateInputError(
            f"{func}: every point of `points` lies on a plane of `{names[1]}`, so the normaliser "
            "rho is 0; pass points that are not all coplanar with it"
        ) from None
    if len(points) and not (np.isfinite(mat).all() and np.isfinite(rho_a).all()):
        raise NonFiniteInputError(
            f"{func}: the dense errors overflow float64; `points` or the offsets of "
            f"`{names[0]}`/`{names[1]}` are too large"
        )
    return mat, rho_a


def check_duplicate_tol(
    value: Any, func: str, *, positive: bool = False
) -> tuple[float, float] | None:
    """``duplicate_tol``: None, or ``(angle_deg, offset)`` with ``0 <= angle_deg < 90``.

    ``offset >= 0``; an infinite ``offset`` ignores offsets (normals only). With ``positive``
    both must be above 0 (suppression clusters with them, and a cluster needs a radius).
    """
    if value is None:
        return None
    pair = check_iterable(
        value, func, "duplicate_tol", expected="None or a pair (angle_deg, offset)"
    )
    if len(pair) != 2:
        raise InvalidArgumentError(
            f"{func}: `duplicate_tol` must be a pair (angle_deg, offset); got {len(pair)} values"
        )
    angle = check_real(pair[0], func, "duplicate_tol[0] (angle_deg)", low=0.0, low_open=positive)
    if angle >= 90.0:
        raise InvalidArgumentError(
            f"{func}: `duplicate_tol[0]` (angle_deg) must be < 90; got {angle!r}"
        )
    offset = check_real(
        pair[1], func, "duplicate_tol[1] (offset)", low=0.0, low_open=positive, allow_inf=True
    )
    return angle, offset
