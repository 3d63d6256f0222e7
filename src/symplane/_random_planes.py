"""Random planes: normals uniform on the sphere (re-exported by :mod:`symplane.plane`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ._checks import check_int, check_real
from .errors import ArgumentTypeError, InvalidArgumentError

if TYPE_CHECKING:
    from .plane import Plane

__all__ = ["random_planes"]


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
    from .plane import Plane  # here, not at the top: symplane.plane re-exports this function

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
    if not (rng is None or isinstance(rng, np.random.Generator)):
        rng = check_int(rng, func, "rng", low=0)
    gen = np.random.default_rng(rng)
    n = gen.normal(size=(*shape, 3))
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    while bool((norm < 1e-6).any()):  # astronomically rare; redraw to keep exact uniformity
        n = np.where(norm < 1e-6, gen.normal(size=n.shape), n)
        norm = np.linalg.norm(n, axis=-1, keepdims=True)
    n = n / norm
    d = gen.uniform(-scale, scale, size=shape)
    if device is not None or (dtype is not None and not isinstance(dtype, (type, np.dtype, str))):
        from ._optional import require_torch

        torch = require_torch("random_planes")
        tdtype = dtype if dtype is not None else torch.float64
        return Plane.from_unit(
            torch.as_tensor(n, dtype=tdtype, device=device),
            torch.as_tensor(d, dtype=tdtype, device=device),
            validate=False,
        )
    try:
        npdtype = np.dtype(dtype) if dtype is not None else np.dtype(np.float64)
    except TypeError:
        raise ArgumentTypeError(f"{func}: `dtype` {dtype!r} is not a dtype") from None
    if npdtype.kind != "f":  # an integer dtype would round the unit normals to 0 or ±1
        raise InvalidArgumentError(f"{func}: `dtype` must be a floating dtype; got {npdtype}")
    return Plane.from_unit(n.astype(npdtype), d.astype(npdtype), validate=False)
