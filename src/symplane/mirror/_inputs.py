"""Checked host arrays from the public functions' point, normal and mesh arguments."""

from __future__ import annotations

from typing import Any

import numpy as np

from .._internal.backend import to_numpy64
from .._internal.checks import check_finite, check_points, check_shape
from .._internal.types import FloatArray
from ..errors import ArgumentTypeError, DegenerateInputError, ShapeError
from ._surface import is_mesh, mesh_arrays, sample_triangles

__all__ = ["Inputs", "read_inputs"]


class Inputs:
    """Float64 points and unit normals (or None), the mesh if one was given, and the input.

    ``like`` is the array whose kind (numpy or torch), dtype and device the results follow;
    ``verts`` and ``faces`` are set for a mesh.
    """

    def __init__(
        self,
        points: FloatArray,
        normals: FloatArray | None,
        like: Any,
        mesh: tuple[FloatArray, Any] | None = None,
    ) -> None:
        self.points = points
        self.normals = normals
        self.like = like
        self.mesh = mesh


def _unit_normals(normals: Any, pts: FloatArray, func: str) -> FloatArray:
    nrm = to_numpy64(check_points(normals, func, "normals", xp=None))
    if nrm.shape != pts.shape:
        raise ShapeError(
            f"{func}: `normals` must have the shape of `points` {pts.shape}; got {nrm.shape}"
        )
    check_finite(nrm, func, "normals")
    nrm = nrm / np.maximum(np.abs(nrm).max(axis=1, keepdims=True), 1e-300)  # no overflow
    norm = np.linalg.norm(nrm, axis=1)
    if not bool((norm > 0).all()):
        raise DegenerateInputError(f"{func}: `normals` has {int((norm <= 0).sum())} zero rows")
    out: FloatArray = nrm / norm[:, None]
    return out


def read_inputs(
    points: Any,
    normals: Any,
    samples: int | None,
    gen: np.random.Generator,
    func: str,
    name: str = "points",
) -> Inputs:
    """Host float64 points and normals (a mesh is sampled by area), checked by name.

    With ``samples`` None a mesh is not sampled (``points`` and ``normals`` are then empty).
    """
    if is_mesh(points):
        if normals is not None:
            raise ArgumentTypeError(f"{func}: `normals` must be None for a mesh (they are its own)")
        verts, faces = mesh_arrays(points, func, name)
        if samples is None:
            empty = np.zeros((0, 3))
            return Inputs(empty, empty, empty, (verts, faces))
        pts, nrm, _ = sample_triangles(verts[faces], samples, gen, func=func, name=name)
        return Inputs(pts, nrm, pts, (verts, faces))
    arr = check_points(points, func, name, xp=None)
    check_shape(arr, func, name, spec="(N, 3)", trailing=(None, 3))
    if arr.ndim != 2:
        raise ShapeError(f"{func}: `{name}` must have shape (N, 3); got {tuple(arr.shape)}")
    check_finite(arr, func, name)
    pts = to_numpy64(arr)
    if normals is None:
        return Inputs(pts, None, arr)
    return Inputs(pts, _unit_normals(normals, pts, func), arr)
