"""Drawing planes: plane quads (pure numpy) and matplotlib helpers (``symplane[plot]``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from ._internal.checks import as_f64, check_finite, check_real, host_f64, host_points
from ._internal.optional import require
from ._internal.types import FloatArray
from .camera._planes import plane_basis as basis_kernel
from .errors import ArgumentTypeError, InvalidArgumentError, ShapeError
from .plane import Plane
from .plane._sets import check_plane

__all__ = ["plane_basis", "plane_quad", "plot_planes_3d"]


def _host_plane(plane: Any, func: str, name: str) -> Plane[npt.NDArray[Any]]:
    """A finite, real float64 numpy copy of a Plane (numpy or torch, any float dtype)."""
    pl = check_plane(plane, func, name)
    n = host_f64(pl.normal, func, name)
    d = host_f64(pl.offset, func, name)
    check_finite(n, func, name)
    check_finite(d, func, name)
    return Plane.from_unit(n, d, validate=False)


def plane_basis(plane: Plane[Any]) -> tuple[FloatArray, FloatArray]:
    """Two unit vectors spanning each plane, orthogonal to each other and to the normal.

    The first in-plane axis is the projection of the world axis least aligned with the normal,
    so that the basis is deterministic and well conditioned.

    Parameters
    ----------
    plane : Plane
        Planes of any batch shape (numpy or torch; the basis is computed on the host).

    Returns
    -------
    tuple of ndarray
        ``(e1, e2)`` with ``e2 = n × e1``.

    Raises
    ------
    ArgumentTypeError
        If ``plane`` is not a real :class:`~symplane.Plane`.
    NonFiniteInputError
        If ``plane`` holds NaN or inf.

    Shapes
    ------
    - ``plane``: ``(...)``; returns two arrays ``(..., 3)``

    Examples
    --------
    >>> from symplane import Plane
    >>> from symplane.viz import plane_basis
    >>> e1, e2 = plane_basis(Plane([0.0, 0.0, 1.0], 0.0))
    >>> e1, e2
    (array([1., 0., 0.]), array([0., 1., 0.]))
    """
    return basis_kernel(_host_plane(plane, "plane_basis", "plane"))


def _check_side(size: Any, func: str) -> FloatArray:
    """A side length >= 0: a number, or a finite array (broadcast later against the planes)."""
    if isinstance(size, bool | np.bool_ | int | float | np.integer | np.floating):
        return np.asarray(check_real(size, func, "size", low=0.0))
    if size is None or isinstance(size, str | complex):
        check_real(size, func, "size", low=0.0)  # raises the error of a non-number
    a = as_f64(size, func, "size")
    if (a < 0).any():
        raise InvalidArgumentError(f"{func}: `size` must be >= 0; got a minimum of {a.min():g}")
    return a


def _quads(
    func: str, plane: Plane[npt.NDArray[Any]], center: Any, size: Any
) -> npt.NDArray[np.float64]:
    """:func:`plane_quad` of a checked host plane, with ``center`` and ``size`` checked."""
    c = host_points(center, func, "center", width=3)
    try:
        batch = np.broadcast_shapes(c.shape[:-1], plane.shape)
    except ValueError:
        raise ShapeError(
            f"{func}: `center` of shape {c.shape} does not broadcast against the planes' batch "
            f"shape {plane.shape}"
        ) from None
    sz = _check_side(size, func)
    try:
        np.broadcast_shapes(sz.shape, batch)
    except ValueError:
        raise ShapeError(
            f"{func}: `size` of shape {sz.shape} does not broadcast against the batch shape {batch}"
        ) from None
    base = plane.project(c[..., None, :])[..., 0, :]
    e1, e2 = basis_kernel(plane)
    half = 0.5 * sz[..., None]
    signs = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    corners = (
        base[..., None, :]
        + signs[:, 0, None] * (half * e1)[..., None, :]
        + signs[:, 1, None] * (half * e2)[..., None, :]
    )
    return np.asarray(corners + 0.0)


def plane_quad(
    plane: Plane[Any], *, center: npt.ArrayLike, size: float | npt.ArrayLike
) -> npt.NDArray[np.float64]:
    """A square patch of each plane, centred at the projection of ``center``, for drawing.

    Parameters
    ----------
    plane : Plane
        The planes.
    center : array_like
        A point near which to draw (projected onto each plane).
    size : float or array_like
        Side length of the square.

    Returns
    -------
    ndarray
        The corners, in order around the square.

    Raises
    ------
    ArgumentTypeError
        If ``plane`` is not a real :class:`~symplane.Plane` or ``size`` not a number/array.
    ShapeError
        If ``center`` is not ``(..., 3)`` or it or ``size`` does not broadcast against the
        planes.
    InvalidArgumentError
        If ``size`` is negative.
    NonFiniteInputError
        If an input holds NaN or inf.

    Shapes
    ------
    - ``plane``: ``(...)``; ``center``: ``(3,)`` or ``(..., 3)``; return: ``(..., 4, 3)``

    Examples
    --------
    >>> from symplane import Plane
    >>> from symplane.viz import plane_quad
    >>> plane_quad(Plane([0.0, 0.0, 1.0], -1.0), center=[0, 0, 0], size=2.0)
    array([[-1., -1.,  1.],
           [ 1., -1.,  1.],
           [ 1.,  1.,  1.],
           [-1.,  1.,  1.]])
    """
    return _quads("plane_quad", _host_plane(plane, "plane_quad", "plane"), center, size=size)


def plot_planes_3d(
    ax: Any,
    planes: Plane[Any],
    *,
    center: npt.ArrayLike,
    size: float,
    colors: Sequence[Any] | None = None,
    alpha: float = 0.3,
    labels: Sequence[str] | None = None,
) -> list[Any]:
    """Draw planes as translucent squares on a matplotlib 3D axis.

    Parameters
    ----------
    ax : mpl_toolkits.mplot3d.axes3d.Axes3D
        The axis (``fig.add_subplot(projection="3d")``).
    planes : Plane
        Planes of shape ``(M,)`` or ``()``.
    center : array_like
        Point near which the squares are drawn.
    size : float
        Side of each square.
    colors : sequence, optional
        One matplotlib colour per plane (default: the property cycle).
    alpha : float
        Opacity of the faces.
    labels : sequence of str, optional
        Legend labels.

    Returns
    -------
    list
        The ``Poly3DCollection`` artists.

    Raises
    ------
    ArgumentTypeError
        If ``ax`` is not a 3D axis, ``planes`` not a Plane, or ``colors``/``labels`` not
        sequences.
    InvalidArgumentError
        If ``colors`` or ``labels`` hold fewer items than planes, an item is not a colour
        (a str), or ``alpha`` is outside [0, 1].

    Shapes
    ------
    - ``planes``: ``(M,)`` or ``()``

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> from symplane import Plane
    >>> from symplane.viz import plot_planes_3d
    >>> ax = plt.figure().add_subplot(projection="3d")
    >>> artists = plot_planes_3d(ax, Plane([[1.0, 0, 0], [0, 1.0, 0]], [0.0, 0.0]),
    ...                          center=[0, 0, 0], size=2.0)
    >>> len(artists)
    2
    >>> plt.close("all")
    """
    func = "plot_planes_3d"
    require("matplotlib", func)
    from matplotlib.colors import is_color_like
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    if not callable(getattr(ax, "add_collection3d", None)):
        raise ArgumentTypeError(
            f"{func}: `ax` must be a matplotlib 3D axis (fig.add_subplot(projection='3d')); "
            f"got {type(ax).__name__}"
        )
    host = _host_plane(planes, func, "planes")
    batch = host.reshape(-1) if host.ndim != 1 else host
    quads = _quads(func, batch, center, size=size)
    n = len(batch)
    cycle = [f"C{i % 10}" for i in range(n)]
    cols = _per_plane(colors, n, func, name="colors", ok=is_color_like, what="a matplotlib colour")
    check_real(alpha, func, "alpha", low=0.0, high=1.0)
    labs = _per_plane(labels, n, func, name="labels", ok=lambda x: isinstance(x, str), what="a str")
    cols = cols if cols is not None else cycle
    artists = []
    for i, quad in enumerate(quads):
        poly = Poly3DCollection(
            [quad], facecolor=cols[i], edgecolor=cols[i], alpha=alpha, linewidths=1.0
        )
        if labs is not None:
            poly.set_label(labs[i])
        ax.add_collection3d(poly)
        artists.append(poly)
    return artists


def _per_plane(values: Any, n: int, func: str, name: str, ok: Any, what: str) -> list[Any] | None:
    """None, or a list of at least ``n`` items (one per plane) that each pass ``ok``."""
    if values is None:
        return None
    if isinstance(values, str | bytes) or not isinstance(values, Sequence | np.ndarray):
        raise ArgumentTypeError(
            f"{func}: `{name}` must be a sequence with one item per plane; got "
            f"{type(values).__name__} {values!r}"
        )
    items = list(values)
    if len(items) < n:
        raise InvalidArgumentError(
            f"{func}: `{name}` must hold one item per plane (`planes` holds {n}); got {len(items)}"
        )
    for i, item in enumerate(items[:n]):
        if not ok(item):
            raise InvalidArgumentError(f"{func}: `{name}[{i}]` must be {what}; got {item!r}")
    return items
