r"""Triangle meshes: reading one, sampling it by area, and exact distances to its surface.

:func:`sample_surface` is public (re-exported by :mod:`symplane.mirror`). :class:`MeshSurface`
answers exact point-to-surface distance queries (the closest point on any triangle), which
:func:`symplane.mirror.mirror_error` needs for the symmetry-distance error of a mesh. Host-side
float64 numpy code.

**The exact distance.** For a query :math:`x`, an upper bound :math:`u` is the exact distance to
the 8 triangles with the nearest centroids. A triangle :math:`t` with centroid :math:`c_t` and
bounding radius :math:`r_t = \max_v \lVert v - c_t\rVert` can only be closer than :math:`u` if
:math:`\lVert x - c_t\rVert \le u + r_t`; the triangles are grouped by radius (powers of two) and
each group's centroids are searched with that ball (a KD-tree each), so every triangle that could
be closer is examined and the minimum over them is the exact distance. The closest point on a
triangle is found by Voronoi regions (vertices, edges, interior), as in Ericson, *Real-Time
Collision Detection* (2005), §5.1.5.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from .._internal.backend import to_numpy64
from .._internal.checks import as_generator, check_finite, check_int
from .._internal.types import BoolArray, FloatArray, IntArray
from ..errors import ArgumentTypeError, DegenerateInputError, ShapeError

__all__ = [
    "MeshSurface",
    "is_mesh",
    "mesh_arrays",
    "open_edge_samples",
    "sample_surface",
    "sample_triangles",
]

# Triangles whose nearest centroids give the first upper bound of the exact distance.
_FIRST = 8
# Query points per batch of the exact distance (bounds the memory of the candidate pairs).
_CHUNK = 2048


def _is_scene(obj: Any) -> bool:
    return hasattr(obj, "geometry") and hasattr(obj, "graph") and not hasattr(obj, "faces")


def is_mesh(obj: Any) -> bool:
    """Whether ``obj`` is a mesh (``vertices`` and ``faces``) or a trimesh scene."""
    return (hasattr(obj, "vertices") and hasattr(obj, "faces")) or _is_scene(obj)


def mesh_arrays(mesh: Any, func: str, name: str = "mesh") -> tuple[FloatArray, IntArray]:
    """Vertices and faces of a trimesh mesh or scene (or any object with both attributes)."""
    if _is_scene(mesh):  # a trimesh.Scene: its geometry in the world frame, as one mesh
        mesh = mesh.to_mesh() if hasattr(mesh, "to_mesh") else mesh.dump(concatenate=True)
    if not (hasattr(mesh, "vertices") and hasattr(mesh, "faces")):
        raise ArgumentTypeError(
            f"{func}: `{name}` must be a mesh with `vertices` and `faces` (e.g. trimesh.Trimesh); "
            f"got {type(mesh).__name__}"
        )
    verts = to_numpy64(mesh.vertices)
    faces = np.asarray(mesh.faces)
    if verts.ndim != 2 or verts.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        raise ShapeError(
            f"{func}: `{name}` must have vertices (V, 3) and triangles (F, 3); got "
            f"{verts.shape} and {faces.shape}"
        )
    check_finite(verts, func, name)
    if len(faces) == 0 or not np.issubdtype(faces.dtype, np.integer):
        raise DegenerateInputError(f"{func}: `{name}` has no triangles (integer faces (F, 3))")
    if faces.min() < 0 or faces.max() >= len(verts):
        raise ShapeError(f"{func}: `{name}` has faces indexing beyond its {len(verts)} vertices")
    return verts, faces.astype(np.int64)


def sample_triangles(
    tri: FloatArray, count: int, gen: np.random.Generator, func: str, name: str = "mesh"
) -> tuple[FloatArray, FloatArray, IntArray]:
    """``count`` points uniform by area on triangles ``(F, 3, 3)``, their normals and faces."""
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(cross, axis=1)
    total = float(area2.sum())
    if not total > 0:
        raise DegenerateInputError(f"{func}: `{name}` has zero surface area")
    face = np.minimum(np.searchsorted(np.cumsum(area2) / total, gen.random(count)), len(tri) - 1)
    r1, r2 = gen.random(count), gen.random(count)
    flip = r1 + r2 > 1.0  # fold the unit square onto the triangle: uniform barycentrics
    r1, r2 = np.where(flip, 1.0 - r1, r1), np.where(flip, 1.0 - r2, r2)
    t = tri[face]
    pts = t[:, 0] + r1[:, None] * (t[:, 1] - t[:, 0]) + r2[:, None] * (t[:, 2] - t[:, 0])
    normals = cross[face] / np.maximum(area2[face], 1e-300)[:, None]
    return pts, normals, face.astype(np.int64)


def sample_surface(
    mesh: Any, n: int, rng: int | np.random.Generator | None = None
) -> tuple[FloatArray, FloatArray]:
    """Points sampled uniformly by area on a triangle mesh, with the face normals.

    Parameters
    ----------
    mesh : trimesh.Trimesh or trimesh.Scene
        The mesh (any object with ``vertices (V, 3)`` and ``faces (F, 3)``; a scene is
        concatenated).
    n : int
        Number of points, ``>= 1``.
    rng : int or numpy.random.Generator, optional
        Seed or generator (default 0); the same seed gives the same points.

    Returns
    -------
    points, normals : ndarray
        The samples and the unit normals of their faces (oriented as the faces are wound).

    Raises
    ------
    ArgumentTypeError
        If ``mesh`` is not a mesh or ``n`` not an integer.
    DegenerateInputError
        If the mesh has no triangles or zero area.

    Shapes
    ------
    - return: ``(n, 3)`` and ``(n, 3)``

    Examples
    --------
    >>> import trimesh
    >>> pts, nrm = sample_surface(trimesh.creation.box(extents=(1, 2, 3)), 500, rng=0)
    >>> pts.shape, bool(np.allclose(np.abs(nrm).max(axis=1), 1.0))
    ((500, 3), True)
    """
    func = "sample_surface"
    count = check_int(n, func, "n", low=1)
    gen = as_generator(0 if rng is None else rng, func)
    verts, faces = mesh_arrays(mesh, func)
    pts, normals, _ = sample_triangles(verts[faces], count, gen, func=func)
    return pts, normals


def closest_on_triangles(x: FloatArray, a: FloatArray, b: FloatArray, c: FloatArray) -> Any:
    """Closest points on triangles ``(a, b, c)`` to points ``x`` (all ``(M, 3)``), and region.

    The region code is 0 for the interior, 1 to 3 for the vertices ``a``, ``b``, ``c`` and 4 to
    6 for the edges ``ab``, ``bc``, ``ca`` (Ericson's Voronoi-region test; a triangle of zero
    area gets the closest point of its three edges).
    """
    ab, ac, ap = b - a, c - a, x - a
    d1, d2 = (ab * ap).sum(1), (ac * ap).sum(1)
    bp = x - b
    d3, d4 = (ab * bp).sum(1), (ac * bp).sum(1)
    cp = x - c
    d5, d6 = (ab * cp).sum(1), (ac * cp).sum(1)
    vc = d1 * d4 - d3 * d2
    vb = d5 * d2 - d1 * d6
    va = d3 * d6 - d5 * d4
    # A degenerate triangle (zero area) divides by zero here: its NaN candidates are replaced
    # by its nearest vertex below.
    with np.errstate(divide="ignore", invalid="ignore"):
        v_ab = d1 / (d1 - d3)
        w_ac = d2 / (d2 - d6)
        w_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        denom = va + vb + vc
        v_in, w_in = vb / denom, vc / denom
        region = np.zeros(len(x), dtype=np.int64)
        out = a + ab * v_in[:, None] + ac * w_in[:, None]
        # Later tests take precedence (the order of Ericson's early returns, reversed).
        cases = [
            ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), 5, b + (c - b) * w_bc[:, None]),
            ((vb <= 0) & (d2 >= 0) & (d6 <= 0), 6, a + ac * w_ac[:, None]),
            ((d6 >= 0) & (d5 <= d6), 3, c),
            ((vc <= 0) & (d1 >= 0) & (d3 <= 0), 4, a + ab * v_ab[:, None]),
            ((d3 >= 0) & (d4 <= d3), 2, b),
            ((d1 <= 0) & (d2 <= 0), 1, a),
        ]
    for mask, code, point in cases:
        out = np.where(mask[:, None], point, out)
        region = np.where(mask, code, region)
    bad = ~np.isfinite(out).all(axis=1)  # a degenerate triangle that reached the interior case
    if bad.any():
        # A triangle of zero area is the union of its edges: the closest point of the three
        # segments (a zero-length one is its vertex).
        xb = x[bad, None, :]
        p = np.stack([a[bad], b[bad], c[bad]], axis=1)
        q = np.stack([b[bad], c[bad], a[bad]], axis=1)
        e = q - p
        ee = (e * e).sum(-1)
        t = np.clip(((xb - p) * e).sum(-1) / np.where(ee > 0, ee, 1.0), 0.0, 1.0)
        cand = p + t[..., None] * e
        k = np.argmin(((cand - xb) ** 2).sum(-1), axis=1)
        rows = np.arange(len(k))
        out[bad] = cand[rows, k]
        tk = t[rows, k]
        # The region: a vertex at a segment's end, else the edge (ab, bc, ca are 4, 5, 6).
        region[bad] = np.where(tk <= 0.0, k + 1, np.where(tk >= 1.0, (k + 1) % 3 + 1, k + 4))
    return out, region


def _edge_counts(faces: IntArray, n_verts: int) -> IntArray:
    """How many triangles use each edge (ab, bc, ca of each face, in that order, flattened).

    An edge is keyed by ``lo * n_verts + hi`` of its vertex indices: one sort of integers.
    """
    edges = np.stack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], axis=1)
    edges = edges.reshape(-1, 2)
    key = edges.min(axis=1) * n_verts + edges.max(axis=1)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    start = np.r_[True, ks[1:] != ks[:-1]]
    group = np.cumsum(start) - 1
    sizes = np.bincount(group)
    out = np.empty(len(key), dtype=np.int64)
    out[order] = sizes[group]
    return out


class MeshSurface:
    """Exact closest-point queries on a triangle mesh (see the module docstring).

    ``boundary`` marks the edges used by one triangle only (the open boundary of the surface);
    :meth:`nearest` reports, for each query, whether its closest point lies on such an edge or
    at a vertex of one, and the outward direction there (in the triangle's plane, away from the
    triangle), which the observability test of partial shapes uses.
    """

    def __init__(self, verts: FloatArray, faces: IntArray) -> None:
        tri = verts[faces]
        cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        area2 = np.linalg.norm(cross, axis=1)
        keep = area2 > 0
        self.faces = faces[keep]
        self.tri = tri[keep]
        self.normals = cross[keep] / area2[keep, None]
        centre = self.tri.mean(axis=1)
        radius = np.sqrt(((self.tri - centre[:, None, :]) ** 2).sum(-1)).max(axis=1)
        self.centres = cKDTree(centre)
        top = float(radius.max(initial=0.0))
        # Radius classes: powers of two, so a class's ball overshoots by at most twice.
        level = np.floor(np.log2(np.maximum(radius, top * 2.0**-30 + 1e-300))).astype(np.int64)
        self.classes = []
        for lv in np.unique(level):
            idx = np.nonzero(level == lv)[0]
            rmax = float(radius[idx].max())
            self.classes.append((cKDTree(centre[idx]), idx, rmax))
        self.edge_open = self._open_edges()

    def _open_edges(self) -> BoolArray:
        """Per triangle and edge (ab, bc, ca): whether no other triangle shares the edge."""
        counts = _edge_counts(self.faces, int(self.faces.max(initial=0)) + 1)
        return np.asarray(counts == 1).reshape(-1, 3)

    def _pairs(self, x: FloatArray, bound: FloatArray) -> tuple[IntArray, IntArray]:
        """(query, triangle) pairs whose bounding spheres come within ``bound`` of the queries."""
        qs: list[IntArray] = []
        ts: list[IntArray] = []
        for tree, idx, rmax in self.classes:
            lists = tree.query_ball_point(x, bound + rmax)
            sizes = np.fromiter((len(v) for v in lists), dtype=np.int64, count=len(lists))
            if sizes.sum() == 0:
                continue
            flat = np.fromiter((t for v in lists for t in v), dtype=np.int64, count=sizes.sum())
            qs.append(np.repeat(np.arange(len(x)), sizes))
            ts.append(idx[flat])
        if not qs:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        return np.concatenate(qs), np.concatenate(ts)

    def nearest(self, x: FloatArray) -> tuple[FloatArray, FloatArray, IntArray, IntArray]:
        """Exact distance, closest point, triangle and region code of each query point."""
        dist = np.empty(len(x))
        point = np.empty((len(x), 3))
        tri_of = np.empty(len(x), dtype=np.int64)
        region = np.empty(len(x), dtype=np.int64)
        k = min(_FIRST, len(self.tri))
        for lo in range(0, len(x), _CHUNK):
            q = x[lo : lo + _CHUNK]
            _, first = self.centres.query(q, k=k)
            first = np.asarray(first).reshape(len(q), k)
            rows = np.repeat(np.arange(len(q)), k)
            cand = first.reshape(-1)
            pts, _ = closest_on_triangles(q[rows], *self._corners(cand))
            upper = np.full(len(q), np.inf)
            np.minimum.at(upper, rows, np.sqrt(((pts - q[rows]) ** 2).sum(1)))
            # every triangle that could be closer than the bound (rounding margin included)
            qi, ti = self._pairs(q, upper * (1.0 + 1e-9) + 1e-12)
            qi, ti = np.concatenate([rows, qi]), np.concatenate([cand, ti])
            pts, reg = closest_on_triangles(q[qi], *self._corners(ti))
            d = np.sqrt(((pts - q[qi]) ** 2).sum(1))
            order = np.lexsort((ti, d, qi))  # per query: the nearest, ties by triangle index
            first_of = order[np.r_[True, qi[order][1:] != qi[order][:-1]]]
            sel = qi[first_of]
            dist[lo + sel] = d[first_of]
            point[lo + sel] = pts[first_of]
            tri_of[lo + sel] = ti[first_of]
            region[lo + sel] = reg[first_of]
        return dist, point, tri_of, region

    def _corners(self, idx: IntArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        t = self.tri[idx]
        return t[:, 0], t[:, 1], t[:, 2]

    def beyond_boundary(
        self, x: FloatArray, point: FloatArray, tri: IntArray, region: IntArray
    ) -> BoolArray:
        """Whether each ``x`` has its closest point on an open edge and lies beyond it.

        Beyond: on the far side of the edge in the triangle's plane, ``(x - p)·o > 0`` with
        ``o`` the in-plane direction orthogonal to the edge, pointing away from the triangle. At
        a vertex, any open edge of that triangle through the vertex counts.
        """
        out = np.zeros(len(x), dtype=bool)
        t = self.tri[tri]
        nrm = self.normals[tri]
        opened = self.edge_open[tri]
        # edges ab, bc, ca and, for vertex regions, the edges through the vertex
        edge_sets = {4: (0,), 5: (1,), 6: (2,), 1: (0, 2), 2: (0, 1), 3: (1, 2)}
        for code, edges in edge_sets.items():
            sel = region == code
            if not sel.any():
                continue
            for e in edges:
                p0, p1, opp = t[sel, e], t[sel, (e + 1) % 3], t[sel, (e + 2) % 3]
                along = p1 - p0
                o = np.cross(along, nrm[sel])
                o *= np.where(((opp - p0) * o).sum(1) > 0, -1.0, 1.0)[:, None]
                hit = opened[sel, e] & (((x[sel] - point[sel]) * o).sum(1) > 0)
                out[np.nonzero(sel)[0][hit]] = True
        return out


def open_edge_samples(
    verts: FloatArray, faces: IntArray, step: float, cap: int = 20_000
) -> tuple[FloatArray, FloatArray]:
    """Points along the edges used by one triangle only, with their outward directions.

    The outward direction lies in the triangle's plane, orthogonal to the edge, away from the
    triangle. Points are ``step`` apart at most (every edge gets its two ends and its middle
    at least); beyond ``cap`` points, an evenly strided subset. A closed mesh has none.
    """
    tri = verts[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(cross, axis=1)
    keep = area2 > 0
    f, t, nrm = faces[keep], tri[keep], cross[keep] / area2[keep, None]
    single = np.nonzero(_edge_counts(f, len(verts)) == 1)[0]
    if not len(single):
        return np.zeros((0, 3)), np.zeros((0, 3))
    ti, e = single // 3, single % 3
    p0, p1, opp = t[ti, e], t[ti, (e + 1) % 3], t[ti, (e + 2) % 3]
    out = np.cross(p1 - p0, nrm[ti])
    out /= np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-300)
    out *= np.where(((opp - p0) * out).sum(axis=1) > 0, -1.0, 1.0)[:, None]
    length = np.linalg.norm(p1 - p0, axis=1)
    parts = np.maximum(2, np.ceil(length / max(step, 1e-300)).astype(np.int64))
    rows = np.repeat(np.arange(len(p0)), parts + 1)
    frac = np.concatenate([np.linspace(0.0, 1.0, k + 1) for k in parts])
    pts = p0[rows] + frac[:, None] * (p1 - p0)[rows]
    dirs = out[rows]
    if len(pts) > cap:
        pick = np.linspace(0, len(pts) - 1, cap).astype(np.int64)
        pts, dirs = pts[pick], dirs[pick]
    return pts, dirs


def aabb_diagonal(verts: FloatArray, faces: IntArray) -> float:
    """The diagonal of the axis-aligned bounding box of the vertices the faces use."""
    used = verts[np.unique(faces)]
    return float(math.hypot(*(used.max(axis=0) - used.min(axis=0))))
