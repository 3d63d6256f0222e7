r"""Scene annotations: clustering candidate planes, dihedral completion and rotation axes.

Set-level code: numpy or torch input is accepted, computed on the host in float64 and returned as
numpy (not differentiable; tensors are synchronised to the CPU).

The neighbourhood used by :func:`cluster_planes` is exact: planes :math:`(n_i, d_i)` and
:math:`(n_j, d_j)` are neighbours iff, after aligning their signs so that
:math:`n_i\cdot n_j \ge 0`,

.. math:: \angle(n_i, n_j) \le \varepsilon_\theta \quad\text{and}\quad
          |d_i - d_j| \le \varepsilon_d\, s .

Candidate pairs are found with a KD-tree over the embedding
:math:`e(n, d) = (n, \lambda d)` with :math:`\lambda = c / (\varepsilon_d s)`,
:math:`c = 2\sin(\varepsilon_\theta/2)`, each plane stored with the sign that makes
:math:`n\cdot u \ge 0` for a fixed generic direction :math:`u`, plus a flipped copy when
:math:`|n\cdot u| \le c`. Every neighbour pair is then within Chebyshev distance :math:`c` of
each other in the embedding (the aligned chord is :math:`2\sin(\theta/2) \le c`), so the tree
returns a superset, which is filtered with the exact angle and offset tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
from scipy import sparse
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ._backend import to_numpy64
from ._planes import angles_deg, planes_np
from ._types import FloatArray, IntArray
from .errors import InvalidArgumentError, ShapeError
from .plane import Plane

__all__ = [
    "DihedralCompletion",
    "DihedralGroup",
    "PlaneCluster",
    "PlaneClustering",
    "RotationAxes",
    "cluster_planes",
    "complete_dihedral",
    "default_scale",
    "rotation_axes",
]


#: Fixed generic direction that splits the sphere into the two hemispheres of the embedding.
_SPLIT = np.array([0.5257311121, 0.6180339887, 0.5847102846])
_SPLIT = _SPLIT / np.linalg.norm(_SPLIT)
_IRLS_STEPS = 8


def _readonly(a: npt.NDArray[Any]) -> npt.NDArray[Any]:
    a = np.array(a)
    a.flags.writeable = False
    return a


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
    a = np.abs(to_numpy64(offsets)).ravel()
    if a.size == 0:
        return 1.0
    for value in (float(np.median(a)), float(a.mean())):
        if value > 0:
            return value
    return 1.0


def _check_positive(value: float, func: str, name: str, *, allow_inf: bool = False) -> float:
    v = float(value)
    if math.isnan(v) or v <= 0 or (math.isinf(v) and not allow_inf):
        extra = " (or inf)" if allow_inf else ""
        raise InvalidArgumentError(
            f"{func}: `{name}` must be a positive finite number{extra}; got {value!r}"
        )
    return v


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

    It is a ``list[PlaneCluster]`` sorted by decreasing support (ties by the centre's
    coordinates), with extra attributes.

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
        self.labels = _readonly(labels)
        self.noise = _readonly(noise)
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


def _neighbour_pairs(
    n: FloatArray, d: FloatArray, angle_eps: float, off_tol: float
) -> tuple[IntArray, IntArray, FloatArray, FloatArray]:
    """Exact neighbour pairs ``i < j`` with their squared aligned chords and offset gaps."""
    num = len(n)
    c = 2.0 * math.sin(math.radians(angle_eps) / 2.0)
    radius = c * (1.0 + 1e-9) + 1e-15
    lam = 0.0 if math.isinf(off_tol) else c / off_tol
    sign = np.where(n @ _SPLIT >= 0, 1.0, -1.0)
    tn = n * sign[:, None]
    td = d * sign
    near = np.nonzero(np.abs(tn @ _SPLIT) <= radius)[0]
    if len(near):
        tn = np.concatenate([tn, -tn[near]])
        td = np.concatenate([td, -td[near]])
    owner = np.concatenate([np.arange(num), near])
    tree = cKDTree(np.concatenate([tn, (lam * td)[:, None]], axis=1))
    pairs = tree.query_pairs(radius, p=np.inf, output_type="ndarray")
    a, b = pairs[:, 0], pairs[:, 1]
    if len(near):
        oa, ob = owner[a], owner[b]
        if c < 1.0:
            # A copy-copy pair repeats an original-original one (negation keeps distances), and
            # (i, copy of j) repeats (j, copy of i); with c < 1 nothing else can repeat.
            keep = (b < num) | ((a < num) & (oa < ob))
        else:
            key = np.minimum(oa, ob) * num + np.maximum(oa, ob)
            _, first = np.unique(key, return_index=True)
            keep = np.zeros(len(a), bool)
            keep[first] = True
            keep &= oa != ob
        a, b = a[keep], b[keep]
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    cols = np.ascontiguousarray(tn.T)
    sq = np.zeros(len(a))
    for k in range(3):  # column-wise keeps the temporaries small
        dk = cols[k][a] - cols[k][b]
        sq += dk * dk
    aligned = sq <= 2.0  # n_a . n_b >= 0 for the stored representatives
    chord_sq = sq if bool(aligned.all()) else np.where(aligned, sq, np.maximum(4.0 - sq, 0.0))
    # chord = 2 sin(theta / 2) is increasing on [0, 180°]: chord <= c  <=>  theta <= eps.
    ok = chord_sq <= c * c
    if not math.isinf(off_tol):
        tdb = td[b]
        off = np.abs(td[a] - (tdb if bool(aligned.all()) else np.where(aligned, tdb, -tdb)))
        ok &= off <= off_tol
    else:
        off = np.zeros(len(a))
    if bool(ok.all()):
        i, j, csq = a, b, chord_sq
    else:
        i, j, csq, off = a[ok], b[ok], chord_sq[ok], off[ok]
    if len(near):
        i, j = owner[i], owner[j]
        i, j = np.minimum(i, j), np.maximum(i, j)
    return i.astype(np.int64, copy=False), j.astype(np.int64, copy=False), csq, off


def _ratio(chord_sq: FloatArray, off: FloatArray, angle_eps: float, off_tol: float) -> FloatArray:
    """The normalised distance ``max(theta / eps_theta, |dd| / eps_d)`` of neighbour pairs."""
    ang = np.degrees(2.0 * np.arcsin(np.minimum(np.sqrt(chord_sq) * 0.5, 1.0)))
    ratio = ang / angle_eps
    if not math.isinf(off_tol):
        ratio = np.maximum(ratio, off / off_tol)
    return np.asarray(ratio)


def _dbscan_labels(
    num: int,
    i: IntArray,
    j: IntArray,
    dist: tuple[FloatArray, FloatArray, float, float],
    w: FloatArray,
    min_samples: int,
    algorithm: str,
) -> IntArray:
    """DBSCAN labels on the exact neighbour graph; border points go to the nearest core."""
    if algorithm == "sklearn":
        ratio = _ratio(*dist)
        diag = np.arange(num)
        rows = np.concatenate([i, j, diag])
        cols = np.concatenate([j, i, diag])
        # Stored distances live in [0.5, 1]: explicit entries are neighbours, absent ones not.
        vals = np.concatenate([0.5 + 0.5 * ratio, 0.5 + 0.5 * ratio, np.full(num, 0.5)])
        graph = sparse.csr_matrix((vals, (rows, cols)), shape=(num, num))
        from sklearn.cluster import DBSCAN  # imported on use: `import symplane` stays light

        db = DBSCAN(eps=1.0, min_samples=int(min_samples), metric="precomputed")
        db.fit(graph, sample_weight=w)
        core = np.zeros(num, bool)
        core[db.core_sample_indices_] = True
        raw = np.asarray(db.labels_, dtype=np.int64).copy()
        raw[~core] = -1
    else:
        if bool((w == 1.0).all()):
            weight = 1.0 + np.bincount(i, minlength=num) + np.bincount(j, minlength=num)
        else:
            weight = w + np.bincount(i, weights=w[j], minlength=num)
            weight += np.bincount(j, weights=w[i], minlength=num)
        core = weight >= min_samples * (1.0 - 1e-12)
        cc = core[i] & core[j]
        graph = sparse.coo_matrix(
            (np.ones(int(cc.sum()), np.int8), (i[cc], j[cc])), shape=(num, num)
        ).tocsr()
        _, comp = connected_components(graph, directed=True, connection="weak")
        raw = np.full(num, -1, np.int64)
        _, raw[core] = np.unique(comp[core], return_inverse=True)
    src, dst = np.concatenate([i, j]), np.concatenate([j, i])
    sel = (~core[src]) & core[dst]
    if sel.any():
        bs, bd = src[sel], dst[sel]
        half = sel[: len(i)] | sel[len(i) :]
        edge = _ratio(dist[0][half], dist[1][half], dist[2], dist[3])
        full = np.zeros(len(i))
        full[half] = edge
        bdist = np.concatenate([full, full])[sel]
        order = np.lexsort((bd, bdist, bs))
        bs, bd = bs[order], bd[order]
        first = np.ones(len(bs), bool)
        first[1:] = bs[1:] != bs[:-1]
        raw[bs[first]] = raw[bd[first]]
    return raw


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
        dot = np.abs((nm * centre[lm]).sum(1))
        cross = np.cross(nm, centre[lm])
        theta = np.arctan2(np.sqrt((cross * cross).sum(1)), dot)
        coef = wm / np.maximum(theta, floor)
    sign = np.where((nm * centre[lm]).sum(1) >= 0, 1.0, -1.0)
    offset = _weighted_median(dm * sign, wm, lm, k)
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
    components of core points (scikit-learn's DBSCAN on the exact sparse neighbourhood graph);
    each border point joins the cluster of its nearest core neighbour in the normalised distance
    :math:`\max(\theta/\varepsilon_\theta, |\Delta d|/(\varepsilon_d s))`, which makes the result
    independent of the input order. The remaining points are noise (``.noise``, label ``-1``).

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
        ``"graph"`` (default, fast): core points from the summed neighbour weights and clusters
        as connected components (:func:`scipy.sparse.csgraph.connected_components`) of the
        core-core graph, which is DBSCAN's definition. ``"sklearn"``:
        :class:`sklearn.cluster.DBSCAN` on the same sparse graph (``metric="precomputed"``).
        Both give identical labels.

    Returns
    -------
    PlaneClustering
        A ``list[PlaneCluster]`` sorted by decreasing support, with ``.labels``, ``.noise`` and
        ``.scale``. Empty input gives an empty result.

    Raises
    ------
    ShapeError
        If ``planes`` or ``weights`` has the wrong shape.
    NonFiniteInputError
        On NaN or infinite planes.
    ValueError
        If a radius, ``scale`` or ``min_samples`` is not positive, or a weight is negative.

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
    n, d = planes_np(planes, func, "planes", need_offset=not isinstance(planes, Plane))
    angle_eps = _check_positive(angle_eps_deg, func, "angle_eps_deg")
    if angle_eps >= 90.0:
        raise InvalidArgumentError(f"{func}: `angle_eps_deg` must be < 90; got {angle_eps_deg!r}")
    off_eps = _check_positive(offset_eps, func, "offset_eps", allow_inf=True)
    if isinstance(min_samples, bool) or int(min_samples) != min_samples or min_samples < 1:
        raise InvalidArgumentError(
            f"{func}: `min_samples` must be a positive integer; got {min_samples!r}"
        )
    num = len(n)
    s = default_scale(d) if scale is None else _check_positive(scale, func, "scale")
    if weights is None:
        w = np.ones(num)
    else:
        w = to_numpy64(weights).reshape(-1) if np.ndim(to_numpy64(weights)) else np.zeros(0)
        if w.shape != (num,):
            raise ShapeError(
                f"{func}: `weights` must have shape (N,) = ({num},); "
                f"got {np.shape(to_numpy64(weights))}"
            )
        if not np.isfinite(w).all() or (w < 0).any():
            raise InvalidArgumentError(f"{func}: `weights` must be finite and non-negative")
    if algorithm not in ("graph", "sklearn"):
        raise InvalidArgumentError(
            f"{func}: `algorithm` must be 'graph' or 'sklearn'; got {algorithm!r}"
        )
    if num == 0:
        return PlaneClustering([], np.zeros(0, np.int64), np.zeros(0, np.int64), s)
    i, j, chord_sq, off = _neighbour_pairs(n, d, angle_eps, off_eps * s)
    dist = (chord_sq, off, angle_eps, off_eps * s)
    raw = _dbscan_labels(num, i, j, dist, w, int(min_samples), algorithm)
    k = int(raw.max()) + 1 if (raw >= 0).any() else 0
    if k == 0:
        return PlaneClustering([], raw, np.arange(num, dtype=np.int64), s)
    centre, offset = _centres(n, d, w, raw, k, angle_eps)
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
            _readonly(members_sorted[starts[r] : starts[r + 1]].astype(np.int64)),
            float(support[o]),
        )
        for r, o in enumerate(order)
    ]
    noise = np.nonzero(labels < 0)[0].astype(np.int64)
    return PlaneClustering(clusters, labels.astype(np.int64), noise, s)


# --------------------------------------------------------------------------- symmetry groups
def _axis_basis(a: FloatArray) -> tuple[FloatArray, FloatArray]:
    helper = np.eye(3)[int(np.argmin(np.abs(a)))]
    e1 = np.cross(a, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(a, e1)


def _line_point(n: FloatArray, d: FloatArray, a: FloatArray) -> FloatArray:
    """Least-squares point on the planes ``n x + d = 0`` closest to the origin along ``a``."""
    lhs = np.vstack([n, a[None, :]])
    rhs = np.concatenate([-d, [0.0]])
    sol, *_ = np.linalg.lstsq(lhs, rhs, rcond=None)
    return np.asarray(sol)


def _canon_dir(a: FloatArray) -> FloatArray:
    return a if a[int(np.argmax(np.abs(a)))] >= 0 else -a


@dataclass(frozen=True, eq=False, slots=True)
class DihedralGroup:
    r"""A k-fold dihedral group of mirror planes sharing one axis.

    Attributes
    ----------
    axis_point, axis_direction : ndarray
        The common line (point nearest the origin, canonical unit direction).
    order : int
        ``k``: the group has ``k`` mirror planes at multiples of :math:`180°/k`.
    planes : Plane
        The ``k`` ideal planes through the axis, ``planes[m]`` at angle
        :math:`\varphi_0 + m\,180°/k` in the plane orthogonal to the axis.
    members : ndarray of int64
        Indices of the input planes that belong to the group.
    missing : ndarray of int64
        Slots ``m`` of ``planes`` that no input plane occupies.

    Shapes
    ------
    - ``axis_point``, ``axis_direction``: ``(3,)``; ``planes``: ``(k,)``

    Examples
    --------
    >>> ang = np.radians([0.0, 45.0, 90.0])
    >>> planes = Plane(np.stack([np.cos(ang), np.sin(ang), 0 * ang], 1), 0.0)
    >>> g = complete_dihedral(planes).groups[0]
    >>> g.order, len(g.missing)
    (4, 1)
    """

    axis_point: FloatArray
    axis_direction: FloatArray
    order: int
    planes: Plane[Any]
    members: IntArray
    missing: IntArray


@dataclass(frozen=True, eq=False, slots=True)
class DihedralCompletion:
    """The result of :func:`complete_dihedral`.

    Attributes
    ----------
    planes : Plane
        The input planes, unchanged, followed by the added ones.
    added : Plane
        The planes added to complete the groups (deduplicated across groups).
    groups : list of DihedralGroup
        The groups found, by decreasing number of members.

    Shapes
    ------
    - ``planes``: ``(M + A,)``; ``added``: ``(A,)``

    Examples
    --------
    >>> complete_dihedral(Plane.stack([])).planes.shape
    (0,)
    """

    planes: Plane[Any]
    added: Plane[Any]
    groups: list[DihedralGroup]


def _fit_order(phi: FloatArray, tol: float, max_order: int) -> tuple[int, float] | None:
    """Smallest k whose 180°/k lattice contains every angle (degrees, mod 180) within ``tol``."""
    for k in range(1, max_order + 1):
        period = 180.0 / k
        z = np.exp(1j * np.radians(phi) * (360.0 / period))
        base = math.degrees(float(np.angle(z.mean()))) * period / 360.0
        res = (phi - base + period / 2) % period - period / 2
        if np.abs(res).max() <= tol:
            return k, base % period
    return None


def complete_dihedral(
    planes: Any,
    *,
    angle_tol_deg: float = 1.0,
    distance_tol: float | None = None,
    max_order: int = 24,
    min_members: int = 3,
) -> DihedralCompletion:
    r"""Complete partial k-fold (dihedral) symmetry groups of mirror planes.

    Planes that share an intersection line (each normal within ``angle_tol_deg`` of orthogonal
    to the line's direction, and the line's point within ``distance_tol`` of each plane) form a
    candidate group. With :math:`\varphi_i` the angle of member :math:`i` about the axis (mod
    180°), the group's order is the smallest :math:`k \le` ``max_order`` such that every
    :math:`\varphi_i` is within ``angle_tol_deg`` of the lattice :math:`\varphi_0 + m\,180°/k`;
    the mirror planes of the dihedral group :math:`D_k` are exactly that lattice, because two
    reflections at angle :math:`\theta` compose to a rotation by :math:`2\theta` about the axis.
    Empty lattice slots are added (an octagonal tomb with 5 of 8 planes found gets the other 3).
    :math:`\varphi_0` is the circular mean of the members' residues.

    Parameters
    ----------
    planes : Plane or array_like or Tensor
        Mirror planes (for example cluster centres), shape ``(M,)`` or equations ``(M, 4)``.
    angle_tol_deg : float
        Angular tolerance in degrees for axis membership and the lattice test.
    distance_tol : float, optional
        Distance tolerance for axis membership; default ``0.02 * default_scale(offsets)``.
    max_order : int
        Largest ``k`` considered.
    min_members : int
        Minimum number of distinct input planes in a group (default 3, since two planes at any
        angle fit some lattice within the tolerance).

    Returns
    -------
    DihedralCompletion
        The input plus added planes, the added planes alone and the groups.

    Raises
    ------
    ShapeError
        On wrong shapes.
    ValueError
        If a tolerance is not positive or ``max_order``/``min_members`` is below 1/2.

    Shapes
    ------
    - ``planes``: ``(M,)``; ``DihedralCompletion.planes``: ``(M + A,)``

    Examples
    --------
    >>> ang = np.radians([0.0, 22.5, 45.0, 90.0, 112.5])    # 5 of the 8 planes of an octagon
    >>> res = complete_dihedral(Plane(np.stack([np.cos(ang), np.sin(ang), 0 * ang], 1), 0.0))
    >>> res.groups[0].order, len(res.added)
    (8, 3)
    """
    func = "complete_dihedral"
    n, d = planes_np(planes, func, "planes", need_offset=not isinstance(planes, Plane))
    tol = _check_positive(angle_tol_deg, func, "angle_tol_deg")
    dtol = (
        0.02 * default_scale(d)
        if distance_tol is None
        else _check_positive(distance_tol, func, "distance_tol")
    )
    if max_order < 1 or min_members < 2:
        raise InvalidArgumentError(
            f"{func}: need max_order >= 1 and min_members >= 2; got {max_order}, {min_members}"
        )
    m = len(n)
    sin_tol = math.sin(math.radians(tol))
    seen: set[frozenset[int]] = set()
    candidates: list[tuple[frozenset[int], FloatArray, FloatArray]] = []
    for a_i in range(m):
        for b_i in range(a_i + 1, m):
            axis = np.cross(n[a_i], n[b_i])
            norm = float(np.linalg.norm(axis))
            if norm < math.sin(math.radians(2 * tol)):
                continue
            axis = _canon_dir(axis / norm)
            point = _line_point(n[[a_i, b_i]], d[[a_i, b_i]], axis)
            on = (np.abs(n @ axis) <= sin_tol) & (np.abs(n @ point + d) <= dtol)
            key = frozenset(np.nonzero(on)[0].tolist())
            if len(key) >= min_members and key not in seen:
                seen.add(key)
                candidates.append((key, axis, point))
    # Keep maximal member sets only.
    maximal = [c for c in candidates if not any(c[0] < o[0] for o in candidates)]
    maximal.sort(key=lambda c: (-len(c[0]), sorted(c[0])))
    groups: list[DihedralGroup] = []
    added_n: list[FloatArray] = []
    added_d: list[float] = []
    for key, axis0, _ in maximal:
        idx = np.array(sorted(key), dtype=np.int64)
        # Refine the axis: the direction most orthogonal to all member normals.
        _, vec = np.linalg.eigh(n[idx].T @ n[idx])
        axis = _canon_dir(vec[:, 0] if vec[:, 0] @ axis0 >= 0 else -vec[:, 0])
        point = _line_point(n[idx], d[idx], axis)
        e1, e2 = _axis_basis(axis)
        phi = np.degrees(np.arctan2(n[idx] @ e2, n[idx] @ e1)) % 180.0
        fit = _fit_order(phi, tol, max_order)
        if fit is None:
            continue
        k, base = fit
        slots = (base + 180.0 / k * np.arange(k)) % 180.0
        rad = np.radians(slots)
        normals = np.cos(rad)[:, None] * e1 + np.sin(rad)[:, None] * e2
        offsets = -(normals @ point)
        gap = np.abs((phi[None, :] - slots[:, None] + 90.0) % 180.0 - 90.0)
        missing = np.nonzero(gap.min(axis=1) > tol)[0].astype(np.int64)
        ideal = Plane.from_unit(normals, offsets, validate=False).canonical()
        groups.append(
            DihedralGroup(
                _readonly(point), _readonly(axis), k, ideal, _readonly(idx), _readonly(missing)
            )
        )
        for slot in missing:
            cand_n = np.asarray(ideal.normal)[slot]
            cand_d = float(np.asarray(ideal.offset)[slot])
            dup = any(
                float(angles_deg(cand_n[None], an[None])[0, 0]) <= tol
                and abs(cand_d - math.copysign(1.0, float(cand_n @ an)) * ad) <= dtol
                for an, ad in zip(added_n, added_d, strict=True)
            )
            if not dup:
                added_n.append(cand_n)
                added_d.append(cand_d)
    add_n = np.array(added_n).reshape(-1, 3)
    add_d = np.array(added_d, dtype=np.float64)
    added = Plane.from_unit(add_n, add_d, validate=False)
    full = Plane.from_unit(np.concatenate([n, add_n]), np.concatenate([d, add_d]), validate=False)
    return DihedralCompletion(full, added, groups)


@dataclass(frozen=True, eq=False, slots=True)
class RotationAxes:
    r"""Rotational symmetries composed from pairs of mirror planes.

    Reflecting in plane ``i`` and then in plane ``j`` is the rotation about their intersection
    line by :math:`2\theta`, :math:`\theta \in (0°, 90°]` the angle between the planes (its
    inverse, reflecting in ``j`` first, is the rotation by :math:`-2\theta`).

    Attributes
    ----------
    point : ndarray
        Point of each axis closest to the origin.
    direction : ndarray
        Unit direction of each axis, oriented so that ``reflect_j ∘ reflect_i`` is the
        right-handed rotation by ``angle_deg`` about it.
    angle_deg : ndarray
        ``2θ`` in degrees, in ``(0, 180]``.
    pairs : ndarray of int64
        The plane indices ``(i, j)``, ``i < j``.

    Shapes
    ------
    - ``point``, ``direction``: ``(P, 3)``; ``angle_deg``: ``(P,)``; ``pairs``: ``(P, 2)``

    Examples
    --------
    >>> ax = rotation_axes(Plane([[1.0, 0, 0], [1.0, 1.0, 0]], 0.0))
    >>> ax.angle_deg, ax.pairs
    (array([90.]), array([[0, 1]]))
    """

    point: FloatArray
    direction: FloatArray
    angle_deg: FloatArray
    pairs: IntArray

    def matrices(self) -> FloatArray:
        """The rotations as 4×4 matrices (column vectors), shape ``(P, 4, 4)``.

        Examples
        --------
        >>> rotation_axes(Plane([[1.0, 0, 0], [0, 1.0, 0]], 0.0)).matrices()[0, :3, :3].round(6)
        array([[-1., -0.,  0.],
               [ 0., -1.,  0.],
               [ 0.,  0.,  1.]])
        """
        a = self.direction
        th = np.radians(self.angle_deg)[:, None, None]
        kx = np.zeros((len(a), 3, 3))
        kx[:, 0, 1], kx[:, 0, 2], kx[:, 1, 2] = -a[:, 2], a[:, 1], -a[:, 0]
        kx = kx - np.swapaxes(kx, 1, 2)
        rot = np.eye(3) + np.sin(th) * kx + (1 - np.cos(th)) * (kx @ kx)
        out = np.zeros((len(a), 4, 4))
        out[:, :3, :3] = rot
        out[:, :3, 3] = self.point - (rot @ self.point[:, :, None])[:, :, 0]
        out[:, 3, 3] = 1.0
        return out


def rotation_axes(planes: Any, *, parallel_tol_deg: float = 1e-6) -> RotationAxes:
    r"""The rotations that pairs of mirror planes compose to (axis = intersection line, 2θ).

    For planes with normals :math:`n_i, n_j` (signs aligned so :math:`n_i \cdot n_j \ge 0` is not
    required: the result is sign-invariant), the axis direction is
    :math:`a = n_i \times n_j / \lVert n_i \times n_j\rVert` and
    :math:`R_j R_i = \mathrm{Rot}(a, 2\angle(n_i, n_j))` with the oriented angle
    :math:`\angle(n_i, n_j) = \operatorname{atan2}(\lVert n_i\times n_j\rVert, n_i\cdot n_j)`. The
    result reports :math:`\theta \in (0, 90°]` and flips :math:`a` when the oriented angle is
    obtuse, so the rotation is unchanged. Parallel pairs (angle below ``parallel_tol_deg``)
    compose to translations and are skipped.

    Parameters
    ----------
    planes : Plane or array_like or Tensor
        Mirror planes ``(M,)`` or equations ``(M, 4)``.
    parallel_tol_deg : float
        Pairs closer to parallel than this are skipped.

    Returns
    -------
    RotationAxes
        One entry per non-parallel pair ``i < j``.

    Raises
    ------
    ShapeError
        On wrong shapes.
    ValueError
        If ``parallel_tol_deg`` is not positive.

    Shapes
    ------
    - ``planes``: ``(M,)``; result arrays have ``P <= M (M - 1) / 2`` rows.

    Examples
    --------
    >>> ax = rotation_axes(Plane([[1.0, 0, 0], [0, 1.0, 0]], [-1.0, 0.0]))
    >>> ax.point, ax.direction, ax.angle_deg
    (array([[1., 0., 0.]]), array([[0., 0., 1.]]), array([180.]))
    """
    func = "rotation_axes"
    n, d = planes_np(planes, func, "planes", need_offset=not isinstance(planes, Plane))
    tol = _check_positive(parallel_tol_deg, func, "parallel_tol_deg")
    ii, jj = np.triu_indices(len(n), k=1)
    ni, nj = n[ii], n[jj]
    cross = np.cross(ni, nj)
    sin = np.linalg.norm(cross, axis=1)
    dot = (ni * nj).sum(1)
    theta = np.degrees(np.arctan2(sin, np.abs(dot)))
    keep = theta >= tol
    ii, jj, cross, sin, dot, theta = (
        ii[keep],
        jj[keep],
        cross[keep],
        sin[keep],
        dot[keep],
        theta[keep],
    )
    a = cross / sin[:, None] if len(sin) else np.zeros((0, 3))
    a = a * np.where(dot >= 0, 1.0, -1.0)[:, None]
    if len(a):
        lhs = np.stack([n[ii], n[jj], a], axis=1)
        rhs = np.stack([-d[ii], -d[jj], np.zeros(len(a))], axis=1)
        point = np.linalg.solve(lhs, rhs[:, :, None])[:, :, 0]
    else:
        point = np.zeros((0, 3))
    return RotationAxes(
        _readonly(point + 0.0),
        _readonly(a + 0.0),
        _readonly(2.0 * theta),
        _readonly(np.stack([ii, jj], axis=1).astype(np.int64).reshape(-1, 2)),
    )
