r"""Mirror planes of a mesh or a point cloud, with no correspondences given.

:func:`find_mirror_planes` finds the planes :math:`\Pi` for which the reflected shape
:math:`R_\Pi(S)` lies on the shape :math:`S`. It is assembled from the library's parts:

1. **Normalise.** Points are centred at their centroid and divided by the diagonal of their
   bounding box in the principal-axes frame, so every tolerance is a fraction of that diagonal
   and the result is equivariant under rotations, translations and uniform scaling.
2. **Vote.** Local shape descriptors (covariance eigenvalue ratios at two scales) are matched
   between a few hundred points and a coarse subsample; each matched, well separated pair
   :math:`(p, q)` whose normals are mirror-consistent votes for its bisector
   :math:`n = (p - q)/\lVert p - q\rVert`, :math:`d = -n\cdot(p + q)/2`. The votes are clustered
   with :func:`symplane.cluster_planes` (scale-normalised offsets); the cluster centres and the
   three principal-axis planes through the centroid are the seeds.
3. **Refine.** Symmetric ICP: reflect the points, take the nearest neighbour (a KD-tree), move
   it to the foot of the reflection on the neighbour's tangent plane, trim the pairs farther
   than a shrinking threshold or with disagreeing normals, refit with
   :func:`symplane.fit_reflection`, repeat to convergence. Every seed is refined on a small
   subset first; only those scoring near the best are refined on many points, all in
   lockstep (one KD-tree search per step for all planes).
4. **Score and select.** A plane's score is the fraction of points whose reflection lands on
   the surface within the tolerance with an agreeing normal; near-duplicates of a better plane
   are dropped (non-maximum suppression) and planes under ``min_score`` are discarded.

See the docs page "Mirror planes of shapes" for the details and the choice of the defaults.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Generic

import numpy as np

from ._internal.backend import ArrayT, is_torch, to_numpy64
from ._internal.checks import (
    as_generator,
    check_bool,
    check_finite,
    check_int,
    check_points,
    check_real,
    check_shape,
)
from ._internal.optional import require
from ._internal.types import FloatArray
from ._mirror_ops import (
    Cloud,
    Settings,
    candidate_planes,
    coarse_icp,
    normalise,
    prepare_cloud,
    refine_planes,
    score_planes,
    suppress,
)
from .cluster import complete_dihedral
from .errors import ArgumentTypeError, DegenerateInputError, ShapeError
from .plane import Plane

__all__ = ["MirrorPlanes", "find_mirror_planes", "sample_surface"]

# Working-set sizes. The target set bounds the cost of the KD-tree and of scoring (the score
# is a fraction, estimated well from tens of thousands of points); the coarse set gives the
# neighbourhoods of normals and descriptors; the candidate points are paired with the coarse
# set; the ICP seeds run on a small prefix before the survivors are refined on more points.
_N_TARGET = 30_000
_N_COARSE = 3_000
_N_CANDIDATES = 300
_N_SEED_WORK = 1_500
_N_FINAL_WORK = 15_000
# Points scored: the score is a fraction, so its standard error is at most 0.5/sqrt(count).
_N_SEED_SCORE = 3_000
_N_SCORE = 15_000
# Seeds refined per requested plane: later clusters are mostly votes of partial symmetries.
_SEEDS_PER_PLANE = 3
# The starting trim threshold of ICP from a seed: wide enough to pull in a seed a few degrees
# off, since the votes' centres are that coarse.
_START = 0.08
# Point-to-plane steps on the seeds' small working set: Gauss-Newton converges in about five
# from a coarse ICP result; a seed that needs more is not a symmetry and is scored as it is.
_SEED_ITER = 8
# The seeds' steps stop at this size: the fine refinement takes the plane on from there.
_SEED_CONVERGED = 1e-5
# The seeds refined on many points: those scoring (on the small set) at least this fraction of
# ``min_score`` ...
_SEED_FLOOR = 0.7
# ... and of ``min_relative_score`` times the best seed's score. The planes of a symmetry group
# score alike (within 2 % on the test shapes), partial symmetries lower (a teapot's vertical
# planes about 0.9 of its true plane, a box's diagonal planes 0.5 of its faces' planes); the
# margin covers the rough estimate's error (the seeds' planes are less accurate).
_SEED_RELATIVE = 0.9
# The refinement on many points drops a settled plane under this fraction of the bars: its
# fraction of kept pairs is its score on those points (std. error under 0.4 %), and once
# settled it moves by less than a tenth of the tolerance.
_FINE_MARGIN = 0.97


@dataclass(frozen=True, eq=False, slots=True)
class MirrorPlanes(Generic[ArrayT]):
    """Result of :func:`find_mirror_planes`.

    Attributes
    ----------
    planes : Plane
        The mirror planes, best first, canonical sign, in the input's frame and kind.
    score : ndarray or Tensor
        Fraction of the points whose reflection lands on the surface within ``tolerance``
        (with an agreeing normal), one per plane, decreasing.
    scale : float
        The bounding-box diagonal (principal-axes box) all relative tolerances refer to.
    tolerance : float
        The distance tolerance used for scoring, in input units (at least
        ``tolerance * scale``; wider when the surface is noisy).

    Shapes
    ------
    - ``planes``: ``(K,)``; ``score``: ``(K,)``

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> sphere = rng.normal(size=(4000, 3))
    >>> ellipsoid = sphere / np.linalg.norm(sphere, axis=1, keepdims=True) * [3.0, 2.0, 1.0]
    >>> res = find_mirror_planes(ellipsoid, rng=0)         # its three planes of symmetry
    >>> res.planes.shape, res.score.shape, bool(res.score.min() > 0.9)
    ((3,), (3,), True)
    """

    planes: Plane[ArrayT]
    score: ArrayT
    scale: float
    tolerance: float


def _is_scene(obj: Any) -> bool:
    return hasattr(obj, "geometry") and hasattr(obj, "graph") and not hasattr(obj, "faces")


def _is_mesh(obj: Any) -> bool:
    return (hasattr(obj, "vertices") and hasattr(obj, "faces")) or _is_scene(obj)


def _mesh_arrays(mesh: Any, func: str) -> tuple[FloatArray, Any]:
    """Vertices and faces of a trimesh mesh or scene (or any object with both attributes)."""
    if _is_scene(mesh):  # a trimesh.Scene: its geometry in the world frame, as one mesh
        mesh = mesh.to_mesh() if hasattr(mesh, "to_mesh") else mesh.dump(concatenate=True)
    if not (hasattr(mesh, "vertices") and hasattr(mesh, "faces")):
        raise ArgumentTypeError(
            f"{func}: `mesh` must be a mesh with `vertices` and `faces` (e.g. trimesh.Trimesh); "
            f"got {type(mesh).__name__}"
        )
    verts = to_numpy64(mesh.vertices)
    faces = np.asarray(mesh.faces)
    if verts.ndim != 2 or verts.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        raise ShapeError(
            f"{func}: `mesh` must have vertices (V, 3) and triangles (F, 3); got "
            f"{verts.shape} and {faces.shape}"
        )
    check_finite(verts, func, "mesh")
    if len(faces) == 0 or not np.issubdtype(faces.dtype, np.integer):
        raise DegenerateInputError(f"{func}: `mesh` has no triangles (integer faces (F, 3))")
    if faces.min() < 0 or faces.max() >= len(verts):
        raise ShapeError(f"{func}: `mesh` has faces indexing beyond its {len(verts)} vertices")
    return verts, faces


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
    verts, faces = _mesh_arrays(mesh, func)
    tri = verts[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(cross, axis=1)
    total = float(area2.sum())
    if not total > 0:
        raise DegenerateInputError(f"{func}: `mesh` has zero surface area")
    face = np.minimum(np.searchsorted(np.cumsum(area2) / total, gen.random(count)), len(tri) - 1)
    r1, r2 = gen.random(count), gen.random(count)
    flip = r1 + r2 > 1.0  # fold the unit square onto the triangle: uniform barycentrics
    r1, r2 = np.where(flip, 1.0 - r1, r1), np.where(flip, 1.0 - r2, r2)
    t = tri[face]
    pts = t[:, 0] + r1[:, None] * (t[:, 1] - t[:, 0]) + r2[:, None] * (t[:, 2] - t[:, 0])
    normals = cross[face] / np.maximum(area2[face], 1e-300)[:, None]
    return pts, normals


def _settings(opts: dict[str, Any], func: str) -> Settings:
    """Check every option (before any work) and build the run's settings."""
    max_iter = check_int(opts["max_iter"], func, "max_iter", low=1)
    return Settings(
        tolerance=check_real(opts["tolerance"], func, "tolerance", low=0.0, low_open=True),
        normal_angle=check_real(
            opts["normal_angle_deg"], func, "normal_angle_deg", low=0.0, high=90.0, low_open=True
        ),
        oriented=check_bool(opts["oriented"], func, "oriented"),
        n_target=check_int(opts["max_points"], func, "max_points", low=100),
        n_coarse=_N_COARSE,
        n_candidates=_N_CANDIDATES,
        n_work=_N_FINAL_WORK,
        max_iter=max_iter,
        nms_angle=check_real(
            opts["nms_angle_deg"], func, "nms_angle_deg", low=0.0, high=90.0, low_open=True
        ),
        nms_offset=check_real(opts["nms_offset"], func, "nms_offset", low=0.0, low_open=True),
    )


def _inputs(points: Any, normals: Any, samples: int, rng: Any, func: str) -> tuple[Any, ...]:
    """Host float64 points and normals (meshes sampled), and the input for the result's kind."""
    if _is_mesh(points):
        if normals is not None:
            raise ArgumentTypeError(f"{func}: `normals` must be None for a mesh (they are its own)")
        pts, nrm = sample_surface(points, samples, rng)
        return pts, nrm, pts
    arr = check_points(points, func, "points", None)
    check_shape(arr, func, "points", "(N, 3)", trailing=(None, 3))
    if arr.ndim != 2:
        raise ShapeError(f"{func}: `points` must have shape (N, 3); got {tuple(arr.shape)}")
    check_finite(arr, func, "points")
    pts = to_numpy64(arr)
    if normals is None:
        return pts, None, arr
    nrm = to_numpy64(check_points(normals, func, "normals", None))
    if nrm.shape != pts.shape:
        raise ShapeError(
            f"{func}: `normals` must have the shape of `points` {pts.shape}; got {nrm.shape}"
        )
    check_finite(nrm, func, "normals")
    nrm = nrm / np.maximum(np.abs(nrm).max(axis=1, keepdims=True), 1e-300)  # no overflow
    norm = np.linalg.norm(nrm, axis=1)
    if not bool((norm > 0).all()):
        raise DegenerateInputError(f"{func}: `normals` has {int((norm <= 0).sum())} zero rows")
    return pts, nrm / norm[:, None], arr


def _seeds(cloud: Cloud, max_planes: int, st: Settings) -> list[tuple[FloatArray, float]]:
    """The centres of the bisector votes, then the principal-axis planes through the centroid."""
    voted = candidate_planes(cloud, st)[: _SEEDS_PER_PLANE * max_planes]
    x = cloud.target - cloud.target.mean(axis=0)
    _, axes = np.linalg.eigh(x.T @ x)
    centre = cloud.target.mean(axis=0)
    principal = [(axes[:, k].copy(), float(-axes[:, k] @ centre)) for k in range(3)]
    return voted + principal


def _rough(
    cloud: Cloud, starts: list[tuple[FloatArray, float]], st: Settings, icp: bool
) -> list[Any]:
    """The seeds' stage: (coarse ICP and) a few point-to-plane steps on the small prefix."""
    n_seed = min(_N_SEED_WORK, len(cloud.target))
    if icp:
        found = [coarse_icp(cloud, n, d, n_seed, st, _START) for n, d in starts]
        starts = [p for p in found if p is not None]
    iters = min(_SEED_ITER, st.max_iter)
    got, _, _ = refine_planes(cloud, starts, n_seed, st, iters, _SEED_CONVERGED)
    return [p for p in got if p is not None]


def _survivors(
    planes: list[Any], rough: FloatArray, st: Settings, bars: tuple[float, float], limit: int
) -> tuple[list[Any], FloatArray]:
    """The planes worth refining on many points (distinct, close enough to the best), scores."""
    bar = max(_SEED_FLOOR * bars[0], _SEED_RELATIVE * bars[1] * float(rough.max(initial=0.0)))
    keep = [k for k in suppress(planes, rough, st) if rough[k] >= bar][:limit]
    return [planes[k] for k in keep], rough[keep]


def _search(
    cloud: Cloud, st: Settings, max_planes: int, bars: tuple[float, float]
) -> tuple[list[Any], FloatArray]:
    """Seeds -> rough ICP -> completion -> selection -> fine ICP -> score -> NMS (best first).

    ``bars`` are ``min_score`` and ``min_relative_score``: the seeds far below them on the
    rough score are not refined on many points.
    """
    coarse = _rough(cloud, _seeds(cloud, max_planes, st), st, icp=True)
    n_rough = min(_N_SEED_SCORE, len(cloud.target))
    rough = score_planes(cloud, coarse, st, n_rough)
    coarse, rough = _survivors(coarse, rough, st, bars, 2 * max_planes)
    slots = _rough(cloud, _completed(coarse, st), st, icp=False)
    if slots:
        rough = np.concatenate([rough, score_planes(cloud, slots, st, n_rough)])
        coarse, rough = _survivors(coarse + slots, rough, st, bars, 3 * max_planes)
    if not coarse:
        return [], np.zeros(0)
    count = min(st.n_work, len(cloud.target))
    # The planes far below the bars on many points are dropped as soon as they settle.
    margin = (_FINE_MARGIN * bars[0], _FINE_MARGIN * bars[1])
    got, _, kept = refine_planes(cloud, coarse, count, st, st.max_iter, bars=margin)
    # A plane the many points determine no better is scored as it was.
    fine = [c if p is None else p for c, p, ok in zip(coarse, got, kept, strict=True) if ok]
    scores = score_planes(cloud, fine, st, min(_N_SCORE, len(cloud.target)))
    order = suppress(fine, scores, st)
    return [fine[k] for k in order], scores[order]


def _completed(planes: list[Any], st: Settings) -> list[tuple[FloatArray, float]]:
    """The missing planes of the k-fold groups the planes form (to be refined and scored).

    Votes for the planes of a k-fold group are spread over k clusters, so one may be missed;
    :func:`symplane.complete_dihedral` proposes the empty slots of each group's lattice, which
    are refined like the seeds and scored with the rest (a wrong slot simply scores low).
    """
    if len(planes) < 3:
        return []
    found = Plane.from_unit(np.array([n for n, _ in planes]), np.array([d for _, d in planes]))
    added = complete_dihedral(found, angle_tol_deg=1.0, distance_tol=st.nms_offset).added
    normals, offsets = np.asarray(added.normal).reshape(-1, 3), np.asarray(added.offset)
    return [(n, float(d)) for n, d in zip(normals, offsets.reshape(-1), strict=True)]


def find_mirror_planes(
    points: Any,
    normals: Any = None,
    *,
    max_planes: int = 8,
    min_score: float = 0.58,
    min_relative_score: float = 0.95,
    tolerance: float = 0.01,
    normal_angle_deg: float = 20.0,
    oriented: bool = False,
    samples: int = 20_000,
    max_points: int = _N_TARGET,
    max_iter: int = 30,
    nms_angle_deg: float = 2.0,
    nms_offset: float = 0.01,
    rng: int | np.random.Generator | None = None,
) -> MirrorPlanes[Any]:
    r"""The mirror planes of a point cloud or mesh, best first, with no correspondences given.

    Candidate planes are voted by pairs of points with matching local descriptors, clustered
    with :func:`symplane.cluster_planes`, refined by symmetric ICP with
    :func:`symplane.fit_reflection`, scored and de-duplicated (method in :mod:`symplane.mirror`).
    A plane's score is the fraction of points :math:`p` whose reflection :math:`R(p)` lies
    within the tolerance of the surface (the tangent plane of the nearest point :math:`q`) and
    whose reflected normal agrees with :math:`q`'s to within ``normal_angle_deg`` (up to sign
    unless ``oriented``). Normals are estimated from the neighbourhoods when not given. All
    lengths are relative to the bounding-box diagonal (the box of the principal axes), so the
    result transforms with the input under any similarity.

    Parameters
    ----------
    points : array_like or Tensor or trimesh.Trimesh
        Points ``(N, 3)``, or a mesh (sampled by area: ``samples`` points with face normals).
    normals : array_like or Tensor, optional
        One normal per point (any length; unoriented unless ``oriented``).
    max_planes : int
        Most planes returned, ``>= 1``.
    min_score : float
        Least score of a returned plane, in ``[0, 1]``. The default rejects the best plane of a
        generic asymmetric shape (the Stanford bunny's scores about 0.5) and keeps the plane of
        a symmetric shape with 30 % of its surface cropped away and 1 % noise (0.64 or more).
    min_relative_score : float
        Least score relative to the best plane's, in ``[0, 1]``: planes of partial symmetries
        (the vertical planes of a teapot's body of revolution, which miss its spout and handle,
        score about 0.9 of its true plane) are dropped, while the planes of one symmetry group
        score alike.
    tolerance : float
        Distance tolerance relative to the diagonal, ``> 0``; widened to 2.5 times the
        estimated surface noise (times :math:`\sqrt 2`) when that is larger.
    normal_angle_deg : float
        Largest angle between a reflected normal and its match, in ``(0, 90]``.
    oriented : bool
        The normals are oriented (outward): the reflected normal must agree in sign too.
    samples : int
        Points sampled on a mesh, ``>= 1``.
    max_points : int
        Points used at most (a random subset of larger clouds), ``>= 100``.
    max_iter : int
        ICP iterations per plane at most, ``>= 1``.
    nms_angle_deg, nms_offset : float
        Planes within this angle (degrees, ``(0, 90]``) and offset (relative to the diagonal)
        of a better one are dropped.
    rng : int or numpy.random.Generator, optional
        Seed or generator of the subsampling (default 0). Same input and seed, same result.

    Returns
    -------
    MirrorPlanes
        ``.planes`` (numpy or torch as ``points``, its dtype and device; float64 for a mesh),
        ``.score``, ``.scale`` and ``.tolerance``.

    Raises
    ------
    ShapeError
        If ``points`` is not ``(N, 3)`` or ``normals`` does not match it.
    DegenerateInputError
        With fewer than 8 points, coincident points, or zero normals.
    NonFiniteInputError
        On NaN or infinite points or normals.
    InvalidArgumentError
        If an option is out of range (:class:`ArgumentTypeError` if of the wrong type).

    Shapes
    ------
    - ``points``, ``normals``: ``(N, 3)``
    - ``.planes``: ``(K,)``; ``.score``: ``(K,)``, ``K <= max_planes``

    Examples
    --------
    >>> import trimesh
    >>> box = trimesh.creation.box(extents=(1.0, 2.0, 3.0))     # three mirror planes
    >>> _ = box.apply_translation([2.0, 0.0, 0.0])              # x = 2, y = 0, z = 0
    >>> res = find_mirror_planes(box, rng=0)
    >>> res.planes.normal.round(4) + 0.0, res.planes.offset.round(4) + 0.0
    (array([[0., 1., 0.],
           [0., 0., 1.],
           [1., 0., 0.]]), array([ 0.,  0., -2.]))
    """
    func = "find_mirror_planes"
    opts = dict(locals())
    k_max = check_int(max_planes, func, "max_planes", low=1)
    floor = check_real(min_score, func, "min_score", low=0.0, high=1.0)
    rel = check_real(min_relative_score, func, "min_relative_score", low=0.0, high=1.0)
    st = _settings(opts, func)
    n_samples = check_int(samples, func, "samples", low=1)
    gen = as_generator(0 if rng is None else rng, func)
    pts, nrm, like = _inputs(points, normals, n_samples, gen, func)
    if len(pts) < 8:
        raise DegenerateInputError(f"{func}: `points` needs at least 8 points; got {len(pts)}")
    x, center, diag = normalise(pts, func)
    perm = gen.permutation(len(x))
    cloud, _ = prepare_cloud(x, nrm, perm, st)
    found, scores = _search(cloud, st, k_max, (floor, rel))
    ok = scores >= max(floor, rel * float(scores.max(initial=0.0)))
    found = [p for p, good in zip(found, ok, strict=True) if good][:k_max]
    scores = scores[ok][:k_max]
    tol = max(st.tolerance, 2.5 * math.sqrt(2.0) * cloud.noise) * diag
    normal = np.array([n for n, _ in found]).reshape(-1, 3)
    offset = np.array([d * diag - n @ center for n, d in found]).reshape(-1)
    planes = Plane.from_unit(normal, offset, validate=False).canonical()
    return _result(planes, scores, diag, tol, like)


def _result(
    planes: Plane[Any], scores: FloatArray, diag: float, tol: float, like: Any
) -> MirrorPlanes[Any]:
    """The result on the backend, dtype and device of ``like``."""
    if is_torch(like):
        torch = require("torch", "find_mirror_planes")
        dtype = like.dtype if like.is_floating_point() else torch.float64
        score = torch.as_tensor(scores, dtype=dtype, device=like.device)
        return MirrorPlanes(planes.as_torch(like.device, dtype), score, diag, tol)
    dtype = like.dtype if np.issubdtype(like.dtype, np.floating) else np.float64
    return MirrorPlanes(planes.to(dtype=dtype), scores.astype(dtype), diag, tol)
