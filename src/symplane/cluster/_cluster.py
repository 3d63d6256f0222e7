"""Clustering candidate planes with the exact DBSCAN (documented in :mod:`symplane.cluster`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .._internal.angles import angle_rad
from .._internal.checks import check_int, check_positive, host_f64
from .._internal.types import FloatArray, IntArray
from ..errors import InvalidArgumentError, NonFiniteInputError, ShapeError
from ..plane import Plane
from ..plane._sets import plane_set, readonly
from ._dbscan import dbscan

__all__ = ["PlaneCluster", "PlaneClustering", "cluster_planes", "default_scale"]


#: Reweighting steps of the geodesic median of a cluster's normals.
_IRLS_STEPS = 8


def default_scale(offsets: Any) -> float:
    """The default scene scale for offset tolerances: the median of ``|d|``.

    Falls back to the mean of ``|d|`` when the median is zero, and to ``1.0`` when every offset is
    zero (all planes through the origin) or there are none. Pass ``scale`` explicitly (for example
    the extent of the scene's points) when the origin is not at the scene's centre or camera.

    Parameters
    ----------
    offsets : array_like
        Plane offsets ``d``.

    Returns
    -------
    float
        A positive scale.

    Raises
    ------
    NonFiniteInputError
        Never for finite input; offsets are assumed validated.

    Shapes
    ------
    - ``offsets``: any shape

    Examples
    --------
    >>> default_scale([1.0, -2.0, 3.0])
    2.0
    >>> default_scale([0.0, 0.0])
    1.0
    """
    a = np.abs(host_f64(offsets, "default_scale", "offsets")).ravel()
    if not np.isfinite(a).all():
        raise NonFiniteInputError("default_scale: `offsets` must be finite")
    if a.size == 0:
        return 1.0
    for value in (float(np.median(a)), float(a.mean())):
        if value > 0:
            return value
    return 1.0


@dataclass(frozen=True, eq=False, slots=True)
class PlaneCluster:
    """One cluster of candidate planes.

    Attributes
    ----------
    plane : Plane
        The robust centre (an unbatched plane, canonical sign: largest normal component positive).
    members : ndarray of int64
        Indices of the member candidates in the input, ascending.
    support : float
        The total weight of the members (their number when unweighted).

    Shapes
    ------
    - ``plane``: ``()``; ``members``: ``(M,)``

    Examples
    --------
    >>> c = cluster_planes(Plane(np.tile([0.0, 0, 1], (3, 1)), [1.0, 1.0, 1.0]), min_samples=2)[0]
    >>> c.members, c.support
    (array([0, 1, 2]), 3.0)
    """

    plane: Plane[Any]
    members: IntArray
    support: float


class PlaneClustering(list[PlaneCluster]):
    """The result of :func:`cluster_planes`: a list of clusters that also reports the noise.

    It is a ``list[PlaneCluster]`` sorted by decreasing support (ties by the canonical centre's
    ``(n_x, n_y, n_z, d)``, then by the smallest index of a core member), with extra attributes.
    The same input always gives the same result, byte for byte.

    Attributes
    ----------
    labels : ndarray of int64
        Cluster index of each input candidate (its position in this list), ``-1`` for noise.
    noise : ndarray of int64
        Indices of the candidates in no cluster, ascending.
    scale : float
        The scale that ``offset_eps`` was multiplied by.

    Shapes
    ------
    - ``labels``: ``(N,)``; ``noise``: ``(K,)``

    Examples
    --------
    >>> res = cluster_planes(Plane([[0.0, 0, 1], [0, 0, 1], [1, 0, 0]], [0.0, 0, 5]), min_samples=2)
    >>> len(res), res.labels, res.noise
    (1, array([ 0,  0, -1]), array([2]))
    """

    labels: IntArray
    noise: IntArray
    scale: float

    def __init__(
        self, clusters: list[PlaneCluster], labels: IntArray, noise: IntArray, scale: float
    ) -> None:
        super().__init__(clusters)
        self.labels = readonly(labels)
        self.noise = readonly(noise)
        self.scale = scale

    @property
    def planes(self) -> Plane[Any]:
        """All cluster centres as one batch of shape ``(len(self),)``."""
        if not self:
            return Plane.stack([])
        return Plane.from_unit(
            np.stack([c.plane.normal for c in self]),
            np.stack([c.plane.offset for c in self]),
            validate=False,
        )


def _principal(scatter: FloatArray) -> FloatArray:
    _, vec = np.linalg.eigh(scatter)
    return np.asarray(vec[..., :, -1])


def _weighted_median(values: FloatArray, weights: FloatArray, groups: IntArray, k: int) -> Any:
    """Per-group weighted median (midpoint of the lower and upper weighted medians)."""
    order = np.lexsort((values, groups))
    v, w, g = values[order], weights[order], groups[order]
    starts = np.searchsorted(g, np.arange(k))
    total = np.bincount(g, weights=w, minlength=k)
    cum = np.cumsum(w)
    before = (cum - w)[starts]
    within = cum - before[g]
    pos = np.arange(len(v))
    half = 0.5 * total[g]
    lower = np.minimum.reduceat(np.where(within >= half * (1 - 1e-12), pos, len(v)), starts)
    upper = np.minimum.reduceat(np.where(within > half * (1 + 1e-12), pos, len(v)), starts)
    upper = np.minimum(upper, np.append(starts[1:], len(v)) - 1)
    return 0.5 * (v[lower] + v[upper])


def _centres(
    n: FloatArray, d: FloatArray, w: FloatArray, labels: IntArray, k: int, angle_eps: float
) -> tuple[FloatArray, FloatArray]:
    """Robust centres: an IRLS geodesic median of the normals and a weighted median offset."""
    m = labels >= 0
    nm, dm, wm, lm = n[m], d[m], w[m], labels[m]
    outer = nm[:, :, None] * nm[:, None, :]
    floor = math.radians(angle_eps) * 1e-3
    coef = wm
    centre = np.zeros((k, 3))
    for _ in range(_IRLS_STEPS):
        scatter = np.zeros((k, 9))
        flat = outer.reshape(-1, 9) * coef[:, None]
        for col in range(9):
            scatter[:, col] = np.bincount(lm, weights=flat[:, col], minlength=k)
        centre = _principal(scatter.reshape(k, 3, 3))
        theta = angle_rad(nm, centre[lm])
        coef = wm / np.maximum(theta, floor)
    sign = np.where((nm * centre[lm]).sum(1) >= 0, 1.0, -1.0)
    offset = _weighted_median(dm * sign, wm, lm, k=k)
    return centre, offset


def cluster_planes(
    planes: Any,
    *,
    angle_eps_deg: float = 2.0,
    offset_eps: float = 0.05,
    min_samples: int = 5,
    scale: float | None = None,
    weights: Any = None,
    algorithm: Literal["graph", "sklearn"] = "graph",
) -> PlaneClustering:
    r"""Cluster candidate planes with DBSCAN under an exact, sign-invariant neighbourhood.

    Two candidates are neighbours iff their normals are within ``angle_eps_deg`` degrees (up to
    sign) **and**, with the signs aligned, their offsets differ by at most ``offset_eps * scale``
    (both non-strict, like DBSCAN's ``eps``). A candidate is a core point when the total weight
    of its neighbourhood (itself included) is at least ``min_samples``. Clusters are the connected
    components of core points (DBSCAN's definition, computed exactly on a grid without listing
    the neighbour pairs: see :mod:`symplane.cluster`); each border point joins the cluster of its
    nearest core neighbour in the normalised distance
    :math:`\max(\theta/\varepsilon_\theta, |\Delta d|/(\varepsilon_d s))`, ties to the smaller
    index, which makes the result independent of the input order up to such ties. The remaining
    points are noise (``.noise``, label ``-1``). The same input always gives the same result.

    The centre of a cluster is robust: its normal is a geodesic median on the projective plane
    (iteratively reweighted principal eigenvector of :math:`\sum w\, n n^\top`), its offset the
    weighted median of the sign-aligned member offsets.

    Parameters
    ----------
    planes : Plane or array_like or Tensor
        Candidates: a Plane of shape ``(N,)`` or equations ``(N, 4)``.
    angle_eps_deg : float
        Angular radius in degrees, in ``(0, 90)``.
    offset_eps : float
        Offset radius relative to ``scale``; ``inf`` ignores offsets (normal-only clustering).
    min_samples : int
        Minimum neighbourhood weight of a core point (itself included).
    scale : float, optional
        Scene scale; default :func:`default_scale` of the offsets (the median ``|d|``).
    weights : array_like, optional
        Non-negative weight per candidate (default 1).
    algorithm : {"graph", "sklearn"}
        ``"graph"`` (default, fast): the grid algorithm of :mod:`symplane.cluster`, in time and
        memory about linear in ``N`` for dense clusters. ``"sklearn"`` (a cross-check):
        :class:`sklearn.cluster.DBSCAN` (``metric="precomputed"``) on the exact neighbour graph,
        which it materialises, so its memory grows with the number of neighbour pairs
        (quadratic in the size of a dense cluster). Both give identical labels.

    Returns
    -------
    PlaneClustering
        A ``list[PlaneCluster]`` sorted by decreasing support (ties by the centre's
        ``(n_x, n_y, n_z, d)``, then by the smallest core index), with ``.labels``, ``.noise``
        and ``.scale``. Empty input gives an empty result.

    Raises
    ------
    ShapeError
        If ``planes`` or ``weights`` has the wrong shape.
    NonFiniteInputError
        On NaN or infinite planes.
    InvalidArgumentError
        If a radius, ``scale`` or ``min_samples`` is not positive, a weight is negative, or an
        offset over ``offset_eps * scale`` overflows float64 (beyond about ``1e308``).

    Shapes
    ------
    - ``planes``: ``(N,)``; ``weights``: ``(N,)``
    - ``labels``: ``(N,)``

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> normals = np.repeat(np.eye(3), 10, axis=0) + 0.005 * rng.normal(size=(30, 3))
    >>> signs = rng.choice([-1.0, 1.0], size=30)
    >>> cands = Plane(normals * signs[:, None], np.repeat([1.0, 2.0, 3.0], 10) * signs)
    >>> res = cluster_planes(cands, angle_eps_deg=3.0, offset_eps=0.1, min_samples=3)
    >>> sorted(round(float(c.plane.offset), 2) for c in res), res.noise
    ([1.0, 2.0, 3.0], array([], dtype=int64))
    """
    func = "cluster_planes"
    n, d = plane_set(planes, func, "planes", need_offset=True)
    angle_eps = check_positive(angle_eps_deg, func, "angle_eps_deg")
    if angle_eps >= 90.0:
        raise InvalidArgumentError(f"{func}: `angle_eps_deg` must be < 90; got {angle_eps_deg!r}")
    off_eps = check_positive(offset_eps, func, "offset_eps", allow_inf=True)
    min_samples = check_int(min_samples, func, "min_samples", low=1)
    num = len(n)
    s = default_scale(d) if scale is None else check_positive(scale, func, "scale")
    if weights is None:
        w = np.ones(num)
    else:
        w_in = host_f64(weights, func, "weights")
        w = w_in.reshape(-1) if w_in.ndim else np.zeros(0)
        if w.shape != (num,):
            raise ShapeError(
                f"{func}: `weights` must have shape (N,) with N = {num}, the number of `planes`; "
                f"got {w_in.shape}"
            )
        if not np.isfinite(w).all() or (w < 0).any():
            raise InvalidArgumentError(f"{func}: `weights` must be finite and non-negative")
        with np.errstate(over="ignore"):
            total = float(w.sum())
        if not math.isfinite(total):  # the supports and the centres' weighted sums would be
            raise NonFiniteInputError(f"{func}: the sum of `weights` overflows float64")
    if algorithm not in ("graph", "sklearn"):
        raise InvalidArgumentError(
            f"{func}: `algorithm` must be 'graph' or 'sklearn'; got {algorithm!r}"
        )
    if num == 0:
        return PlaneClustering([], np.zeros(0, np.int64), np.zeros(0, np.int64), s)
    raw, _ = dbscan(
        n,
        d,
        w,
        angle_eps=angle_eps,
        off_tol=off_eps * s,
        min_samples=int(min_samples),
        algorithm=algorithm,
    )
    k = int(raw.max()) + 1 if (raw >= 0).any() else 0
    if k == 0:
        return PlaneClustering([], raw, np.arange(num, dtype=np.int64), s)
    centre, offset = _centres(n, d, w, labels=raw, k=k, angle_eps=angle_eps)
    canon = Plane.from_unit(centre, offset, validate=False).canonical()
    cn, cd = np.asarray(canon.normal), np.asarray(canon.offset)
    support = np.bincount(raw[raw >= 0], weights=w[raw >= 0], minlength=k)
    order = np.lexsort((cd, cn[:, 2], cn[:, 1], cn[:, 0], -support))
    remap = np.empty(k, np.int64)
    remap[order] = np.arange(k)
    labels = np.where(raw >= 0, remap[np.maximum(raw, 0)], -1)
    members_sorted = np.argsort(labels, kind="stable")
    lab_sorted = labels[members_sorted]
    starts = np.searchsorted(lab_sorted, np.arange(k + 1))
    clusters = [
        PlaneCluster(
            Plane.from_unit(cn[o], cd[o], validate=False),
            readonly(members_sorted[starts[r] : starts[r + 1]].astype(np.int64)),
            float(support[o]),
        )
        for r, o in enumerate(order)
    ]
    noise = np.nonzero(labels < 0)[0].astype(np.int64)
    return PlaneClustering(clusters, labels.astype(np.int64), noise, s)
