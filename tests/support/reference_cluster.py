"""Reference DBSCAN for ``cluster_planes``: the pair-list algorithm it used before the grid.

A copy of the former ``symplane.cluster._neighbour_pairs`` / ``_dbscan_labels`` (``"graph"``
branch), kept as the specification the grid algorithm is tested against. It materialises every
neighbour pair (quadratic in the size of a dense cluster), so use it on small inputs only.

``reference_dbscan`` returns the raw labels (clusters numbered by their smallest core index,
border points joined to their nearest core neighbour, ``-1`` for noise) and the core mask, the
same quantities as ``symplane.cluster._dbscan``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

#: The fixed generic direction of ``symplane.cluster`` (the same literal).
SPLIT = np.array([0.5257311121, 0.6180339887, 0.5847102846])
SPLIT = SPLIT / np.linalg.norm(SPLIT)


def neighbour_pairs(n, d, angle_eps, off_tol):
    """Exact neighbour pairs ``i < j`` with their squared aligned chords and offset gaps."""
    num = len(n)
    c = 2.0 * math.sin(math.radians(angle_eps) / 2.0)
    radius = c * (1.0 + 1e-9) + 1e-15
    lam = 0.0 if math.isinf(off_tol) else c / off_tol
    sign = np.where(n @ SPLIT >= 0, 1.0, -1.0)
    tn = n * sign[:, None]
    td = d * sign
    near = np.nonzero(np.abs(tn @ SPLIT) <= radius)[0]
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
    for k in range(3):
        dk = cols[k][a] - cols[k][b]
        sq += dk * dk
    aligned = sq <= 2.0
    chord_sq = sq if bool(aligned.all()) else np.where(aligned, sq, np.maximum(4.0 - sq, 0.0))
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


def ratio(chord_sq, off, angle_eps, off_tol):
    """The normalised distance ``max(theta / eps_theta, |dd| / eps_d)`` of neighbour pairs."""
    ang = np.degrees(2.0 * np.arcsin(np.minimum(np.sqrt(chord_sq) * 0.5, 1.0)))
    out = ang / angle_eps
    if not math.isinf(off_tol):
        out = np.maximum(out, off / off_tol)
    return np.asarray(out)


def dbscan_labels(num, i, j, dist, w, min_samples):
    """DBSCAN labels on the exact neighbour graph; border points go to the nearest core."""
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
        edge = ratio(dist[0][half], dist[1][half], dist[2], dist[3])
        full = np.zeros(len(i))
        full[half] = edge
        bdist = np.concatenate([full, full])[sel]
        order = np.lexsort((bd, bdist, bs))
        bs, bd = bs[order], bd[order]
        first = np.ones(len(bs), bool)
        first[1:] = bs[1:] != bs[:-1]
        raw[bs[first]] = raw[bd[first]]
    return raw, core


def reference_dbscan(n, d, w, angle_eps, off_tol, min_samples):
    """Raw labels and core mask of the former algorithm (unit normals ``n``, offsets ``d``)."""
    num = len(n)
    if num == 0:
        return np.zeros(0, np.int64), np.zeros(0, bool)
    i, j, chord_sq, off = neighbour_pairs(n, d, angle_eps, off_tol)
    return dbscan_labels(num, i, j, (chord_sq, off, angle_eps, off_tol), w, int(min_samples))
