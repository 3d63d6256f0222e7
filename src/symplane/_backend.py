"""A small numpy/torch shim: dispatch, dtype policy and input validation.

symplane's geometric core is written once against the operations that numpy and torch share
(arithmetic, ``@``, ``sum(axis=...)``, ``einsum``, ``where``, ``sqrt``) and uses this module for the
few that differ. torch is imported only when a tensor is actually passed in.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
import numpy.typing as npt

from .errors import NonFiniteInputError, ShapeError

if TYPE_CHECKING:
    import torch

__all__ = [
    "ArrayT",
    "as_float",
    "astype",
    "check_finite",
    "check_shape",
    "eigh64",
    "is_torch",
    "namespace",
]

#: An array of either backend; functions return the kind they were given.
ArrayT = TypeVar("ArrayT", npt.NDArray[Any], "torch.Tensor")


def is_torch(x: object) -> bool:
    """Return True if ``x`` is a torch tensor (without importing torch)."""
    torch = sys.modules.get("torch")
    return torch is not None and isinstance(x, torch.Tensor)


def namespace(func: str, *arrays: object) -> Any:
    """Return ``numpy`` or ``torch`` for the given arguments.

    ``None`` entries are ignored. Mixing tensors with numpy arrays raises :class:`TypeError`;
    plain Python sequences and scalars follow the other arguments.
    """
    kinds = {is_torch(a) for a in arrays if a is not None and not _is_plain(a)}
    if len(kinds) > 1:
        raise TypeError(
            f"{func}: arguments mix numpy arrays and torch tensors; convert them to one kind "
            "(e.g. torch.as_tensor(x) or tensor.numpy())"
        )
    if kinds == {True}:
        import torch

        return torch
    return np


def _is_plain(a: object) -> bool:
    return isinstance(a, (int, float, bool, list, tuple, np.generic))


def _float_dtype_np(dtype: np.dtype[Any], func: str, name: str) -> np.dtype[Any]:
    if np.issubdtype(dtype, np.complexfloating):
        raise TypeError(f"{func}: `{name}` must be real; got dtype {dtype}")
    if dtype in (np.float32, np.float64):
        return dtype
    if np.issubdtype(dtype, np.floating):  # float16, longdouble: compute in float64
        return np.dtype(np.float64) if dtype.itemsize > 8 else np.dtype(np.float32)
    if np.issubdtype(dtype, np.integer) or dtype == np.bool_:
        return np.dtype(np.float64)
    raise TypeError(f"{func}: `{name}` must be a real numeric array; got dtype {dtype}")


def as_float(x: Any, func: str, name: str, xp: Any = None, like: Any = None) -> Any:
    """Convert ``x`` to a floating array of backend ``xp``.

    Floating dtypes are kept (float16/bfloat16 computed in float32), integers and booleans become
    float64 (numpy) or torch's default dtype, complex input raises :class:`TypeError`. ``like``
    gives the device and the dtype to use for plain Python input when the backend is torch.
    """
    if xp is None:
        xp = namespace(func, x)
    if xp is np:
        if is_torch(x):
            raise TypeError(f"{func}: `{name}` is a torch tensor but other arguments are numpy")
        arr = np.asarray(x)
        return arr.astype(_float_dtype_np(arr.dtype, func, name), copy=False)
    import torch

    if not isinstance(x, torch.Tensor):
        device = like.device if isinstance(like, torch.Tensor) else None
        dtype = like.dtype if isinstance(like, torch.Tensor) and like.is_floating_point() else None
        arr_np = np.asarray(x)
        if np.issubdtype(arr_np.dtype, np.complexfloating):
            raise TypeError(f"{func}: `{name}` must be real; got dtype {arr_np.dtype}")
        return torch.as_tensor(arr_np, dtype=dtype or torch.get_default_dtype(), device=device)
    if x.is_complex():
        raise TypeError(f"{func}: `{name}` must be real; got dtype {x.dtype}")
    if x.dtype in (torch.float16, torch.bfloat16):
        return x.to(torch.float32)
    if not x.is_floating_point():
        return x.to(torch.get_default_dtype())
    return x


def astype(x: Any, dtype: Any) -> Any:
    """Cast ``x`` to ``dtype`` (numpy dtype or torch dtype), without copying when possible."""
    if is_torch(x):
        return x.to(dtype)
    return np.asarray(x).astype(dtype, copy=False)


def result_dtype(*arrays: Any) -> Any:
    """The floating dtype of a result computed from ``arrays`` (numpy/torch promotion)."""
    if is_torch(arrays[0]):
        import torch

        dt = arrays[0].dtype
        for a in arrays[1:]:
            dt = torch.promote_types(dt, a.dtype)
        return dt
    return np.result_type(*arrays)


def eigh64(mat: Any) -> tuple[Any, Any]:
    """Symmetric eigendecomposition in float64, eigenvalues ascending (backend kept)."""
    if is_torch(mat):
        import torch

        m = mat.to(torch.float64)
        w, v = torch.linalg.eigh(0.5 * (m + m.mT))
        return w, v
    m = np.asarray(mat, dtype=np.float64)
    w, v = np.linalg.eigh(0.5 * (m + np.swapaxes(m, -1, -2)))
    return w, v


def check_shape(x: Any, func: str, name: str, spec: str, *, trailing: Sequence[int | None]) -> None:
    """Check that ``x`` has at least ``len(trailing)`` axes with the given trailing sizes.

    ``None`` in ``trailing`` accepts any size. ``spec`` is the human-readable expected shape, e.g.
    ``"(..., N, 3)"``.
    """
    shape = tuple(x.shape)
    if len(shape) < len(trailing):
        raise ShapeError(f"{func}: `{name}` must have shape {spec}; got shape {shape}")
    for got, want in zip(shape[len(shape) - len(trailing) :], trailing, strict=True):
        if want is not None and got != want:
            raise ShapeError(f"{func}: `{name}` must have shape {spec}; got shape {shape}")


def all_finite(x: Any) -> bool:
    """Return True if every entry of ``x`` is finite (synchronises torch tensors)."""
    if is_torch(x):
        import torch

        return bool(torch.isfinite(x).all())
    return bool(np.isfinite(x).all())


def check_finite(x: Any, func: str, name: str) -> None:
    """Raise :class:`NonFiniteInputError` if ``x`` contains NaN or inf."""
    if not all_finite(x):
        n_bad = _count_nonfinite(x)
        raise NonFiniteInputError(
            f"{func}: `{name}` must be finite; got {n_bad} NaN or infinite value(s)"
        )


def _count_nonfinite(x: Any) -> int:
    if is_torch(x):
        import torch

        return int((~torch.isfinite(x)).sum())
    return int((~np.isfinite(x)).sum())


def from_numpy(x: npt.NDArray[Any], like: Any) -> Any:
    """A numpy result as the kind (numpy or torch), dtype and device of ``like``."""
    if is_torch(like):
        import torch

        return torch.as_tensor(np.ascontiguousarray(x)).to(device=like.device, dtype=like.dtype)
    return x.astype(like.dtype, copy=False)


def to_numpy64(x: Any) -> npt.NDArray[np.float64]:
    """A float64 numpy copy/view of ``x`` (tensors are detached and moved to the CPU)."""
    if is_torch(x):
        return np.asarray(x.detach().cpu().double().numpy())
    return np.asarray(x, dtype=np.float64)
