"""A small numpy/torch shim: dispatch, the dtype policy and the operations the two spell apart.

symplane's geometric core is written once against the operations that numpy and torch share
(arithmetic, ``@``, ``sum(axis=...)``, ``einsum``, ``where``, ``sqrt``, ``broadcast_to``,
``moveaxis``) and calls the named operations here for the few that differ. The forks on the
backend live in this module (and, for converting input, in :mod:`.checks`), except the
few that are about meaning rather than spelling (torch-only autograd handling, numpy-only
chunking, devices), which their modules comment. torch is imported only when a tensor is
actually passed in.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
import numpy.typing as npt

from ..errors import ArgumentTypeError

if TYPE_CHECKING:
    import torch

__all__ = [
    "ArrayT",
    "all_finite",
    "amax",
    "argmax",
    "as_backend",
    "as_bool",
    "as_float64",
    "asarray",
    "astype",
    "cat",
    "clamp_min",
    "copy",
    "count_nonfinite",
    "cross",
    "eigh64",
    "eps",
    "expand_batch",
    "eye_like",
    "flip",
    "follow",
    "freeze",
    "full",
    "is_bool",
    "is_float32",
    "is_floating",
    "is_torch",
    "is_uint8",
    "namespace",
    "promote",
    "result_dtype",
    "scalar_like",
    "stack",
    "take_along",
    "to_host",
    "to_like",
    "to_numpy64",
    "xp_of",
    "zeros",
]

#: An array of either backend; functions return the kind they were given.
ArrayT = TypeVar("ArrayT", npt.NDArray[Any], "torch.Tensor")


# ------------------------------------------------------------------------------------ dispatch
def is_torch(x: object) -> bool:
    """Return True if ``x`` is a torch tensor (without importing torch)."""
    torch = sys.modules.get("torch")
    return torch is not None and isinstance(x, torch.Tensor)


def _torch() -> Any:
    # Only reached once a tensor has been seen, so torch is already imported.
    import torch

    return torch


def xp_of(*arrays: object) -> Any:
    """``torch`` if one of ``arrays`` is a tensor, else ``numpy`` (no mixing check)."""
    return _torch() if any(is_torch(a) for a in arrays) else np


def namespace(func: str, *arrays: object, names: Sequence[str] | None = None) -> Any:
    """Return ``numpy`` or ``torch`` for the given arguments.

    ``None`` entries are ignored. Mixing tensors with numpy arrays raises
    :class:`~symplane.errors.ArgumentTypeError` (a :class:`TypeError`); plain Python sequences
    and scalars follow the other arguments. ``names`` (one per array) lets the message say which
    arguments are tensors and which are numpy arrays.
    """
    kinds = {is_torch(a) for a in arrays if a is not None and not _is_plain(a)}
    if len(kinds) > 1:
        which = ""
        if names is not None:
            tensors = [f"`{n}`" for n, a in zip(names, arrays, strict=False) if is_torch(a)]
            arrs = [
                f"`{n}`"
                for n, a in zip(names, arrays, strict=False)
                if a is not None and not _is_plain(a) and not is_torch(a)
            ]
            which = f" ({', '.join(tensors)}: torch; {', '.join(arrs)}: numpy)"
        raise ArgumentTypeError(
            f"{func}: arguments mix numpy arrays and torch tensors{which}; convert them to one "
            "kind (e.g. torch.as_tensor(x) or tensor.numpy())"
        )
    return _torch() if kinds == {True} else np


def _is_plain(a: object) -> bool:
    return isinstance(a, (int, float, bool, list, tuple, np.generic))


# ------------------------------------------------------------------------------ dtypes, casts
def astype(x: Any, dtype: Any) -> Any:
    """Cast ``x`` to ``dtype`` (numpy dtype or torch dtype), without copying when possible."""
    if is_torch(x):
        return x.to(dtype)
    return np.asarray(x).astype(dtype, copy=False)


def result_dtype(*arrays: Any) -> Any:
    """The floating dtype of a result computed from ``arrays`` (numpy/torch promotion)."""
    if is_torch(arrays[0]):
        dt = arrays[0].dtype
        for a in arrays[1:]:
            dt = _torch().promote_types(dt, a.dtype)
        return dt
    return np.result_type(*arrays)


def promote(*arrays: Any) -> tuple[Any, ...]:
    """``arrays`` cast to their common dtype (tensors also onto the first one's device)."""
    dtype = result_dtype(*arrays)
    if is_torch(arrays[0]):
        device = arrays[0].device
        return tuple(a.to(device=device, dtype=dtype) for a in arrays)
    return tuple(a.astype(dtype, copy=False) for a in arrays)


def follow(data: Any, *arrays: Any) -> tuple[Any, ...]:
    """``arrays`` cast for arithmetic with ``data``.

    torch follows ``data`` (its dtype and device: a tensor in gives the same dtype out); numpy
    promotes, to the common dtype of ``data`` and the first array.
    """
    if is_torch(data):
        return tuple(a.to(device=data.device, dtype=data.dtype) for a in arrays)
    dtype = np.result_type(data.dtype, arrays[0].dtype)
    return tuple(a.astype(dtype, copy=False) for a in arrays)


def to_like(x: Any, like: Any) -> Any:
    """``x`` (numpy, or a tensor when ``like`` is one) as the kind, dtype and device of ``like``."""
    if is_torch(like):
        if not is_torch(x):
            a = np.asarray(x)  # not ascontiguousarray: it makes a 0-d value 1-d
            x = _torch().as_tensor(a if a.flags.c_contiguous else a.copy(order="C"))
        return x.to(device=like.device, dtype=like.dtype)
    return np.asarray(x).astype(like.dtype, copy=False)


def as_backend(x: npt.NDArray[Any], like: Any) -> Any:
    """A numpy array as the kind (and device) of ``like``, its dtype kept."""
    if is_torch(like):
        return _torch().as_tensor(x, device=like.device)
    return x


def as_float64(x: Any) -> Any:
    """``x`` in float64, backend kept (no copy when it already is)."""
    if is_torch(x):
        return x.to(_torch().float64)
    return np.asarray(x, dtype=np.float64)


def as_bool(x: Any, like: Any) -> Any:
    """``x`` as a boolean array of the kind (and device) of ``like``."""
    if not is_torch(like):
        return np.asarray(x, dtype=bool)
    torch = _torch()
    if is_torch(x):
        return x.to(device=like.device, dtype=torch.bool)
    return torch.as_tensor(np.asarray(x, dtype=bool), device=like.device)


def asarray(x: Any) -> Any:
    """Tensors unchanged, anything else through :func:`numpy.asarray`."""
    return x if is_torch(x) else np.asarray(x)


def scalar_like(value: float, like: Any) -> Any:
    """A 0-d array holding ``value``, of the kind, dtype and device of ``like``."""
    if is_torch(like):
        return _torch().as_tensor(value, dtype=like.dtype, device=like.device)
    return np.asarray(value, dtype=like.dtype)


def is_float32(x: Any) -> bool:
    """Whether ``x`` holds single-precision floats (either backend)."""
    return bool(x.dtype == (_torch().float32 if is_torch(x) else np.float32))


def is_floating(x: Any) -> bool:
    """Whether ``x`` has a floating dtype (either backend)."""
    if is_torch(x):
        return bool(x.is_floating_point())
    return bool(np.issubdtype(x.dtype, np.floating))


def is_bool(x: Any) -> bool:
    """Whether ``x`` has a boolean dtype (either backend)."""
    return bool(x.dtype == (_torch().bool if is_torch(x) else np.bool_))


def is_uint8(x: Any) -> bool:
    """Whether ``x`` has dtype ``uint8`` (either backend)."""
    return bool(x.dtype == (_torch().uint8 if is_torch(x) else np.uint8))


def eps(dtype: Any) -> float:
    """Machine epsilon of a numpy or torch floating dtype."""
    torch = sys.modules.get("torch")
    if torch is not None and isinstance(dtype, torch.dtype):
        return float(torch.finfo(dtype).eps)
    return float(np.finfo(dtype).eps)


# ---------------------------------------------------------------------------- construction
def zeros(shape: tuple[int, ...], like: Any) -> Any:
    """Zeros of ``shape`` with the kind, dtype and device of ``like``."""
    if is_torch(like):
        return _torch().zeros(shape, dtype=like.dtype, device=like.device)
    return np.zeros(shape, dtype=like.dtype)


def full(shape: tuple[int, ...], value: float, like: Any) -> Any:
    """``value`` repeated to ``shape``, with the kind, dtype and device of ``like``."""
    if is_torch(like):
        return like.new_full(shape, value)
    return np.full(shape, value, dtype=like.dtype)


def eye_like(n: int, like: Any) -> Any:
    """The ``n × n`` identity with the kind, dtype and device of ``like``."""
    if is_torch(like):
        return _torch().eye(n, dtype=like.dtype, device=like.device)
    return np.eye(n, dtype=like.dtype)


def cat(arrays: Sequence[Any], axis: int) -> Any:
    """Concatenate along an existing axis (``np.concatenate`` / ``torch.cat``)."""
    if is_torch(arrays[0]):
        return _torch().cat(list(arrays), dim=axis)
    return np.concatenate(arrays, axis=axis)


def stack(arrays: Sequence[Any], axis: int) -> Any:
    """Stack along a new axis (``np.stack`` / ``torch.stack``)."""
    if is_torch(arrays[0]):
        return _torch().stack(list(arrays), dim=axis)
    return np.stack(arrays, axis=axis)


def copy(x: Any) -> Any:
    """A copy of ``x`` that owns its memory (``np.array`` / ``Tensor.clone``)."""
    return x.clone() if is_torch(x) else np.array(x)


def freeze(x: Any) -> Any:
    """A read-only numpy copy, or a contiguous tensor (tensors cannot be made read-only)."""
    if is_torch(x):
        return x.contiguous()
    out = np.array(x)
    out.flags.writeable = False
    return out


def flip(x: Any, axis: int) -> Any:
    """``x`` reversed along ``axis``, as a new contiguous array."""
    if is_torch(x):
        return _torch().flip(x, dims=(axis,))
    return np.ascontiguousarray(np.flip(x, axis))


# ------------------------------------------------------------------------------ operations
def amax(x: Any, axis: int, keepdims: bool = False) -> Any:
    """The maximum along ``axis`` (values only)."""
    if is_torch(x):
        return x.amax(dim=axis, keepdim=keepdims)
    return np.max(x, axis=axis, keepdims=keepdims)


def argmax(x: Any, axis: int) -> Any:
    """The index of the maximum along ``axis`` (the first one on ties)."""
    return x.argmax(dim=axis) if is_torch(x) else x.argmax(axis=axis)


def take_along(x: Any, idx: Any, axis: int) -> Any:
    """``np.take_along_axis`` / ``torch.take_along_dim``."""
    if is_torch(x):
        return _torch().take_along_dim(x, idx, dim=axis)
    return np.take_along_axis(x, idx, axis=axis)


def clamp_min(x: Any, low: float) -> Any:
    """``max(x, low)`` element-wise (differentiable on torch)."""
    return x.clamp(min=low) if is_torch(x) else np.maximum(x, low)


def cross(a: Any, b: Any) -> Any:
    """Cross products along the last axis, batch dims broadcast."""
    if is_torch(a):
        torch = _torch()
        a, b = torch.broadcast_tensors(a, b)
        return torch.linalg.cross(a, b)
    return np.cross(a, b)


def expand_batch(x: Any, extra: int, *, vector: bool) -> Any:
    """Insert ``extra`` singleton axes before the component axis (vector) or at the end.

    Lets a batch of planes ``(...)`` broadcast against data with ``extra`` more axes, such as the
    points ``(..., N, 3)`` or the pixels ``(..., H, W, 3)``.
    """
    if vector:
        return x.reshape(*x.shape[:-1], *([1] * extra), x.shape[-1])
    return x.reshape(*x.shape, *([1] * extra))


def eigh64(mat: Any) -> tuple[Any, Any]:
    """Symmetric eigendecomposition in float64, eigenvalues ascending (backend kept)."""
    m = as_float64(mat)
    w, v = xp_of(m).linalg.eigh(0.5 * (m + m.swapaxes(-1, -2)))
    return w, v


def all_finite(x: Any) -> bool:
    """Return True if every entry of ``x`` is finite (synchronises torch tensors)."""
    return bool(xp_of(x).isfinite(x).all())


def count_nonfinite(x: Any) -> int:
    """The number of NaN or infinite entries of ``x``."""
    return int((~xp_of(x).isfinite(x)).sum())


# ------------------------------------------------------------------------------------ host
def to_host(x: Any, *, widen_half: bool = False) -> npt.NDArray[Any]:
    """A numpy view/copy of ``x``: tensors are detached and moved to the CPU.

    With ``widen_half``, 16-bit float tensors (which numpy cannot hold as bfloat16) come back as
    float32.
    """
    if not is_torch(x):
        return np.asarray(x)
    t = x.detach().cpu()
    if widen_half and t.is_floating_point() and t.dtype.itemsize < 4:
        t = t.float()
    return np.asarray(t.numpy())


def to_numpy64(x: Any) -> npt.NDArray[np.float64]:
    """A float64 numpy copy/view of ``x`` (tensors are detached and moved to the CPU)."""
    if is_torch(x):
        return np.asarray(x.detach().cpu().double().numpy())
    return np.asarray(x, dtype=np.float64)
