r"""Exact DBSCAN over planes on a grid: the engine of :func:`symplane.cluster.cluster_planes`.

The neighbourhood, the grid, the cell sides, the four steps and why the result is exact are
described in :mod:`symplane.cluster`. Nothing here holds the list of neighbour pairs (except
:func:`neighbour_pairs`, for ``algorithm="sklearn"`` and the tests): pairs are tested in chunks
of at most :data:`CHUNK` and reduced at once (neighbourhood weights, one witness joining two
cells, the nearest core neighbour of a border point).

Step by step: :func:`build_grid` (points, cells, candidate cell pairs), :func:`core_mask`,
:func:`core_clusters` (with :func:`witnesses` and :func:`refined_witnesses`) and
:func:`assign_border`; :func:`dbscan` runs them.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from .._internal.types import BoolArray, FloatArray, IntArray
from ..errors import InvalidArgumentError

__all__ = ["SPLIT", "dbscan", "neighbour_pairs", "ratio"]

#: Fixed generic direction that splits the sphere into the two hemispheres of the embedding.
SPLIT = np.array([0.5257311121, 0.6180339887, 0.5847102846])
SPLIT = SPLIT / np.linalg.norm(SPLIT)
#: Most point pairs tested at once (about 60 bytes each): bounds the temporaries, not the result.
CHUNK = 1 << 20
#: How many core points of each of two cells a witness is first looked for among (then all):
#: inside a cluster almost any pair is one, so the full search is left to cells that are apart.
WITNESS_TRIES = (4, 32)
#: Node pairs of the refined witness search are tested point by point from this size of
#: ``|u| |v|`` down (cheaper than splitting them further), and all at the last level, which
#: bounds the depth for duplicates that sit within rounding of the radii and never split.
SMALL_PAIR = 256
MAX_LEVEL = 24


@dataclass(frozen=True, slots=True)
class Grid:
    """The augmented points (planes with their hemisphere sign, plus mirrored copies) in cells."""

    x: FloatArray  # (4, M) normal coordinates and offset, one contiguous row each
    owner: IntArray  # (M,) the plane a point stands for; points 0..N-1 are the planes themselves
    cell: IntArray  # (M,) cell of each point
    members: IntArray  # the points sorted by cell: cell k holds members[start[k]:start[k + 1]]
    start: IntArray  # (C + 1,)
    nb_start: IntArray  # (C + 1,) CSR of the cells that may hold neighbours of a cell's points,
    nb: IntArray  # the cell itself included
    c2: float  # squared chord radius
    tau: float  # offset radius (inf: offsets ignored)


def side_y(c: float) -> tuple[float, int]:
    """Cell side in the normal coordinates, and how many cells apart two neighbours can lie."""
    h = c / math.sqrt(3.0) * (1.0 - 2.0**-20) - 2.0**-48
    if h > c / 4.0:
        # fl(y / h) is off by < 2**-53 / h cells for |y| <= 1: hence the margins (module doc).
        return h, int(c / h * (1.0 + 1e-9) + 4e-16 / h) + 1
    # Radii below ~1e-14: a power of two makes y / h exact; keep 3 h^2 <= fl(c^2).
    h = math.ldexp(1.0, math.frexp(c / math.sqrt(3.0))[1] - 1)
    while 3.0 * h * h > c * c:
        h /= 2.0
    return h, int(c / h * (1.0 + 1e-9)) + 1


def boxes(x: FloatArray, members: IntArray, start: IntArray) -> FloatArray:
    """Bounding boxes ``(8, C)`` of the cells' points: rows 0-3 low, 4-7 high; empty: +-inf."""
    count = np.diff(start)
    out = np.empty((8, len(count)))
    out[:4], out[4:] = np.inf, -np.inf
    full = count > 0
    if full.any():
        at = start[:-1][full]
        for k in range(4):
            v = x[k][members]
            out[k, full] = np.minimum.reduceat(v, at)
            out[4 + k, full] = np.maximum.reduceat(v, at)
    return out


def reach(
    lo: list[FloatArray],
    hi: list[FloatArray],
    box: FloatArray,
    cells: IntArray,
    c2: float,
    tau: float,
    *,
    wholly: bool = False,
) -> BoolArray:
    """Whether boxes ``[lo, hi]`` (four coordinate rows) and those of ``cells`` can be in reach.

    With ``wholly``: whether every point in ``[lo, hi]`` passes the exact test with every point
    in ``cells``. Each coordinate is bounded by the gap between the boxes, or with ``wholly`` by
    their farthest sides; the normal part is compared with ``c2``, the offset with ``tau``.
    """

    def bound(k: int) -> FloatArray:
        if wholly:
            far: FloatArray = np.maximum(
                np.abs(box[4 + k][cells] - lo[k]), np.abs(hi[k] - box[k][cells])
            )
            return far
        gap: FloatArray = np.maximum(box[k][cells] - hi[k], lo[k] - box[4 + k][cells])
        return gap  # negative where the boxes overlap

    # reach: slack, never prune a pair the test would keep; wholly: a margin that covers the
    # rounding (module doc)
    slack = 1.0 - 1e-9 if wholly else 1.0 + 1e-9
    d2 = np.zeros(len(cells))
    for k in range(3):
        d = bound(k) if wholly else np.maximum(bound(k), 0.0)
        d2 += d * d
    ok: BoolArray = d2 <= c2 * slack
    if not math.isinf(tau):
        ok &= bound(3) <= tau * slack
    return ok


def cell_keys(pts: FloatArray, c: float, tau: float) -> tuple[FloatArray, int, int]:
    """Integer cell coordinates ``(4, M)`` (as floats) and the reach in cells (normal, offset)."""
    h_y, r_y = side_y(c)
    keys = np.vstack([np.floor(pts[:3] / h_y), np.zeros(pts.shape[1])])
    if math.isinf(tau):
        return keys, r_y, 0
    with np.errstate(over="ignore"):  # reported just below
        keys[3] = np.floor(pts[3] / math.ldexp(1.0, math.frexp(tau)[1] - 1))  # 2**floor(log2 tau)
    if not np.isfinite(keys[3]).all():
        raise InvalidArgumentError(
            "cluster_planes: offsets too large for `offset_eps * scale` (their ratio overflows "
            "float64)"
        )
    return keys, r_y, 2


def cell_pairs(ck: FloatArray, r_y: int, r_t: int) -> tuple[IntArray, IntArray]:
    """Pairs ``i < j`` of cells (rows of ``ck``) at most ``r_y`` and ``r_t`` cells apart."""
    pairs = cKDTree(ck).query_pairs(max(r_y, r_t) + 0.5, p=np.inf, output_type="ndarray")
    if r_t not in (0, r_y):
        gap = np.abs(ck[pairs[:, 0]] - ck[pairs[:, 1]])
        pairs = pairs[(gap[:, :3] <= r_y).all(axis=1) & (gap[:, 3] <= r_t)]
    return pairs[:, 0].astype(np.int64), pairs[:, 1].astype(np.int64)


def build_grid(n: FloatArray, d: FloatArray, c: float, tau: float) -> Grid:
    """Sign the planes into the hemisphere ``n . u >= 0``, add copies and sort them into cells."""
    num = len(n)
    sign = np.where(n @ SPLIT >= 0, 1.0, -1.0)
    x, t = n * sign[:, None], d * sign
    # A copy (-x, -t) is needed where the pair test with sigma = -1 can pass: x . u <= c.
    near = np.nonzero(np.abs(x @ SPLIT) <= c * (1.0 + 1e-9) + 1e-15)[0]
    pts = np.vstack([np.concatenate([x, -x[near]]).T, np.concatenate([t, -t[near]])])
    keys, r_y, r_t = cell_keys(pts, c, tau)
    members = np.lexsort(keys)
    sk = keys[:, members]
    new = np.ones(len(members), bool)
    new[1:] = (sk[:, 1:] != sk[:, :-1]).any(axis=0)
    first = np.nonzero(new)[0]
    cell = np.empty(len(members), np.int64)
    cell[members] = np.cumsum(new) - 1
    start = np.append(first, len(members)).astype(np.int64)
    # Cells within reach by their integer coordinates whose points' boxes are in reach too.
    a, b = cell_pairs(sk[:, first].T, r_y, r_t)
    box = boxes(pts, members, start)
    lo, hi = [box[k][a] for k in range(4)], [box[k][a] for k in range(4, 8)]
    keep = reach(lo, hi, box, cells=b, c2=c * c, tau=tau)
    a, b = a[keep], b[keep]
    ncell = len(first)
    src = np.concatenate([np.arange(ncell), a, b])
    order = np.argsort(src, kind="stable")
    nb_start = np.searchsorted(src[order], np.arange(ncell + 1)).astype(np.int64)
    nb = np.concatenate([np.arange(ncell), b, a])[order]
    owner = np.concatenate([np.arange(num), near]).astype(np.int64)
    return Grid(pts, owner, cell, members, start, nb_start, nb, c * c, tau)


def expand(
    cells: IntArray,
    start: IntArray,
    members: IntArray,
    cap: int | None = None,
    chunk: int | None = None,
) -> Iterator[tuple[IntArray, IntArray]]:
    """Chunks of ``(row, point)``: for each row ``k`` the points of cell ``cells[k]``.

    Only the first ``cap`` points of each cell when ``cap`` is given; at most about ``chunk``
    pairs at a time (default :data:`CHUNK`), so that no list of pairs is ever held whole.
    """
    chunk = CHUNK if chunk is None else chunk
    size = start[cells + 1] - start[cells]
    if cap is not None:
        size = np.minimum(size, cap)
    end = np.cumsum(size)
    lo = 0
    while lo < len(cells):
        hi = max(int(np.searchsorted(end, end[lo] - size[lo] + chunk, side="right")), lo + 1)
        sz = size[lo:hi]
        rows = np.repeat(np.arange(lo, hi), sz)
        pos = np.arange(len(rows)) + np.repeat(start[cells[lo:hi]] - (np.cumsum(sz) - sz), sz)
        yield rows, members[pos]
        lo = hi


def pair_test(g: Grid, p: IntArray, q: IntArray) -> tuple[BoolArray, FloatArray, FloatArray]:
    """The exact test of points ``p``, ``q``, with their squared chords and offset gaps.

    Term by term the same float operations as the pair-list algorithm this one replaced, so the
    decisions (and the border distances) are bitwise the same.
    """
    y0, y1, y2, t = g.x
    dk = y0[p] - y0[q]
    sq = dk * dk
    dk = y1[p] - y1[q]
    sq += dk * dk
    dk = y2[p] - y2[q]
    sq += dk * dk
    ok = sq <= g.c2
    if math.isinf(g.tau):
        return ok, sq, np.zeros(len(p))
    off = np.abs(t[p] - t[q])
    return ok & (off <= g.tau), sq, off


def point_rows(
    g: Grid, pts: IntArray, box: FloatArray, covers: bool
) -> Iterator[tuple[IntArray, IntArray, BoolArray]]:
    """Chunks of ``(point, cell, covered)``: each point against the cells in its reach.

    A cell is kept when its box (``box[:, cell]``) can hold a neighbour of the point;
    ``covered`` says that all of it does (all False unless ``covers``).
    """
    for r, cells in expand(g.cell[pts], g.nb_start, g.nb, chunk=CHUNK // 4):
        p = pts[r]
        at = [row[p] for row in g.x]
        keep = reach(at, at, box, cells=cells, c2=g.c2, tau=g.tau)
        p, cells, at = p[keep], cells[keep], [v[keep] for v in at]
        cov = (
            reach(at, at, box, cells=cells, c2=g.c2, tau=g.tau, wholly=True)
            if covers
            else np.zeros(len(p), bool)
        )
        yield p, cells, cov


def core_mask(g: Grid, w: FloatArray, num: int, thr: float) -> BoolArray:
    """Core planes: neighbourhood weight (itself included) at least ``thr``."""
    wp = w[g.owner]
    wcell = np.add.reduceat(wp[g.members], g.start[:-1])
    core = np.zeros(num, bool)
    # Each cell is a clique of neighbours, so a heavy cell is all core (a copy for its plane).
    core[g.owner[wcell[g.cell] >= thr]] = True
    pend = np.nonzero(~core)[0]  # points 0..N-1 are the planes
    box = boxes(g.x, g.members, g.start)
    acc = np.zeros(num)
    # First the own cell and the cells wholly in reach (no pair tests), ...
    for p, cells, cov in point_rows(g, pend, box, covers=True):
        whole = cov | (cells == g.cell[p])
        acc += np.bincount(p[whole], weights=wcell[cells[whole]], minlength=num)
    pend = pend[acc[pend] < thr]
    # ... then exact tests against the cells in partial reach, for the planes still undecided.
    for p, cells, cov in point_rows(g, pend, box, covers=True):
        part = ~cov & (cells != g.cell[p])
        p, cells = p[part], cells[part]
        for r, q in expand(cells, g.start, g.members):
            ok = pair_test(g, p[r], q)[0]
            acc += np.bincount(p[r][ok], weights=wp[q[ok]], minlength=num)
    core[acc >= thr] = True
    return core


def core_cells(g: Grid, core: BoolArray) -> tuple[IntArray, IntArray, FloatArray]:
    """The core points by cell (``members``, ``start``) and their bounding boxes."""
    members = g.members[core[g.owner][g.members]]
    count = np.bincount(g.cell[members], minlength=len(g.start) - 1)
    start = np.concatenate([[0], np.cumsum(count)]).astype(np.int64)
    return members, start, boxes(g.x, members, start)


def components(ncell: int, a: list[IntArray], b: list[IntArray]) -> IntArray:
    """Connected components of the cells under the edges ``(a[k][i], b[k][i])``."""
    ea, eb = np.concatenate(a), np.concatenate(b)
    graph = sparse.coo_matrix((np.ones(len(ea), np.int32), (ea, eb)), shape=(ncell, ncell))
    comp: IntArray = connected_components(graph.tocsr(), directed=False)[1]
    return comp


def witnesses(
    g: Grid, u: IntArray, v: IntArray, start: IntArray, members: IntArray, cap: int | None = None
) -> BoolArray:
    """For each pair of point sets, whether a point of one neighbours a point of the other.

    The sets are ``members[start[u]:start[u + 1]]`` and the same for ``v``; only the first
    ``cap`` points of each are tried when ``cap`` is given.
    """
    found = np.zeros(len(u), bool)
    for e, p in expand(u, start, members, cap=cap, chunk=CHUNK // 4):
        for r, q in expand(v[e], start, members, cap=cap):
            found[e[r[pair_test(g, p[r], q)[0]]]] = True
    return found


def split_nodes(
    g: Grid, pts: IntArray, node: IntArray, z: FloatArray, level: int
) -> tuple[IntArray, IntArray, IntArray, FloatArray, IntArray]:
    """The nodes of a level: the points of each node of the level above, split by their keys.

    Returns the node of each point, the nodes' point lists (``start``, ``members``), their boxes
    and their parents (ascending: the children of a node are consecutive).
    """
    keys = np.floor(z * 2.0**level)  # exact: halving a key gives the key a level up
    order = np.lexsort((*keys, node))
    sk, sn = keys[:, order], node[order]
    new = np.ones(len(order), bool)
    new[1:] = (sk[:, 1:] != sk[:, :-1]).any(axis=0) | (sn[1:] != sn[:-1])
    first = np.nonzero(new)[0]
    child = np.empty(len(order), np.int64)
    child[order] = np.cumsum(new) - 1
    start = np.append(first, len(order)).astype(np.int64)
    members = pts[order]
    return child, start, members, boxes(g.x, members, start), sn[first]


def refined_witnesses(
    g: Grid, a: IntArray, b: IntArray, cc: tuple[IntArray, IntArray, FloatArray]
) -> BoolArray:
    """For each cell pair, whether some core point of ``a`` neighbours one of ``b`` (all tried).

    A dual-tree search: the core points of each cell are halved along every coordinate of
    their box, level by level; node pairs out of reach are dropped, a node pair wholly in reach
    is a witness and small node pairs are tested point by point. Two dense cells that face each
    other just beyond the radii so cost about their boundary layers, not their product.
    """
    members, start, box = cc
    found = np.zeros(len(a), bool)
    used = np.zeros(len(start) - 1, bool)
    used[a] = used[b] = True
    pts = members[used[g.cell[members]]]
    node = g.cell[pts]
    lo, width = box[:4, node], box[4:, node] - box[:4, node]
    # Position of each point within its cell's box, in [0, 1]; coordinates of no extent (and
    # ignored offsets) are not split.
    z = np.divide(g.x[:, pts] - lo, width, out=np.zeros_like(lo), where=width > 0)
    if math.isinf(g.tau):
        z[3] = 0.0
    e, u, v, nprev = np.arange(len(a)), a, b, len(start) - 1
    for level in range(1, MAX_LEVEL + 1):
        node, nstart, nmembers, nbox, parent = split_nodes(g, pts, node, z=z, level=level)
        cstart = np.searchsorted(parent, np.arange(nprev + 1)).astype(np.int64)
        ids, size, nprev = np.arange(len(parent)), np.diff(nstart), len(parent)
        kept: list[tuple[IntArray, IntArray, IntArray]] = []
        for r, cu in expand(u, cstart, ids, chunk=CHUNK // 4):
            for r2, cv in expand(v[r], cstart, ids):
                pe, pu = e[r[r2]], cu[r2]
                ulo, uhi = [nbox[k][pu] for k in range(4)], [nbox[k][pu] for k in range(4, 8)]
                ok = reach(ulo, uhi, nbox, cells=cv, c2=g.c2, tau=g.tau) & ~found[pe]
                found[pe[ok & reach(ulo, uhi, nbox, cells=cv, c2=g.c2, tau=g.tau, wholly=True)]] = (
                    True
                )
                ok &= ~found[pe]
                small = ok & ((size[pu] * size[cv] <= SMALL_PAIR) | (level == MAX_LEVEL))
                found[
                    pe[small][witnesses(g, pu[small], cv[small], start=nstart, members=nmembers)]
                ] = True
                ok &= ~small
                kept.append((pe[ok], pu[ok], cv[ok]))
        e, u, v = (np.concatenate(x) for x in zip(*kept, strict=True))
        live = ~found[e]
        e, u, v = e[live], u[live], v[live]
        if not len(e):
            break
    return found


def core_clusters(g: Grid, core: BoolArray, cc: tuple[IntArray, IntArray, FloatArray]) -> IntArray:
    """Cluster of each core plane (-1 elsewhere), numbered by their smallest core index."""
    num, ncell = len(core), len(g.start) - 1
    members, start, box = cc
    has = np.diff(start) > 0
    src = np.repeat(np.arange(ncell), np.diff(g.nb_start))
    sel = (src < g.nb) & has[src] & has[g.nb]
    a, b = src[sel], g.nb[sel]
    keep = reach(
        [box[k][a] for k in range(4)],
        [box[k][a] for k in range(4, 8)],
        box,
        cells=b,
        c2=g.c2,
        tau=g.tau,
    )
    a, b = a[keep], b[keep]
    # The core points of one cell are mutual neighbours; a plane's copy is the plane itself.
    copies = np.arange(num, len(g.owner))[core[g.owner[num:]]]
    ea, eb = [g.cell[copies]], [g.cell[g.owner[copies]]]
    comp = components(ncell, ea, eb)
    for cap in (*WITNESS_TRIES, None):
        todo = comp[a] != comp[b]
        a, b = a[todo], b[todo]
        if not len(a):
            break
        if cap is None:
            found = refined_witnesses(g, a, b, cc=cc)
        else:
            found = witnesses(g, a, b, start=start, members=members, cap=cap)
        ea.append(a[found])
        eb.append(b[found])
        comp = components(ncell, ea, eb)
    idx = np.nonzero(core)[0]
    raw = np.full(num, -1, np.int64)
    raw[idx] = by_first(comp[g.cell[idx]])
    return raw


def by_first(keys: IntArray) -> IntArray:
    """Renumber ``keys`` ``0, 1, ...`` in the order of their first occurrence."""
    _, first, inv = np.unique(keys, return_index=True, return_inverse=True)
    rank = np.empty(len(first), np.int64)
    rank[np.argsort(first)] = np.arange(len(first))
    out: IntArray = rank[inv.reshape(-1)]
    return out


def assign_border(
    g: Grid,
    raw: IntArray,
    core: BoolArray,
    cc: tuple[IntArray, IntArray, FloatArray],
    eps: tuple[float, float],
) -> None:
    """Give each non-core plane with a core neighbour the label of its nearest (in place).

    Nearest in the normalised distance of :func:`ratio`, ties to the smallest index.
    """
    members, start, box = cc
    found: list[tuple[IntArray, IntArray, FloatArray]] = []
    for p, cells, _ in point_rows(g, np.nonzero(~core)[0], box, covers=False):
        for r, q in expand(cells, start, members):
            ok, sq, off = pair_test(g, p[r], q)
            if ok.any():
                found.append((p[r][ok], g.owner[q[ok]], ratio(sq[ok], off[ok], *eps)))
    if not found:
        return
    bs, bd, dist = (np.concatenate(f) for f in zip(*found, strict=True))
    order = np.lexsort((bd, dist, bs))
    bs, bd = bs[order], bd[order]
    first = np.ones(len(bs), bool)
    first[1:] = bs[1:] != bs[:-1]
    raw[bs[first]] = raw[bd[first]]


def neighbour_pairs(
    n: FloatArray, d: FloatArray, angle_eps: float, off_tol: float
) -> tuple[IntArray, IntArray, FloatArray, FloatArray]:
    """All exact neighbour pairs ``i < j`` with their squared chords and offset gaps.

    Materialises the neighbour graph: for ``algorithm="sklearn"`` and the tests only.
    """
    c = 2.0 * math.sin(math.radians(angle_eps) / 2.0)
    return all_pairs(build_grid(n, d, c, tau=off_tol), len(n))


def all_pairs(g: Grid, num: int) -> tuple[IntArray, IntArray, FloatArray, FloatArray]:
    out: list[tuple[IntArray, IntArray, FloatArray, FloatArray]] = []
    box = boxes(g.x, g.members, g.start)
    for p, cells, _ in point_rows(g, np.arange(num), box, covers=False):
        for r, q in expand(cells, g.start, g.members):
            i, j = p[r], g.owner[q]
            ok, sq, off = pair_test(g, i, q)
            ok &= j > i  # each pair is met from both ends (itself too): keep it once
            out.append((i[ok], j[ok], sq[ok], off[ok]))
    if not out:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0), np.zeros(0)
    i, j, sq, off = (np.concatenate(f) for f in zip(*out, strict=True))
    return i, j, sq, off


def sklearn_core(
    g: Grid, w: FloatArray, min_samples: int, eps: tuple[float, float]
) -> tuple[IntArray, BoolArray]:
    """Clusters of the core planes and the core mask from :class:`sklearn.cluster.DBSCAN`."""
    num = len(w)
    i, j, sq, off = all_pairs(g, num)
    dist = ratio(sq, off, *eps)
    diag = np.arange(num)
    rows = np.concatenate([i, j, diag])
    cols = np.concatenate([j, i, diag])
    # Stored distances live in [0.5, 1]: explicit entries are neighbours, absent ones not.
    vals = np.concatenate([0.5 + 0.5 * dist, 0.5 + 0.5 * dist, np.full(num, 0.5)])
    graph = sparse.csr_matrix((vals, (rows, cols)), shape=(num, num))
    from sklearn.cluster import DBSCAN  # imported on use: `import symplane` stays light

    db = DBSCAN(eps=1.0, min_samples=int(min_samples), metric="precomputed")
    db.fit(graph, sample_weight=w)
    core = np.zeros(num, bool)
    core[db.core_sample_indices_] = True
    raw = np.full(num, -1, np.int64)
    raw[core] = by_first(np.asarray(db.labels_, dtype=np.int64)[core])
    return raw, core


def dbscan(
    n: FloatArray,
    d: FloatArray,
    w: FloatArray,
    angle_eps: float,
    off_tol: float,
    min_samples: int,
    algorithm: str = "graph",
) -> tuple[IntArray, BoolArray]:
    """DBSCAN labels (clusters numbered by smallest core index, -1 noise) and the core mask."""
    if len(n) == 0:
        return np.zeros(0, np.int64), np.zeros(0, bool)
    g = build_grid(n, d, 2.0 * math.sin(math.radians(angle_eps) / 2.0), tau=off_tol)
    if algorithm == "sklearn":
        raw, core = sklearn_core(g, w, min_samples, eps=(angle_eps, off_tol))
        cc = core_cells(g, core)
    else:
        core = core_mask(g, w, len(n), thr=min_samples * (1.0 - 1e-12))
        cc = core_cells(g, core)
        raw = core_clusters(g, core, cc)
    assign_border(g, raw, core, cc=cc, eps=(angle_eps, off_tol))
    return raw, core


def ratio(chord_sq: FloatArray, off: FloatArray, angle_eps: float, off_tol: float) -> FloatArray:
    """The normalised distance ``max(theta / eps_theta, |dd| / eps_d)`` of neighbour pairs."""
    ang = np.degrees(2.0 * np.arcsin(np.minimum(np.sqrt(chord_sq) * 0.5, 1.0)))
    out = ang / angle_eps
    if not math.isinf(off_tol):
        out = np.maximum(out, off / off_tol)
    return np.asarray(out)
