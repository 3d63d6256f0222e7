"""The numerical steps of :func:`symplane.mirror.find_mirror_planes`, on normalised float64 data.

Every function here works in the normalised frame (centroid at the origin, bounding-box diagonal
1), so all lengths are fractions of the diagonal. Planes are ``(n, d)`` with ``n·x + d = 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from ._internal.types import BoolArray, FloatArray, IntArray
from .cluster import cluster_planes
from .errors import DegenerateInputError
from .fitting import fit_reflection
from .plane import Plane

__all__ = [
    "Cloud",
    "Settings",
    "brute_force_planes",
    "candidate_planes",
    "coarse_icp",
    "normalise",
    "prepare_cloud",
    "refine_planes",
    "score_planes",
    "suppress",
]

# Neighbours of a local covariance (normals, descriptors): enough for a stable 3x3 scatter.
_K_NORMAL = 16
# Neighbours of the coarse-scale descriptor: about three times the radius of the fine one.
_K_WIDE = 64
# Off-surface scatter over this fraction of the patch size (its in-plane deviation) makes the
# small patches' normals unreliable (errors of tens of degrees); the wide patches then give both
# normals and descriptors.
_NOISY = 0.15
# A pair closer than this (diagonal units) gives a bisector normal dominated by sampling noise.
_MIN_SEPARATION = 0.05
# Largest difference of the eigenvalue ratios of matched neighbourhoods (they lie in [0, 1/3]
# and [0, 1/2]): loose, since the votes are filtered by normals and clustering as well.
_FEATURE_TOL = 0.03
# A Gauss-Newton step this small (normal change plus offset change, diagonal units) ends ICP:
# the steps shrink at least geometrically, so the plane is then within about 1e-6 rad (6e-5
# degrees) of the fixed point, far below the accuracy the sampling allows.
_CONVERGED = 1e-6
# Steps below this that stop shrinking (a match switching between two neighbours makes them
# alternate at about 1e-6 to 1e-5 instead of shrinking) also end ICP: the plane is cycling.
_CYCLING = 1e-5
# A plane whose steps are this small (diagonal units) has settled: reflections move by at most
# twice this, a tenth of the default tolerance, so its score changes little from here on.
_SETTLED = 1e-3
# Point searches at least this large use both cores: below it, starting the threads costs more
# than it saves (a query of 1,500 points is three times slower with them).
_PARALLEL = 10_000
# Query points per KD-tree search when many planes are scored at once (bounds the memory).
_BATCH = 200_000
# Largest distance along the surface of a match, in sample spacings.
_ALONG = 3.0
# Fewest trimmed correspondences an ICP step may fit a plane to.
_MIN_PAIRS = 12


@dataclass(frozen=True)
class Settings:
    """The tuning of one run (lengths in diagonal units, angles in degrees)."""

    tolerance: float
    normal_angle: float
    oriented: bool
    n_target: int
    n_coarse: int
    n_candidates: int
    n_work: int
    max_iter: int
    nms_angle: float
    nms_offset: float


@dataclass(frozen=True)
class Cloud:
    """The normalised points with their subsets, normals and search structure.

    ``target`` are the points reflections are matched against (a KD-tree over them), ``coarse``
    a nested subset whose neighbourhoods give normals and descriptors, ``spacing`` the median
    nearest-neighbour distance in ``target``, ``noise`` a robust estimate of the off-surface
    scatter (median normal-direction standard deviation of the local neighbourhoods).
    """

    target: FloatArray
    normals: FloatArray
    features: FloatArray
    tree: Any
    spacing: float
    noise: float


def normalise(points: FloatArray, func: str) -> tuple[FloatArray, FloatArray, float]:
    """Centre at the centroid and divide by the diagonal of the principal-axes bounding box.

    The box is aligned with the principal axes (not the coordinate axes) so that the scale, and
    with it every tolerance, is the same for any rotation of the input.
    """
    # Work at unit scale: the mean and the scatter of coordinates near 1e300 would overflow.
    # The scaling is by a power of two, so it is exact.
    top = float(np.abs(points).max())
    unit = 2.0 ** -math.frexp(top)[1] if top > 0 else 1.0
    scaled = points * unit
    center = scaled.mean(axis=0)
    x = scaled - center
    _, vec = np.linalg.eigh(x.T @ x)
    proj = x @ vec
    diag = float(np.linalg.norm(proj.max(axis=0) - proj.min(axis=0)))
    if not diag > 0 or not math.isfinite(diag):
        raise DegenerateInputError(
            f"{func}: `points` must span some extent; all {len(points)} points coincide"
        )
    return x / diag, center / unit, diag / unit


def _local_pca(
    points: FloatArray, tree: Any, source: FloatArray, k: int
) -> tuple[FloatArray, FloatArray]:
    """Eigenvalues (ascending) and eigenvectors of the covariance of each point's k neighbours."""
    k = min(k, len(source))
    _, idx = tree.query(points, k=k)
    nb = source[idx.reshape(len(points), k)]
    nb = nb - nb.mean(axis=1, keepdims=True)
    cov = np.einsum("nki,nkj->nij", nb, nb) / k
    evals, evecs = np.linalg.eigh(cov)
    return np.maximum(evals, 0.0), evecs


def _descriptor(evals: FloatArray) -> FloatArray:
    """Rotation- and reflection-invariant shape ratios of a neighbourhood (scale-free)."""
    total = np.maximum(evals.sum(axis=1), 1e-300)
    return np.stack([evals[:, 0] / total, evals[:, 1] / total], axis=1)


def prepare_cloud(
    x: FloatArray, normals: FloatArray | None, perm: IntArray, st: Settings
) -> tuple[Cloud, IntArray]:
    """Subsample, estimate normals (unless given) and descriptors; returns the cloud and order.

    ``perm`` is a random permutation of the points; its first ``n_target`` entries are the
    target set and every smaller set (coarse, candidates, ICP) is a prefix of it, so the subsets
    are nested and depend on the number of points and the seed only.
    """
    order = perm[: st.n_target]
    target = x[order]
    coarse = target[: st.n_coarse]
    ctree = cKDTree(coarse)
    evals, evecs = _local_pca(target, ctree, coarse, _K_NORMAL)
    noise = float(np.median(np.sqrt(evals[:, 0])))
    radius = float(np.median(np.sqrt(evals[:, 1] + evals[:, 2])))
    wide, _ = _local_pca(coarse, ctree, coarse, _K_WIDE)
    if noise > _NOISY * radius:  # noise dominates the small patches: use the wide ones
        evals, evecs = _local_pca(target, ctree, coarse, _K_WIDE)
        evals[: len(coarse)] = wide
    nrm = evecs[:, :, 0] if normals is None else normals[order]
    feats = np.concatenate([_descriptor(evals[: len(coarse)]), _descriptor(wide)], axis=1)
    tree = cKDTree(target)
    probe = target[: min(len(target), 2000)]
    dist, _ = tree.query(probe, k=2)
    spacing = float(np.median(dist[:, -1])) if len(target) > 1 else 0.0
    cloud = Cloud(target, np.ascontiguousarray(nrm), feats, tree, spacing, noise)
    return cloud, order


def _mirror_normals(nrm: FloatArray, u: FloatArray) -> FloatArray:
    out: FloatArray = nrm - 2.0 * (nrm * u).sum(axis=-1, keepdims=True) * u
    return out


def candidate_planes(cloud: Cloud, st: Settings) -> list[tuple[FloatArray, float]]:
    """Bisector planes of descriptor-matched, normal-consistent pairs, clustered by voting.

    Each of the ``n_candidates`` first target points is paired with every point of the coarse
    set. A pair votes for its bisector (normal ``(p - q)/|p - q|`` through the midpoint) when
    both descriptors agree, the points are well separated, and the reflected normal of ``p``
    agrees with the normal of ``q``. The votes are clustered with :func:`cluster_planes`; the
    cluster centres, by decreasing support, are the seeds.
    """
    c = len(cloud.features)
    m = min(st.n_candidates, c)
    p, q = cloud.target[:m], cloud.target[:c]
    fp, fc = cloud.features[:m], cloud.features
    i, j = np.nonzero(np.abs(fp[:, None, :] - fc[None, :, :]).max(axis=2) <= _FEATURE_TOL)
    diff = p[i] - q[j]
    sep = np.linalg.norm(diff, axis=1)
    ok = sep >= _MIN_SEPARATION
    i, j, diff, sep = i[ok], j[ok], diff[ok], sep[ok]
    u = diff / sep[:, None]
    refl = _mirror_normals(cloud.normals[i], u)
    dots = (refl * cloud.normals[j]).sum(axis=1)
    cos_tol = math.cos(math.radians(max(st.normal_angle, 10.0)))
    ok = (dots if st.oriented else np.abs(dots)) >= cos_tol
    u, mid = u[ok], 0.5 * (p[i[ok]] + q[j[ok]])
    if len(u) < 3:
        return []
    d = -(u * mid).sum(axis=1)
    votes = Plane.from_unit(u, d, validate=False)
    min_samples = max(3, len(u) // 400)
    res = cluster_planes(
        votes, angle_eps_deg=3.0, offset_eps=0.015, scale=1.0, min_samples=min_samples
    )
    return [(np.asarray(cl.plane.normal), float(cl.plane.offset)) for cl in res]


class Match(NamedTuple):
    """The reflected points and their nearest target points (see :func:`_match_many`)."""

    refl: FloatArray
    dist: FloatArray
    resid: FloatArray
    agree: FloatArray
    nq: FloatArray
    j: IntArray


def _query(cloud: Cloud, x: FloatArray, bound: float) -> tuple[FloatArray, IntArray]:
    """Nearest target point of each row of ``x``: distance (inf beyond ``bound``) and index.

    The bound is the largest distance any caller accepts, so it changes no result: it only
    lets the search give up early on the points that land far from the surface. A point with
    no target within the bound gets the index 0 (any valid one; its distance is inf).
    """
    workers = -1 if len(x) >= _PARALLEL else 1  # the threads change no result, only the time
    dist, j = cloud.tree.query(x, k=1, distance_upper_bound=bound, workers=workers)
    return dist, np.where(j < len(cloud.target), j, 0)


def _match_many(
    cloud: Cloud,
    pts: FloatArray,
    nrm: FloatArray,
    planes: list[tuple[FloatArray, float]],
    bound: float,
) -> list[Match]:
    """Reflect ``pts`` in each plane and find their nearest target points (within ``bound``).

    Each match holds the reflected points, the distance to the nearest target, the normal
    residual ``n_q·(R(p) - q)``, the agreement ``n_q·R(n_p)`` of the normals, ``n_q`` and
    ``q``'s index. The planes are searched in batches, one KD-tree search each.
    """
    out: list[Match] = []
    step = max(1, _BATCH // max(len(pts), 1))
    for lo in range(0, len(planes), step):
        n = np.array([p[0] for p in planes[lo : lo + step]]).reshape(-1, 3)  # (B, 3)
        d = np.array([p[1] for p in planes[lo : lo + step]])  # (B,)
        side = pts @ n.T + d  # (count, B)
        refl = pts[None, :, :] - 2.0 * side.T[:, :, None] * n[:, None, :]  # (B, count, 3)
        dist, j = _query(cloud, refl.reshape(-1, 3), bound)
        dist, j = dist.reshape(side.T.shape), j.reshape(side.T.shape)
        for b in range(len(n)):
            nq = cloud.normals[j[b]]
            resid = ((refl[b] - cloud.target[j[b]]) * nq).sum(axis=1)
            agree = (_mirror_normals(nrm, n[b]) * nq).sum(axis=1)
            out.append(Match(refl[b], dist[b], resid, agree, nq, j[b]))
    return out


def _match(
    cloud: Cloud, pts: FloatArray, nrm: FloatArray, n: FloatArray, d: float, bound: float
) -> Match:
    """:func:`_match_many` of one plane."""
    return _match_many(cloud, pts, nrm, [(n, d)], bound)[0]


def _surface_bound(cloud: Cloud, tol: float) -> float:
    """The farthest a match accepted by :func:`_on_surface` can be (with a rounding margin)."""
    return math.hypot(tol, _ALONG * cloud.spacing) * (1.0 + 1e-9) + 1e-12


def _on_surface(cloud: Cloud, dist: FloatArray, resid: FloatArray, tol: float) -> BoolArray:
    """The reflection is within ``tol`` of its match's tangent plane, and near the match.

    The match must also be close along the surface (a few sample spacings): a reflection that
    lands beyond the edge of a hole or of a cropped part matches the edge tangentially far
    away, and such pairs would pull the plane towards the missing part.
    """
    along = np.sqrt(np.maximum(dist * dist - resid * resid, 0.0))
    return np.asarray((np.abs(resid) <= tol) & (along <= _ALONG * cloud.spacing))


def _consistent(agree: FloatArray, st: Settings, angle: float) -> BoolArray:
    cos_tol = math.cos(math.radians(angle))
    return np.asarray((agree if st.oriented else np.abs(agree)) >= cos_tol)


def _fit(src: FloatArray, dst: FloatArray, n: FloatArray) -> tuple[FloatArray, float] | None:
    """:func:`fit_reflection` of the pairs, signed like ``n``; None when they determine no plane."""
    try:
        fit = fit_reflection(src, dst)
    except DegenerateInputError:
        return None
    n_new, d_new = np.asarray(fit.plane.normal), float(fit.plane.offset)
    return (n_new, d_new) if n_new @ n >= 0 else (-n_new, -d_new)


def coarse_icp(
    cloud: Cloud, n: FloatArray, d: float, count: int, st: Settings, start: float
) -> tuple[FloatArray, float] | None:
    """Point-to-point symmetric ICP from a seed, with a trim threshold shrinking to the tolerance.

    Each point is paired with the nearest target point of its reflection; the pairs within the
    threshold (and with agreeing normals, loosely at first) are refitted with
    :func:`fit_reflection`. Its basin is wide; its last digits are left to :func:`refine_plane`.
    """
    pts, nrm = cloud.target[:count], cloud.normals[:count]
    tol = _tolerance(cloud, st)
    thr, angle = max(start, tol), max(st.normal_angle, 45.0)
    while True:
        bound = (thr + cloud.spacing) * (1.0 + 1e-9)
        m = _match(cloud, pts, nrm, n, d, bound)
        keep = (m.dist <= thr + cloud.spacing) & _consistent(m.agree, st, angle)
        if int(keep.sum()) < _MIN_PAIRS:
            return None
        got = _fit(cloud.target[m.j[keep]], pts[keep], n)
        if got is None:
            return None
        n, d = got
        if thr <= tol:
            return n, d
        thr, angle = max(tol, 0.6 * thr), max(st.normal_angle, 0.8 * angle)


def _gauss_newton(
    pts: FloatArray, q: FloatArray, nq: FloatArray, n: FloatArray, d: float
) -> tuple[FloatArray, float]:
    """One Gauss-Newton step on the point-to-plane residuals ``n_q·(R(p) - q)``.

    The normal moves in its tangent plane (two coordinates), the offset freely; a tiny ridge
    keeps the step finite along directions the data leave free (a surface of revolution).
    """
    e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    side = pts @ n + d
    refl = pts - 2.0 * side[:, None] * n
    resid = ((refl - q) * nq).sum(axis=1)
    qn = nq @ n
    jac = -2.0 * np.stack(
        [(pts @ e1) * qn + side * (nq @ e1), (pts @ e2) * qn + side * (nq @ e2), qn], axis=1
    )
    jtj = jac.T @ jac
    ridge = 1e-10 * float(np.trace(jtj)) + 1e-300
    step = np.linalg.solve(jtj + ridge * np.eye(3), -(jac.T @ resid))
    n_new = n + step[0] * e1 + step[1] * e2
    norm = float(np.linalg.norm(n_new))
    return n_new / norm, (d + step[2]) / norm


@dataclass
class _Track:
    """The state of one plane's ICP in :func:`refine_planes`."""

    n: FloatArray
    d: float
    back: tuple[FloatArray, float]  # the plane one step before (a two-cycle returns to it)
    last: float = math.inf  # the previous step's size
    moved: float = math.inf
    cycled: bool = False
    pairs: tuple[BoolArray, Match] | None = None  # the last match and its kept pairs
    state: str = "active"  # or "done", "failed", "dropped"


def _step(cloud: Cloud, tr: _Track, m: Match, pts: FloatArray, st: Settings, tol: float) -> float:
    """One point-to-plane step of a track from its match; returns the fraction of pairs kept.

    The pairs are those within the tolerance of their match's tangent plane with agreeing
    normals (exactly the points :func:`score_planes` counts); the step is one Gauss-Newton
    step on their distances to the tangent planes (the surface, not the samples).
    """
    keep = _on_surface(cloud, m.dist, m.resid, tol) & _consistent(m.agree, st, st.normal_angle)
    if int(keep.sum()) < _MIN_PAIRS:
        tr.state = "failed"
        return float(keep.mean())
    q = m.refl[keep] - m.resid[keep, None] * m.nq[keep]  # the foot: on q's tangent plane
    n_new, d_new = _gauss_newton(pts[keep], q, m.nq[keep], tr.n, tr.d)
    tr.moved = float(np.linalg.norm(n_new - tr.n)) + abs(d_new - tr.d)
    # A two-cycle: the new plane is back where it was two steps ago.
    tr.cycled = (
        float(np.linalg.norm(n_new - tr.back[0])) + abs(d_new - tr.back[1]) < 0.25 * tr.moved
    )
    tr.back, tr.n, tr.d, tr.pairs = (tr.n, tr.d), n_new, d_new, (keep, m)
    return float(keep.mean())


def refine_planes(
    cloud: Cloud,
    planes: list[tuple[FloatArray, float]],
    count: int,
    st: Settings,
    max_iter: int,
    converged: float = _CONVERGED,
    bars: tuple[float, float] = (0.0, 0.0),
) -> tuple[list[tuple[FloatArray, float] | None], FloatArray, BoolArray]:
    """Point-to-plane symmetric ICP of several planes in lockstep, then a final fit each.

    Each step matches every plane's reflections with their nearest target points (one KD-tree
    search for all), trims the pairs and takes a Gauss-Newton step (:func:`_step`). A plane
    stops when its step is below ``converged`` or its steps cycle. With ``bars = (floor,
    relative)``, a plane whose fraction of kept pairs (its score on these points) is under
    ``max(floor, relative * best)`` once its steps are below ``_SETTLED`` (refinement can no
    longer lift it much) is dropped. The last fit pairs each point of the last match with the
    foot of its reflection on its match's tangent plane: at convergence it is the same plane
    (the fixed point of the point-to-plane iteration), now the closed-form optimum over them.

    Returns the planes (None where the pairs determine none, or dropped), the fractions and
    which planes were not dropped.
    """
    pts, nrm = cloud.target[:count], cloud.normals[:count]
    tol = _tolerance(cloud, st)
    bound = _surface_bound(cloud, tol)
    tracks = [_Track(np.asarray(n, dtype=np.float64), float(d), (n, d)) for n, d in planes]
    frac = np.zeros(len(planes))
    for _ in range(max_iter):
        live = [k for k, tr in enumerate(tracks) if tr.state == "active"]
        if not live:
            break
        matches = _match_many(cloud, pts, nrm, [(tracks[k].n, tracks[k].d) for k in live], bound)
        for k, m in zip(live, matches, strict=True):
            frac[k] = _step(cloud, tracks[k], m, pts, st, tol)
        bar = max(bars[0], bars[1] * float(frac.max(initial=0.0)))
        for tr, f in ((tracks[k], frac[k]) for k in live if tracks[k].state == "active"):
            if f < bar and tr.moved < _SETTLED:
                tr.state = "dropped"
            elif tr.moved < converged or tr.cycled or _CYCLING > tr.moved > 0.5 * tr.last:
                tr.state = "done"
            tr.last = tr.moved
    kept = np.array([tr.state != "dropped" for tr in tracks], dtype=bool)
    return [_final_fit(cloud, tr, pts) for tr in tracks], frac, kept


def _final_fit(cloud: Cloud, tr: _Track, pts: FloatArray) -> tuple[FloatArray, float] | None:
    """:func:`fit_reflection` of the last match's pairs, re-projected on the final plane.

    The last steps moved the plane too little to change the nearest neighbours, so they are
    not searched again.
    """
    if tr.state in ("failed", "dropped") or tr.pairs is None:
        return None
    keep, m = tr.pairs
    src, nq = pts[keep], m.nq[keep]
    refl = src - 2.0 * (src @ tr.n + tr.d)[:, None] * tr.n
    resid = ((refl - cloud.target[m.j[keep]]) * nq).sum(axis=1)
    return _fit(refl - resid[:, None] * nq, src, tr.n)


def _tolerance(cloud: Cloud, st: Settings) -> float:
    """The scoring tolerance: the requested one, widened for noisy surfaces."""
    # Two noisy surfaces a tolerance apart: the difference of two scatters has sqrt(2) times
    # their deviation, and 2.5 deviations keep about 99 % of the true matches.
    return max(st.tolerance, 2.5 * math.sqrt(2.0) * cloud.noise)


def score_planes(
    cloud: Cloud, planes: list[tuple[FloatArray, float]], st: Settings, count: int
) -> FloatArray:
    """The fraction of the first ``count`` target points whose reflection lands on the surface.

    A point counts when its reflection is within the tolerance of the tangent plane of its
    nearest target point (and within a few sample spacings of the point along it) and the
    normals agree.
    """
    tol = _tolerance(cloud, st)
    pts, nrm = cloud.target[:count], cloud.normals[:count]
    out = np.zeros(len(planes))
    for k, m in enumerate(_match_many(cloud, pts, nrm, planes, _surface_bound(cloud, tol))):
        ok = _on_surface(cloud, m.dist, m.resid, tol)
        out[k] = float((ok & _consistent(m.agree, st, st.normal_angle)).mean())
    return out


def suppress(planes: list[tuple[FloatArray, float]], scores: FloatArray, st: Settings) -> list[int]:
    """Non-maximum suppression: indices by decreasing score, dropping near-duplicates."""
    order = sorted(range(len(planes)), key=lambda k: (-scores[k], k))
    kept: list[int] = []
    cos_tol = math.cos(math.radians(st.nms_angle))
    for k in order:
        n, d = planes[k]
        dup = False
        for j in kept:
            dot = float(n @ planes[j][0])
            sign = 1.0 if dot >= 0 else -1.0
            if abs(dot) >= cos_tol and abs(d - sign * planes[j][1]) <= st.nms_offset:
                dup = True
                break
        if not dup:
            kept.append(k)
    return kept


def sphere_normals(count: int) -> FloatArray:
    """``count`` nearly uniform unit normals on a hemisphere (a Fibonacci lattice)."""
    k = np.arange(count) + 0.5
    z = k / count  # the upper hemisphere: a normal and its negative are one plane
    phi = math.pi * (3.0 - math.sqrt(5.0)) * k
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def brute_force_planes(
    cloud: Cloud, count: int, st: Settings, scored: int
) -> tuple[FloatArray, FloatArray]:
    """The baseline: score ``count`` grid normals through the centroid on ``scored`` points."""
    normals = sphere_normals(count)
    scores = score_planes(cloud, [(n, 0.0) for n in normals], st, scored)
    best = int(np.argmax(scores))
    return normals[best], scores
