r"""The mirror-plane search on a prepared cloud: seeds, screening, ICP, selection, axes.

All in the normalised frame (:mod:`symplane.mirror._cloud`). The stages, each on more points
than the one before (multiscale), each dropping the planes that can no longer be returned:

1. **Seeds**: the principal planes (always), rings or a hemisphere of them where principal axes
   are undetermined, and the peaks of the pair votes (:mod:`symplane.mirror._candidates`).
2. **Screening** on 400 points with a loose tolerance (3 times the tolerance, normals within
   30°): the principal planes and the seeds scoring at least half the best seed's score, none
   within 6° of a better one, go on (at most ``12 + max_planes // 2`` besides the principal
   planes).
3. **Coarse ICP** on 800 coarse points (:func:`symplane.mirror._refine.coarse_icp`); then the
   slots of the k-fold groups the survivors form (:func:`symplane.complete_dihedral`) are refined
   the same way. A group of many planes through one line with no lattice (a ring of planes of a
   surface of revolution) is reduced to two of them at right angles.
4. **Fine ICP** on 3,000 points (more on noisy surfaces,
   :func:`symplane.mirror._refine.fine_icp`) and the final score, coverage and SDE on 6,000
   (:mod:`symplane.mirror._scoring`).
5. **Selection** (:class:`Rule`), de-duplication, and the slots of the selected planes' groups,
   which are kept when their score is within twice the margin of the best.
6. **Axes**: the lines shared by two or more selected planes. A line with planes at multiples of
   :math:`180°/k` is a :math:`k`-fold axis. The line is continuous (a surface of revolution) when
   test planes through it, turned by 7.5° either way from its two best planes (off every
   lattice of order 12 or less), pass the selection rule too and score within 0.05 of its best
   plane; then only two of its planes are returned, at right angles.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from .._internal.types import BoolArray, FloatArray, IntArray
from ..cluster._groups import axis_basis
from ._candidates import dihedral_slots, pca_seeds, vote_seeds
from ._cloud import Cloud, Settings
from ._refine import coarse_icp, fine_icp, polish_sde
from ._rotation import axes_of_planes, planes_through
from ._scoring import score_planes, suppress

__all__ = ["Found", "Rule", "search_planes", "working_tolerance"]

# Points of each stage (prefixes of the fine level): screening, coarse ICP, fine ICP, final
# score. The fine ICP uses more points on noisy surfaces (its precision is noise-limited):
# up to 15,000 (see :func:`_fine_count`).
_N_SCREEN = 400
_N_COARSE = 600
_N_FINE = 3000
_N_FINE_MAX = 20_000
_N_FINAL = 6000
# The tolerance is at least this many times the scatter of the difference of two noisy points.
_NOISE_WIDTH = 2.5
# The noise (diagonal units) at which the fine ICP doubles its points.
_NOISE_UNIT = 0.003
# The loose screening tolerance (times the tolerance), normal angle and the angle within which
# a seed is a near-duplicate of a better one (degrees); seeds kept at most (besides the
# principal planes): this many plus one per two requested planes.
_SCREEN_TOL = 3.0
_SCREEN_ANGLE = 30.0
_SCREEN_NMS = 6.0
_SCREEN_CAP = 12
# Seeds from the votes: this many plus one per two requested planes.
_VOTES = 8
# A plane is judged only where at least this fraction of its reflections is observable.
MIN_COVERAGE = 0.45
# Margins of the coarse and fine stages below the selection bar (for their estimates' error).
_COARSE_MARGIN = 0.06
_FINE_MARGIN = 0.02
# A group of this many planes through one line with no lattice is taken for a ring of planes
# of a surface of revolution (reduced to two planes before the fine stage).
_RING_GROUP = 5
# Planes with an SDE above this many squared tolerances are polished towards the least SDE.
_POLISH_ABOVE = 0.5
# A plane's SDE is at most the square of this many tolerances: one where (nearly) every
# reflection is observed (a complete view, coverage at least _SDE_COVERAGE), two on a partial
# view, where reflections next to the cut land where the surface is missing but no boundary is
# marked, and add to the SDE without saying anything against the plane.
_RMS_TOLERANCES = 1.0
_RMS_PARTIAL = 2.0
# Planes through one line fitting no lattice make a ring by their SDE when at least this many.
_IRREGULAR = 3
# The SDE clause of the selection needs this coverage.
_SDE_COVERAGE = 0.98
# A seed of the hemisphere is a peak when it scores at least all seeds this close (degrees).
_PEAK_DEG = 12.0
# A ring's test planes score at most this far below its best plane; they are first scored on
# this many points, and a line whose test planes fall this far below on them is no ring.
_RING_MARGIN = 0.05
_N_QUICK = 600
_QUICK_MARGIN = 0.1
# Largest order of the dihedral groups completed and reported.
MAX_ORDER = 12
# Test planes of a continuous axis: turned this far (degrees) either way from the two best
# planes through it. No plane of a dihedral group of order k <= 12 is within 7.5° of them (its
# planes are 180°/k apart and one of them is a found plane), so they pass only for a surface of
# revolution (or an order above 12, which the tolerance cannot tell from one).
_OFF_LATTICE = 90.0 / MAX_ORDER


@dataclass(frozen=True)
class Rule:
    r"""Which planes are returned.

    With ``best`` the best score among the valid planes (coverage at least
    :data:`MIN_COVERAGE`, SDE at most :math:`\tau^2` where at least :data:`_SDE_COVERAGE` of
    its reflections are observable and :math:`(2\tau)^2` elsewhere, unless ``relative`` is
    given), a valid plane is kept when its score is at least ``min_score`` and :meth:`bar`, or
    when its SDE is at most ``sde_max`` (the squared requested tolerance, not widened for
    noise) with (nearly) every reflection observable and a score of at least half
    ``min_score`` (a symmetry to within the tolerance in the mean-square sense, though most
    reflections may land just beyond it).
    """

    min_score: float
    gap: float
    relative: float | None
    sde_max: float

    def bar(self, best: float) -> float:
        """``max(min_score, best - gap)``, or ``max(min_score, relative * best)``."""
        near = best - self.gap if self.relative is None else self.relative * best
        return max(self.min_score, near)


@dataclass(frozen=True)
class Found:
    """The selected planes (best first) and the axes they share, in the normalised frame."""

    normals: FloatArray
    offsets: FloatArray
    score: FloatArray
    coverage: FloatArray
    sde: FloatArray
    axis_dirs: FloatArray
    axis_points: FloatArray
    axis_orders: IntArray
    axis_score: FloatArray


def working_tolerance(cloud: Cloud, st: Settings) -> float:
    """The scoring tolerance: the requested one, widened for noisy surfaces."""
    # Two noisy surfaces a tolerance apart: the difference of two scatters has sqrt(2) times
    # their deviation, and 2.5 deviations keep about 99 % of the true matches.
    return max(st.tolerance, _NOISE_WIDTH * math.sqrt(2.0) * cloud.noise)


def _stack(parts: list[tuple[FloatArray, FloatArray]]) -> tuple[FloatArray, FloatArray]:
    n = np.concatenate([p[0].reshape(-1, 3) for p in parts])
    d = np.concatenate([p[1].reshape(-1) for p in parts])
    return n, d


def _test_planes(
    axis: FloatArray, point: FloatArray, n: FloatArray, ranked: list[int]
) -> tuple[FloatArray, FloatArray]:
    """Planes through the axis turned by ±7.5° from its two best planes (``ranked`` first)."""
    e1, e2 = axis_basis(axis)
    base = [math.degrees(math.atan2(float(n[i] @ e2), float(n[i] @ e1))) for i in ranked[:2]]
    angles = np.array([b + s * _OFF_LATTICE for b in base for s in (-1.0, 1.0)])
    return planes_through(axis, point, angles)


def _promising(
    frac: FloatArray,
    sde: FloatArray,
    alive: BoolArray,
    bar: Callable[[float], float],
    tol: float,
) -> BoolArray:
    """The live planes whose fraction reaches the bar or whose SDE is within twice tol²."""
    b = bar(float(frac[alive].max(initial=0.0)))
    return np.asarray(alive & ((frac >= b) | (sde <= 2.0 * tol * tol)))  # tol: the requested


def _fine_count(cloud: Cloud) -> int:
    """Points of the fine ICP: 3,000 on clean surfaces, more with noise (up to 15,000)."""
    grow = 1.0 + (cloud.noise / _NOISE_UNIT) ** 2
    return int(min(_N_FINE_MAX, round(_N_FINE * grow)))


def _ring_reduce(
    cloud: Cloud,
    n: FloatArray,
    d: FloatArray,
    frac: FloatArray,
    st: Settings,
    tol: float,
    bar: Callable[[float], float],
) -> list[int]:
    """Indices kept after reducing each ring of coaxial planes to two at right angles.

    A ring: at least :data:`_RING_GROUP` planes through one line whose test planes
    (:func:`_test_planes`) all reach ``bar`` and score within :data:`_RING_MARGIN` of the best
    plane through the line (a uniform ring, as a surface of revolution gives; a teapot's body
    gives planes that score well below its one true plane). Groups are taken largest first; a
    plane kept by one is not removed by another.
    """
    order = np.argsort(-frac, kind="stable")
    removed: set[int] = set()
    kept: set[int] = set()
    best = float(frac.max(initial=0.0))
    for axis, point, members, _ in axes_of_planes(n, d, MAX_ORDER, dtol=2.0 * st.nms_offset):
        live = [i for i in members if i not in removed]
        if len(live) < _RING_GROUP:
            continue
        ranked = [i for i in order.tolist() if i in live]
        tn, td = _test_planes(axis, point, n, ranked=ranked)
        ts = score_planes(
            cloud.fine, tn, td, st=st, count=_N_COARSE, tol=tol, angle=st.normal_angle
        )
        floor = max(bar(best), float(frac[ranked[0]]) - _RING_MARGIN)
        if not bool(((ts.score >= floor) & (ts.coverage >= MIN_COVERAGE)).all()):
            continue
        first = ranked[0]
        second = ranked[int(np.argmin(np.abs(n[ranked] @ n[first])))]
        kept |= {first, second}
        removed |= set(ranked) - kept
    return [i for i in range(len(n)) if i not in removed]


def _uniform_rings(
    cloud: Cloud,
    n: FloatArray,
    d: FloatArray,
    rings: list[tuple[int, int]],
    st: Settings,
    tol: float,
) -> tuple[IntArray, list[FloatArray]]:
    """The seeds kept: of a uniform ring, only the best one and the one at right angles to it.

    A ring of principal-plane seeds (3° apart) whose scores at the tolerance, on the
    screening's points, are all within :data:`_RING_MARGIN` of the best one is a ring of
    mirror planes of a surface of revolution (a dihedral group of order 12 or less leaves seeds
    7.5° or more from its planes, which score much less): refining its 60 seeds would find
    them all again. The reduction is confirmed later (:func:`_rings`). Of a ring that is not
    uniform only the peaks (seeds scoring at least their neighbours and half the best) are
    kept. Also returns the lines of the uniform rings (through the centroid, the origin).
    """
    drop: set[int] = set()
    lines: list[FloatArray] = []
    for lo, hi in rings:
        sc = score_planes(
            cloud.fine, n[lo:hi], d[lo:hi], st=st, count=_N_SCREEN, tol=tol, angle=st.normal_angle
        )
        if float(sc.score.min()) < float(sc.score.max()) - _RING_MARGIN:
            # not uniform: only its peaks are seeds (a ring is circular: 180° closes it)
            v = sc.score
            peak = (v >= np.roll(v, 1)) & (v >= np.roll(v, -1)) & (v >= 0.5 * float(v.max()))
            drop |= {lo + i for i in range(hi - lo) if not peak[i]}
            continue
        best = int(np.argmax(sc.score))
        right = (best + (hi - lo) // 2) % (hi - lo)
        drop |= set(range(lo, hi)) - {lo + best, lo + right}
        axis = np.cross(n[lo + best], n[lo + right])
        lines.append(axis / np.linalg.norm(axis))
    return np.array([i for i in range(len(n)) if i not in drop], dtype=np.int64), lines


def _screen(
    cloud: Cloud, n: FloatArray, d: FloatArray, n_fixed: int, st: Settings, tol: float, cap: int
) -> IntArray:
    """The seeds worth refining: the first ``n_fixed`` always, then the best distinct ones.

    Distinct: not within :data:`_SCREEN_NMS` degrees (and twice the offset margin) of a better
    seed, so that a ring of similar seeds gives a few well spread ones to refine.
    """
    sc = score_planes(
        cloud.fine,
        n,
        d,
        st=st,
        count=_N_SCREEN,
        tol=_SCREEN_TOL * tol,
        angle=max(st.normal_angle, _SCREEN_ANGLE),
    )
    s = sc.score * (sc.coverage >= MIN_COVERAGE)
    best = float(s.max(initial=0.0))
    order = np.argsort(-s, kind="stable")
    wide = replace(st, nms_angle=_SCREEN_NMS, nms_offset=2.0 * st.nms_offset)
    rest = [k for k in suppress(n, d, order, st=wide) if k >= n_fixed and s[k] >= 0.5 * best]
    return np.array(list(range(n_fixed)) + rest[:cap], dtype=np.int64)


def search_planes(cloud: Cloud, st: Settings, k_max: int, rule: Rule) -> Found:
    """Seeds -> screening -> coarse ICP -> slots -> fine ICP -> score -> selection -> axes."""
    tol = working_tolerance(cloud, st)
    pn, pd, rings = pca_seeds(cloud)
    if len(pn) > 3 and not rings:  # a hemisphere of seeds: is every plane a mirror plane?
        sc = score_planes(
            cloud.fine, pn[3:], pd[3:], st=st, count=_N_SCREEN, tol=tol, angle=st.normal_angle
        )
        if float(sc.score.min()) >= float(sc.score.max()) - _RING_MARGIN:
            return _sphere(cloud, st, tol, rule=rule)
        peaks = _peaks(pn[3:], sc.score)  # only the local maxima are seeds
        pn, pd = np.concatenate([pn[:3], pn[3:][peaks]]), np.concatenate([pd[:3], pd[3:][peaks]])
    keep, lines = _uniform_rings(cloud, pn, pd, rings=rings, st=st, tol=tol)
    pn, pd = pn[keep], pd[keep]
    n_pca = 3
    vn, vd = vote_seeds(cloud, st, _VOTES + k_max // 2)
    # the votes for planes through a uniform ring's line: the ring's two seeds stand for them
    off = np.zeros(len(vn), dtype=bool)
    for axis in lines:
        off |= (np.abs(vn @ axis) <= math.sin(math.radians(2.0))) & (np.abs(vd) <= st.nms_offset)
    vn, vd = vn[~off], vd[~off]
    n, d = _stack([(pn[:n_pca], pd[:n_pca]), (vn, vd), (pn[n_pca:], pd[n_pca:])])
    pick = _screen(cloud, n, d, n_fixed=n_pca, st=st, tol=tol, cap=_SCREEN_CAP + k_max // 2)

    def coarse_bar(best: float) -> float:
        return max(0.7 * rule.min_score, rule.bar(best) - _COARSE_MARGIN)

    def fine_bar(best: float) -> float:
        return max(0.85 * rule.min_score, rule.bar(best) - _FINE_MARGIN)

    level = cloud.fine
    cn, cd, frac, csde, alive = coarse_icp(
        level, n[pick], d[pick], count=_N_COARSE, st=st, tol=tol, bar=coarse_bar
    )
    good = np.nonzero(_promising(frac, csde, alive, bar=coarse_bar, tol=st.tolerance))[0]
    kept = good[suppress(cn[good], cd[good], np.argsort(-frac[good], kind="stable"), st=st)]
    cn, cd, frac, csde = cn[kept], cd[kept], frac[kept], csde[kept]
    sn, sd = dihedral_slots(cn[:k_max], cd[:k_max], st, max_order=MAX_ORDER)
    sn, sd = sn[: 2 * k_max], sd[: 2 * k_max]
    if len(sn):
        sn, sd, sfrac, ssde, salive = coarse_icp(
            level, sn, sd, count=_N_COARSE, st=st, tol=tol, bar=coarse_bar, start=2.0 * tol
        )
        cn = np.concatenate([cn, sn[salive]])
        cd = np.concatenate([cd, sd[salive]])
        frac = np.concatenate([frac, sfrac[salive]])
        csde = np.concatenate([csde, ssde[salive]])
        ones = np.ones(len(frac), dtype=bool)
        good = np.nonzero(_promising(frac, csde, ones, bar=coarse_bar, tol=st.tolerance))[0]
        kept = good[suppress(cn[good], cd[good], np.argsort(-frac[good], kind="stable"), st=st)]
        cn, cd, frac = cn[kept], cd[kept], frac[kept]
    if not len(cn):
        return _empty()
    ring = np.array(
        _ring_reduce(cloud, cn, cd, frac=frac, st=st, tol=tol, bar=coarse_bar)[: 3 * k_max],
        dtype=np.int64,
    )
    fn, fd, ok = fine_icp(
        cloud.fine, cn[ring], cd[ring], count=_fine_count(cloud), st=st, tol=tol, bar=fine_bar
    )
    fn, fd = fn[ok], fd[ok]
    return _select(cloud, fn, fd, st=st, tol=tol, k_max=k_max, rule=rule)


def _peaks(normals: FloatArray, score: FloatArray) -> IntArray:
    """Seeds scoring at least every seed within :data:`_PEAK_DEG` (up to sign) and half the best."""
    near = np.abs(normals @ normals.T) >= math.cos(math.radians(_PEAK_DEG))
    top = np.where(near, score[None, :], -np.inf).max(axis=1)
    return np.nonzero((score >= top) & (score >= 0.5 * float(score.max())))[0]


def _sphere(cloud: Cloud, st: Settings, tol: float, rule: Rule) -> Found:
    """A sphere (every plane through the centroid scores alike): the principal planes only.

    Every line through the centroid is then a continuous axis; the three principal axes are
    reported, with order 0.
    """
    n, d = cloud.axes.T.copy(), np.zeros(3)
    found = _scored(cloud, n, d, st=st, tol=tol, exact=True)
    keep = np.nonzero(
        _accepted(found.score, found.cover, found.sde, rule=rule, tol=tol, best=None)
    )[0]
    if len(keep) < 3:
        return _empty()
    found = found.take(np.argsort(-found.score, kind="stable"))
    axes = cloud.axes.T.copy()
    return Found(
        found.n,
        found.d,
        found.score,
        found.cover,
        found.sde,
        axes,
        np.zeros((3, 3)),
        np.zeros(3, dtype=np.int64),
        found.score.copy(),
    )


def _empty() -> Found:
    z3, z = np.zeros((0, 3)), np.zeros(0)
    return Found(z3, z, z, z, z, z3, z3, np.zeros(0, np.int64), z)


@dataclass
class _Set:
    """Planes with their scores, coverages and SDEs (``(K,)`` each)."""

    n: FloatArray
    d: FloatArray
    score: FloatArray
    cover: FloatArray
    sde: FloatArray

    def take(self, idx: list[int] | IntArray) -> _Set:
        i = np.asarray(idx, dtype=np.int64)
        return _Set(self.n[i], self.d[i], self.score[i], self.cover[i], self.sde[i])

    def add(self, other: _Set) -> _Set:
        return _Set(
            np.concatenate([self.n, other.n]),
            np.concatenate([self.d, other.d]),
            np.concatenate([self.score, other.score]),
            np.concatenate([self.cover, other.cover]),
            np.concatenate([self.sde, other.sde]),
        )

    def best_first(self, st: Settings) -> _Set:
        """Sorted by score (ties by index), near-duplicates of better planes dropped."""
        return self.take(suppress(self.n, self.d, np.argsort(-self.score, kind="stable"), st=st))


def _scored(
    cloud: Cloud, n: FloatArray, d: FloatArray, st: Settings, tol: float, exact: bool = False
) -> _Set:
    sc = score_planes(
        cloud.fine, n, d, st=st, count=_N_FINAL, tol=tol, angle=st.normal_angle, exact=exact
    )
    return _Set(n, d, sc.score, sc.coverage, sc.sde)


def _select(
    cloud: Cloud,
    n: FloatArray,
    d: FloatArray,
    st: Settings,
    tol: float,
    k_max: int,
    rule: Rule,
) -> Found:
    """Final scores, the selection rule, surfaces of revolution, the groups' slots, the axes."""
    if not len(n):
        return _empty()
    found = _scored(cloud, n, d, st=st, tol=tol, exact=True)
    keep = _accepted(found.score, found.cover, found.sde, rule=rule, tol=tol, best=None)
    found = found.take(np.nonzero(keep)[0]).best_first(st)
    if not len(found.n):
        return _empty()
    best = float(found.score.max())
    # surfaces of revolution: two planes through each continuous line
    rings = _rings(cloud, found, st, tol=tol, rule=rule, best=best)
    found = _two_through(cloud, found, rings, st=st, tol=tol)
    found = _polished(cloud, found, ~_on_rings(found.n, found.d, rings, st=st), st=st, tol=tol)
    found = found.best_first(st)
    # planes implied by the groups of the selected ones (refined, kept with a wider margin);
    # a ring's planes imply nothing more (every plane through its line is a mirror plane)
    free = ~_on_rings(found.n, found.d, rings, st=st)
    sn, sd = dihedral_slots(found.n[free], found.d[free], st, max_order=MAX_ORDER)
    if len(sn):
        bar = lambda b: rule.bar(b) - rule.gap  # noqa: E731
        sn, sd, ok = fine_icp(cloud.fine, sn, sd, count=_fine_count(cloud), st=st, tol=tol, bar=bar)
        slots = _scored(cloud, sn[ok], sd[ok], st=st, tol=tol, exact=True)
        take = _accepted(
            slots.score, slots.cover, slots.sde, rule=rule, tol=tol, best=best, slack=rule.gap
        )
        take &= ~_on_rings(slots.n, slots.d, rings, st=st)
        found = found.add(slots.take(np.nonzero(take)[0])).best_first(st)
    axes = _axes(found, rings, st)  # of every selected plane, also those beyond max_planes
    found = found.take(list(range(min(k_max, len(found.n)))))
    return Found(found.n, found.d, found.score, found.cover, found.sde, *axes)


def _polished(cloud: Cloud, found: _Set, free: BoolArray, st: Settings, tol: float) -> _Set:
    """The planes, each polished towards the least SDE where that lowers its SDE.

    Only the ``free`` planes (not through the line of a ring) whose SDE exceeds half the
    squared tolerance are polished (an exact symmetry is at the least SDE already), and not on
    a noisy surface (the tolerance widened), where the SDE is mostly the noise's; the polished
    plane keeps its place and takes its own scores.
    """
    rows = [i for i in range(len(found.n)) if free[i] and found.sde[i] > _POLISH_ABOVE * tol * tol]
    if not rows or tol > st.tolerance:  # on a noisy surface the SDE is the noise's
        return found
    pn = np.empty((len(rows), 3))
    pd = np.empty(len(rows))
    for k, i in enumerate(rows):
        pn[k], pd[k] = polish_sde(
            cloud.fine, found.n[i], float(found.d[i]), count=_N_FINAL, st=st, tol=tol
        )
    new = _scored(cloud, pn, pd, st=st, tol=tol, exact=True)
    out = found.take(list(range(len(found.n))))
    for k, i in enumerate(rows):
        if new.sde[k] < found.sde[i] and new.cover[k] >= MIN_COVERAGE:
            out.n[i], out.d[i] = new.n[k], new.d[k]
            out.score[i], out.cover[i], out.sde[i] = new.score[k], new.cover[k], new.sde[k]
    return out


def _accepted(
    score: FloatArray,
    cover: FloatArray,
    sde: FloatArray,
    rule: Rule,
    tol: float,
    best: float | None,
    slack: float = 0.0,
) -> BoolArray:
    """The planes the rule keeps (``best`` from these planes unless given)."""
    # a plane whose reflections are off the surface by more than the tolerance (in the
    # root-mean-square sense; twice it on a partial view) is no mirror plane, whatever fraction
    # lands within it (the relative rule of 0.1.0 keeps such partial symmetries when asked for)
    valid = cover >= MIN_COVERAGE
    if rule.relative is None:
        rms = np.where(cover >= _SDE_COVERAGE, _RMS_TOLERANCES, _RMS_PARTIAL) * tol
        valid &= sde <= rms * rms
    if best is None:
        best = float(score[valid].max(initial=0.0))
    bar = rule.bar(best) - slack
    # the SDE vouches for a plane only where (nearly) every reflection is observed: an excused
    # reflection is no evidence either way
    close = (sde <= rule.sde_max) & (cover >= _SDE_COVERAGE) & (score >= 0.5 * rule.min_score)
    return np.asarray(valid & (((score >= rule.min_score) & (score >= bar)) | close))


def _rings(
    cloud: Cloud, found: _Set, st: Settings, tol: float, rule: Rule, best: float
) -> list[tuple[FloatArray, FloatArray, list[int], float]]:
    """The continuous lines: (direction, point, members, least test score), largest first.

    A line shared by two or more selected planes is continuous when its test planes
    (:func:`_test_planes`) pass the selection rule and score within :data:`_RING_MARGIN` of its
    best plane, or, when its planes (at least :data:`_IRREGULAR`) fit no lattice of order
    :data:`MAX_ORDER` or less, when its test planes are symmetries by their SDE: a body of
    revolution that is not exactly one (a turned part with an exact dihedral group of a higher
    order, its other planes within 1e-4 of the diagonal squared). An octagonal prism's planes
    fit the lattice of order 8, and stay 8 planes. The test planes of all lines are scored on
    600 points first (one search): most lines fail there.
    """
    lines = axes_of_planes(found.n, found.d, MAX_ORDER, dtol=2.0 * st.nms_offset)
    if not lines:
        return []
    # the quick test of every line at once: one search for all their test planes
    tests = [
        _test_planes(a, p, found.n, ranked=sorted(m, key=lambda i: (-found.score[i], i)))
        for a, p, m, _ in lines
    ]
    quick = score_planes(
        cloud.fine,
        np.concatenate([t[0] for t in tests]),
        np.concatenate([t[1] for t in tests]),
        st=st,
        count=_N_QUICK,
        tol=tol,
        angle=st.normal_angle,
    )
    out = []
    used: set[int] = set()
    for row, ((axis, point, members, k), (tn, td)) in enumerate(zip(lines, tests, strict=True)):
        if set(members) <= used:
            continue
        ranked = sorted(members, key=lambda i: (-found.score[i], i))
        floor = max(rule.bar(best), float(found.score[ranked[0]]) - _RING_MARGIN)
        irregular = k is None and len(members) >= _IRREGULAR
        part = slice(row * len(tn), (row + 1) * len(tn))
        low = quick.score[part] < floor - _QUICK_MARGIN
        if irregular:
            low &= quick.sde[part] > 2.0 * rule.sde_max
        if bool(low.any()):
            continue
        ts = _scored(cloud, tn, td, st=st, tol=tol)
        passed = _accepted(ts.score, ts.cover, ts.sde, rule=rule, tol=tol, best=best)
        like = ts.score >= floor
        if irregular:  # planes at no lattice: symmetries by their SDE make a ring too
            like |= (ts.sde <= rule.sde_max) & (ts.cover >= _SDE_COVERAGE)
        if bool(passed.all()) and bool(like.all()):
            out.append((axis, point, ranked, float(ts.score.min())))
            used |= set(members)
    return out


def _on_rings(
    n: FloatArray,
    d: FloatArray,
    rings: list[tuple[FloatArray, FloatArray, list[int], float]],
    st: Settings,
) -> BoolArray:
    """Which planes contain the line of a ring (within 1° and twice the offset margin)."""
    out = np.zeros(len(n), dtype=bool)
    sin_tol = math.sin(math.radians(1.0))
    for axis, point, _, _ in rings:
        out |= (np.abs(n @ axis) <= sin_tol) & (np.abs(n @ point + d) <= 2.0 * st.nms_offset)
    return out


def _two_through(
    cloud: Cloud,
    found: _Set,
    rings: list[tuple[FloatArray, FloatArray, list[int], float]],
    st: Settings,
    tol: float,
) -> _Set:
    """The planes with only two of those through each continuous line: the best, a right one.

    The best is the member of the least SDE (every member is a mirror plane, and the score
    saturates where the SDE still ranks them: a gear of more than 12 teeth, near-symmetric in
    every tooth's plane, is exactly symmetric in a few); ties go to the better score. The
    second is the member closest to 90° from the best when one is within 10° of that, or else
    the plane through the line at 90° from the best.
    """
    removed: set[int] = set()
    kept: set[int] = set()
    extra: list[tuple[FloatArray, FloatArray]] = []
    right = math.cos(math.radians(80.0))
    for axis, point, ranked, _ in rings:
        first = min(ranked, key=lambda i: (float(found.sde[i]), ranked.index(i)))
        rest = [i for i in ranked if i != first]
        kept.add(first)
        dots = np.abs(found.n[rest] @ found.n[first]) if rest else np.ones(0)
        if len(rest) and float(dots.min()) <= right:
            kept.add(rest[int(np.argmin(dots))])
        else:
            e1, e2 = axis_basis(axis)
            phi0 = math.degrees(math.atan2(float(found.n[first] @ e2), float(found.n[first] @ e1)))
            extra.append(planes_through(axis, point, np.array([phi0 + 90.0])))
        removed |= set(rest)
    out = found.take([i for i in range(len(found.n)) if i not in removed - kept])
    for rn, rd in extra:
        out = out.add(_scored(cloud, rn, rd, st=st, tol=tol, exact=True))
    return out.best_first(st)


def _axes(
    found: _Set,
    rings: list[tuple[FloatArray, FloatArray, list[int], float]],
    st: Settings,
) -> tuple[FloatArray, FloatArray, IntArray, FloatArray]:
    """The axes of the returned planes: continuous lines, then the lines of their groups.

    A line shared by planes at multiples of :math:`180°/k` is a :math:`k`-fold axis, with the
    least score of its planes; a line of a ring is continuous (order 0), with the least score
    of its test planes.
    """
    dirs = [r[0] for r in rings]
    pts = [r[1] for r in rings]
    orders = [0] * len(rings)
    ascore = [r[3] for r in rings]
    cos_tol = math.cos(math.radians(2.0))
    for axis, point, members, k in axes_of_planes(
        found.n, found.d, MAX_ORDER, dtol=2.0 * st.nms_offset
    ):
        if k is None:
            continue
        same = any(
            abs(float(axis @ a)) >= cos_tol and np.linalg.norm(np.cross(point - p, a)) <= 0.02
            for a, p in zip(dirs, pts, strict=True)
        )
        if same:
            continue
        dirs.append(axis)
        pts.append(point)
        orders.append(k)
        ascore.append(float(found.score[members].min()))
    return (
        np.array(dirs).reshape(-1, 3),
        np.array(pts).reshape(-1, 3),
        np.array(orders, dtype=np.int64),
        np.array(ascore),
    )
