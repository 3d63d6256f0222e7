r"""Refining candidate planes: trimmed symmetric ICP with :func:`symplane.fit_reflection`.

All planes are refined in lockstep: each step reflects the points in every live plane and finds
their nearest points in one KD-tree search, then refits every plane.

**Coarse ICP** (on a few hundred points): the trim threshold shrinks from 6 % of the diagonal
to the tolerance, the normal angle from 45° to the normal angle. While the threshold is above
3 % the pairs :math:`(p, q)`, :math:`q` the nearest point of :math:`R(p)`, within it are
refitted in closed form by :func:`symplane.fit_reflection` (one batched call for all planes,
the trimmed pairs weighted 0): its basin is wide. Then Gauss-Newton steps on the distances to
the tangent planes (as below) converge fast, also where the surface slides along itself (point
to point ICP gains only a few per cent a step there).

**Fine ICP** (on the fine level, point to plane): with the inliers of the score as pairs, one
Gauss-Newton step on the residuals :math:`r = n_q\cdot(R(p) - q)` over the normal's two tangent
directions and the offset, until a step is under :math:`10^{-6}` or the steps cycle. A last
:func:`symplane.fit_reflection` pairs each inlier with the foot :math:`R(p) - r\,n_q` of its
reflection on its match's tangent plane: at the fixed point of the point-to-plane iteration it
returns the same plane, as the closed-form optimum over these pairs.

**Early stopping.** After each step the fraction of inliers of each plane is known (it is its
score on these points); a plane is dropped as soon as its fraction is below a bar derived from
the best plane's (``bar(best)``, less a margin for the planes still moving), so the work goes to
the planes that can be returned.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .._internal.types import BoolArray, FloatArray, IntArray
from ..errors import DegenerateInputError
from ..fitting import fit_reflection
from ._cloud import Level, Settings
from ._scoring import (
    ALONG,
    Match,
    consistent,
    evaluate,
    fraction,
    match_many,
    mean_square,
    reflect_normals,
    search_bound,
)

__all__ = ["coarse_icp", "fine_icp", "polish_sde"]

# Fewest pairs a step may fit a plane to.
_MIN_PAIRS = 12
# A Gauss-Newton step this small (normal change plus offset change, diagonal units) ends ICP:
# the steps shrink at least geometrically, so the plane is then within about 1e-6 rad of the
# fixed point, far below the accuracy the sampling allows.
_CONVERGED = 1e-6
# Steps below this that stop shrinking (a match switching between two neighbours) also end it.
_CYCLING = 1e-5
# A plane whose steps are this small has settled: its fraction of inliers changes little more.
_SETTLED = 2e-3
# A plane whose SDE is within this many squared tolerances is kept whatever its fraction, if
# at least this fraction of its points is observable (the selection's test, with a margin for
# the smaller sample; an SDE over a few observable points says little).
_SDE_SLACK = 2.0
_SDE_COVER = 0.9
# Steps of the SDE polish at most.
_POLISH_STEPS = 6
# The fine ICP drops a plane still moving this far below the bar (it cannot reach it).
_FAR_BELOW = 0.1
# Planes still moving are dropped only this far below the bar.
_MOVING_MARGIN = 0.15
# Steps of the coarse ICP, and the trim threshold (diagonal units) above which they pair point
# with point.
_COARSE_STEPS = 5
_POINT_TO_POINT = 0.03


def _align(
    n_new: FloatArray, d_new: FloatArray, n_old: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Signs flipped so that each new normal points like its old one."""
    s = np.where((n_new * n_old).sum(axis=1) >= 0, 1.0, -1.0)
    return n_new * s[:, None], d_new * s


def _fit_pairs(
    src: FloatArray, dst: FloatArray, weights: FloatArray, n_old: FloatArray
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """Batched :func:`fit_reflection` of weighted pairs ``(B, M, 3)``; per plane on failure."""
    try:
        fit = fit_reflection(src, dst, weights=weights)
        n, d = np.asarray(fit.plane.normal).reshape(-1, 3), np.asarray(fit.plane.offset)
        ok = np.ones(len(n), dtype=bool)
    except DegenerateInputError:  # one of them determines no plane: fit them one by one
        n, d, ok = n_old.copy(), np.zeros(len(n_old)), np.zeros(len(n_old), dtype=bool)
        for b in range(len(n_old)):
            try:
                one = fit_reflection(src[b], dst[b], weights=weights[b])
            except DegenerateInputError:
                continue
            n[b], d[b], ok[b] = np.asarray(one.plane.normal), float(one.plane.offset), True
    n, d = _align(n, d.reshape(-1), n_old)
    return n, d, ok


def _trimmed(level: Level, m: Match, st: Settings, thr: float, angle: float) -> BoolArray:
    """The pairs of a match within the trim threshold of the tangent plane, near along it."""
    along = np.sqrt(np.maximum(np.where(m.far, 0.0, m.dist) ** 2 - m.resid**2, 0.0))
    near = ~m.far & (np.abs(m.resid) <= thr) & (along <= max(thr, ALONG * level.spacing))
    return np.asarray(near & consistent(m.agree, st, angle))


def coarse_icp(
    level: Level,
    normals: FloatArray,
    offsets: FloatArray,
    count: int,
    st: Settings,
    tol: float,
    bar: Callable[[float], float],
    start: float = 0.06,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, BoolArray]:
    """Trimmed symmetric ICP of all planes in lockstep (module docstring).

    The trim threshold shrinks from ``start`` to the tolerance by factors of 0.6 (at most
    :data:`_COARSE_STEPS` steps): the first steps above 0.03 of the diagonal pair points with
    points and refit with :func:`fit_reflection` (a wide basin), the others take Gauss-Newton
    steps on the distances to the tangent planes (fast convergence, also where the surface
    slides along itself). Returns the planes, their fractions of inliers and SDEs (of the final
    planes, for those alive) and which are alive (not dropped and not failed). A plane whose
    SDE is within the squared requested tolerance (times :data:`_SDE_SLACK`) is not dropped
    for its fraction: the selection keeps such planes whatever their score. The SDE is infinite
    where fewer than :data:`_SDE_COVER` of the points are observable.
    """
    pts, nrm = level.points[:count], level.normals[:count]
    n, d = normals.copy(), offsets.copy()
    alive = np.ones(len(n), dtype=bool)
    frac, sde = np.zeros(len(n)), np.full(len(n), np.inf)
    thr, angle = max(start, tol), max(st.normal_angle, 45.0)
    for step in range(_COARSE_STEPS + 1):
        live = np.nonzero(alive)[0]
        if not len(live):
            break
        bound = max(search_bound(level, tol), thr + level.spacing)
        matches = match_many(level, pts, nrm, normals=n[live], offsets=d[live], st=st, bound=bound)
        for b, m in zip(live.tolist(), matches, strict=True):
            inlier, observed, delta = evaluate(level, m, st, tol=tol, angle=st.normal_angle)
            frac[b], sde[b] = fraction(inlier, observed), _guarded_sde(delta, observed)
        if step == _COARSE_STEPS:  # the fractions of the final planes
            break
        if step >= 1:  # early stopping: drop the planes that cannot reach the bar
            b_now = bar(float(frac[alive].max(initial=0.0)))
            hopeless = frac[live] < b_now - _MOVING_MARGIN
            hopeless &= sde[live] > _SDE_SLACK * st.tolerance**2
            alive[live[hopeless]] = False
        if thr > _POINT_TO_POINT:
            _point_to_point(
                level, pts, matches, live=live, alive=alive, n=n, d=d, st=st, thr=thr, angle=angle
            )
        else:
            for b, m in zip(live.tolist(), matches, strict=True):
                if not alive[b]:
                    continue
                keep = _trimmed(level, m, st, thr=thr, angle=angle)
                if int(keep.sum()) < _MIN_PAIRS:
                    alive[b] = False
                    continue
                foot = m.refl[keep] - m.resid[keep, None] * m.nq[keep]
                n[b], d[b] = _gauss_newton(pts[keep], foot, m.nq[keep], n=n[b], d=float(d[b]))
        thr, angle = max(tol, 0.6 * thr), max(st.normal_angle, 0.8 * angle)
    return n, d, frac, sde, alive


def _guarded_sde(delta: FloatArray, observed: BoolArray) -> float:
    """The SDE of the observable points; infinite where fewer than :data:`_SDE_COVER` are."""
    if float(observed.mean()) < _SDE_COVER:
        return math.inf
    return mean_square(delta, observed)


def _point_to_point(
    level: Level,
    pts: FloatArray,
    matches: list[Match],
    live: IntArray,
    alive: BoolArray,
    n: FloatArray,
    d: FloatArray,
    st: Settings,
    thr: float,
    angle: float,
) -> None:
    """One point-to-point step of the live planes (in place): :func:`fit_reflection` of pairs."""
    count = len(pts)
    w = np.zeros((len(live), count))
    q = np.empty((len(live), count, 3))
    for b, m in enumerate(matches):
        w[b] = ~m.far & (m.dist <= thr + level.spacing) & consistent(m.agree, st, angle)
        q[b] = level.points[m.j]
    enough = (w.sum(axis=1) >= _MIN_PAIRS) & alive[live]
    alive[live[~enough]] = False
    sel = np.nonzero(enough)[0]
    if not len(sel):
        return
    n_new, d_new, ok = _fit_pairs(
        q[sel], np.broadcast_to(pts, q[sel].shape), w[sel], n_old=n[live[sel]]
    )
    n[live[sel]], d[live[sel]] = n_new, d_new
    alive[live[sel][~ok]] = False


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


def _symmetric_normals(m: Match, nrm: FloatArray, n: FloatArray, sel: BoolArray) -> FloatArray:
    """The mean of each match's normal and the reflected normal of its point (signs aligned).

    Distances along it are those of the symmetric point-to-plane objective (Rusinkiewicz, "A
    symmetric objective function for ICP", SIGGRAPH 2019): the normal noise of the two points
    averages, and the first-order error of a curved surface cancels.
    """
    nq = m.nq[sel]
    rn = reflect_normals(nrm[sel], n)
    rn = rn * np.where((rn * nq).sum(axis=1) >= 0, 1.0, -1.0)[:, None]
    ns = nq + rn
    out: FloatArray = ns / np.maximum(np.linalg.norm(ns, axis=1), 1e-12)[:, None]
    return out


def fine_icp(
    level: Level,
    normals: FloatArray,
    offsets: FloatArray,
    count: int,
    st: Settings,
    tol: float,
    bar: Callable[[float], float],
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """Point-to-plane ICP of all planes in lockstep, then a final fit each (module docstring).

    Returns the planes and which are alive; a plane whose pairs determine no better plane keeps
    its input.
    """
    pts, nrm = level.points[:count], level.normals[:count]
    n, d = normals.copy(), offsets.copy()
    k = len(n)
    active = np.ones(k, dtype=bool)
    alive = np.ones(k, dtype=bool)
    frac, sde = np.zeros(k), np.full(k, np.inf)
    last = np.full(k, math.inf)
    back = [(n[b].copy(), float(d[b])) for b in range(k)]
    pairs: list[tuple[BoolArray, FloatArray, IntArray] | None] = [None] * k
    for _ in range(st.max_iter):
        live = np.nonzero(active & alive)[0]
        if not len(live):
            break
        moved = np.zeros(len(live))
        matches = match_many(
            level, pts, nrm, normals=n[live], offsets=d[live], st=st, bound=search_bound(level, tol)
        )
        for row, (b, m) in enumerate(zip(live.tolist(), matches, strict=True)):
            inlier, observed, delta = evaluate(level, m, st, tol=tol, angle=st.normal_angle)
            frac[b], sde[b] = fraction(inlier, observed), _guarded_sde(delta, observed)
            if int(inlier.sum()) < _MIN_PAIRS:
                alive[b] = False
                continue
            ns = _symmetric_normals(m, nrm, n[b], sel=inlier)
            resid = ((m.refl[inlier] - level.points[m.j[inlier]]) * ns).sum(axis=1)
            foot = m.refl[inlier] - resid[:, None] * ns
            n_new, d_new = _gauss_newton(pts[inlier], foot, ns, n=n[b], d=float(d[b]))
            step = float(np.linalg.norm(n_new - n[b])) + abs(d_new - float(d[b]))
            cycled = (
                float(np.linalg.norm(n_new - back[b][0])) + abs(d_new - back[b][1]) < 0.25 * step
            )
            back[b] = (n[b].copy(), float(d[b]))
            n[b], d[b] = n_new, d_new
            pairs[b] = (inlier, ns, m.j[inlier])
            moved[row] = step
            if step < _CONVERGED or cycled or _CYCLING > step > 0.5 * last[b]:
                active[b] = False
            last[b] = step
        b_now = bar(float(frac[alive].max(initial=0.0)))
        drop = (frac[live] < b_now) & ((moved < _SETTLED) | (frac[live] < b_now - _FAR_BELOW))
        drop &= sde[live] > _SDE_SLACK * st.tolerance**2
        alive[live[drop]] = False
    return _final_fit(level, pts, n, d=d, pairs=pairs, alive=alive)


def polish_sde(
    level: Level, n: FloatArray, d: float, count: int, st: Settings, tol: float
) -> tuple[FloatArray, float]:
    """Gauss-Newton steps towards the least SDE: all near pairs, not only the inliers.

    The ICP maximises the inliers within the tolerance; on an approximate symmetry the plane of
    the least mean squared distance can lie a degree or two away. These steps use every
    observable pair within three tolerances of its tangent plane (the farther ones belong to
    the parts that are not symmetric at all), with the symmetric normals, as the fine ICP.
    """
    pts, nrm = level.points[:count], level.normals[:count]
    bound = search_bound(level, 3.0 * tol)
    for _ in range(_POLISH_STEPS):
        m = match_many(
            level, pts, nrm, normals=n[None, :], offsets=np.array([d]), st=st, bound=bound
        )[0]
        inlier, observed, _ = evaluate(level, m, st, tol=3.0 * tol, angle=90.0)
        near = inlier & observed
        if int(near.sum()) < _MIN_PAIRS:
            break
        ns = _symmetric_normals(m, nrm, n, sel=near)
        resid = ((m.refl[near] - level.points[m.j[near]]) * ns).sum(axis=1)
        foot = m.refl[near] - resid[:, None] * ns
        n_new, d_new = _gauss_newton(pts[near], foot, ns, n=n, d=d)
        step = float(np.linalg.norm(n_new - n)) + abs(d_new - d)
        n, d = n_new, d_new
        if step < _CONVERGED:
            break
    return n, d


def _final_fit(
    level: Level,
    pts: FloatArray,
    n: FloatArray,
    d: FloatArray,
    pairs: list[tuple[BoolArray, FloatArray, IntArray] | None],
    alive: BoolArray,
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """:func:`fit_reflection` of each plane's last pairs, re-projected on the final plane."""
    chosen = [(b, got) for b, got in enumerate(pairs) if alive[b] and got is not None]
    if not chosen:
        return n, d, alive
    sel = [b for b, _ in chosen]
    count = len(pts)
    src = np.zeros((len(sel), count, 3))
    dst = np.broadcast_to(pts, (len(sel), count, 3))
    w = np.zeros((len(sel), count))
    for row, (b, (inlier, nq, j)) in enumerate(chosen):
        p = pts[inlier]
        refl = p - 2.0 * (p @ n[b] + d[b])[:, None] * n[b]
        resid = ((refl - level.points[j]) * nq).sum(axis=1)
        src[row, inlier] = refl - resid[:, None] * nq
        src[row, ~inlier] = pts[~inlier]  # weight 0
        w[row, inlier] = 1.0
    n_new, d_new, ok = _fit_pairs(src, dst, w, n_old=n[sel])
    idx = np.array(sel)
    n[idx[ok]], d[idx[ok]] = n_new[ok], d_new[ok]
    return n, d, alive
