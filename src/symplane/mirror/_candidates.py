r"""Candidate mirror planes: principal-axis seeds, rings and spheres of them, pair votes, slots.

All in the normalised frame (centroid at the origin, diagonal 1); a plane is a row of ``N``
(unit normals, ``(B, 3)``) and ``D`` (offsets, ``(B,)``), ``n·x + d = 0``.

**Principal-axis seeds.** Every mirror plane of a complete shape passes through its centroid
(a reflection preserves the surface measure, hence its centroid) and its normal is an
eigenvector of the covariance :math:`C` (:math:`R C R = C` with :math:`R = I - 2nn^\top` means
:math:`Cn \parallel n`). So the three principal planes through the centroid are always scored.
When two variances are within 20 % of each other their eigenvectors are ill-determined and any
direction of their plane may be the normal: a ring of 60 normals (3° apart) in that plane is
scored as well; when all three are, a hemisphere of 300 normals (about 7° apart).

**Pair votes at three scales.** The first 96 coarse points are paired with all the coarse
points. A pair :math:`(p, q)` votes for its bisector :math:`u = (p - q)/\lVert p - q\rVert`,
:math:`d = -u\cdot(p + q)/2` when its points are at least 5 % of the diagonal apart, their shape
descriptors (covariance eigenvalue ratios of 12, 24 and 48 neighbours) agree to 0.03 at every
scale (or to twice their median difference between neighbouring points, on a noisy surface),
and the reflected normal of :math:`p` agrees with :math:`q`'s within the normal angle. The
votes are accumulated on a Hough grid: 2,048 normals (a Fibonacci lattice of the sphere, about
4.5° apart, each vote counted at :math:`u` and :math:`-u`) times offset bins of 1/64 of the
diagonal, smoothed over the lattice neighbours within 5.5° and one offset bin on either side.
Peaks are taken greedily (each one suppressing its neighbourhood); a peak's plane is the mean of
the votes within 5° and 0.02 of it. The grid is filled twice, with one vote per pair and with
each source's votes weighing one over its number of pairs (:func:`vote_seeds`).
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from .._internal.types import FloatArray, IntArray
from ..cluster import complete_dihedral
from ..plane import Plane
from ._cloud import Cloud, Settings

__all__ = ["dihedral_slots", "fibonacci_sphere", "pca_seeds", "vote_seeds"]

# Relative gap of two variances under which their principal axes are treated as undetermined.
_DEGENERATE = 0.2
# Normals of a ring (3° apart) and of the hemisphere used for isotropic shapes (about 7°).
_RING = 60
_HEMISPHERE = 300
# Vote sources (a prefix of the coarse points), least pair separation, descriptor tolerance.
_SOURCES = 96
_MIN_SEPARATION = 0.05
_FEATURE_TOL = 0.03
# The Hough grid: lattice normals, offset bin width and range, smoothing radius (degrees).
_LATTICE = 2048
_BIN = 1.0 / 64.0
_OFFSET_RANGE = 0.75
_SMOOTH_DEG = 5.5
# A peak's plane: the mean of the votes within this angle (degrees) and offset.
_PEAK_DEG = 5.0
_PEAK_OFFSET = 0.02
# Peaks within these of a taken one are suppressed (degrees, offset).
_SUPPRESS_DEG = 8.0
_SUPPRESS_OFFSET = 0.04
# Peaks with fewer smoothed votes than this fraction of the best one (or than 6) are not seeds.
_PEAK_FLOOR = 0.08
_MIN_VOTES = 6.0
# Source points per chunk of the pair matrix (bounds the memory).
_CHUNK = 64


def fibonacci_sphere(count: int, *, hemisphere: bool = False) -> FloatArray:
    """``count`` nearly uniform unit vectors on the sphere (or the upper hemisphere)."""
    k = np.arange(count) + 0.5
    z = k / count if hemisphere else 1.0 - 2.0 * k / count
    phi = math.pi * (3.0 - math.sqrt(5.0)) * k
    r = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def pca_seeds(cloud: Cloud) -> tuple[FloatArray, FloatArray, list[tuple[int, int]]]:
    """The principal planes through the centroid, plus rings or a hemisphere where undetermined.

    Returns the normals, the offsets (all 0: the centroid is the origin) and the index ranges
    of the rings (the three principal planes come first, then the rings or the hemisphere).
    """
    lam, axes = cloud.spread, cloud.axes
    normals = [axes.T]
    rings: list[tuple[int, int]] = []
    top = max(float(lam[2]), 1e-300)
    close = [(i, j) for i, j in ((0, 1), (1, 2), (0, 2)) if lam[j] - lam[i] <= _DEGENERATE * lam[j]]
    if len(close) >= 2 or lam[2] - lam[0] <= _DEGENERATE * top:  # isotropic: a hemisphere
        normals.append(fibonacci_sphere(_HEMISPHERE, hemisphere=True) @ axes.T)
    else:
        for i, j in close:
            ang = np.pi * (np.arange(_RING) + 0.5) / _RING
            start = sum(len(a) for a in normals)
            normals.append(np.cos(ang)[:, None] * axes[:, i] + np.sin(ang)[:, None] * axes[:, j])
            rings.append((start, start + _RING))
    n = np.concatenate(normals)
    return n, np.zeros(len(n)), rings


@functools.lru_cache(maxsize=2)
def _lattice(count: int, radius_deg: float) -> tuple[Any, FloatArray, IntArray]:
    """The Hough lattice: its KD-tree, normals and neighbour lists (padded with ``count``)."""
    pts = fibonacci_sphere(count)
    tree = cKDTree(pts)
    chord = 2.0 * math.sin(math.radians(radius_deg) / 2.0)
    lists = tree.query_ball_point(pts, chord)
    width = max(len(v) for v in lists)
    nb = np.array([sorted(v) + [count] * (width - len(v)) for v in lists])  # count: padding
    nb.setflags(write=False)
    return tree, pts, nb


def _feature_tolerance(cloud: Cloud) -> FloatArray:
    """Per descriptor: 0.03, or twice its median difference between coarse neighbours.

    On a noisy surface the descriptors of neighbouring points differ by much more than 0.03;
    the tolerance follows, so that mirror-image points still match.
    """
    c = cloud.coarse
    _, nn = c.tree.query(c.points, k=2)
    diff = np.abs(cloud.features - cloud.features[nn[:, 1]])
    out: FloatArray = np.maximum(_FEATURE_TOL, 2.0 * np.median(diff, axis=0))
    return out


def _votes(cloud: Cloud, st: Settings) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The bisector votes of the descriptor-matched, normal-consistent pairs (module docstring).

    Returns their normals, offsets and weights: one over the number of pairs of the vote's
    source point, scaled to a mean of 1 over the sources that vote (so that the vote floors
    keep their meaning).
    """
    c = cloud.coarse
    m = min(_SOURCES, len(c.points))
    cos_tol = math.cos(math.radians(max(st.normal_angle, 10.0)))
    us: list[FloatArray] = []
    ds: list[FloatArray] = []
    src: list[IntArray] = []
    feats = cloud.features / _feature_tolerance(cloud)  # a match: all within 1
    for lo in range(0, m, _CHUNK):
        hi = min(lo + _CHUNK, m)
        # the first descriptor on the whole block, the others on the pairs that pass it
        i, j = np.nonzero(np.abs(feats[lo:hi, None, 0] - feats[None, :, 0]) <= 1.0)
        i += lo
        ok = (np.abs(feats[i, 1:] - feats[j, 1:]) <= 1.0).all(axis=1)
        i, j = i[ok], j[ok]
        diff = c.points[i] - c.points[j]
        sep = np.sqrt((diff * diff).sum(axis=1))
        ok = sep >= _MIN_SEPARATION
        i, j, diff, sep = i[ok], j[ok], diff[ok], sep[ok]
        u = diff / sep[:, None]
        npi = c.normals[i]
        refl = npi - 2.0 * (npi * u).sum(axis=1, keepdims=True) * u
        dots = (refl * c.normals[j]).sum(axis=1)
        ok = (dots if st.oriented else np.abs(dots)) >= cos_tol
        u = u[ok]
        mid = 0.5 * (c.points[i[ok]] + c.points[j[ok]])
        us.append(u)
        ds.append(-(u * mid).sum(axis=1))
        src.append(i[ok])
    source = np.concatenate(src)
    per = np.bincount(source, minlength=m).astype(np.float64)
    w = (len(source) / max(int((per > 0).sum()), 1)) / np.maximum(per[source], 1.0)
    return np.concatenate(us), np.concatenate(ds), w


def vote_seeds(cloud: Cloud, st: Settings, count: int) -> tuple[FloatArray, FloatArray]:
    """Planes at the peaks of the pair votes: at most ``count`` plain, then ``count`` weighted.

    The plain votes favour planes many pairs agree on; the weighted ones (each source's votes
    weigh one over its number of pairs, :func:`_votes`) favour planes many sources agree on,
    which generic parts (smooth patches whose descriptors match everywhere) cannot outvote.
    Near-duplicates of the two lists are left to the screening.
    """
    u, d, w = _votes(cloud, st)
    if len(u) < 3:
        return np.zeros((0, 3)), np.zeros(0)
    pn, pd = _hough_peaks(u, d, np.ones(len(u)), count=count)
    wn, wd = _hough_peaks(u, d, w, count=count)
    return np.concatenate([pn, wn]), np.concatenate([pd, wd])


def _hough_peaks(
    u: FloatArray, d: FloatArray, w: FloatArray, count: int
) -> tuple[FloatArray, FloatArray]:
    """At most ``count`` planes at the peaks of the votes ``(u, d)`` of weights ``w``."""
    tree, lattice, nb = _lattice(_LATTICE, _SMOOTH_DEG)
    n_bins = round(2 * _OFFSET_RANGE / _BIN)
    both_u = np.concatenate([u, -u])
    both_d = np.concatenate([d, -d])
    both_w = np.concatenate([w, w])
    _, cell = tree.query(both_u)
    obin = np.floor((both_d + _OFFSET_RANGE) / _BIN).astype(np.int64)
    inside = (obin >= 0) & (obin < n_bins)
    counts = np.bincount(
        cell[inside] * n_bins + obin[inside],
        weights=both_w[inside],
        minlength=len(lattice) * n_bins,
    ).reshape(len(lattice), n_bins)
    smooth = _smooth(counts, nb)
    best = float(smooth.max())
    floor = max(_MIN_VOTES, _PEAK_FLOOR * best)
    cos_peak = math.cos(math.radians(_PEAK_DEG))
    cos_sup = math.cos(math.radians(_SUPPRESS_DEG))
    centres = -_OFFSET_RANGE + (np.arange(n_bins) + 0.5) * _BIN
    out_n: list[FloatArray] = []
    out_d: list[float] = []
    while len(out_n) < count:
        k = int(np.argmax(smooth))
        cell_k, bin_k = divmod(k, n_bins)
        if smooth[cell_k, bin_k] < floor:
            break
        n0, d0 = lattice[cell_k], float(centres[bin_k])
        dots = u @ n0
        sign = np.where(dots >= 0, 1.0, -1.0)
        near = (np.abs(dots) >= cos_peak) & (np.abs(sign * d - d0) <= _PEAK_OFFSET)
        if near.sum() >= 3:
            mean = (u[near] * sign[near, None]).sum(axis=0)
            n_hat = mean / np.linalg.norm(mean)
            out_n.append(n_hat)
            out_d.append(float(np.median(sign[near] * d[near])))
        # suppress the peak's neighbourhood, and its antipodal copy
        for s in (1.0, -1.0):
            close = (lattice @ (s * n0)) >= cos_sup
            rows = np.abs(centres - s * d0) <= _SUPPRESS_OFFSET
            smooth[np.ix_(close, rows)] = 0.0
    if not out_n:
        return np.zeros((0, 3)), np.zeros(0)
    return np.array(out_n), np.array(out_d)


def _smooth(counts: Any, nb: IntArray) -> FloatArray:
    """Counts summed over one offset bin either side and over each cell's lattice neighbours."""
    wide = np.zeros((len(counts) + 1, counts.shape[1]))  # the last row: the padding's zeros
    wide[:-1] = counts
    wide[:-1, 1:] += counts[:, :-1]
    wide[:-1, :-1] += counts[:, 1:]
    out: FloatArray = wide[nb].sum(axis=1)
    return out


def dihedral_slots(
    normals: FloatArray, offsets: FloatArray, st: Settings, max_order: int
) -> tuple[FloatArray, FloatArray]:
    """The empty slots of the k-fold groups the planes form (:func:`complete_dihedral`).

    Votes for the planes of a k-fold group are spread over k peaks, so one may be missed; the
    slots of each group's lattice are refined and scored with the rest (a wrong slot simply
    scores low). Two planes already form a group (their angle fits some lattice).
    """
    if len(normals) < 2:
        return np.zeros((0, 3)), np.zeros(0)
    found = Plane.from_unit(normals, offsets, validate=False)
    added = complete_dihedral(
        found,
        angle_tol_deg=1.0,
        distance_tol=max(st.nms_offset, 0.01),
        max_order=max_order,
        min_members=2,
    ).added
    return np.asarray(added.normal).reshape(-1, 3), np.asarray(added.offset).reshape(-1)
