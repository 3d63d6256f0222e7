r"""Scoring candidate planes on the working cloud: matches, inliers, observability, SDE.

All in the normalised frame. A plane :math:`(n, d)` reflects :math:`p` to
:math:`R(p) = p - 2(n\cdot p + d)\,n`; its match is the nearest point :math:`q` of the level's
KD-tree, with normal :math:`n_q`. With the residual :math:`r = n_q\cdot(R(p) - q)` (distance to
:math:`q`'s tangent plane) and :math:`a = \sqrt{\lVert R(p) - q\rVert^2 - r^2}` (distance along
it), and :math:`h` the level's sample spacing:

- :math:`p` is an **inlier** when :math:`|r| \le \tau`, :math:`a \le 3h` and the reflected
  normal agrees with :math:`n_q` within the normal angle (up to sign unless oriented);
- its **surface distance** is :math:`\delta = \sqrt{r^2 + \max(a - 3h, 0)^2}` (the tangent
  plane stands for the surface within three spacings of :math:`q`; farther away the distance
  to it counts), capped at 0.1 of the diagonal;
- with ``partial``, it is **not observable** when it is no inlier, :math:`\delta > \tau`,
  :math:`q` is on the open boundary of the observed surface and :math:`R(p)` lies beyond it,
  :math:`(R(p) - q)\cdot o_q > 0` (:mod:`symplane.mirror._cloud`): the reflection lands where the
  surface may continue unobserved.

The **score** is the number of inliers over the number of observable points plus a quarter of
the others (:func:`fraction`), the **coverage** the fraction of points observable, and the
**SDE** the mean of :math:`\delta^2` over the observable points.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._internal.types import BoolArray, FloatArray, IntArray
from ._cloud import PARALLEL, Level, Settings

__all__ = [
    "Match",
    "Scores",
    "evaluate",
    "fraction",
    "match_many",
    "mean_square",
    "score_planes",
    "search_bound",
    "suppress",
]

# Largest distance along the surface of an inlier's match, in sample spacings.
ALONG = 3.0
# The surface distance of a point is capped here (diagonal units): one point in 100 that far
# already gives an SDE of 1e-4.
CAP = 0.1
# Reflections farther than this many tolerances from every point are far: their distance is
# measured against a small subsample (a cheaper search), see :func:`_far`.
FAR = 3.0
# The weight of an unobservable reflection in the score (an observed miss weighs 1).
UNSEEN_WEIGHT = 0.25
# Query points per KD-tree search when many planes are scored at once (bounds the memory).
_BATCH = 120_000


class Match(NamedTuple):
    """The reflected points of one plane and their nearest points (see :func:`match_many`).

    ``far`` marks the reflections with no point of the level within the search bound; for them
    ``j`` is 0 (any valid index), ``far_dist`` their distance to the far points and
    ``far_beyond`` whether they lie beyond the open boundary (``partial`` only).
    """

    refl: FloatArray
    dist: FloatArray
    j: IntArray
    resid: FloatArray
    agree: FloatArray
    nq: FloatArray
    far: BoolArray
    far_dist: FloatArray
    far_beyond: BoolArray


class Scores(NamedTuple):
    """Score, coverage and SDE of planes (``(B,)`` each) and the observable counts."""

    score: FloatArray
    coverage: FloatArray
    sde: FloatArray
    observed: FloatArray


def reflect_normals(nrm: FloatArray, u: FloatArray) -> FloatArray:
    """Normals reflected by the linear part of planes with normal ``u`` (broadcasting)."""
    out: FloatArray = nrm - 2.0 * (nrm * u).sum(axis=-1, keepdims=True) * u
    return out


def search_bound(level: Level, tol: float) -> float:
    """The bound of the nearest-point searches: beyond it a reflection is far."""
    return max(FAR * tol, math.hypot(tol, ALONG * level.spacing)) * (1.0 + 1e-9) + 1e-12


def _far(level: Level, x: FloatArray, st: Settings, exact: bool) -> tuple[FloatArray, BoolArray]:
    """Distance of far reflections (to the coarse points, or exact) and whether beyond the edge.

    The distance to the nearest coarse point exceeds the distance to the surface by at most
    about the coarse spacing (more than the search bound already; every distance counts as at
    most :data:`CAP`), so it is used unless ``exact``. A far reflection is beyond the open
    boundary when a marked boundary point is no farther from it than its nearest point plus
    the reach of the marks and it lies on the outward side of that marked point.
    """
    fa = level.far
    dist, _ = (level.tree if exact else fa.tree).query(x, k=1)
    beyond = np.zeros(len(x), dtype=bool)
    if st.partial and fa.edge_tree is not None:
        de, je = fa.edge_tree.query(x, k=1)
        ahead = ((x - fa.edge_points[je]) * fa.edge_out[je]).sum(axis=1) > 0.0
        beyond = ahead & (de <= dist + fa.edge_reach)
    return np.asarray(dist), np.asarray(beyond)


def match_many(
    level: Level,
    pts: FloatArray,
    nrm: FloatArray,
    normals: FloatArray,
    offsets: FloatArray,
    st: Settings,
    bound: float,
    exact: bool = False,
) -> list[Match]:
    """Reflect ``pts`` in each plane and find their nearest points of ``level``.

    The searches are bounded by ``bound``; the reflections beyond it are measured by
    :func:`_far` (against the far points, or the level's own points when ``exact``). The planes
    are searched in batches, one KD-tree search each (threads for large ones; the threads
    change no result).
    """
    out: list[Match] = []
    step = max(1, _BATCH // max(len(pts), 1))
    for lo in range(0, len(normals), step):
        n = normals[lo : lo + step]
        d = offsets[lo : lo + step]
        side = pts @ n.T + d  # (count, B)
        refl = pts[None, :, :] - 2.0 * side.T[:, :, None] * n[:, None, :]  # (B, count, 3)
        flat = refl.reshape(-1, 3)
        workers = -1 if len(flat) >= PARALLEL else 1
        dist, j = level.tree.query(flat, k=1, distance_upper_bound=bound, workers=workers)
        far = j >= len(level.points)
        j = np.where(far, 0, j)
        fdist = np.zeros(len(flat))
        fbeyond = np.zeros(len(flat), dtype=bool)
        if far.any():
            fdist[far], fbeyond[far] = _far(level, flat[far], st, exact=exact)
        shape = side.T.shape
        dist2, j2, far2 = dist.reshape(shape), j.reshape(shape), far.reshape(shape)
        fdist2, fbeyond2 = fdist.reshape(shape), fbeyond.reshape(shape)
        for b in range(len(n)):
            nq = level.normals[j2[b]]
            resid = ((refl[b] - level.points[j2[b]]) * nq).sum(axis=1)
            agree = (reflect_normals(nrm, n[b]) * nq).sum(axis=1)
            out.append(
                Match(refl[b], dist2[b], j2[b], resid, agree, nq, far2[b], fdist2[b], fbeyond2[b])
            )
    return out


def consistent(agree: FloatArray, st: Settings, angle: float) -> BoolArray:
    """The reflected normals agree with their matches' within ``angle`` degrees."""
    cos_tol = math.cos(math.radians(angle))
    return np.asarray((agree if st.oriented else np.abs(agree)) >= cos_tol)


def evaluate(
    level: Level, m: Match, st: Settings, tol: float, angle: float
) -> tuple[BoolArray, BoolArray, FloatArray]:
    """Inliers, observable points and surface distances of one match (module docstring)."""
    h = level.spacing
    near = ~m.far
    dist = np.where(near, m.dist, 0.0)
    along = np.sqrt(np.maximum(dist * dist - m.resid * m.resid, 0.0))
    inlier = near & (np.abs(m.resid) <= tol) & (along <= ALONG * h)
    inlier &= consistent(m.agree, st, angle)
    delta = np.sqrt(m.resid * m.resid + np.maximum(along - ALONG * h, 0.0) ** 2)
    delta = np.minimum(np.where(near, delta, m.far_dist), CAP)
    if not st.partial:
        return inlier, np.ones(len(inlier), dtype=bool), delta
    excused = m.far & m.far_beyond
    fa = level.far
    ask = np.nonzero(near & ~inlier & (delta > tol))[0]
    if fa.edge_tree is not None and len(ask):
        q = level.points[m.j[ask]]
        _de, je = fa.edge_tree.query(q, k=1, distance_upper_bound=fa.edge_reach)
        marked = je < len(fa.edge_points)
        je = np.where(marked, je, 0)
        ahead = ((m.refl[ask] - q) * fa.edge_out[je]).sum(axis=1) > 0.0
        excused[ask] = marked & ahead
    return inlier, ~excused, delta


def fraction(inlier: BoolArray, observed: BoolArray) -> float:
    """The score: inliers over the observable points plus a quarter of the others.

    An unobservable reflection (beyond the open boundary) is weak evidence against a plane: it
    counts :data:`UNSEEN_WEIGHT` of an observed miss. A complete shape has no such points; a
    plane that only scores well by leaving most points unobserved does not.
    """
    n_obs = int(observed.sum())
    seen = n_obs + UNSEEN_WEIGHT * (len(observed) - n_obs)
    return float((inlier & observed).sum()) / max(seen, 1.0)


def mean_square(delta: FloatArray, observed: BoolArray) -> float:
    """The SDE: the mean squared surface distance of the observable points."""
    n_obs = int(observed.sum())
    return float((delta[observed] ** 2).sum()) / max(n_obs, 1)


def score_planes(
    level: Level,
    normals: FloatArray,
    offsets: FloatArray,
    st: Settings,
    count: int,
    tol: float,
    angle: float,
    exact: bool = False,
) -> Scores:
    """Score, coverage and SDE of each plane on the first ``count`` points of ``level``.

    With ``exact`` the far reflections are measured against all the level's points.
    """
    pts, nrm = level.points[:count], level.normals[:count]
    k = len(normals)
    score, cover, sde, seen = np.zeros(k), np.zeros(k), np.zeros(k), np.zeros(k)
    bound = search_bound(level, tol)
    matches = match_many(
        level, pts, nrm, normals=normals, offsets=offsets, st=st, bound=bound, exact=exact
    )
    for b, m in enumerate(matches):
        inlier, observed, delta = evaluate(level, m, st, tol=tol, angle=angle)
        n_obs = int(observed.sum())
        seen[b] = n_obs
        cover[b] = n_obs / max(len(observed), 1)
        score[b] = fraction(inlier, observed)
        sde[b] = mean_square(delta, observed)
    return Scores(score, cover, sde, seen)


def suppress(normals: FloatArray, offsets: FloatArray, order: IntArray, st: Settings) -> list[int]:
    """Non-maximum suppression: the indices of ``order`` (best first) without near-duplicates."""
    cos_tol = math.cos(math.radians(st.nms_angle))
    kept: list[int] = []
    for k in order.tolist():
        dup = False
        for j in kept:
            dot = float(normals[k] @ normals[j])
            sign = 1.0 if dot >= 0 else -1.0
            if abs(dot) >= cos_tol and abs(offsets[k] - sign * offsets[j]) <= st.nms_offset:
                dup = True
                break
        if not dup:
            kept.append(k)
    return kept
