r"""``mirror_error``: the symmetry-distance error (PRS-Net) and inlier fraction of given planes.

For surface samples :math:`s_1, \dots, s_M` with normals :math:`n_i` and a plane with
reflection :math:`R`, let :math:`\delta_i` be the distance of :math:`R(s_i)` to the surface
:math:`S` and :math:`D` the scale (by default the diagonal of the axis-aligned bounding box):

.. math::

    \mathrm{SDE} = \frac{1}{M} \sum_i \frac{\delta_i^2}{D^2}, \qquad
    \mathrm{inliers} = \frac{1}{M}\,\#\{i : \delta_i \le \tau D,\;
    |R_0(n_i)\cdot n_{q_i}| \ge \cos\alpha\}

with :math:`q_i` the closest point of :math:`S` to :math:`R(s_i)`, :math:`R_0` the linear part of
the reflection, :math:`\tau` the tolerance and :math:`\alpha` the normal angle. For a mesh
:math:`S` is its surface: the samples are drawn uniformly by area and :math:`\delta_i` is the
exact distance to the nearest triangle (:class:`~symplane.mirror._surface.MeshSurface`). For a
point cloud the samples are a random subset of the points and the surface near a point
:math:`q` is its tangent plane (normal :math:`n_q`) within three sample spacings :math:`h` (the
median nearest-neighbour distance): with :math:`r = n_q\cdot(R(s_i) - q)` and :math:`a` the
rest of :math:`\lVert R(s_i) - q\rVert`, :math:`\delta_i` is the least
:math:`\sqrt{r^2 + \max(a - 3h, 0)^2}` over the 4 nearest points :math:`q` (so the spacing of
the samples adds almost no error, and at a crease the points of the right face count), and
:math:`q_i` is the point that gives it. With ``partial``,
the samples whose reflection lands beyond the open boundary of the surface
(:math:`\delta_i > \tau D`, the closest point on an open edge of the mesh, or a boundary point
of the cloud, and :math:`R(s_i)` beyond it) are left out of both means; ``observed`` is the
fraction kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from .._internal.checks import as_generator, check_bool, check_int, check_real
from .._internal.types import BoolArray, FloatArray
from ..errors import DegenerateInputError, NonFiniteInputError
from ..plane._sets import plane_set, readonly
from ._cloud import boundary_marks, estimate_normals, sample_spacing
from ._inputs import read_inputs
from ._surface import MeshSurface, sample_triangles

__all__ = ["MirrorError", "mirror_error"]

# The nearest points of a cloud whose tangent planes a reflected sample is measured against,
# and how far along them (in sample spacings) a tangent plane stands for the surface: a point
# of the surface is farther than 3 spacings from every sample with a probability of 2^-9.
_NEIGHBOURS = 4
_ALONG = 3.0


@dataclass(frozen=True, eq=False, slots=True)
class MirrorError:
    """Result of :func:`mirror_error`.

    Attributes
    ----------
    sde : ndarray
        The symmetry-distance error of each plane: the mean squared distance of the reflected
        samples to the surface divided by ``scale**2``.
    inlier_fraction : ndarray
        Fraction of the samples whose reflection is within ``tolerance`` of the surface with an
        agreeing normal.
    observed : ndarray
        Fraction of the samples counted (1 unless ``partial``).
    scale : float
        The length the distances are divided by (the bounding-box diagonal by default).
    tolerance : float
        The distance tolerance of the inliers, in input units.
    samples : int
        Number of samples.

    Shapes
    ------
    - ``sde``, ``inlier_fraction``, ``observed``: ``(K,)``

    Examples
    --------
    >>> import trimesh
    >>> from symplane import Plane
    >>> box = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    >>> err = mirror_error(box, Plane([[1.0, 0, 0], [1.0, 1.0, 0]], 0.0), rng=0)
    >>> bool(err.sde[0] < 1e-12), bool(err.sde[1] > 1e-3), float(err.inlier_fraction[0])
    (True, True, 1.0)
    """

    sde: FloatArray
    inlier_fraction: FloatArray
    observed: FloatArray
    scale: float
    tolerance: float
    samples: int


def _reflect(x: FloatArray, n: FloatArray, d: float) -> FloatArray:
    out: FloatArray = x - 2.0 * (x @ n + d)[:, None] * n
    return out


def mirror_error(
    points_or_mesh: Any,
    planes: Any,
    *,
    normals: Any = None,
    samples: int = 1000,
    tolerance: float = 0.01,
    normal_angle_deg: float = 20.0,
    oriented: bool = False,
    partial: bool = False,
    scale: float | None = None,
    rng: int | np.random.Generator | None = None,
) -> MirrorError:
    r"""The symmetry-distance error (SDE) and inlier fraction of mirror planes of a shape.

    The SDE is PRS-Net's measure (Gao et al., TVCG 2020): the mean squared distance of
    reflected surface samples to the surface, in units of the bounding-box diagonal (exact
    definitions in :mod:`symplane.mirror` and on the docs page, "Scoring given planes"). The
    inlier fraction is the library's score of a plane: the fraction of reflected samples that
    land on the surface within the tolerance with an agreeing normal. Rank your own planes by
    either, against the same numbers :func:`find_mirror_planes` reports.

    Parameters
    ----------
    points_or_mesh : array_like or trimesh.Trimesh
        A point cloud ``(N, 3)`` or a mesh (``vertices``, ``faces``; a trimesh scene is
        concatenated).
    planes : Plane or array_like
        The planes, ``(K,)`` (or one), or equations ``(K, 4)``.
    normals : array_like, optional
        One normal per point of a cloud (estimated from 16 neighbours when not given; must be
        None for a mesh).
    samples : int
        Samples drawn on a mesh by area, or points drawn from a cloud (all of them when it has
        fewer), ``>= 1``. PRS-Net uses 1,000.
    tolerance : float
        Distance of an inlier, relative to ``scale``, ``> 0``.
    normal_angle_deg : float
        Largest angle between a reflected normal and the surface's, in ``(0, 90]``.
    oriented : bool
        The normals are oriented: an inlier's must agree in sign too.
    partial : bool
        Leave out the samples whose reflection lands beyond the open boundary of the surface
        (an incomplete shape; see the module docstring).
    scale : float, optional
        The length distances are measured in, ``> 0`` (default: the diagonal of the
        axis-aligned bounding box of the mesh's used vertices or of the points).
    rng : int or numpy.random.Generator, optional
        Seed or generator of the samples (default 0).

    Returns
    -------
    MirrorError
        ``.sde``, ``.inlier_fraction`` and ``.observed`` per plane (float64 numpy), with the
        ``scale``, ``tolerance`` and number of samples used.

    Raises
    ------
    ShapeError
        If the points are not ``(N, 3)`` or ``planes`` has a wrong shape.
    DegenerateInputError
        If the shape has no extent (or no area) or a plane has a zero normal.
    NonFiniteInputError
        On NaN or infinite points, normals or planes.
    InvalidArgumentError
        If an option is out of range (:class:`ArgumentTypeError` if of the wrong type).

    Shapes
    ------
    - ``points_or_mesh``: ``(N, 3)`` points or a mesh; ``planes``: ``(K,)``
    - ``.sde``, ``.inlier_fraction``, ``.observed``: ``(K,)``

    Examples
    --------
    >>> import trimesh
    >>> from symplane import Plane
    >>> box = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    >>> err = mirror_error(box, Plane([[1.0, 0, 0], [1.0, 1.0, 0]], 0.0), rng=0)
    >>> err.sde.round(6), err.inlier_fraction.round(3)     # a plane of the box, and not
    (array([0.      , 0.008573]), array([1.   , 0.109]))
    """
    func = "mirror_error"
    count = check_int(samples, func, "samples", low=1)
    tol = check_real(tolerance, func, "tolerance", low=0.0, low_open=True)
    angle = check_real(
        normal_angle_deg, func, "normal_angle_deg", low=0.0, high=90.0, low_open=True
    )
    signed = check_bool(oriented, func, "oriented")
    part = check_bool(partial, func, "partial")
    unit = None if scale is None else check_real(scale, func, "scale", low=0.0, low_open=True)
    gen = as_generator(0 if rng is None else rng, func)
    pn, pd = plane_set(planes, func, "planes", need_offset=True)
    inp = read_inputs(points_or_mesh, normals, None, gen=gen, func=func, name="points_or_mesh")
    cos_tol = math.cos(math.radians(angle))
    # Work in units of the box's diagonal, about its middle: no overflow for huge inputs.
    raw = inp.mesh[0][np.unique(inp.mesh[1])] if inp.mesh is not None else inp.points
    centre, box = _frame(raw, func)
    size = box if unit is None else unit
    ratio = size / box  # the scale in working units
    od = (pd + pn @ centre) / box  # the planes' offsets in the working frame
    tol = tol * ratio
    if inp.mesh is not None:
        verts, faces = inp.mesh
        surface = MeshSurface((verts - centre) / box, faces)
        if not len(surface.tri):
            raise DegenerateInputError(f"{func}: `points_or_mesh` has zero surface area")
        src, src_n, _ = sample_triangles(surface.tri, count, gen, func=func, name="points_or_mesh")
        results = [
            _mesh_plane(
                surface,
                src,
                src_n,
                n=n,
                d=float(d),
                tol=tol,
                cos_tol=cos_tol,
                signed=signed,
                partial=part,
            )
            for n, d in zip(pn, od, strict=True)
        ]
    else:
        pts = (inp.points - centre) / box
        tree = cKDTree(pts)
        nrm = inp.normals if inp.normals is not None else estimate_normals(pts, tree)
        pick = np.sort(gen.permutation(len(pts))[: min(count, len(pts))])
        marks = boundary_marks(pts, nrm, tree) if part else None
        gap = sample_spacing(tree, pts)
        results = [
            _cloud_plane(
                pts,
                nrm,
                tree,
                pick=pick,
                n=n,
                d=float(d),
                tol=tol,
                cos_tol=cos_tol,
                signed=signed,
                marks=marks,
                spacing=gap,
            )
            for n, d in zip(pn, od, strict=True)
        ]
        count = len(pick)
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        sq = np.array([r[0] for r in results]).reshape(-1) / ratio / ratio
    if not np.isfinite(sq).all():
        raise NonFiniteInputError(
            f"{func}: the SDE overflows float64: `scale` ({size:g}) is too small for the "
            f"extent of `points_or_mesh` ({box:g})"
        )
    frac = np.array([r[1] for r in results]).reshape(-1)
    seen = np.array([r[2] for r in results]).reshape(-1)
    return MirrorError(readonly(sq), readonly(frac), readonly(seen), size, tol * box, count)


def _frame(points: FloatArray, func: str) -> tuple[FloatArray, float]:
    """The middle of the axis-aligned bounding box and its diagonal."""
    top = float(np.abs(points).max(initial=0.0))
    unit = 2.0 ** -math.frexp(top)[1] if top > 0 else 1.0  # exact: a power of two
    lo, hi = points.min(axis=0) * unit, points.max(axis=0) * unit
    centre = 0.5 * (lo + hi) / unit
    size = float(math.hypot(*(hi - lo))) / unit
    if not size > 0 or not math.isfinite(size):
        raise DegenerateInputError(
            f"{func}: `points_or_mesh` must span some extent; all {len(points)} points coincide"
        )
    return centre, size


def _summary(
    dist: FloatArray, inlier: BoolArray, beyond: BoolArray | None, tol: float
) -> tuple[float, float, float]:
    """Mean squared distance, inlier fraction and observed fraction of one plane's samples."""
    seen = np.ones(len(dist), dtype=bool)
    if beyond is not None:
        seen = ~((dist > tol) & beyond)
        if not seen.any():  # nothing observable: every sample counts
            seen[:] = True
    k = int(seen.sum())
    return (
        float((dist[seen] ** 2).sum()) / k,
        float((inlier & seen).sum()) / k,
        k / len(dist),
    )


def _agree(a: FloatArray, b: FloatArray, cos_tol: float, signed: bool) -> BoolArray:
    dots = (a * b).sum(axis=1)
    return np.asarray((dots if signed else np.abs(dots)) >= cos_tol)


def _mesh_plane(
    surface: MeshSurface,
    src: FloatArray,
    src_n: FloatArray,
    n: FloatArray,
    d: float,
    tol: float,
    cos_tol: float,
    signed: bool,
    partial: bool,
) -> tuple[float, float, float]:
    x = _reflect(src, n, d)
    rn = src_n - 2.0 * (src_n @ n)[:, None] * n
    dist, point, tri, region = surface.nearest(x)
    inlier = (dist <= tol) & _agree(rn, surface.normals[tri], cos_tol, signed=signed)
    beyond = surface.beyond_boundary(x, point, tri, region) if partial else None
    return _summary(dist, inlier, beyond, tol=tol)


def _cloud_plane(
    pts: FloatArray,
    nrm: FloatArray,
    tree: Any,
    pick: Any,
    n: FloatArray,
    d: float,
    tol: float,
    cos_tol: float,
    signed: bool,
    marks: tuple[BoolArray, FloatArray] | None,
    spacing: float,
) -> tuple[float, float, float]:
    src, src_n = pts[pick], nrm[pick]
    x = _reflect(src, n, d)
    rn = src_n - 2.0 * (src_n @ n)[:, None] * n
    k = min(_NEIGHBOURS, len(pts))
    near, idx = tree.query(x, k=k)
    near, idx = np.asarray(near).reshape(len(x), k), np.asarray(idx).reshape(len(x), k)
    off = x[:, None, :] - pts[idx]
    resid = (off * nrm[idx]).sum(axis=2)
    along = np.sqrt(np.maximum(near * near - resid * resid, 0.0))
    every = np.sqrt(resid * resid + np.maximum(along - _ALONG * spacing, 0.0) ** 2)
    pick = np.argmin(every, axis=1)
    rows = np.arange(len(x))
    dist, j = every[rows, pick], idx[rows, pick]
    inlier = (dist <= tol) & _agree(rn, nrm[j], cos_tol, signed=signed)
    beyond = None
    if marks is not None:
        mark, out = marks
        beyond = mark[j] & (((x - pts[j]) * out[j]).sum(axis=1) > 0.0)
    return _summary(dist, inlier, beyond, tol=tol)
