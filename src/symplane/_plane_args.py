"""Argument checks of the :class:`~symplane.Plane` methods (kept out of ``plane.py`` for size).

Everything here reads metadata only (types, shapes, dtypes, devices), so none of it synchronises
a CUDA device. The checks take the Plane class as an argument rather than importing it, because
``plane.py`` imports this module.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ._internal.backend import is_floating, is_torch, namespace
from ._internal.checks import check_broadcast, check_int
from .errors import ArgumentTypeError, InvalidArgumentError, ShapeError

__all__ = [
    "check_axis",
    "check_other",
    "check_plane_dtype",
    "check_planes_seq",
    "check_tolerance",
    "numpy_float_dtype",
    "parse_shape",
    "place",
    "torch_target",
]


def check_plane_dtype(p: Any, func: str, name: str) -> None:
    """A Plane's arrays must be real floating (complex planes exist only unchecked)."""
    if not is_floating(p.normal) or not is_floating(p.offset):
        raise ArgumentTypeError(
            f"{func}: `{name}` must hold real floating normals and offsets; got dtype "
            f"{p.normal.dtype}"
        )


def check_other(self: Any, other: Any, func: str, name: str = "other") -> tuple[int, ...]:
    """``other`` must be a Plane of ``self``'s backend whose batch broadcasts; the broadcast."""
    cls = type(self)
    if not isinstance(other, cls):
        raise ArgumentTypeError(
            f"{func}: `{name}` must be a Plane; got {type(other).__name__}. Build one with "
            "Plane(normal, offset) or Plane.from_equation(equation) to compare arrays"
        )
    check_plane_dtype(other, func, name)
    namespace(func, self.normal, other.normal, names=("self", name))
    if is_torch(self.normal) and self.normal.device != other.normal.device:
        raise ArgumentTypeError(
            f"{func}: `{name}` is on {other.normal.device} but the planes are on "
            f"{self.normal.device}"
        )
    return check_broadcast(func, self.shape, **{name: other.shape})


def parse_shape(shape: tuple[Any, ...], size: int, func: str) -> tuple[int, ...]:
    """The new batch shape of ``reshape(*shape)``: ints (one ``-1`` allowed) of product ``size``."""
    items: Any = shape
    if len(shape) == 1 and isinstance(shape[0], np.ndarray) and shape[0].ndim == 1:
        shape = (tuple(shape[0].tolist()),)  # reshape(np.array([2, 2])), as numpy takes it
    if len(shape) == 1 and not isinstance(shape[0], int | np.integer):
        if not isinstance(shape[0], Sequence) or isinstance(shape[0], str):
            raise ArgumentTypeError(
                f"{func}: `shape` must be integers or a sequence of integers; got "
                f"{type(shape[0]).__name__} {shape[0]!r}"
            )
        items = shape[0]
    sh = tuple(check_int(s, func, "shape", low=-1) for s in items)
    unknown = sh.count(-1)
    known = math.prod(s for s in sh if s != -1)
    fits = known == size if unknown == 0 else unknown == 1 and known > 0 and size % known == 0
    if not fits:
        raise ShapeError(
            f"{func}: `shape` {sh} does not hold the {size} plane(s) of the batch (at most one "
            "-1 is allowed)"
        )
    if unknown:
        sh = tuple(size // known if s == -1 else s for s in sh)
    return sh


def check_tolerance(value: Any, func: str, name: str) -> float:
    """A real number ``>= 0`` (``inf`` allowed: no limit); not a bool, not NaN."""
    if isinstance(value, bool | np.bool_) or not isinstance(
        value, int | float | np.integer | np.floating
    ):
        raise ArgumentTypeError(
            f"{func}: `{name}` must be a number >= 0; got {type(value).__name__} {value!r}"
        )
    x = float(value)
    if not x >= 0.0:  # NaN fails too
        raise InvalidArgumentError(f"{func}: `{name}` must be >= 0; got {value!r}")
    return x


def check_axis(axis: Any, ndim: int, func: str) -> int:
    """An axis index in ``[-ndim, ndim)``, made non-negative."""
    a = check_int(axis, func, "axis", low=-ndim, high=ndim - 1)
    return a + ndim if a < 0 else a


def check_planes_seq(planes: Any, func: str, cls: type) -> list[Any]:
    """A sequence (list, tuple) of Planes of one backend, device and real dtype."""
    if not isinstance(planes, Sequence) or isinstance(planes, str | bytes):
        raise ArgumentTypeError(
            f"{func}: `planes` must be a list or tuple of Planes; got {type(planes).__name__}"
        )
    for i, p in enumerate(planes):
        if not isinstance(p, cls):
            raise ArgumentTypeError(
                f"{func}: `planes` must hold only Planes; item {i} is {type(p).__name__}"
            )
        check_plane_dtype(p, func, "planes")
    items = list(planes)
    if items:
        names = [f"planes[{i}]" for i in range(len(items))]
        namespace(func, *(p.normal for p in items), names=names)
        if is_torch(items[0].normal) and len({p.normal.device for p in items}) > 1:
            devices = sorted({str(p.normal.device) for p in items})
            raise ArgumentTypeError(f"{func}: `planes` are on several devices: {devices}")
    return items


def numpy_float_dtype(dtype: Any, func: str) -> np.dtype[Any]:
    """``dtype`` as a numpy floating dtype (``np.float32``, ``"float64"``, ...)."""
    if isinstance(dtype, bool) or not isinstance(dtype, str | type | np.dtype):
        raise ArgumentTypeError(
            f"{func}: `dtype` must be a numpy floating dtype such as np.float32; got "
            f"{type(dtype).__name__} {dtype!r}"
        )
    try:
        dt = np.dtype(dtype)
    except TypeError:
        raise ArgumentTypeError(
            f"{func}: `dtype` must be a numpy floating dtype such as np.float32; got {dtype!r}"
        ) from None
    if not np.issubdtype(dt, np.floating):
        raise ArgumentTypeError(f"{func}: `dtype` must be a floating dtype; got {dt}")
    return dt


def torch_target(device: Any, dtype: Any, func: str, torch: Any) -> tuple[Any, Any]:
    """Checked ``(device, dtype)`` for torch (metadata only).

    ``device``: a string, an index or a ``torch.device`` (or None); ``dtype``: a floating
    ``torch.dtype`` (or None).
    """
    dev = None
    if device is not None:
        ok_kind = isinstance(device, str | torch.device) or (
            isinstance(device, int) and not isinstance(device, bool)
        )
        if not ok_kind:
            raise ArgumentTypeError(
                f"{func}: `device` must be a string such as 'cpu' or 'cuda:0', a device index or "
                f"a torch.device; got {type(device).__name__} {device!r}"
            )
        try:
            dev = torch.device(device)
        except (RuntimeError, ValueError, TypeError) as err:
            msg = f"{func}: `device` {device!r} is not a device: {err}"
            raise InvalidArgumentError(msg) from None
    if dtype is not None and not (isinstance(dtype, torch.dtype) and dtype.is_floating_point):
        raise ArgumentTypeError(
            f"{func}: `dtype` must be a floating torch.dtype such as torch.float32; got "
            f"{type(dtype).__name__} {dtype!r}"
        )
    return dev, dtype


def place(arrays: Sequence[Any], device: Any, dtype: Any, func: str, torch: Any) -> list[Any]:
    """``arrays`` (tensors or numpy) as tensors on ``device`` in ``dtype``.

    numpy arrays are copied into new tensors. A device that exists in name but not on this
    machine (``'cuda'`` without a GPU) is an :class:`InvalidArgumentError` naming ``device``.
    """
    try:
        return [
            a.to(device=device, dtype=dtype)
            if is_torch(a)
            else torch.tensor(a, device=device, dtype=dtype)
            for a in arrays
        ]
    except (RuntimeError, AssertionError) as err:  # torch: no such device here (CUDA absent)
        first = " ".join(str(err).split())[:200]
        raise InvalidArgumentError(f"{func}: cannot use `device` {device!r}: {first}") from None
