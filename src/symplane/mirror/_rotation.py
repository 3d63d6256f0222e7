r"""Rotational symmetry: axes, their orders, and surfaces of revolution.

:func:`find_rotation_axes` (public, re-exported by :mod:`symplane.mirror`) finds the axes
:math:`(a, c)` (direction, point) and orders :math:`k` such that the rotation by
:math:`360°/k` about the axis maps the surface onto itself; order 0 means every angle does (a
surface of revolution). In the normalised frame of :mod:`symplane.mirror._cloud`:

1. **Candidate axes.** A rotation of a complete shape preserves its surface measure, so its axis
   passes through the centroid and is a principal axis (:math:`QCQ^\top = C` for the rotation
   :math:`Q`: for an order of 3 or more the two other variances are equal). The three principal
   axes through the centroid are the candidates, and, when two variances are within 20 % of
   each other (every order of 3 or more), so are the intersection lines of the shape's mirror
   planes (:func:`symplane.mirror.find_mirror_planes`): they give the 2-fold axes of a prism
   and the axes of an isotropic shape such as a cube.
2. **The order, from circular harmonics.** About a candidate axis each point has an azimuth
   :math:`\varphi`; its height, radius, the axial component of its normal and the tangential one
   (signed by the radial one) are invariant under rotations about the axis and sort the points
   into 960 bins. For :math:`k = 1, \dots,` ``max_order`` the harmonic power
   :math:`P_k = \sum_b |\sum_{i\in b} e^{ik\varphi_i}|^2` is compared with its value :math:`N`
   for uniform azimuths (any rotation) and with its largest possible value :math:`\sum_b n_b^2`:
   the concentration :math:`C_k = (P_k - N)/(\sum_b n_b^2 - N)`. A shape invariant under the
   rotation by :math:`360°/n` has :math:`E[P_k] = N` for every :math:`k` that is not a multiple
   of :math:`n`; so the order is the greatest common divisor of the significant :math:`k`
   (:math:`C_k \ge 0.05` and :math:`(P_k - N)/\sqrt{\sum_b n_b^2} \ge 6`), and 0 (continuous)
   when none is. An order above ``max_order`` is therefore reported as continuous.
3. **Refinement and test.** The axis is refined by point-to-plane ICP of the rotation by
   :math:`360°/k` (by 1 and 2 radians for order 0): Gauss-Newton on the residuals
   :math:`n_q\cdot(Q(p) - q)` over the axis's two tilt directions and its two offset
   directions. The axis is kept when the rotation's **score** (the fraction of points whose
   image lands on the surface within the tolerance, with an agreeing normal; the least over the
   two angles for order 0) is at least ``min_score``; an order whose test fails is replaced by
   its largest divisor that passes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._internal.types import FloatArray, IntArray
from ..cluster._groups import axis_basis, axis_candidates, canon_dir, fit_order, line_point
from ..plane._sets import readonly
from ._cloud import Cloud, Level, Settings
from ._scoring import ALONG, consistent

__all__ = [
    "RotationSymmetry",
    "axes_of_planes",
    "empty_axes",
    "planes_through",
    "refine_axis",
    "rotation_order",
    "rotation_score",
    "to_input_frame",
    "verify_axis",
]

# Bins of the invariant features: height, radius, |axial normal| (edges 0.3 and 0.7) and the
# signed tangential normal (edges ±0.6, ±0.2: no edge near 0, where a slightly tilted axis
# would flip the sign of the caps' tiny tangential components).
_BINS = (8, 8, 3, 5)
_AXIAL_EDGES = np.array([0.3, 0.7])
_TANGENT_EDGES = np.array([-0.6, -0.2, 0.2, 0.6])
# Points closer to the axis than this (diagonal units) have no stable azimuth.
_NEAR_AXIS = 0.02
# A harmonic is significant with a concentration and a z-value at least these.
_CONCENTRATION = 0.05
_Z = 6.0
# Angles (radians) that test a continuous axis: not multiples of 360°/k for small k.
_CONTINUOUS_ANGLES = (1.0, 2.0)
# Rotation ICP: trim schedule (diagonal units, shrinking to the tolerance) and steps at most.
_ICP_START = 0.05
_ICP_STEPS = 10
_ICP_CONVERGED = 1e-7


@dataclass(frozen=True, eq=False, slots=True)
class RotationSymmetry:
    """Rotation axes of a shape: :func:`find_rotation_axes`, or ``MirrorPlanes.axes``.

    Attributes
    ----------
    directions : ndarray
        Unit direction of each axis (canonical sign: largest component positive).
    points : ndarray
        The point of each axis closest to the origin, in the input's frame.
    orders : ndarray of int64
        ``k`` of the ``k``-fold rotation (by :math:`360°/k`) about each axis; 0 for a
        continuous rotation (a surface of revolution about the axis).
    score : ndarray
        Fraction of the points that the axis's rotation maps onto the surface (for order 0
        the least over the angles tested); for ``MirrorPlanes.axes``, the least score of the
        mirror planes (or test planes) through the axis.
    scale : float
        The bounding-box diagonal (principal-axes box) relative tolerances refer to.
    tolerance : float
        The distance tolerance of the score, in input units.

    Shapes
    ------
    - ``directions``, ``points``: ``(K, 3)``; ``orders``, ``score``: ``(K,)``

    Examples
    --------
    >>> import trimesh
    >>> from symplane.mirror import find_rotation_axes
    >>> res = find_rotation_axes(trimesh.creation.box(extents=(1.0, 2.0, 3.0)), rng=0)
    >>> res.orders, np.abs(res.directions).round(3) + 0.0
    (array([2, 2, 2]), array([[0., 0., 1.],
           [0., 1., 0.],
           [1., 0., 0.]]))
    """

    directions: FloatArray
    points: FloatArray
    orders: IntArray
    score: FloatArray
    scale: float
    tolerance: float

    def __len__(self) -> int:
        return len(self.orders)


def empty_axes(scale: float, tolerance: float) -> RotationSymmetry:
    """No axes."""
    return RotationSymmetry(
        readonly(np.zeros((0, 3))),
        readonly(np.zeros((0, 3))),
        readonly(np.zeros(0, dtype=np.int64)),
        readonly(np.zeros(0)),
        scale,
        tolerance,
    )


def to_input_frame(
    directions: FloatArray,
    points: FloatArray,
    orders: IntArray,
    score: FloatArray,
    frame: tuple[FloatArray, float],
    tolerance: float,
) -> RotationSymmetry:
    """Axes from the normalised frame (centre, diagonal) to the input's, canonical directions."""
    center, diag = frame
    dirs = np.array([canon_dir(a) for a in directions]).reshape(-1, 3)
    pts = points.reshape(-1, 3) * diag + center
    # the point of each axis closest to the origin
    pts = pts - (pts * dirs).sum(axis=1, keepdims=True) * dirs
    return RotationSymmetry(
        readonly(dirs + 0.0),
        readonly(pts + 0.0),
        readonly(orders.astype(np.int64)),
        readonly(score.astype(np.float64)),
        diag,
        tolerance,
    )


def _rotate(v: FloatArray, a: FloatArray, theta: float) -> FloatArray:
    """Vectors ``v (M, 3)`` rotated by ``theta`` about the unit direction ``a`` (Rodrigues)."""
    c, s = math.cos(theta), math.sin(theta)
    out: FloatArray = v * c + np.cross(a, v) * s + np.outer(v @ a, a) * (1.0 - c)
    return out


def _rotation_match(
    level: Level, pts: FloatArray, nrm: FloatArray, a: FloatArray, c: FloatArray, theta: float
) -> tuple[FloatArray, Any, Any, FloatArray, FloatArray]:
    """Rotated points and normals, nearest points (distance, index), residual and agreement."""
    rot = c + _rotate(pts - c, a, theta)
    rn = _rotate(nrm, a, theta)
    dist, j = level.tree.query(rot, k=1)
    nq = level.normals[j]
    resid = ((rot - level.points[j]) * nq).sum(axis=1)
    agree = (rn * nq).sum(axis=1)
    return rot, dist, j, resid, agree


def rotation_score(
    level: Level,
    a: FloatArray,
    c: FloatArray,
    theta: float,
    count: int,
    st: Settings,
    tol: float,
) -> float:
    """Fraction of the first ``count`` points the rotation maps onto the surface (inliers)."""
    pts, nrm = level.points[:count], level.normals[:count]
    _, dist, _, resid, agree = _rotation_match(level, pts, nrm, a=a, c=c, theta=theta)
    along = np.sqrt(np.maximum(dist * dist - resid * resid, 0.0))
    ok = (np.abs(resid) <= tol) & (along <= ALONG * level.spacing)
    ok &= consistent(agree, st, st.normal_angle)
    return float(ok.mean())


def _rotation_residual(
    params: FloatArray,
    frame: tuple[FloatArray, FloatArray, FloatArray, FloatArray, float],
    p: FloatArray,
    q: FloatArray,
    nq: FloatArray,
) -> FloatArray:
    """Residuals ``n_q·(Q(p) - q)`` of the rotation about the axis moved by ``params``.

    ``frame`` is the axis direction and point, the two directions orthogonal to it and the
    angle; ``params`` tilt the direction along those two directions and shift the point.
    """
    a, c, e1, e2, theta = frame
    axis = a + params[0] * e1 + params[1] * e2
    axis = axis / np.linalg.norm(axis)
    centre = c + params[2] * e1 + params[3] * e2
    moved = centre + _rotate(p - centre, axis, theta)
    out: FloatArray = ((moved - q) * nq).sum(axis=1)
    return out


def refine_axis(
    level: Level,
    a: FloatArray,
    c: FloatArray,
    theta: float,
    count: int,
    st: Settings,
    tol: float,
) -> tuple[FloatArray, FloatArray]:
    """Point-to-plane ICP of the rotation by ``theta`` about the axis (module docstring)."""
    pts, nrm = level.points[:count], level.normals[:count]
    thr = max(_ICP_START, tol)
    for _ in range(_ICP_STEPS):
        _rot, dist, j, resid, agree = _rotation_match(level, pts, nrm, a=a, c=c, theta=theta)
        keep = (np.abs(resid) <= thr) & (dist <= thr + ALONG * level.spacing)
        keep &= consistent(agree, st, max(st.normal_angle, 30.0))
        if int(keep.sum()) < 12:
            break
        p, q, nq = pts[keep], level.points[j[keep]], level.normals[j[keep]]
        e1, e2 = axis_basis(a)
        r0 = _rotation_residual(np.zeros(4), (a, c, e1, e2, theta), p, q=q, nq=nq)
        eps = 1e-6
        jac = np.stack(
            [
                (_rotation_residual(eps * np.eye(4)[i], (a, c, e1, e2, theta), p, q=q, nq=nq) - r0)
                / eps
                for i in range(4)
            ],
            axis=1,
        )
        jtj = jac.T @ jac
        step = np.linalg.solve(
            jtj + (1e-10 * float(np.trace(jtj)) + 1e-300) * np.eye(4), -(jac.T @ r0)
        )
        a_new = a + step[0] * e1 + step[1] * e2
        a = a_new / np.linalg.norm(a_new)
        c = c + step[2] * e1 + step[3] * e2
        c = c - (c @ a) * a  # the point of the axis nearest the centroid (the origin)
        thr = max(tol, 0.6 * thr)
        if float(np.abs(step).sum()) < _ICP_CONVERGED and thr <= tol:
            break
    return a, c


def _features(
    pts: FloatArray, nrm: FloatArray, a: FloatArray, c: FloatArray
) -> tuple[FloatArray, IntArray]:
    """Azimuths about the axis and the invariant bin of each point (far enough from the axis)."""
    v = pts - c
    h = v @ a
    rad = v - np.outer(h, a)
    r = np.linalg.norm(rad, axis=1)
    far = r >= _NEAR_AXIS
    e1, e2 = axis_basis(a)
    phi = np.arctan2(rad @ e2, rad @ e1)[far]
    rhat = rad[far] / r[far, None]
    n = nrm[far]
    n_a = np.abs(n @ a)
    n_r = (n * rhat).sum(axis=1)
    n_t = (n * np.cross(a, rhat)).sum(axis=1) * np.where(n_r >= 0, 1.0, -1.0)
    hf, rf = h[far], r[far]

    def bins(x: FloatArray, lo: float, hi: float, count: int) -> IntArray:
        span = max(hi - lo, 1e-12)
        return np.clip(((x - lo) / span * count).astype(np.int64), 0, count - 1)

    nb = _BINS
    b = bins(hf, float(hf.min(initial=0.0)), float(hf.max(initial=0.0)), nb[0])
    b = b * nb[1] + bins(rf, 0.0, float(rf.max(initial=0.0)), nb[1])
    b = b * nb[2] + np.digitize(n_a, _AXIAL_EDGES)
    b = b * nb[3] + np.digitize(n_t, _TANGENT_EDGES)
    return phi, b


def _divisors_desc(n: int) -> list[int]:
    return [k for k in range(n, 1, -1) if n % k == 0]


def _significant(
    pts: FloatArray, nrm: FloatArray, a: FloatArray, c: FloatArray, max_order: int
) -> list[int]:
    """The significant harmonics about the axis (module docstring), in increasing order."""
    phi, b = _features(pts, nrm, a, c=c)
    if len(phi) < 16:
        return [1]
    size = int(np.prod(_BINS))
    counts = np.bincount(b, minlength=size).astype(np.float64)
    total, square = float(counts.sum()), float((counts**2).sum())
    if square <= total:  # every bin holds at most one point: nothing to compare
        return [1]
    sig: list[int] = []
    for k in range(1, max_order + 1):
        re = np.bincount(b, weights=np.cos(k * phi), minlength=size)
        im = np.bincount(b, weights=np.sin(k * phi), minlength=size)
        power = float((re * re + im * im).sum())
        conc = (power - total) / (square - total)
        z = (power - total) / math.sqrt(square)
        if conc >= _CONCENTRATION and z >= _Z:
            sig.append(k)
    return sig


def rotation_order(
    pts: FloatArray, nrm: FloatArray, a: FloatArray, c: FloatArray, max_order: int
) -> int:
    """The order suggested by the circular harmonics (module docstring): 0 for continuous."""
    sig = _significant(pts, nrm, a, c=c, max_order=max_order)
    return 0 if not sig else int(np.gcd.reduce(np.array(sig)))


def verify_axis(
    cloud: Cloud,
    a: FloatArray,
    c: FloatArray,
    st: Settings,
    tol: float,
    max_order: int,
    counts: tuple[int, int, int],
    min_score: float,
    refine: bool = True,
) -> tuple[FloatArray, FloatArray, int, float] | None:
    """Order, refinement and test of one candidate axis (module docstring, steps 2 and 3).

    Without ``refine`` (an axis shared by refined mirror planes, as accurate as they are) the
    axis is tested as it is.

    The orders tried are the greatest common divisor of the significant harmonics and, when
    that is 1 (an axis a little off blurs the harmonics), each significant harmonic, largest
    first; each is refined and accepted when the harmonics about the refined axis agree and its
    rotation (or the largest divisor of its order whose rotation does) passes the score.
    ``counts`` are the points of the harmonic test, of the ICP and of the final score.
    """
    fine = cloud.fine
    n_h, n_icp, n_score = counts
    pts, nrm = fine.points[:n_h], fine.normals[:n_h]
    sig = _significant(pts, nrm, a, c=c, max_order=max_order)
    first = 0 if not sig else int(np.gcd.reduce(np.array(sig)))
    tries = [first] if first != 1 else sorted(set(sig) - {1}, reverse=True)[:2]
    for order in tries:
        angle = _CONTINUOUS_ANGLES[0] if order == 0 else 2.0 * math.pi / order
        a2, c2 = (
            refine_axis(fine, a, c, theta=angle, count=n_icp, st=st, tol=tol) if refine else (a, c)
        )
        again = rotation_order(pts, nrm, a2, c=c2, max_order=max_order)
        if again == 1 or (order != 0 and (again == 0 or (again % order and order % again))):
            continue
        options = [0] if again == 0 else _divisors_desc(again)
        for k in options:
            angles = _CONTINUOUS_ANGLES if k == 0 else (2.0 * math.pi / k,)
            score = min(
                rotation_score(fine, a2, c2, theta=t, count=n_score, st=st, tol=tol) for t in angles
            )
            if score >= min_score:
                return a2, c2, k, score
    return None


def axes_of_planes(
    normals: FloatArray, offsets: FloatArray, max_order: int, dtol: float
) -> list[tuple[FloatArray, FloatArray, list[int], int | None]]:
    r"""Groups of planes through a common line: axis direction, point, members, lattice order.

    The order is that of the smallest lattice of planes at multiples of :math:`180°/k`
    containing the members (:func:`symplane.cluster.complete_dihedral`'s test), or None when
    no lattice with :math:`k \\le` ``max_order`` does.
    """
    groups = axis_candidates(normals, offsets, 1.0, dtol=dtol, min_members=2)
    maximal = [g for g in groups if not any(g[0] < o[0] for o in groups)]
    maximal.sort(key=lambda g: (-len(g[0]), sorted(g[0])))
    out: list[tuple[FloatArray, FloatArray, list[int], int | None]] = []
    for key, axis0, _ in maximal:
        idx = sorted(key)
        _, vec = np.linalg.eigh(normals[idx].T @ normals[idx])
        axis = canon_dir(vec[:, 0] if vec[:, 0] @ axis0 >= 0 else -vec[:, 0])
        point = line_point(normals[idx], offsets[idx], axis)
        e1, e2 = axis_basis(axis)
        phi = np.degrees(np.arctan2(normals[idx] @ e2, normals[idx] @ e1)) % 180.0
        fit = fit_order(phi, 1.0, max_order)
        out.append((axis, point, idx, None if fit is None else fit[0]))
    return out


def planes_through(axis: FloatArray, point: FloatArray, angles_deg: FloatArray) -> tuple[Any, Any]:
    """Planes containing the axis at the given angles (degrees) about it."""
    e1, e2 = axis_basis(axis)
    rad = np.radians(angles_deg)
    n = np.cos(rad)[:, None] * e1 + np.sin(rad)[:, None] * e2
    return n, -(n @ point)
