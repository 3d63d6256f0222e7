"""Drawing planes: plane quads (pure numpy) and matplotlib helpers (``symplane[plot]``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from ._planes import check_plane, plane_basis
from .plane import Plane

__all__ = ["plane_basis", "plane_quad", "plot_planes_3d"]

# The in-plane basis is plane geometry (shared with symplane.camera.plane_extent); its public,
# documented home stays here.
plane_basis.__module__ = __name__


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
    numpy_plane = check_plane(plane, "plane_quad").as_numpy().to(dtype=np.float64)
    c = np.asarray(center, dtype=np.float64)
    base = numpy_plane.project(c[..., None, :])[..., 0, :]
    e1, e2 = plane_basis(numpy_plane)
    half = 0.5 * np.asarray(size, dtype=np.float64)[..., None]
    signs = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    corners = (
        base[..., None, :]
        + signs[:, 0, None] * (half * e1)[..., None, :]
        + signs[:, 1, None] * (half * e2)[..., None, :]
    )
    return np.asarray(corners + 0.0)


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
    from ._optional import require

    require("matplotlib", "plot_planes_3d")
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    batch = planes.reshape(-1) if planes.ndim != 1 else planes
    quads = plane_quad(batch, center=center, size=size)
    cycle = [f"C{i % 10}" for i in range(len(batch))]
    cols = list(colors) if colors is not None else cycle
    artists = []
    for i, quad in enumerate(quads):
        poly = Poly3DCollection(
            [quad], facecolor=cols[i], edgecolor=cols[i], alpha=alpha, linewidths=1.0
        )
        if labels is not None:
            poly.set_label(labels[i])
        ax.add_collection3d(poly)
        artists.append(poly)
    return artists
