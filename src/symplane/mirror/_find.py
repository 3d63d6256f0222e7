"""``find_mirror_planes`` and its result: checks, the search, the result in the input's frame."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Generic

import numpy as np

from .._internal.backend import ArrayT, is_torch
from .._internal.checks import as_generator, check_bool, check_int, check_real
from .._internal.optional import require
from .._internal.types import FloatArray
from ..errors import DegenerateInputError
from ..plane import Plane
from ._cloud import Cloud, Settings, normalise, prepare_cloud
from ._inputs import Inputs, read_inputs
from ._rotation import RotationSymmetry, to_input_frame
from ._search import Found, Rule, search_planes, working_tolerance
from ._surface import open_edge_samples

__all__ = ["MirrorPlanes", "find_mirror_planes", "prepare", "settings"]

# The coarse set: normals, descriptors, votes, screening and coarse ICP (a few thousand points).
N_COARSE = 2_000
# Points along a mesh's open edges at most this far apart (diagonal units).
_EDGE_STEP = 0.005


@dataclass(frozen=True, eq=False, slots=True)
class MirrorPlanes(Generic[ArrayT]):
    """Result of :func:`find_mirror_planes`.

    Attributes
    ----------
    planes : Plane
        The mirror planes, best first, canonical sign, in the input's frame and kind.
    score : ndarray or Tensor
        Fraction of the points whose reflection lands on the surface within ``tolerance``
        (with an agreeing normal), among the points whose reflection is observable, one per
        plane, decreasing.
    scale : float
        The bounding-box diagonal (principal-axes box) all relative tolerances refer to.
    tolerance : float
        The distance tolerance used for scoring, in input units (at least
        ``tolerance * scale``; wider when the surface is noisy).
    sde : ndarray or Tensor
        Symmetry-distance error of each plane on the points used: the mean squared distance of
        the reflected points to the surface, in units of ``scale`` (so dimensionless), over the
        observable points (see the docs page; :func:`mirror_error` computes PRS-Net's SDE).
    coverage : ndarray or Tensor
        Fraction of the points whose reflection is observable (1 for a complete shape).
    axes : RotationSymmetry
        The rotation axes the planes imply: a line shared by planes at multiples of
        :math:`180°/k` is a ``k``-fold axis; order 0 marks a surface of revolution (every plane
        through the axis is a mirror plane; two of them are returned).

    Shapes
    ------
    - ``planes``, ``score``, ``sde``, ``coverage``: ``(K,)``; ``axes``: ``(A,)`` axes

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> sphere = rng.normal(size=(4000, 3))
    >>> ellipsoid = sphere / np.linalg.norm(sphere, axis=1, keepdims=True) * [3.0, 2.0, 1.0]
    >>> res = find_mirror_planes(ellipsoid, rng=0)         # its three planes of symmetry
    >>> res.planes.shape, res.score.shape, bool(res.score.min() > 0.9)
    ((3,), (3,), True)
    >>> res.axes.orders, res.revolution                    # three 2-fold axes
    (array([2, 2, 2]), False)
    """

    planes: Plane[ArrayT]
    score: ArrayT
    scale: float
    tolerance: float
    sde: ArrayT
    coverage: ArrayT
    axes: RotationSymmetry

    @property
    def revolution(self) -> bool:
        """Whether the shape is a surface of revolution (an axis of order 0 in ``axes``)."""
        return bool((self.axes.orders == 0).any())


def settings(opts: dict[str, Any], func: str) -> Settings:
    """Check the common options (before any work) and build the run's settings."""
    return Settings(
        tolerance=check_real(
            opts["tolerance"], func, "tolerance", low=0.0, high=1.0, low_open=True
        ),  # a fraction of the diagonal: more than 1 is no tolerance (and overflows)
        normal_angle=check_real(
            opts["normal_angle_deg"], func, "normal_angle_deg", low=0.0, high=90.0, low_open=True
        ),
        oriented=check_bool(opts["oriented"], func, "oriented"),
        partial=check_bool(opts["partial"], func, "partial"),
        n_target=check_int(opts["max_points"], func, "max_points", low=100),
        n_coarse=N_COARSE,
        max_iter=check_int(opts["max_iter"], func, "max_iter", low=1),
        nms_angle=check_real(
            opts["nms_angle_deg"], func, "nms_angle_deg", low=0.0, high=90.0, low_open=True
        ),
        nms_offset=check_real(opts["nms_offset"], func, "nms_offset", low=0.0, low_open=True),
    )


def prepare(
    points: Any,
    normals: Any,
    samples: int,
    gen: np.random.Generator,
    st: Settings,
    func: str,
    name: str = "points",
) -> tuple[Inputs, Cloud, tuple[FloatArray, float]]:
    """Read, normalise and prepare the cloud; returns the inputs, cloud and (centre, diagonal)."""
    inp = read_inputs(points, normals, samples, gen=gen, func=func, name=name)
    if len(inp.points) < 8:
        raise DegenerateInputError(
            f"{func}: `{name}` needs at least 8 points; got {len(inp.points)}"
        )
    x, center, diag = normalise(inp.points, func)
    perm = gen.permutation(len(x))
    edges = None
    if inp.mesh is not None and st.partial:  # the mesh's own open boundary, normalised
        verts, faces = inp.mesh
        pts, out = open_edge_samples((verts - center) / diag, faces, _EDGE_STEP)
        edges = (pts, out)
    return inp, prepare_cloud(x, inp.normals, perm, st=st, edges=edges), (center, diag)


def find_mirror_planes(
    points: Any,
    normals: Any = None,
    *,
    max_planes: int = 16,
    min_score: float = 0.58,
    score_gap: float = 0.05,
    min_relative_score: float | None = None,
    tolerance: float = 0.01,
    normal_angle_deg: float = 20.0,
    oriented: bool = False,
    partial: bool = True,
    samples: int = 20_000,
    max_points: int = 20_000,
    max_iter: int = 30,
    nms_angle_deg: float = 2.0,
    nms_offset: float = 0.01,
    rng: int | np.random.Generator | None = None,
) -> MirrorPlanes[Any]:
    r"""The mirror planes of a point cloud or mesh, best first, with no correspondences given.

    Seeds (the principal planes, always, and the peaks of pair votes at three scales) are
    screened on a few hundred points, refined by trimmed symmetric ICP with
    :func:`symplane.fit_reflection` on more, scored on more still, selected and completed with
    the planes their dihedral groups imply (:func:`symplane.complete_dihedral`); method in
    :mod:`symplane.mirror` and on the docs page. A plane's score is the fraction of the points
    :math:`p` whose reflection :math:`R(p)` lies within the tolerance of the surface (the
    tangent plane of the nearest point :math:`q`) and whose reflected normal agrees with
    :math:`q`'s to within ``normal_angle_deg`` (up to sign unless ``oriented``), among the
    points whose reflection is observable (``partial``). Normals are estimated when not given.
    All lengths are relative to the bounding-box diagonal (the box of the principal axes), so
    the result transforms with the input under any similarity.

    Parameters
    ----------
    points : array_like or Tensor or trimesh.Trimesh
        Points ``(N, 3)``, or a mesh (sampled by area: ``samples`` points with face normals).
    normals : array_like or Tensor, optional
        One normal per point (any length; unoriented unless ``oriented``).
    max_planes : int
        Most planes returned, ``>= 1`` (a cube has 9, a regular n-gon prism n + 1).
    min_score : float
        Least score of a returned plane, in ``[0, 1]``. The default rejects the best plane of a
        generic asymmetric shape (the Stanford bunny's scores about 0.5).
    score_gap : float
        Planes scoring more than this below the best plane are dropped (an absolute margin, in
        ``[0, 1]``), unless their SDE is at most the squared tolerance: partial symmetries (the
        vertical planes of a teapot's body of revolution, which miss its spout and handle, score
        about 0.1 below its true plane) are dropped, while the planes of one symmetry group score
        alike.
    min_relative_score : float, optional
        If given, a relative bar replaces ``score_gap``: planes scoring under this fraction of
        the best plane's score are dropped (in ``[0, 1]``; 0 keeps every plane above
        ``min_score``).
    tolerance : float
        Distance tolerance relative to the diagonal, in ``(0, 1]``; widened to 2.5 times the
        estimated surface noise (times :math:`\sqrt 2`) when that is larger.
    normal_angle_deg : float
        Largest angle between a reflected normal and its match, in ``(0, 90]``.
    oriented : bool
        The normals are oriented (outward): the reflected normal must agree in sign too.
    partial : bool
        The shape may be incomplete: reflections that land beyond the open boundary of the
        observed surface do not count against a plane (see the docs page, "Partial shapes").
    samples : int
        Points sampled on a mesh, ``>= 1``.
    max_points : int
        Points used at most (a random subset of larger clouds), ``>= 100``.
    max_iter : int
        Point-to-plane ICP iterations per plane at most, ``>= 1``.
    nms_angle_deg, nms_offset : float
        Planes within this angle (degrees, ``(0, 90]``) and offset (relative to the diagonal)
        of a better one are dropped.
    rng : int or numpy.random.Generator, optional
        Seed or generator of the sampling and subsampling (default 0). Same input and seed,
        same result.

    Returns
    -------
    MirrorPlanes
        ``.planes`` (numpy or torch as ``points``, its dtype and device; float64 for a mesh),
        ``.score``, ``.sde``, ``.coverage``, ``.scale``, ``.tolerance`` and ``.axes`` (with
        ``.revolution`` for a surface of revolution).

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
    - ``.planes``, ``.score``, ``.sde``, ``.coverage``: ``(K,)``, ``K <= max_planes``

    Examples
    --------
    >>> import trimesh
    >>> box = trimesh.creation.box(extents=(1.0, 2.0, 3.0))     # three mirror planes
    >>> _ = box.apply_translation([2.0, 0.0, 0.0])              # x = 2, y = 0, z = 0
    >>> res = find_mirror_planes(box, rng=0)
    >>> sorted((int(np.argmax(np.abs(n))), round(float(d), 4) + 0.0)  # (axis, offset)
    ...        for n, d in zip(res.planes.normal, res.planes.offset))
    [(0, -2.0), (1, 0.0), (2, 0.0)]
    >>> bool(res.sde.max() < 1e-6), res.axes.orders.tolist()    # exact; three 2-fold axes
    (True, [2, 2, 2])
    """
    func = "find_mirror_planes"
    opts = dict(locals())
    k_max = check_int(max_planes, func, "max_planes", low=1)
    floor = check_real(min_score, func, "min_score", low=0.0, high=1.0)
    gap = check_real(score_gap, func, "score_gap", low=0.0, high=1.0)
    rel = (
        None
        if min_relative_score is None
        else check_real(min_relative_score, func, "min_relative_score", low=0.0, high=1.0)
    )
    st = settings(opts, func)
    n_samples = check_int(samples, func, "samples", low=1)
    gen = as_generator(0 if rng is None else rng, func)
    inp, cloud, frame = prepare(points, normals, n_samples, gen=gen, st=st, func=func)
    found = search_planes(cloud, st, k_max, rule=Rule(floor, gap, rel, st.tolerance**2))
    tol = working_tolerance(cloud, st) * frame[1]
    return result(found, frame, tol, like=inp.like)


def result(
    found: Found, frame: tuple[FloatArray, float], tol: float, like: Any
) -> MirrorPlanes[Any]:
    """The result on the backend, dtype and device of ``like``, in the input's frame."""
    center, diag = frame
    normal = found.normals.reshape(-1, 3)
    offset = found.offsets * diag - normal @ center
    planes = Plane.from_unit(normal, offset.reshape(-1), validate=False).canonical()
    axes = to_input_frame(
        found.axis_dirs,
        found.axis_points,
        found.axis_orders,
        score=found.axis_score,
        frame=frame,
        tolerance=tol,
    )
    values = (found.score, found.sde, found.coverage)
    if is_torch(like):
        torch = require("torch", "find_mirror_planes")
        dtype = like.dtype if like.is_floating_point() else torch.float64
        score, sde, cover = (torch.as_tensor(v, dtype=dtype, device=like.device) for v in values)
        return MirrorPlanes(planes.as_torch(like.device, dtype), score, diag, tol, sde, cover, axes)
    dtype = like.dtype if np.issubdtype(like.dtype, np.floating) else np.float64
    score, sde, cover = (v.astype(dtype) for v in values)
    return MirrorPlanes(planes.to(dtype=dtype), score, diag, tol, sde, cover, axes)
