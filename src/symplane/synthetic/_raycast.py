"""CPU ray casting of synthetic scenes: embreex through trimesh, or a pure-numpy caster.

Both give, for every pixel centre of a pinhole camera (OpenCV conventions, see
:mod:`symplane.camera`), the index of the first mesh face hit (-1 for none) and its z-depth,
recomputed in float64 on the hit triangle so that the two backends agree to rounding.
"""

from __future__ import annotations

import importlib
import importlib.util
import weakref
from collections.abc import Callable
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from .._internal.optional import require
from .._internal.types import FloatArray
from ..camera._pinhole import invert_rigid, pixel_grid, pixel_rays, transform_points
from ..errors import InvalidArgumentError
from .scenes import Scene

__all__ = [
    "Backend",
    "cast",
    "embree_faces",
    "exact_depth",
    "has_embree",
    "raster_numpy",
    "resolve_backend",
]

Backend = Literal["auto", "embree", "numpy"]


def has_embree() -> bool:
    """Whether the embreex ray-casting backend is importable.

    Returns
    -------
    bool
        True if ``embreex`` is installed.

    Shapes
    ------
    - return: a Python bool.

    Examples
    --------
    >>> from symplane.synthetic import has_embree
    >>> isinstance(has_embree(), bool)
    True
    """
    return importlib.util.find_spec("embreex") is not None


_INTERSECTORS: weakref.WeakKeyDictionary[Scene, Any] = weakref.WeakKeyDictionary()


def resolve_backend(
    backend: Backend, func: str, embree_available: Callable[[], bool] = has_embree
) -> str:
    """The caster that ``backend`` names: ``"embree"`` or ``"numpy"``.

    ``"auto"`` means embree if ``embree_available()``; callers pass their module's
    ``has_embree`` so that a test that patches it there is obeyed.
    """
    if backend not in ("auto", "embree", "numpy"):
        raise InvalidArgumentError(
            f"{func}: `backend` must be 'auto', 'embree' or 'numpy'; got {backend!r}"
        )
    if backend == "embree" or (backend == "auto" and embree_available()):
        return "embree"
    return "numpy"


def embree_faces(scene: Scene, origin: FloatArray, dirs: FloatArray) -> npt.NDArray[np.int64]:
    """First face hit by each ray (-1 for none) with embreex through trimesh (cached per scene)."""
    if scene not in _INTERSECTORS:
        require("trimesh", "render_view")
        require("embreex", "render_view(backend='embree')")
        module: Any = importlib.import_module("trimesh.ray.ray_pyembree")
        _INTERSECTORS[scene] = module.RayMeshIntersector(scene.mesh)
    unit = dirs / np.linalg.norm(dirs, axis=-1, keepdims=True)
    origins = np.broadcast_to(origin, unit.shape)
    return np.asarray(_INTERSECTORS[scene].intersects_first(origins, unit), dtype=np.int64)


def exact_depth(
    scene: Scene, origin: FloatArray, dirs: FloatArray, face: npt.NDArray[np.int64]
) -> tuple[npt.NDArray[np.int64], FloatArray]:
    """Recompute the ray parameter of each hit on its face in float64 (drops grazing hits)."""
    face = face.copy()
    t = np.zeros(len(dirs))
    hit = face >= 0
    if hit.any():
        tri = np.asarray(scene.mesh.vertices, dtype=np.float64)[
            np.asarray(scene.mesh.faces)[face[hit]]
        ]
        nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        denom = np.einsum("ij,ij->i", nrm, dirs[hit])
        numer = np.einsum("ij,ij->i", nrm, tri[:, 0] - origin)
        scale = np.linalg.norm(nrm, axis=-1) * np.linalg.norm(dirs[hit], axis=-1)
        good = np.abs(denom) > 1e-12 * scale
        th = np.where(good, numer / np.where(good, denom, 1.0), 0.0)
        good &= th > 0
        idx = np.flatnonzero(hit)
        t[idx] = np.where(good, th, 0.0)
        face[idx[~good]] = -1
    return face, t


def raster_numpy(
    scene: Scene, k: FloatArray, pose: FloatArray, h: int, w: int, chunk: int = 1 << 16
) -> tuple[npt.NDArray[np.int64], FloatArray]:
    """Pure-numpy ray casting of a pinhole camera's pixel centres (no acceleration library).

    Every triangle is tested only against the pixels inside its projected bounding box
    (triangles reaching behind the camera against all pixels), with a Möller–Trumbore test in
    camera coordinates, and a z-buffer keeps the nearest hit. Returns the face index (-1 for
    none) and the z-depth per pixel, row-major.
    """
    verts = transform_points(np.asarray(scene.mesh.vertices, dtype=np.float64), pose)
    faces = np.asarray(scene.mesh.faces, dtype=np.int64)
    tri = verts[faces]  # (F, 3, 3) camera coordinates
    z = tri[..., 2]
    near = 1e-6 * scene.scale
    front = (z > near).all(axis=1)
    keep = (z > near).any(axis=1)
    proj = tri[..., :2] / np.where(z > near, z, 1.0)[..., None]
    uv = proj @ k[:2, :2].T + k[:2, 2]
    u0 = np.where(front, np.ceil(uv[..., 0].min(axis=1)), 0).clip(0, w)
    u1 = np.where(front, np.floor(uv[..., 0].max(axis=1)), w - 1).clip(-1, w - 1)
    v0 = np.where(front, np.ceil(uv[..., 1].min(axis=1)), 0).clip(0, h)
    v1 = np.where(front, np.floor(uv[..., 1].max(axis=1)), h - 1).clip(-1, h - 1)
    nu = (u1 - u0 + 1).astype(np.int64)
    nv = (v1 - v0 + 1).astype(np.int64)
    cand = np.flatnonzero(keep & (nu > 0) & (nv > 0))
    area = nu[cand] * nv[cand]
    zbuf = np.full(h * w, np.inf)
    fbuf = np.full(h * w, -1, dtype=np.int64)
    # Rays through the candidate pixels via K^-1 (not camera._pinhole.pixel_rays): the z-buffer
    # breaks ties between faces that share an edge by depths equal to rounding, so the rays must
    # keep these exact bits for renders to stay reproducible.
    kinv = np.linalg.inv(k)
    bounds = np.searchsorted(np.cumsum(area), np.arange(chunk, int(area.sum()) + chunk, chunk))
    lo = 0
    for hi in np.unique(np.append(bounds + 1, len(cand))):
        sel = cand[lo:hi]
        lo = int(hi)
        if len(sel) == 0:
            continue
        a = nu[sel] * nv[sel]
        owner = np.repeat(np.arange(len(sel)), a)
        local = np.arange(int(a.sum())) - np.repeat(np.cumsum(a) - a, a)
        pu = u0[sel][owner] + local % nu[sel][owner]
        pv = v0[sel][owner] + local // nu[sel][owner]
        d = np.stack([pu, pv, np.ones_like(pu)], axis=-1) @ kinv.T  # z = 1
        t0, t1, t2 = tri[sel, 0][owner], tri[sel, 1][owner], tri[sel, 2][owner]
        e1, e2 = t1 - t0, t2 - t0
        pvec = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, pvec)
        ok = np.abs(det) > 1e-14 * np.linalg.norm(e1, axis=-1) * np.linalg.norm(e2, axis=-1)
        inv = 1.0 / np.where(ok, det, 1.0)
        tvec = -t0
        bu = np.einsum("ij,ij->i", tvec, pvec) * inv
        qvec = np.cross(tvec, e1)
        bv = np.einsum("ij,ij->i", d, qvec) * inv
        depth = np.einsum("ij,ij->i", e2, qvec) * inv
        eps = 1e-9
        ok &= (bu >= -eps) & (bv >= -eps) & (bu + bv <= 1 + eps) & (depth > near)
        pix = (pv * w + pu).astype(np.int64)[ok]
        depth, fid = depth[ok], sel[owner[ok]]
        order = np.lexsort((fid, depth, pix))
        pix, depth, fid = pix[order], depth[order], fid[order]
        first = np.ones(len(pix), dtype=bool)
        first[1:] = pix[1:] != pix[:-1]
        pix, depth, fid = pix[first], depth[first], fid[first]
        better = depth < zbuf[pix]
        zbuf[pix[better]] = depth[better]
        fbuf[pix[better]] = fid[better]
    return fbuf, np.where(fbuf >= 0, zbuf, 0.0)


def cast(
    scene: Scene, k: FloatArray, pose: FloatArray, h: int, w: int, backend: str
) -> tuple[npt.NDArray[np.int64], FloatArray, FloatArray]:
    """Face index, z-depth and world ray directions (z = 1 in the camera) of every pixel."""
    origin = invert_rigid(pose)[:3, 3]  # the camera centre
    dirs = pixel_rays(*pixel_grid(h, w), k).reshape(-1, 3) @ pose[:3, :3]  # rows: R^T d
    if backend == "embree":
        face = embree_faces(scene, origin, dirs)
    else:
        face, _ = raster_numpy(scene, k, pose, h=h, w=w)
    face, t = exact_depth(scene, origin, dirs, face=face)
    return face, t, dirs
