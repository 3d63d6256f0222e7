"""Symmetry groups of mirror planes: dihedral completion and the rotations pairs compose to.

Documented in :mod:`symplane.cluster`, which re-exports the public names. Host-side numpy code,
like the clustering.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._internal.angles import angle_deg
from .._internal.checks import check_int, check_positive
from .._internal.types import FloatArray, IntArray
from ..plane import Plane
from ..plane._sets import angles_deg, plane_set, readonly
from ._cluster import default_scale

__all__ = [
    "DihedralCompletion",
    "DihedralGroup",
    "RotationAxes",
    "complete_dihedral",
    "rotation_axes",
]


def axis_basis(a: FloatArray) -> tuple[FloatArray, FloatArray]:
    helper = np.eye(3)[int(np.argmin(np.abs(a)))]
    e1 = np.cross(a, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(a, e1)


def line_point(n: FloatArray, d: FloatArray, a: FloatArray) -> FloatArray:
    """Least-squares point on the planes ``n x + d = 0`` closest to the origin along ``a``."""
    lhs = np.vstack([n, a[None, :]])
    rhs = np.concatenate([-d, [0.0]])
    sol, *_ = np.linalg.lstsq(lhs, rhs, rcond=None)
    return np.asarray(sol)


def canon_dir(a: FloatArray) -> FloatArray:
    return a if a[int(np.argmax(np.abs(a)))] >= 0 else -a


@dataclass(frozen=True, eq=False, slots=True)
class DihedralGroup:
    r"""A k-fold dihedral group of mirror planes sharing one axis.

    Attributes
    ----------
    axis_point, axis_direction : ndarray
        The common line (point nearest the origin, canonical unit direction).
    order : int
        ``k``: the group has ``k`` mirror planes at multiples of :math:`180°/k`.
    planes : Plane
        The ``k`` ideal planes through the axis, ``planes[m]`` at angle
        :math:`\varphi_0 + m\,180°/k` in the plane orthogonal to the axis.
    members : ndarray of int64
        Indices of the input planes that belong to the group.
    missing : ndarray of int64
        Slots ``m`` of ``planes`` that no input plane occupies.

    Shapes
    ------
    - ``axis_point``, ``axis_direction``: ``(3,)``; ``planes``: ``(k,)``

    Examples
    --------
    >>> ang = np.radians([0.0, 45.0, 90.0])
    >>> planes = Plane(np.stack([np.cos(ang), np.sin(ang), 0 * ang], 1), 0.0)
    >>> g = complete_dihedral(planes).groups[0]
    >>> g.order, len(g.missing)
    (4, 1)
    """

    axis_point: FloatArray
    axis_direction: FloatArray
    order: int
    planes: Plane[Any]
    members: IntArray
    missing: IntArray


@dataclass(frozen=True, eq=False, slots=True)
class DihedralCompletion:
    """The result of :func:`complete_dihedral`.

    Attributes
    ----------
    planes : Plane
        The input planes, unchanged, followed by the added ones.
    added : Plane
        The planes added to complete the groups (deduplicated across groups).
    groups : list of DihedralGroup
        The groups found, by decreasing number of members.

    Shapes
    ------
    - ``planes``: ``(M + A,)``; ``added``: ``(A,)``

    Examples
    --------
    >>> complete_dihedral(Plane.stack([])).planes.shape
    (0,)
    """

    planes: Plane[Any]
    added: Plane[Any]
    groups: list[DihedralGroup]


def fit_order(phi: FloatArray, tol: float, max_order: int) -> tuple[int, float] | None:
    """Smallest k whose 180°/k lattice contains every angle (degrees, mod 180) within ``tol``."""
    for k in range(1, max_order + 1):
        period = 180.0 / k
        z = np.exp(1j * np.radians(phi) * (360.0 / period))
        base = math.degrees(float(np.angle(z.mean()))) * period / 360.0
        res = (phi - base + period / 2) % period - period / 2
        if np.abs(res).max() <= tol:
            return k, base % period
    return None


def axis_candidates(
    n: FloatArray, d: FloatArray, tol: float, dtol: float, min_members: int
) -> list[tuple[frozenset[int], FloatArray, FloatArray]]:
    """Distinct sets of planes through the intersection line of some pair (with that line)."""
    m = len(n)
    sin_tol = math.sin(math.radians(tol))
    seen: set[frozenset[int]] = set()
    candidates: list[tuple[frozenset[int], FloatArray, FloatArray]] = []
    for a_i in range(m):
        for b_i in range(a_i + 1, m):
            axis = np.cross(n[a_i], n[b_i])
            norm = float(np.linalg.norm(axis))
            if norm < math.sin(math.radians(2 * tol)):
                continue
            axis = canon_dir(axis / norm)
            point = line_point(n[[a_i, b_i]], d[[a_i, b_i]], axis)
            on = (np.abs(n @ axis) <= sin_tol) & (np.abs(n @ point + d) <= dtol)
            key = frozenset(np.nonzero(on)[0].tolist())
            if len(key) >= min_members and key not in seen:
                seen.add(key)
                candidates.append((key, axis, point))
    return candidates


def complete_dihedral(
    planes: Any,
    *,
    angle_tol_deg: float = 1.0,
    distance_tol: float | None = None,
    max_order: int = 24,
    min_members: int = 3,
) -> DihedralCompletion:
    r"""Complete partial k-fold (dihedral) symmetry groups of mirror planes.

    Planes that share an intersection line (each normal within ``angle_tol_deg`` of orthogonal
    to the line's direction, and the line's point within ``distance_tol`` of each plane) form a
    candidate group. With :math:`\varphi_i` the angle of member :math:`i` about the axis (mod
    180°), the group's order is the smallest :math:`k \le` ``max_order`` such that every
    :math:`\varphi_i` is within ``angle_tol_deg`` of the lattice :math:`\varphi_0 + m\,180°/k`;
    the mirror planes of the dihedral group :math:`D_k` are exactly that lattice, because two
    reflections at angle :math:`\theta` compose to a rotation by :math:`2\theta` about the axis.
    Empty lattice slots are added (an octagonal tomb with 5 of 8 planes found gets the other 3).
    :math:`\varphi_0` is the circular mean of the members' residues.

    Parameters
    ----------
    planes : Plane or array_like or Tensor
        Mirror planes (for example cluster centres), shape ``(M,)`` or equations ``(M, 4)``.
    angle_tol_deg : float
        Angular tolerance in degrees for axis membership and the lattice test.
    distance_tol : float, optional
        Distance tolerance for axis membership; default ``0.02 * default_scale(offsets)`` (see
        :func:`symplane.cluster.default_scale`).
    max_order : int
        Largest ``k`` considered.
    min_members : int
        Minimum number of distinct input planes in a group (default 3, since two planes at any
        angle fit some lattice within the tolerance).

    Returns
    -------
    DihedralCompletion
        The input plus added planes, the added planes alone and the groups.

    Raises
    ------
    ShapeError
        On wrong shapes.
    ValueError
        If a tolerance is not positive or ``max_order``/``min_members`` is below 1/2.

    Shapes
    ------
    - ``planes``: ``(M,)``; ``DihedralCompletion.planes``: ``(M + A,)``

    Examples
    --------
    >>> ang = np.radians([0.0, 22.5, 45.0, 90.0, 112.5])    # 5 of the 8 planes of an octagon
    >>> res = complete_dihedral(Plane(np.stack([np.cos(ang), np.sin(ang), 0 * ang], 1), 0.0))
    >>> res.groups[0].order, len(res.added)
    (8, 3)
    """
    func = "complete_dihedral"
    n, d = plane_set(planes, func, "planes", need_offset=True)
    tol = check_positive(angle_tol_deg, func, "angle_tol_deg")
    dtol = (
        0.02 * default_scale(d)
        if distance_tol is None
        else check_positive(distance_tol, func, "distance_tol")
    )
    max_order = check_int(max_order, func, "max_order", low=1)
    min_members = check_int(min_members, func, "min_members", low=2)
    candidates = axis_candidates(n, d, tol, dtol=dtol, min_members=min_members)
    # Keep maximal member sets only.
    maximal = [c for c in candidates if not any(c[0] < o[0] for o in candidates)]
    maximal.sort(key=lambda c: (-len(c[0]), sorted(c[0])))
    groups: list[DihedralGroup] = []
    added_n: list[FloatArray] = []
    added_d: list[float] = []
    for key, axis0, _ in maximal:
        idx = np.array(sorted(key), dtype=np.int64)
        # Refine the axis: the direction most orthogonal to all member normals.
        _, vec = np.linalg.eigh(n[idx].T @ n[idx])
        axis = canon_dir(vec[:, 0] if vec[:, 0] @ axis0 >= 0 else -vec[:, 0])
        point = line_point(n[idx], d[idx], axis)
        e1, e2 = axis_basis(axis)
        phi = np.degrees(np.arctan2(n[idx] @ e2, n[idx] @ e1)) % 180.0
        fit = fit_order(phi, tol, max_order)
        if fit is None:
            continue
        k, base = fit
        slots = (base + 180.0 / k * np.arange(k)) % 180.0
        rad = np.radians(slots)
        normals = np.cos(rad)[:, None] * e1 + np.sin(rad)[:, None] * e2
        offsets = -(normals @ point)
        gap = np.abs((phi[None, :] - slots[:, None] + 90.0) % 180.0 - 90.0)
        missing = np.nonzero(gap.min(axis=1) > tol)[0].astype(np.int64)
        ideal = Plane.from_unit(normals, offsets, validate=False).canonical()
        groups.append(
            DihedralGroup(
                readonly(point), readonly(axis), k, ideal, readonly(idx), readonly(missing)
            )
        )
        for slot in missing:
            cand_n = np.asarray(ideal.normal)[slot]
            cand_d = float(np.asarray(ideal.offset)[slot])
            dup = False
            if added_n:  # the slot duplicates a plane added before (one test for all of them)
                an, ad = np.array(added_n), np.array(added_d)
                same = angles_deg(cand_n[None], an)[0] <= tol
                sign = np.where(an @ cand_n >= 0.0, 1.0, -1.0)
                dup = bool((same & (np.abs(cand_d - sign * ad) <= dtol)).any())
            if not dup:
                added_n.append(cand_n)
                added_d.append(cand_d)
    add_n = np.array(added_n).reshape(-1, 3)
    add_d = np.array(added_d, dtype=np.float64)
    added = Plane.from_unit(add_n, add_d, validate=False)
    full = Plane.from_unit(np.concatenate([n, add_n]), np.concatenate([d, add_d]), validate=False)
    return DihedralCompletion(full, added, groups)


@dataclass(frozen=True, eq=False, slots=True)
class RotationAxes:
    r"""Rotational symmetries composed from pairs of mirror planes.

    Reflecting in plane ``i`` and then in plane ``j`` is the rotation about their intersection
    line by :math:`2\theta`, :math:`\theta \in (0°, 90°]` the angle between the planes (its
    inverse, reflecting in ``j`` first, is the rotation by :math:`-2\theta`).

    Attributes
    ----------
    point : ndarray
        Point of each axis closest to the origin.
    direction : ndarray
        Unit direction of each axis, oriented so that ``reflect_j ∘ reflect_i`` is the
        right-handed rotation by ``angle_deg`` about it.
    angle_deg : ndarray
        ``2θ`` in degrees, in ``(0, 180]``.
    pairs : ndarray of int64
        The plane indices ``(i, j)``, ``i < j``.

    Shapes
    ------
    - ``point``, ``direction``: ``(P, 3)``; ``angle_deg``: ``(P,)``; ``pairs``: ``(P, 2)``

    Examples
    --------
    >>> ax = rotation_axes(Plane([[1.0, 0, 0], [1.0, 1.0, 0]], 0.0))
    >>> ax.angle_deg, ax.pairs
    (array([90.]), array([[0, 1]]))
    """

    point: FloatArray
    direction: FloatArray
    angle_deg: FloatArray
    pairs: IntArray

    def matrices(self) -> FloatArray:
        """The rotations as 4×4 matrices (column vectors), shape ``(P, 4, 4)``.

        Examples
        --------
        >>> rotation_axes(Plane([[1.0, 0, 0], [0, 1.0, 0]], 0.0)).matrices()[0, :3, :3].round(6)
        array([[-1., -0.,  0.],
               [ 0., -1.,  0.],
               [ 0.,  0.,  1.]])
        """
        a = self.direction
        th = np.radians(self.angle_deg)[:, None, None]
        kx = np.zeros((len(a), 3, 3))
        kx[:, 0, 1], kx[:, 0, 2], kx[:, 1, 2] = -a[:, 2], a[:, 1], -a[:, 0]
        kx = kx - np.swapaxes(kx, 1, 2)
        rot = np.eye(3) + np.sin(th) * kx + (1 - np.cos(th)) * (kx @ kx)
        out = np.zeros((len(a), 4, 4))
        out[:, :3, :3] = rot
        out[:, :3, 3] = self.point - (rot @ self.point[:, :, None])[:, :, 0]
        out[:, 3, 3] = 1.0
        return out


def rotation_axes(planes: Any, *, parallel_tol_deg: float = 1e-6) -> RotationAxes:
    r"""The rotations that pairs of mirror planes compose to (axis = intersection line, 2θ).

    For planes with normals :math:`n_i, n_j` (signs aligned so :math:`n_i \cdot n_j \ge 0` is not
    required: the result is sign-invariant), the axis direction is
    :math:`a = n_i \times n_j / \lVert n_i \times n_j\rVert` and
    :math:`R_j R_i = \mathrm{Rot}(a, 2\angle(n_i, n_j))` with the oriented angle
    :math:`\angle(n_i, n_j) = \operatorname{atan2}(\lVert n_i\times n_j\rVert, n_i\cdot n_j)`. The
    result reports :math:`\theta \in (0, 90°]` and flips :math:`a` when the oriented angle is
    obtuse, so the rotation is unchanged. Parallel pairs (angle below ``parallel_tol_deg``)
    compose to translations and are skipped.

    Parameters
    ----------
    planes : Plane or array_like or Tensor
        Mirror planes ``(M,)`` or equations ``(M, 4)``.
    parallel_tol_deg : float
        Pairs closer to parallel than this are skipped.

    Returns
    -------
    RotationAxes
        One entry per non-parallel pair ``i < j``.

    Raises
    ------
    ShapeError
        On wrong shapes.
    ValueError
        If ``parallel_tol_deg`` is not positive.

    Shapes
    ------
    - ``planes``: ``(M,)``; result arrays have ``P <= M (M - 1) / 2`` rows.

    Examples
    --------
    >>> ax = rotation_axes(Plane([[1.0, 0, 0], [0, 1.0, 0]], [-1.0, 0.0]))
    >>> ax.point, ax.direction, ax.angle_deg
    (array([[1., 0., 0.]]), array([[0., 0., 1.]]), array([180.]))
    """
    func = "rotation_axes"
    n, d = plane_set(planes, func, "planes", need_offset=True)
    tol = check_positive(parallel_tol_deg, func, "parallel_tol_deg")
    ii, jj = np.triu_indices(len(n), k=1)
    ni, nj = n[ii], n[jj]
    cross = np.cross(ni, nj)
    sin = np.linalg.norm(cross, axis=1)
    dot = (ni * nj).sum(1)
    theta = angle_deg(ni, nj)
    keep = theta >= tol
    ii, jj, cross, sin, dot, theta = (
        ii[keep],
        jj[keep],
        cross[keep],
        sin[keep],
        dot[keep],
        theta[keep],
    )
    a = cross / sin[:, None] if len(sin) else np.zeros((0, 3))
    a = a * np.where(dot >= 0, 1.0, -1.0)[:, None]
    if len(a):
        lhs = np.stack([n[ii], n[jj], a], axis=1)
        rhs = np.stack([-d[ii], -d[jj], np.zeros(len(a))], axis=1)
        point = np.linalg.solve(lhs, rhs[:, :, None])[:, :, 0]
    else:
        point = np.zeros((0, 3))
    return RotationAxes(
        readonly(point + 0.0),
        readonly(a + 0.0),
        readonly(2.0 * theta),
        readonly(np.stack([ii, jj], axis=1).astype(np.int64).reshape(-1, 2)),
    )
