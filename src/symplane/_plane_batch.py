"""The batch and conversion methods of :class:`~symplane.Plane` (kept out of ``plane.py`` for size).

``reshape``, ``stack``, ``concatenate``, ``to``, ``as_numpy`` and ``as_torch`` are defined here
and bound in the class body of :class:`~symplane.Plane`, where they are documented (their
``__module__`` and ``__qualname__`` are set to the class's).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ._internal.backend import cat, is_torch, promote, to_host, xp_of
from ._internal.backend import stack as stack_arrays
from ._plane_args import (
    check_axis,
    check_planes_seq,
    numpy_float_dtype,
    parse_shape,
    place,
    torch_target,
)
from .errors import ArgumentTypeError, InvalidArgumentError, ShapeError

if TYPE_CHECKING:
    import torch

    from .plane import Plane

__all__ = ["as_numpy", "as_torch", "concatenate", "reshape", "stack", "to"]


def reshape(self: Plane[Any], *shape: int | Sequence[int]) -> Plane[Any]:
    """The same planes with a new batch shape (integers or one sequence; one may be ``-1``).

    Raises
    ------
    ArgumentTypeError
        If a size is not an integer.
    ShapeError
        If the new shape does not hold exactly the planes of the batch.

    Examples
    --------
    >>> import numpy as np
    >>> from symplane import Plane
    >>> Plane(np.eye(3)[[0, 1, 2, 0]], np.zeros(4)).reshape(2, 2).shape
    (2, 2)
    """
    sh = parse_shape(shape, math.prod(self.shape), "Plane.reshape")
    return self.from_unit(self.normal.reshape(*sh, 3), self.offset.reshape(sh), validate=False)


def stack(cls: type[Plane[Any]], planes: Sequence[Plane[Any]], axis: int = 0) -> Plane[Any]:
    """Stack planes of equal batch shape along a new batch axis.

    An empty sequence gives an empty numpy batch of shape ``(0,)``.

    Raises
    ------
    ArgumentTypeError
        If ``planes`` is not a list or tuple of Planes of one backend and device, or
        ``axis`` is not an integer.
    ShapeError
        If the batch shapes differ.
    InvalidArgumentError
        If ``axis`` is out of range.

    Examples
    --------
    >>> from symplane import Plane
    >>> Plane.stack([Plane([1.0, 0, 0], 0.0), Plane([0, 1.0, 0], 2.0)]).shape
    (2,)
    """
    func = "Plane.stack"
    items = check_planes_seq(planes, func, cls)
    if not items:
        check_axis(axis, 1, func)
        return cls.from_unit(np.zeros((0, 3)), np.zeros((0,)), validate=False)
    shapes = {p.shape for p in items}
    if len(shapes) > 1:
        raise ShapeError(f"{func}: `planes` must have one batch shape; got {sorted(shapes)}")
    ax = check_axis(axis, items[0].ndim + 1, func)
    n = stack_arrays([p.normal for p in items], ax)
    d = stack_arrays([p.offset for p in items], ax)
    return cls.from_unit(n, d, validate=False)


def concatenate(cls: type[Plane[Any]], planes: Sequence[Plane[Any]], axis: int = 0) -> Plane[Any]:
    """Join batches of planes along an existing batch axis (like :func:`numpy.concatenate`).

    Parameters
    ----------
    planes : list or tuple of Plane
        Batched planes (``ndim >= 1``) of one backend (and device), whose batch shapes agree
        except along ``axis``. dtypes are promoted.
    axis : int
        The batch axis to join along (negative counts from the end of the batch shape).

    Returns
    -------
    Plane
        The joined batch.

    Raises
    ------
    ArgumentTypeError
        If ``planes`` is not a list or tuple of Planes, mixes numpy and torch or devices,
        or ``axis`` is not an integer.
    InvalidArgumentError
        If ``planes`` is empty (there is no batch shape to give the result), or ``axis`` is
        out of range.
    ShapeError
        If a plane is unbatched (shape ``()``), or the batch shapes differ off ``axis``.

    Shapes
    ------
    - ``planes``: ``(..., M_i, ...)`` each, ``M_i`` at ``axis``; return:
      ``(..., sum M_i, ...)``

    Examples
    --------
    >>> import numpy as np
    >>> from symplane import Plane
    >>> a = Plane(np.eye(3)[:2], [0.0, 1.0])
    >>> b = Plane([[0.0, 0.0, 1.0]], [2.0])
    >>> both = Plane.concatenate([a, b])
    >>> both.shape, both.offset
    ((3,), array([0., 1., 2.]))
    """
    func = "Plane.concatenate"
    items = check_planes_seq(planes, func, cls)
    if not items:
        raise InvalidArgumentError(
            f"{func}: `planes` is empty; pass at least one batch (Plane.stack([]) makes an "
            "empty one)"
        )
    ndims = {p.ndim for p in items}
    if 0 in ndims or len(ndims) > 1:
        raise ShapeError(
            f"{func}: `planes` must be batches with one number of batch dims (>= 1); got "
            f"shapes {[p.shape for p in items]}"
        )
    ndim = items[0].ndim
    ax = check_axis(axis, ndim, func)
    if len({p.shape[:ax] + p.shape[ax + 1 :] for p in items}) > 1:
        raise ShapeError(
            f"{func}: `planes` must have the same batch shape off axis {ax}; got shapes "
            f"{[p.shape for p in items]}"
        )
    normals = promote(*(p.normal for p in items))
    offsets = promote(*(p.offset for p in items))
    return cls.from_unit(cat(normals, ax), cat(offsets, ax), validate=False)


def to(self: Plane[Any], device: Any = None, dtype: Any = None) -> Plane[Any]:
    """Move torch planes to a device and/or cast to a dtype (numpy: cast only).

    Raises
    ------
    ArgumentTypeError
        If ``dtype`` is not a floating dtype of the planes' backend, or ``device`` is given
        for numpy planes (use :meth:`as_torch`).
    InvalidArgumentError
        If ``device`` names no device of this machine.

    Examples
    --------
    >>> import numpy as np
    >>> from symplane import Plane
    >>> Plane([0.0, 0.0, 1.0], 1.0).to(dtype=np.float32).dtype
    dtype('float32')
    """
    n: Any = self.normal
    d: Any = self.offset
    if is_torch(n):  # only tensors have a device
        torch = xp_of(n)
        dev, dt = torch_target(device, dtype, "Plane.to", torch)
        return self.from_unit(*place((n, d), dev, dt, "Plane.to", torch), validate=False)
    if device is not None and device != "cpu":
        raise ArgumentTypeError("Plane.to: numpy planes have no device; use as_torch(device)")
    if dtype is None:
        return self
    dt_np = numpy_float_dtype(dtype, "Plane.to")
    return self.from_unit(n.astype(dt_np), d.astype(dt_np), validate=False)


def as_numpy(self: Plane[Any]) -> Plane[Any]:
    """The planes as numpy arrays (torch tensors are detached and moved to the CPU).

    Examples
    --------
    >>> from symplane import Plane
    >>> Plane([0.0, 0.0, 1.0], 1.0).as_numpy().offset
    array(1.)
    """
    if not is_torch(self.normal):  # numpy planes are returned as they are, not copied
        return self
    return self.from_unit(to_host(self.normal), to_host(self.offset), validate=False)


def as_torch(self: Plane[Any], device: Any = None, dtype: Any = None) -> Plane[torch.Tensor]:
    """The planes as torch tensors on ``device`` (torch must be installed).

    Raises
    ------
    ArgumentTypeError
        If ``device`` is not a device string, index or ``torch.device``, or ``dtype`` is
        not a floating ``torch.dtype``.
    InvalidArgumentError
        If ``device`` names no device of this machine (``'cuda'`` without a GPU).

    Examples
    --------
    >>> from symplane import Plane
    >>> Plane([0.0, 0.0, 1.0], 1.0).as_torch().offset  # doctest: +SKIP
    tensor(1., dtype=torch.float64)
    """
    from ._internal.optional import require_torch

    func = "Plane.as_torch"
    torch = require_torch(func)
    dev, dt = torch_target(device, dtype, func, torch)
    # tensors are moved; numpy arrays are copied into new tensors
    n, d = place((self.normal, self.offset), dev, dt, func, torch)
    return self.from_unit(n, d, validate=False)
