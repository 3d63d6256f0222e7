"""``find_rotation_axes``: checks, candidate axes, the order test, the result."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._internal.checks import as_generator, check_int, check_real
from .._internal.types import FloatArray
from ..cluster._groups import canon_dir
from ._cloud import Cloud, Settings
from ._find import prepare, settings
from ._rotation import RotationSymmetry, empty_axes, to_input_frame, verify_axis
from ._search import Rule, search_planes, working_tolerance

__all__ = ["find_rotation_axes"]

# Variances within this relative gap: the principal axes are undetermined (see _candidates).
_DEGENERATE = 0.2
# Points of the harmonic test, the ICP of the axis and its final score.
_COUNTS = (4000, 1500, 4000)
# Axes within these of a better one are the same axis (degrees, diagonal units).
_SAME_DEG = 2.0
_SAME_OFFSET = 0.02


def _candidates(cloud: Cloud, st: Settings) -> list[tuple[FloatArray, FloatArray, bool]]:
    """Principal axes through the centroid, and the mirror planes' lines where undetermined.

    Each with whether it is to be refined (a principal axis) or tested as it is (a line shared
    by two refined mirror planes).
    """
    out = [(cloud.axes[:, k].copy(), np.zeros(3), True) for k in range(3)]
    lam = cloud.spread
    close = any(lam[j] - lam[i] <= _DEGENERATE * lam[j] for i, j in ((0, 1), (1, 2), (0, 2)))
    if not close:
        return out
    found = search_planes(cloud, st, 12, rule=Rule(0.58, 0.05, None, st.tolerance**2))
    n, d = found.normals, found.offsets
    for i in range(len(n)):
        for j in range(i + 1, len(n)):
            a = np.cross(n[i], n[j])
            norm = float(np.linalg.norm(a))
            if norm < math.sin(math.radians(5.0)):
                continue
            a = a / norm
            point = np.linalg.solve(np.stack([n[i], n[j], a]), np.array([-d[i], -d[j], 0.0]))
            if not any(_same(a, point, b, e=e) for b, e, _ in out):
                out.append((a, point, False))
    return out


def _same(a: FloatArray, c: FloatArray, b: FloatArray, e: FloatArray) -> bool:
    """Whether two axes (direction, point) are the same line, to a few degrees and offsets."""
    close = abs(float(a @ b)) >= math.cos(math.radians(_SAME_DEG))
    return close and float(np.linalg.norm(np.cross(c - e, b))) <= _SAME_OFFSET


def _distinct(
    axes: list[tuple[FloatArray, FloatArray, int, float]],
) -> list[tuple[FloatArray, FloatArray, int, float]]:
    """Continuous axes first, then by decreasing order and score; without repeated lines."""
    axes = sorted(axes, key=lambda t: (t[2] != 0, -t[2], -t[3]))
    kept: list[tuple[FloatArray, FloatArray, int, float]] = []
    for a, c, k, s in axes:
        if not any(_same(a, c, b, e=e) for b, e, _, _ in kept):
            kept.append((canon_dir(a), c, k, s))
    return kept


def find_rotation_axes(
    points_or_mesh: Any,
    normals: Any = None,
    *,
    max_order: int = 12,
    min_score: float = 0.8,
    tolerance: float = 0.01,
    normal_angle_deg: float = 20.0,
    samples: int = 20_000,
    max_points: int = 20_000,
    rng: int | np.random.Generator | None = None,
) -> RotationSymmetry:
    r"""The rotation axes of a mesh or point cloud, with their orders (0: a surface of revolution).

    The candidate axes are the principal axes through the centroid (every rotation axis of a
    complete shape is one) and, where two variances are close, the lines shared by its mirror
    planes (:func:`find_mirror_planes`). The order of each candidate comes from the circular
    harmonics of the points about it; the axis is then refined by ICP of the rotation and kept
    when the rotation maps at least ``min_score`` of the points onto the surface (method in
    :mod:`symplane.mirror` and on the docs page, "Rotational symmetry").

    Parameters
    ----------
    points_or_mesh : array_like or trimesh.Trimesh
        Points ``(N, 3)``, or a mesh (sampled by area with face normals).
    normals : array_like, optional
        One normal per point (estimated when not given; None for a mesh).
    max_order : int
        Largest order ``k`` tested, ``>= 2``; an axis of a higher order is reported as
        continuous (0).
    min_score : float
        Least fraction of the points the rotation must map onto the surface, in ``[0, 1]``.
    tolerance : float
        Distance tolerance relative to the bounding-box diagonal, in ``(0, 1]`` (widened on noisy
        surfaces, as for :func:`find_mirror_planes`).
    normal_angle_deg : float
        Largest angle between a rotated normal and its match, in ``(0, 90]``.
    samples : int
        Points sampled on a mesh, ``>= 1``.
    max_points : int
        Points used at most, ``>= 100``.
    rng : int or numpy.random.Generator, optional
        Seed or generator of the sampling (default 0).

    Returns
    -------
    RotationSymmetry
        ``directions``, ``points``, ``orders`` and ``score`` of the axes (float64 numpy, in the
        input's frame): continuous axes first, then by decreasing order and score.

    Raises
    ------
    ShapeError
        If ``points_or_mesh`` is not ``(N, 3)`` or ``normals`` does not match it.
    DegenerateInputError
        With fewer than 8 points, coincident points, or zero normals.
    NonFiniteInputError
        On NaN or infinite points or normals.
    InvalidArgumentError
        If an option is out of range (:class:`ArgumentTypeError` if of the wrong type).

    Shapes
    ------
    - ``points_or_mesh``, ``normals``: ``(N, 3)``
    - ``.directions``, ``.points``: ``(K, 3)``; ``.orders``, ``.score``: ``(K,)``

    Examples
    --------
    >>> import trimesh
    >>> cyl = trimesh.creation.cylinder(radius=0.5, height=2.0, sections=64)
    >>> res = find_rotation_axes(cyl, rng=0)
    >>> int(res.orders[0]), np.abs(res.directions[0]).round(3) + 0.0   # continuous, along z
    (0, array([0., 0., 1.]))
    >>> hexagon = trimesh.creation.cylinder(radius=0.5, height=2.0, sections=6)
    >>> int(find_rotation_axes(hexagon, rng=0).orders[0])
    6
    """
    func = "find_rotation_axes"
    order_max = check_int(max_order, func, "max_order", low=2)
    floor = check_real(min_score, func, "min_score", low=0.0, high=1.0)
    opts = {
        "tolerance": tolerance,
        "normal_angle_deg": normal_angle_deg,
        "oriented": False,
        "partial": False,
        "max_points": max_points,
        "max_iter": 30,
        "nms_angle_deg": 2.0,
        "nms_offset": 0.01,
    }
    st = settings(opts, func)
    n_samples = check_int(samples, func, "samples", low=1)
    gen = as_generator(0 if rng is None else rng, func)
    _, cloud, frame = prepare(
        points_or_mesh, normals, n_samples, gen=gen, st=st, func=func, name="points_or_mesh"
    )
    tol = working_tolerance(cloud, st)
    found = []
    for a, c, refine in _candidates(cloud, st):
        got = verify_axis(
            cloud,
            a,
            c,
            st=st,
            tol=tol,
            max_order=order_max,
            counts=_COUNTS,
            min_score=floor,
            refine=refine,
        )
        if got is not None:
            found.append(got)
    axes = _distinct(found)
    if not axes:
        return empty_axes(frame[1], tol * frame[1])
    return to_input_frame(
        np.array([a for a, _, _, _ in axes]),
        np.array([c for _, c, _, _ in axes]),
        np.array([k for _, _, k, _ in axes], dtype=np.int64),
        score=np.array([s for _, _, _, s in axes]),
        frame=frame,
        tolerance=tol * frame[1],
    )
