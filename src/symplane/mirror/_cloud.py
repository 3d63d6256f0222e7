r"""The normalised working cloud of the mirror-plane and rotation-axis searches.

Every function here works in the normalised frame (centroid at the origin, principal-axes
bounding-box diagonal 1), so all lengths are fractions of the diagonal. :func:`prepare_cloud`
builds, once per call, everything the searches query: two nested random subsets of the points
(the *target* set, a KD-tree over it, and its prefix the *coarse* set with its own KD-tree),
normals (given or estimated), multiscale shape descriptors of the coarse points and the open
boundary of the observed surface.

**The open boundary.** A coarse point :math:`p` with normal :math:`n_p` is on the open boundary
of the observed surface when its 20 nearest coarse neighbours, projected on its tangent plane,
leave an empty sector of at least 150° around it (a point on an edge of the surface has its
neighbours on one side; an interior point with 20 neighbours leaves such a sector with a
probability under 0.1 %). At a crease the neighbours on the other face project into the sector,
so a crease is not a boundary. The outward direction :math:`o` bisects the empty sector.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from .._internal.types import BoolArray, FloatArray, IntArray
from ..errors import DegenerateInputError

__all__ = [
    "Cloud",
    "Far",
    "Level",
    "Settings",
    "boundary_marks",
    "estimate_normals",
    "normalise",
    "prepare_cloud",
    "sample_spacing",
]

# Neighbours of a local covariance (normals): enough for a stable 3x3 scatter; on thin parts
# the 6 nearest (see _planar_pca).
_K_NORMAL = 12
_K_THIN = 6
# The noise estimate: quadrics fitted to the 24 nearest neighbours of 500 points.
_K_NOISE = 24
_N_NOISE = 500
# Descriptor scales: neighbourhoods of 12, 24 and 48 coarse points (radii about 1 : 1.4 : 2).
_SCALES = (12, 24, 48)
# Off-surface scatter over this fraction of the patch size (its in-plane deviation) makes the
# small patches' normals unreliable (errors of tens of degrees); the wide patches then give
# the normals.
_NOISY = 0.15
# Boundary test (module docstring): 20 neighbours, an empty sector of at least 150°.
_K_EDGE = 20
_GAP = math.radians(150.0)
# Point searches at least this large run on all cores (``workers=-1``): below it, starting the
# threads costs more than it saves on a busy 2-core machine.
PARALLEL = 40_000


@dataclass(frozen=True)
class Settings:
    """The tuning of one run (lengths in diagonal units, angles in degrees)."""

    tolerance: float
    normal_angle: float
    oriented: bool
    partial: bool
    n_target: int
    n_coarse: int
    max_iter: int
    nms_angle: float
    nms_offset: float


@dataclass(frozen=True)
class Far:
    """What measures reflections far from every point of a level (shared by the levels).

    ``tree`` is the KD-tree over the coarse points (their spacing ``spacing``);
    ``edge_tree`` one over the coarse points on the open boundary (``edge_points``, with their
    outward directions ``edge_out``), or None when there are none; ``edge_reach`` is how far
    from a marked point a point shares its mark (twice the coarse spacing).
    """

    tree: Any
    spacing: float
    edge_tree: Any
    edge_points: FloatArray
    edge_out: FloatArray
    edge_reach: float


@dataclass(frozen=True)
class Level:
    """One resolution of the cloud: points, normals, KD-tree and spacing.

    ``spacing`` is the median nearest-neighbour distance; ``far`` measures the reflections far
    from every point and holds the open boundary.
    """

    points: FloatArray
    normals: FloatArray
    tree: Any
    spacing: float
    far: Far


@dataclass(frozen=True)
class Cloud:
    """The normalised points at two resolutions, with descriptors and the noise level.

    ``fine`` is the target set (at most ``n_target`` points), ``coarse`` its prefix of at most
    ``n_coarse`` points; ``features`` are the coarse points' descriptors; ``noise`` a robust
    estimate of the off-surface scatter (median normal-direction standard deviation of the local
    neighbourhoods); ``axes`` and ``spread`` the principal axes (columns) and variances
    (ascending) of all the points.
    """

    fine: Level
    coarse: Level
    features: FloatArray
    noise: float
    axes: FloatArray
    spread: FloatArray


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


def _query(tree: Any, x: FloatArray, k: int) -> tuple[FloatArray, IntArray]:
    workers = -1 if len(x) * k >= PARALLEL * 4 else 1  # threads change no result, only time
    dist, idx = tree.query(x, k=k, workers=workers)
    return np.asarray(dist).reshape(len(x), k), np.asarray(idx).reshape(len(x), k)


def _local_pca(points: FloatArray, idx: IntArray, source: FloatArray) -> tuple[Any, Any]:
    """Eigenvalues (ascending) and eigenvectors of the covariance of each point's neighbours."""
    nb = source[idx]
    nb = nb - nb.mean(axis=1, keepdims=True)
    cov = np.matmul(nb.transpose(0, 2, 1), nb) / idx.shape[1]
    evals, evecs = np.linalg.eigh(cov)
    return np.maximum(evals, 0.0), evecs


def _planar_pca(target: FloatArray, idx: IntArray) -> tuple[Any, Any]:
    """:func:`_local_pca` of the 6 and of the 12 nearest points; per point the flatter one.

    Flatter: the smaller share of the least eigenvalue. On a thin part, 12 neighbours reach the
    other side and their least principal direction lies in the surface; the 6 nearest stay on
    one side. Elsewhere the 12 give the steadier normal.
    """
    big = _local_pca(target, idx, target)
    if idx.shape[1] <= _K_THIN:
        return big
    small = _local_pca(target, idx[:, :_K_THIN], target)
    share_big = big[0][:, 0] / np.maximum(big[0].sum(axis=1), 1e-300)
    share_small = small[0][:, 0] / np.maximum(small[0].sum(axis=1), 1e-300)
    pick = share_small < share_big
    evals = np.where(pick[:, None], small[0], big[0])
    evecs = np.where(pick[:, None, None], small[1], big[1])
    return evals, evecs


def _descriptors(coarse: FloatArray, idx: IntArray) -> FloatArray:
    """Eigenvalue ratios of the neighbourhoods of 12, 24 and 48 points (nearest first)."""
    out = []
    for k in _SCALES:
        nb = coarse[idx[:, : min(k, idx.shape[1])]]
        nb = nb - nb.mean(axis=1, keepdims=True)
        evals = np.maximum(np.linalg.eigvalsh(np.matmul(nb.transpose(0, 2, 1), nb)), 0.0)
        total = np.maximum(evals.sum(axis=1), 1e-300)
        out += [evals[:, 0] / total, evals[:, 1] / total]
    return np.stack(out, axis=1)


def _boundary(
    pts: FloatArray, nrm: FloatArray, idx: IntArray, source: FloatArray
) -> tuple[BoolArray, FloatArray]:
    """The open-boundary marks and outward directions (module docstring) of ``pts``."""
    v = source[idx] - pts[:, None, :]  # (n, k, 3); the point itself gives a zero offset
    helper = np.where(np.abs(nrm[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(nrm, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(nrm, e1)
    x, y = (v * e1[:, None, :]).sum(-1), (v * e2[:, None, :]).sum(-1)
    used = x * x + y * y > 0
    unused = 4.0 * math.pi  # sorts after every azimuth (they are in [-pi, pi])
    ang = np.sort(np.where(used, np.arctan2(y, x), unused), axis=1)
    count = used.sum(axis=1)
    # gaps between consecutive azimuths, and the wrap-around gap from the last to the first
    gaps = np.where(ang[:, 1:] < unused, np.diff(ang, axis=1), -1.0)
    last = ang[np.arange(len(ang)), np.maximum(count - 1, 0)]
    wrap = ang[:, 0] + 2.0 * math.pi - last
    widest = gaps.max(axis=1, initial=-1.0)
    at = np.argmax(gaps, axis=1)
    start = np.where(wrap >= widest, last, ang[np.arange(len(ang)), at])
    size = np.maximum(wrap, widest)
    mark = (size >= _GAP) & (count >= 8)
    mid = start + 0.5 * size
    outward = np.cos(mid)[:, None] * e1 + np.sin(mid)[:, None] * e2
    return mark, np.where(mark[:, None], outward, 0.0)


def _quadric_rms(
    probe: FloatArray,
    source: FloatArray,
    tree: Any,
    probe_nrm: FloatArray | None = None,
    source_nrm: FloatArray | None = None,
) -> tuple[float, float]:
    """Median residual of quadrics fitted to the 24 nearest ``source`` points of each probe.

    Each neighbourhood is expressed in its principal frame (heights along the least principal
    direction) and a quadric height function is fitted by least squares; the root-mean-square
    residual, corrected for the six fitted coefficients, estimates the scatter. With oriented
    normals, only the neighbours facing the probe's way take part (the other wall of a thin
    part is not scatter). Also returns the median radius of the neighbourhoods.
    """
    k = min(_K_NOISE, len(source))
    _, idx = _query(tree, probe, k)
    w = np.ones(idx.shape)
    if probe_nrm is not None and source_nrm is not None:
        w = ((source_nrm[idx] * probe_nrm[:, None, :]).sum(-1) >= 0.5).astype(np.float64)
    nb = source[idx]
    count = np.maximum(w.sum(axis=1, keepdims=True), 1.0)
    nb = (nb - (nb * w[:, :, None]).sum(axis=1, keepdims=True) / count[:, :, None]) * w[:, :, None]
    _, vec = np.linalg.eigh(np.matmul(nb.transpose(0, 2, 1), nb))
    local = np.matmul(nb, vec)  # coordinates: height first
    z, u, v = local[:, :, 0], local[:, :, 1], local[:, :, 2]
    design = np.stack([u * u, u * v, v * v, u, v, w], axis=2)
    gram = np.matmul(design.transpose(0, 2, 1), design)
    rhs = np.matmul(design.transpose(0, 2, 1), z[:, :, None])[:, :, 0]
    scale = np.maximum(np.trace(gram, axis1=1, axis2=2), 1e-300)[:, None, None]
    coef = np.linalg.solve(gram + 1e-9 * scale * np.eye(6), rhs[:, :, None])[:, :, 0]
    resid = (z - np.matmul(design, coef[:, :, None])[:, :, 0]) * w
    dof = np.maximum(count[:, 0] - 6.0, 1.0)
    ok = count[:, 0] >= 12  # enough neighbours on the probe's side for a fit
    rms = np.sqrt((resid * resid).sum(axis=1) / dof)[ok]
    radius = np.sqrt((u * u + v * v).max(axis=1))
    return float(np.median(rms)) if len(rms) else 0.0, float(np.median(radius))


def _noise(target: FloatArray, tree: Any, normals: FloatArray | None) -> float:
    """The off-surface scatter: :func:`_quadric_rms` of the first 500 target points.

    The quadric absorbs the curvature, so a clean curved surface gives about zero (creases, a
    minority, do not move the median). A scatter comparable with the neighbourhoods' radius
    is underestimated (the quadric then fits part of it: by about 30 % at 1 % of the diagonal
    with 20,000 points), which only makes the tolerance stricter. ``normals``, when given (a
    mesh's, oriented), keep the two walls of a thin part apart.
    """
    if min(len(target), _K_NOISE) < 8:
        return 0.0
    m = min(_N_NOISE, len(target))
    probe_nrm = None if normals is None else normals[:m]
    rms, _ = _quadric_rms(target[:m], target, tree, probe_nrm=probe_nrm, source_nrm=normals)
    return rms


def estimate_normals(pts: FloatArray, tree: Any) -> FloatArray:
    """Unit normals of a whole cloud: the least principal direction of 16 neighbours."""
    k = min(_K_NORMAL, len(pts))
    _, idx = _query(tree, pts, k)
    _, evecs = _local_pca(pts, idx, pts)
    return np.ascontiguousarray(evecs[:, :, 0])


def boundary_marks(pts: FloatArray, nrm: FloatArray, tree: Any) -> tuple[BoolArray, FloatArray]:
    """The open-boundary marks and outward directions of a whole cloud (20 neighbours)."""
    k = min(_K_EDGE, len(pts))
    _, idx = _query(tree, pts, k)
    return _boundary(pts, nrm, idx, source=pts)


def sample_spacing(tree: Any, pts: FloatArray) -> float:
    """The median nearest-neighbour distance (of at most 2,000 of the points)."""
    if len(pts) < 2:
        return 0.0
    probe = pts[: min(len(pts), 2000)]
    dist, _ = tree.query(probe, k=2)
    return float(np.median(dist[:, -1]))


def prepare_cloud(
    x: FloatArray,
    normals: FloatArray | None,
    perm: IntArray,
    st: Settings,
    edges: tuple[FloatArray, FloatArray] | None = None,
) -> Cloud:
    """Subsample, estimate normals (unless given), descriptors and the open boundary.

    ``edges`` (points along the open edges of a mesh, with their outward directions, in the
    frame of ``x``) replace the open boundary found from the points: a mesh knows its own.

    ``perm`` is a random permutation of the points; its first ``n_target`` entries are the
    target set and the coarse set is its prefix, so the subsets are nested and depend on the
    number of points and the seed only.
    """
    order = perm[: st.n_target]
    target = x[order]
    n_t, n_c = len(target), min(st.n_coarse, len(target))
    coarse = target[:n_c]
    ctree = cKDTree(coarse)
    k_wide = min(_SCALES[-1], n_c)
    k_edge = min(_K_EDGE, n_c)
    _, cidx = _query(ctree, coarse, k_wide)  # the coarse points' neighbourhoods, nearest first
    tree = cKDTree(target)
    noise = _noise(target, tree, None if normals is None else normals[order])
    if normals is None:
        # Normals from the target points' own neighbourhoods (thin parts need small patches);
        # when noise dominates them, from coarse patches, and wide ones if it still does.
        evals, evecs = _planar_pca(target, _query(tree, target, min(_K_NORMAL, n_t))[1])
        for source, k in ((ctree, min(_K_NORMAL, n_c)), (ctree, k_wide)):
            spread_n = float(np.median(np.sqrt(evals[:, 0])))
            radius = float(np.median(np.sqrt(evals[:, 1] + evals[:, 2])))
            if spread_n <= _NOISY * radius:
                break
            evals, evecs = _local_pca(target, _query(source, target, k)[1], coarse)
        nrm = np.ascontiguousarray(evecs[:, :, 0])
    else:
        nrm = np.ascontiguousarray(normals[order])
    cnrm = nrm[:n_c]
    feats = _descriptors(coarse, cidx)
    if edges is None:
        cmark, cout = _boundary(coarse, cnrm, cidx[:, :k_edge], source=coarse)
        edge, edge_out = coarse[cmark], cout[cmark]
    else:
        edge, edge_out = edges
    h_c = sample_spacing(ctree, coarse)
    far = Far(ctree, h_c, cKDTree(edge) if len(edge) else None, edge, edge_out, 2.0 * h_c)
    fine = Level(target, nrm, tree, sample_spacing(tree, target), far)
    level = Level(coarse, cnrm, ctree, h_c, far)
    spread, axes = np.linalg.eigh(x.T @ x / len(x))
    return Cloud(fine, level, feats, noise, axes, spread)
