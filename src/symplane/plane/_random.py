"""Random planes: normals uniform on the sphere."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from .._internal.checks import as_generator, check_int, check_real
from .._internal.optional import require_torch
from ..errors import ArgumentTypeError, InvalidArgumentError
from ._plane import Plane

__all__ = ["random_planes"]


def _is_torch_dtype(dtype: Any) -> bool:
    torch = sys.modules.get("torch")
    return torch is not None and isinstance(dtype, torch.dtype)


def _torch_planes(n: Any, d: Any, dtype: Any, device: Any, func: str) -> Plane[Any]:
    torch = require_torch(func)
    tdtype = dtype if dtype is not None else torch.float64
    if not _is_torch_dtype(tdtype) or not tdtype.is_floating_point:
        raise InvalidArgumentError(
            f"{func}: `dtype` must be a torch floating dtype when `device` is given; got {dtype!r}"
        )
    if isinstance(device, bool) or not isinstance(device, str | int | torch.device | None):
        raise ArgumentTypeError(
            f"{func}: `device` must be a str, an int index or a torch.device; got "
            f"{type(device).__name__} {device!r}"
        )
    try:
        return Plane.from_unit(
            torch.as_tensor(n, dtype=tdtype, device=device),
            torch.as_tensor(d, dtype=tdtype, device=device),
            validate=False,
        )
    except RuntimeError as err:  # an unknown device string or an unavailable accelerator
        raise InvalidArgumentError(f"{func}: `device` {device!r} is not usable: {err}") from None


def random_planes(
    size: int | Sequence[int] = (),
    *,
    offset_scale: float = 1.0,
    rng: np.random.Generator | int | None = None,
    dtype: Any = None,
    device: Any = None,
) -> Plane[Any]:
    """Random planes: normals uniform on the sphere, offsets uniform in ``±offset_scale``.

    Parameters
    ----------
    size : int or tuple of int
        Batch shape.
    offset_scale : float
        Half-width of the offset range.
    rng : numpy.random.Generator or int, optional
        Random generator or seed.
    dtype : numpy or torch dtype, optional
        Floating dtype (default float64).
    device : str or torch.device, optional
        If given, the planes are torch tensors on that device.

    Shapes
    ------
    - return: ``Plane`` of shape ``size``

    Examples
    --------
    >>> planes = random_planes(5, rng=0)
    >>> planes.shape
    (5,)
    >>> bool(np.allclose(np.linalg.norm(planes.normal, axis=-1), 1.0))
    True
    """
    func = "random_planes"
    if isinstance(size, int | np.integer):
        shape: tuple[int, ...] = (check_int(size, func, "size", low=0),)
    elif isinstance(size, tuple | list):
        shape = tuple(check_int(k, func, "size", low=0) for k in size)
    else:
        raise ArgumentTypeError(
            f"{func}: `size` must be an int or a tuple of ints; got {type(size).__name__}"
        )
    scale = check_real(offset_scale, func, "offset_scale", low=0.0)
    if dtype is not None and not (
        isinstance(dtype, type | np.dtype | str) or _is_torch_dtype(dtype)
    ):
        raise ArgumentTypeError(
            f"{func}: `dtype` must be a numpy or torch dtype; got {type(dtype).__name__} {dtype!r}"
        )
    gen = as_generator(rng, func)
    n = gen.normal(size=(*shape, 3))
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    while bool((norm < 1e-6).any()):  # astronomically rare; redraw to keep exact uniformity
        n = np.where(norm < 1e-6, gen.normal(size=n.shape), n)
        norm = np.linalg.norm(n, axis=-1, keepdims=True)
    n = n / norm
    d = gen.uniform(-scale, scale, size=shape)
    if device is not None or _is_torch_dtype(dtype):
        return _torch_planes(n, d, dtype, device=device, func=func)
    try:
        npdtype = np.dtype(dtype) if dtype is not None else np.dtype(np.float64)
    except TypeError:
        raise ArgumentTypeError(f"{func}: `dtype` {dtype!r} is not a dtype") from None
    if npdtype.kind != "f":  # an integer dtype would round the unit normals to 0 or ±1
        raise InvalidArgumentError(f"{func}: `dtype` must be a floating dtype; got {npdtype}")
    return Plane.from_unit(n.astype(npdtype), d.astype(npdtype), validate=False)
