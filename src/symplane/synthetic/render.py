"""Camera sampling, CPU ray casting and per-view ground truth for synthetic scenes.

Conventions (OpenCV): the camera frame has x right, y down, z forward; pixel ``(u, v)`` has its
centre at integer coordinates (column ``u``, row ``v``); ``cam_from_world`` maps world points to
camera points, ``x_cam = R x_world + t``; ``depth`` is the z coordinate in the camera frame
(not the distance along the ray); invalid pixels (sky) have ``depth == 0`` and ``valid == False``.
"""

from __future__ import annotations

import importlib
import importlib.util
import weakref
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from .._optional import require
from .._types import BoolArray, FloatArray
from ..errors import InvalidArgumentError, ShapeError
from ..plane import Plane
from . import texture as tx
from .scenes import Scene

__all__ = [
    "Camera",
    "View",
    "has_embree",
    "plane_polygons",
    "render_view",
    "render_views",
    "sample_cameras",
]

Backend = Literal["auto", "embree", "numpy"]
Lighting = Literal["symmetric", "sun"]
#: Viewpoint ranges of :func:`sample_cameras`.
Variety = Literal["standard", "wide"]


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


def _check_size(size: Any, func: str) -> tuple[int, int]:
    if isinstance(size, (int, np.integer)) and not isinstance(size, bool):
        hw = (int(size), int(size))
    elif (
        isinstance(size, (tuple, list))
        and len(size) == 2
        and all(isinstance(s, (int, np.integer)) and not isinstance(s, bool) for s in size)
    ):
        hw = (int(size[0]), int(size[1]))
    else:
        raise ShapeError(
            f"{func}: `size` must be an int or a (height, width) pair of ints; got {size!r}"
        )
    if min(hw) < 8 or max(hw) > 8192:
        raise ShapeError(
            f"{func}: `size` must be between 8 and 8192 pixels per side; got (height, width) = {hw}"
        )
    return hw


@dataclass(frozen=True, eq=False)
class Camera:
    """A pinhole camera: intrinsics, pose and image size (OpenCV convention).

    Attributes
    ----------
    K : ndarray
        Intrinsic matrix ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``.
    cam_from_world : ndarray
        Rigid transform from world to camera coordinates.
    height, width : int
        Image size in pixels.

    Shapes
    ------
    - ``K``: ``(3, 3)``; ``cam_from_world``: ``(4, 4)``

    Examples
    --------
    >>> import numpy as np
    >>> from symplane.synthetic import Camera
    >>> cam = Camera(np.diag([100.0, 100.0, 1.0]), np.eye(4), 64, 64)
    >>> cam.center
    array([0., 0., 0.])
    """

    K: FloatArray
    cam_from_world: FloatArray
    height: int
    width: int

    @property
    def world_from_cam(self) -> FloatArray:
        """The inverse pose, ``(4, 4)``."""
        return _invert_rigid(self.cam_from_world)

    @property
    def center(self) -> FloatArray:
        """The camera centre in world coordinates, ``(3,)``."""
        r, t = self.cam_from_world[:3, :3], self.cam_from_world[:3, 3]
        out: FloatArray = -r.T @ t
        return out


def _invert_rigid(m: FloatArray) -> FloatArray:
    r, t = m[:3, :3], m[:3, 3]
    out = np.eye(4)
    out[:3, :3] = r.T
    out[:3, 3] = -r.T @ t
    return out


@dataclass(frozen=True, eq=False)
class View:
    """One rendered image with its exact ground truth.

    Attributes
    ----------
    rgb : ndarray of uint8
        The colour image.
    depth : ndarray of float64
        z-depth in the camera frame (OpenCV: z forward), 0 where ``valid`` is False.
    valid : ndarray of bool
        Pixels whose ray hit the scene.
    K : ndarray
        Intrinsics (pixel centres at integer coordinates).
    cam_from_world : ndarray
        World-to-camera rigid transform (x right, y down, z forward).
    planes_cam : Plane
        The scene's symmetry planes in the camera frame, in scene order.
    visible : ndarray of bool
        Which scene planes are visible in this view (the ArchSym rule, see :func:`render_view`).
    face_index : ndarray of int64
        Index of the scene-mesh face seen at each pixel, -1 for background.
    building : ndarray of bool
        Pixels that see the symmetric building (not clutter, not sky).
    name : str
        A name such as ``"view_0003"``.

    Shapes
    ------
    - ``rgb``: ``(H, W, 3)``; ``depth``, ``valid``, ``face_index``, ``building``: ``(H, W)``
    - ``K``: ``(3, 3)``; ``cam_from_world``: ``(4, 4)``; ``planes_cam``, ``visible``: ``(P,)``

    Examples
    --------
    >>> pytest = __import__("pytest"); _ = pytest.importorskip("trimesh")
    >>> from symplane.synthetic import make_scene, render_views
    >>> view = render_views(make_scene("facade", seed=0), 1, size=32, seed=0)[0]
    >>> view.rgb.shape, view.depth.dtype, view.planes_cam.shape
    ((32, 32, 3), dtype('float64'), (1,))
    """

    rgb: npt.NDArray[np.uint8]
    depth: FloatArray
    valid: BoolArray
    K: FloatArray
    cam_from_world: FloatArray
    planes_cam: Plane[npt.NDArray[Any]]
    visible: BoolArray
    face_index: npt.NDArray[np.int64]
    building: BoolArray
    name: str = "view"

    @property
    def height(self) -> int:
        """Image height in pixels."""
        return int(self.rgb.shape[0])

    @property
    def width(self) -> int:
        """Image width in pixels."""
        return int(self.rgb.shape[1])

    @property
    def camera(self) -> Camera:
        """The view's :class:`Camera`."""
        return Camera(self.K, self.cam_from_world, self.height, self.width)

    @property
    def world_from_cam(self) -> FloatArray:
        """The inverse pose, ``(4, 4)``."""
        return _invert_rigid(self.cam_from_world)

    def points_cam(self) -> FloatArray:
        """Unproject the depth map: camera-frame points ``depth * K^-1 [u, v, 1]``.

        Invalid pixels give the camera centre (zeros).

        Returns
        -------
        ndarray
            One 3D point per pixel, camera frame.

        Shapes
        ------
        - return: ``(H, W, 3)``

        Examples
        --------
        >>> pytest = __import__("pytest"); _ = pytest.importorskip("trimesh")
        >>> from symplane.synthetic import make_scene, render_views
        >>> view = render_views(make_scene("hall", seed=0), 1, size=16, seed=0)[0]
        >>> pts = view.points_cam()
        >>> bool((pts[..., 2] == view.depth).all())
        True
        """
        return _unproject(self.depth, self.K)

    def points_world(self) -> FloatArray:
        """The unprojected depth map in world coordinates (invalid pixels: the camera centre).

        Returns
        -------
        ndarray
            One 3D point per pixel, world frame.

        Shapes
        ------
        - return: ``(H, W, 3)``

        Examples
        --------
        >>> pytest = __import__("pytest"); _ = pytest.importorskip("trimesh")
        >>> from symplane.synthetic import make_scene, render_views
        >>> scene = make_scene("tower", seed=0)
        >>> view = render_views(scene, 1, size=16, seed=0)[0]
        >>> pts = view.points_world()[view.valid]
        >>> d = scene.planes.signed_distance(pts)      # (4, N): points on both sides
        >>> d.shape[0], bool((d > 0).any() and (d < 0).any())
        (4, True)
        """
        pc = self.points_cam()
        m = self.world_from_cam
        out: FloatArray = pc @ m[:3, :3].T + m[:3, 3]
        return out


def _unproject(depth: FloatArray, k: FloatArray) -> FloatArray:
    h, w = depth.shape
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    x = (u - k[0, 2] - k[0, 1] * (v - k[1, 2]) / k[1, 1]) / k[0, 0]
    y = (v - k[1, 2]) / k[1, 1]
    out: FloatArray = np.stack([x, y, np.ones_like(x)], axis=-1) * depth[..., None]
    return out


def _plane_visibility(
    depth: npt.ArrayLike,
    valid: npt.ArrayLike,
    K: npt.ArrayLike,
    planes_cam: Plane[Any],
    *,
    crop: float = 0.8,
    min_pixels: int | None = None,
    min_side_fraction: float = 0.05,
) -> BoolArray:
    """The visibility rule of ArchSym for ground-truth planes, from a depth map.

    A plane is visible if, in the central ``crop`` of the image (by side length), at least
    ``min_pixels`` pixels have valid depth and at least ``min_side_fraction`` of those pixels lie
    on each side of the plane.

    The paper uses 1000 pixels on full-size images. By default ``min_pixels`` scales with image
    area below one megapixel: ``ceil(1000 * H * W / 10**6)`` (at least 1), and is 1000 above.
    It applies :func:`symplane.visibility.visible_planes` with the area-scaled default.

    Parameters
    ----------
    depth : array_like
        z-depth map (camera frame).
    valid : array_like of bool
        Valid-depth mask.
    K : array_like
        Intrinsics.
    planes_cam : Plane
        Planes in the camera frame.
    crop : float
        Side fraction of the central crop, in (0, 1].
    min_pixels : int, optional
        Minimum number of valid pixels in the crop (default: area-scaled, see above).
    min_side_fraction : float
        Minimum fraction of those pixels on each side, in [0, 0.5].

    Returns
    -------
    ndarray of bool
        One flag per plane.

    Shapes
    ------
    - ``depth``, ``valid``: ``(H, W)``; ``K``: ``(3, 3)``; ``planes_cam``: ``(P,)``
    - return: ``(P,)``

    Raises
    ------
    ShapeError
        If ``depth`` and ``valid`` differ in shape or are not 2D.
    ValueError
        If ``crop`` or ``min_side_fraction`` is out of range.

    Examples
    --------
    >>> import numpy as np
    >>> from symplane import Plane
    >>> from symplane.synthetic.render import _plane_visibility
    >>> depth = np.full((100, 100), 5.0)
    >>> K = np.array([[50.0, 0, 49.5], [0, 50.0, 49.5], [0, 0, 1]])
    >>> planes = Plane([[1.0, 0, 0], [1.0, 0, 0]], [0.0, -3.8])   # x = 0 and x = 3.8
    >>> _plane_visibility(depth, depth > 0, K, planes)
    array([ True, False])
    """
    from ..visibility import visible_planes

    func = "_plane_visibility"
    d = np.asarray(depth, dtype=np.float64)
    ok = np.asarray(valid, dtype=bool)
    if d.ndim != 2 or ok.shape != d.shape:
        raise ShapeError(
            f"{func}: `depth` and `valid` must be (H, W) arrays of one shape; "
            f"got {d.shape} and {ok.shape}"
        )
    h, w = d.shape
    if min_pixels is None:
        min_pixels = max(1, min(1000, int(np.ceil(1000.0 * h * w / 1e6))))
    n_planes = planes_cam.shape[0] if planes_cam.ndim else 1
    # The public rule (symplane.visibility) on camera-frame planes, so the pose is the identity.
    out: BoolArray = visible_planes(
        planes_cam.as_numpy().reshape(n_planes),
        depth=d,
        intrinsics=np.asarray(K, dtype=np.float64),
        cam_from_world=np.eye(4),
        valid=ok,
        crop=crop,
        min_pixels=int(min_pixels),
        min_fraction=min_side_fraction,
    )
    return out


# --------------------------------------------------------------------------- ray casting
_INTERSECTORS: weakref.WeakKeyDictionary[Scene, Any] = weakref.WeakKeyDictionary()


def _resolve_backend(backend: Backend, func: str) -> str:
    if backend not in ("auto", "embree", "numpy"):
        raise InvalidArgumentError(
            f"{func}: `backend` must be 'auto', 'embree' or 'numpy'; got {backend!r}"
        )
    if backend == "embree" or (backend == "auto" and has_embree()):
        return "embree"
    return "numpy"


def _embree_faces(scene: Scene, origin: FloatArray, dirs: FloatArray) -> npt.NDArray[np.int64]:
    """First face hit by each ray (-1 for none) with embreex through trimesh (cached per scene)."""
    if scene not in _INTERSECTORS:
        require("trimesh", "render_view")
        require("embreex", "render_view(backend='embree')")
        module: Any = importlib.import_module("trimesh.ray.ray_pyembree")
        _INTERSECTORS[scene] = module.RayMeshIntersector(scene.mesh)
    unit = dirs / np.linalg.norm(dirs, axis=-1, keepdims=True)
    origins = np.broadcast_to(origin, unit.shape)
    return np.asarray(_INTERSECTORS[scene].intersects_first(origins, unit), dtype=np.int64)


def _exact_depth(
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


def _raster_numpy(
    scene: Scene, k: FloatArray, pose: FloatArray, h: int, w: int, chunk: int = 1 << 16
) -> tuple[npt.NDArray[np.int64], FloatArray]:
    """Pure-numpy ray casting of a pinhole camera's pixel centres (no acceleration library).

    Every triangle is tested only against the pixels inside its projected bounding box
    (triangles reaching behind the camera against all pixels), with a Möller–Trumbore test in
    camera coordinates, and a z-buffer keeps the nearest hit. Returns the face index (-1 for
    none) and the z-depth per pixel, row-major.
    """
    verts = np.asarray(scene.mesh.vertices, dtype=np.float64) @ pose[:3, :3].T + pose[:3, 3]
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


def _cast(
    scene: Scene, k: FloatArray, pose: FloatArray, h: int, w: int, backend: str
) -> tuple[npt.NDArray[np.int64], FloatArray, FloatArray]:
    """Face index, z-depth and world ray directions (z = 1 in the camera) of every pixel."""
    rot, trans = pose[:3, :3], pose[:3, 3]
    origin = -rot.T @ trans
    dirs = _unproject(np.ones((h, w)), k).reshape(-1, 3) @ rot  # rows: R^T d
    if backend == "embree":
        face = _embree_faces(scene, origin, dirs)
    else:
        face, _ = _raster_numpy(scene, k, pose, h, w)
    face, t = _exact_depth(scene, origin, dirs, face)
    return face, t, dirs


def _lights(scene: Scene, lighting: Lighting) -> FloatArray:
    rot = scene.world_from_local[:3, :3]
    if lighting == "sun":
        return (rot @ scene.appearance.sun)[None, :]
    local = scene.group @ scene.appearance.sun
    out: FloatArray = local @ rot.T
    return out


def _shade(
    scene: Scene,
    face: npt.NDArray[np.int64],
    t: FloatArray,
    dirs: FloatArray,
    origin: FloatArray,
    lighting: Lighting,
) -> FloatArray:
    """Linear RGB of every ray: folded procedural albedo times Lambertian light, or sky."""
    hit = face >= 0
    rgb = np.empty((len(face), 3))
    # Sky: a gradient in the ray's world elevation (invariant under vertical mirrors).
    elev = dirs[:, 2] / np.linalg.norm(dirs, axis=-1)
    sky_t = np.clip(elev * 2.0, 0.0, 1.0)[:, None]
    rgb[:] = (1 - sky_t) * np.array([0.78, 0.84, 0.92]) + sky_t * np.array([0.42, 0.58, 0.82])
    if not hit.any():
        return rgb
    fh = face[hit]
    pts = origin + t[hit, None] * dirs[hit]
    verts = np.asarray(scene.mesh.vertices, dtype=np.float64)
    tri = verts[np.asarray(scene.mesh.faces)[fh]]
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    nrm *= -np.sign(np.einsum("ij,ij->i", nrm, dirs[hit]))[:, None]  # face the camera
    to_local = scene.local_from_world
    pl = pts @ to_local[:3, :3].T + to_local[:3, 3]
    nl = nrm @ to_local[:3, :3].T
    on_building = fh < scene.n_building_faces
    q, n_q = pl.copy(), nl.copy()
    if on_building.any():
        qf, gi = tx.fold_points(pl[on_building], scene.group)
        q[on_building] = qf
        n_q[on_building] = np.einsum("nij,nj->ni", scene.group[gi], nl[on_building])
    # Clutter is textured in world coordinates (not symmetric).
    q[~on_building] = pts[~on_building]
    n_q[~on_building] = nrm[~on_building]
    albedo = tx.surface_albedo(q, n_q, scene.face_material[fh], scene.appearance)
    light = tx.shade(nrm, _lights(scene, lighting), scene.appearance.ambient)
    rgb[hit] = albedo * light[:, None]
    return rgb


def render_view(
    scene: Scene,
    camera: Camera,
    *,
    lighting: Lighting = "symmetric",
    backend: Backend = "auto",
    name: str = "view",
    antialias: int = 1,
    crop: float = 0.8,
    min_pixels: int | None = None,
    min_side_fraction: float = 0.05,
) -> View:
    """Ray-cast one view of a scene (one ray per pixel centre, or ``antialias**2`` per pixel).

    Parameters
    ----------
    scene : Scene
        The scene.
    camera : Camera
        Intrinsics, pose and image size.
    lighting : {"symmetric", "sun"}
        ``"symmetric"``: ambient plus the sun replicated over the symmetry group (the building's
        shading is then exactly symmetric). ``"sun"``: ambient plus one sun.
    backend : {"auto", "embree", "numpy"}
        Ray caster: embreex through trimesh (fast), or a pure-numpy caster that tests each
        triangle against the pixels of its projected bounding box (no extra dependency);
        ``"auto"`` uses embreex when it is importable. Hit depths are recomputed in float64 on
        the hit triangle either way, so both give the same depth to rounding.
    name : str
        The view's name.
    antialias : int
        Odd supersampling factor: the colour of a pixel is the mean over an
        ``antialias × antialias`` grid of rays (in linear space); depth, masks and face indices
        come from the central ray, which passes exactly through the pixel centre.
    crop, min_pixels, min_side_fraction
        Visibility thresholds (the ArchSym rule): a plane is visible if, in the central
        ``crop`` of the image (by side length), at least ``min_pixels`` pixels have valid depth
        and at least ``min_side_fraction`` of them lie on each side of it. ``min_pixels``
        defaults to ``ceil(1000 * H * W / 10**6)`` (1000 per megapixel, at least 1, at most
        1000), the paper's 1000 pixels scaled to the image area.

    Returns
    -------
    View
        Image, depth, masks, camera and per-view plane ground truth.

    Shapes
    ------
    - ``view.rgb``: ``(camera.height, camera.width, 3)``

    Raises
    ------
    ValueError
        If ``lighting`` or ``backend`` is unknown, or ``antialias`` is not an odd int in
        [1, 9].
    ImportError
        If trimesh, or embreex for ``backend="embree"``, is missing.

    Examples
    --------
    >>> pytest = __import__("pytest"); _ = pytest.importorskip("trimesh")
    >>> from symplane.synthetic import make_scene, render_view, sample_cameras
    >>> scene = make_scene("octagon", seed=1)
    >>> cam = sample_cameras(scene, 1, size=(24, 32), seed=0)[0]
    >>> render_view(scene, cam).depth.shape
    (24, 32)
    """
    func = "render_view"
    if lighting not in ("symmetric", "sun"):
        raise InvalidArgumentError(
            f"{func}: `lighting` must be 'symmetric' or 'sun'; got {lighting!r}"
        )
    kind = _resolve_backend(backend, func)
    if (
        isinstance(antialias, bool)
        or not isinstance(antialias, (int, np.integer))
        or antialias < 1
        or antialias % 2 == 0
        or antialias > 9
    ):
        raise InvalidArgumentError(
            f"{func}: `antialias` must be an odd int in [1, 9]; got {antialias!r}"
        )
    h, w = camera.height, camera.width
    k = np.asarray(camera.K, dtype=np.float64)
    pose = np.asarray(camera.cam_from_world, dtype=np.float64)
    rot, trans = pose[:3, :3], pose[:3, 3]
    origin = -rot.T @ trans
    s = int(antialias)
    c = (s - 1) / 2
    # Sub-pixel grid: sub-pixel u' = s u + c has its centre at pixel coordinate u + (k - c) / s.
    k_sub = np.array([[s, 0.0, c], [0.0, s, c], [0.0, 0.0, 1.0]]) @ k
    face_s, t_s, dirs_s = _cast(scene, k_sub, pose, h * s, w * s, kind)
    rgb_s = _shade(scene, face_s, t_s, dirs_s, origin, lighting)
    rgb = rgb_s.reshape(h, s, w, s, 3).mean(axis=(1, 3))
    mid = int(c)
    face = face_s.reshape(h, s, w, s)[:, mid, :, mid].reshape(-1)
    t = t_s.reshape(h, s, w, s)[:, mid, :, mid].reshape(-1)
    hit = face >= 0
    depth = np.where(hit, t, 0.0)
    img = np.round(np.clip(rgb, 0.0, 1.0) ** (1 / 1.1) * 255.0).astype(np.uint8)
    depth2 = depth.reshape(h, w)
    valid = hit.reshape(h, w)
    planes_cam = scene.planes.transform(rot, trans)
    visible = _plane_visibility(
        depth2,
        valid,
        k,
        planes_cam,
        crop=crop,
        min_pixels=min_pixels,
        min_side_fraction=min_side_fraction,
    )
    face2 = face.reshape(h, w)
    return View(
        rgb=img,
        depth=depth2,
        valid=valid,
        K=k.copy(),
        cam_from_world=pose.copy(),
        planes_cam=planes_cam,
        visible=visible,
        face_index=face2,
        building=valid & (face2 < scene.n_building_faces),
        name=name,
    )


# --------------------------------------------------------------------------- cameras
def _look_at(center: FloatArray, target: FloatArray, roll: float) -> FloatArray:
    forward = target - center
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    c, s = np.cos(roll), np.sin(roll)
    r_right, r_down = c * right + s * down, -s * right + c * down
    rot = np.stack([r_right, r_down, forward])
    pose = np.eye(4)
    pose[:3, :3] = rot
    pose[:3, 3] = -rot @ center
    return pose


def sample_cameras(
    scene: Scene,
    n_views: int,
    *,
    size: int | tuple[int, int],
    seed: int,
    backend: Backend = "auto",
    variety: Variety = "standard",
) -> list[Camera]:
    """Sample cameras looking at the building, as a photographer on the ground would.

    Positions lie around the building (tower, octagon), in front of it (facade: within ±30°
    of the front normal), or in front of either long side (hall, ±36°), at 1.8–3.0 bounding-sphere
    radii and 1.5 m to 0.8 building heights above ground. Each camera looks at the building's
    centre with a jitter of 5 % of the scene scale and a roll of about 2°; the field of view is
    varied around the one that frames the building (half-angle 0.85–1.25 times the framing one,
    clipped to 18–50°). A camera whose 8×8 probe rays hit the building less than 20 % of the
    time (occluded by clutter) is resampled (at most 10 tries; the best is kept).

    ``variety="wide"`` varies what photo collections vary, for detection benchmarks: distance
    1.2–4.5 radii, camera height 1.5 m to 1.3 building heights (so the pitch ranges from
    looking up to looking down), a look-at point anywhere within 0.45 radii of the centre
    horizontally and 0.35 building heights vertically, a field of view 0.45–1.3 times the
    framing one (zoomed-in, partial views), roll about 4°, and wider arcs (facade ±55°, hall
    ±50° about each long side). The building's placement and yaw come from the scene itself.

    Parameters
    ----------
    scene : Scene
        The scene.
    n_views : int
        Number of cameras, at least 1.
    size : int or (int, int)
        Image size: a side length, or ``(height, width)``.
    seed : int
        Seed of the camera sampler.
    backend : {"auto", "embree", "numpy"}
        Ray caster for the occlusion probe.
    variety : {"standard", "wide"}
        The range of viewpoints (see above).

    Returns
    -------
    list of Camera
        ``n_views`` cameras; ``K`` has ``fx = fy`` and the principal point at the image centre
        ``((W - 1) / 2, (H - 1) / 2)``.

    Shapes
    ------
    - each ``K``: ``(3, 3)``; each ``cam_from_world``: ``(4, 4)``

    Raises
    ------
    ValueError
        If ``n_views < 1``.
    TypeError
        If ``n_views`` or ``seed`` is not an int.
    ShapeError
        If ``size`` is not a positive int or pair of ints (8 to 8192).

    Examples
    --------
    >>> pytest = __import__("pytest"); _ = pytest.importorskip("trimesh")
    >>> from symplane.synthetic import make_scene, sample_cameras
    >>> cams = sample_cameras(make_scene("tower", seed=0), 2, size=64, seed=0)
    >>> len(cams), float(cams[0].K[0, 2])
    (2, 31.5)
    """
    func = "sample_cameras"
    _check_count(n_views, func)
    _check_seed(seed, func)
    h, w = _check_size(size, func)
    if variety not in ("standard", "wide"):
        raise InvalidArgumentError(
            f"{func}: `variety` must be 'standard' or 'wide'; got {variety!r}"
        )
    wide = variety == "wide"
    rng = np.random.default_rng([int(seed), 7] if not wide else [int(seed), 7, 1])
    rot = scene.world_from_local[:3, :3]
    shift = scene.world_from_local[:3, 3]
    top = float(scene.local_bounds[1, 2])
    # (facade arc, hall arc, distance range in radii, top height factor, fov factors, roll°)
    arcs = (np.radians(55), np.radians(50)) if wide else (np.pi / 6, np.pi / 5)
    dist_range = (1.2, 4.5) if wide else (1.8, 3.0)
    top_factor = 1.3 if wide else 0.8
    fov_range = (0.45, 1.3) if wide else (0.85, 1.25)
    roll_deg = 4.0 if wide else 2.0
    cams: list[Camera] = []
    for _ in range(n_views):
        best: tuple[float, Camera] = (-1.0, Camera(np.eye(3), np.eye(4), h, w))
        for _attempt in range(10):
            if scene.kind == "facade":
                az = -np.pi / 2 + rng.uniform(-arcs[0], arcs[0])
            elif scene.kind == "hall":
                az = rng.choice([-np.pi / 2, np.pi / 2]) + rng.uniform(-arcs[1], arcs[1])
            else:
                az = rng.uniform(0.0, 2.0 * np.pi)
            dist = rng.uniform(*dist_range) * scene.radius
            height = rng.uniform(1.5, max(2.0, top_factor * top))
            centre_l = np.array([dist * np.cos(az), dist * np.sin(az), height])
            centre = rot @ centre_l + shift
            if wide:  # look anywhere on the building: off-centre and partial views
                r, phi = 0.45 * scene.radius * np.sqrt(rng.uniform()), rng.uniform(0, 2 * np.pi)
                off_l = np.array([r * np.cos(phi), r * np.sin(phi), rng.uniform(-0.35, 0.35) * top])
                target = scene.center + rot @ off_l
            else:
                target = scene.center + rng.normal(0.0, 0.05 * scene.scale, size=3)
            pose = _look_at(centre, target, float(rng.normal(0.0, np.radians(roll_deg))))
            framing = np.arcsin(min(1.0, scene.radius / float(np.linalg.norm(target - centre))))
            lo_fov = np.radians(10 if wide else 18)
            half = np.clip(framing * rng.uniform(*fov_range), lo_fov, np.radians(50))
            f = 0.5 * min(h, w) / np.tan(half)
            k = np.array([[f, 0.0, (w - 1) / 2], [0.0, f, (h - 1) / 2], [0.0, 0.0, 1.0]])
            cam = Camera(k, pose, h, w)
            score = _probe(scene, cam, backend)
            if score > best[0]:
                best = (score, cam)
            if score >= 0.2:
                break
        cams.append(best[1])
    return cams


def _probe(scene: Scene, cam: Camera, backend: Backend) -> float:
    """Fraction of an 8 x 8 sub-sampled image of ``cam`` that sees the building."""
    sub = np.array([8.0 / cam.width, 8.0 / cam.height])
    k = np.diag([*sub, 1.0]) @ cam.K
    k[:2, 2] += 0.5 * sub - 0.5  # pixel centres: u' = (u + 0.5) s - 0.5
    face, _, _ = _cast(scene, k, cam.cam_from_world, 8, 8, _resolve_backend(backend, "probe"))
    return float(((face >= 0) & (face < scene.n_building_faces)).mean())


def _check_count(n_views: Any, func: str) -> None:
    if isinstance(n_views, bool) or not isinstance(n_views, (int, np.integer)):
        raise TypeError(f"{func}: `n_views` must be an int; got {type(n_views).__name__}")
    if n_views < 1:
        raise InvalidArgumentError(f"{func}: `n_views` must be >= 1; got {n_views}")


def _check_seed(seed: Any, func: str) -> None:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"{func}: `seed` must be an int; got {type(seed).__name__}")


def render_views(
    scene: Scene,
    n_views: int,
    *,
    size: int | tuple[int, int],
    seed: int,
    lighting: Lighting = "symmetric",
    backend: Backend = "auto",
    antialias: int = 1,
    crop: float = 0.8,
    min_pixels: int | None = None,
    min_side_fraction: float = 0.05,
    variety: Variety = "standard",
) -> list[View]:
    """Sample ``n_views`` cameras (:func:`sample_cameras`) and render them (:func:`render_view`).

    Parameters
    ----------
    scene : Scene
        The scene.
    n_views : int
        Number of views, at least 1.
    size : int or (int, int)
        A side length, or ``(height, width)``.
    seed : int
        Seed of the camera sampler; rendering itself is deterministic.
    lighting : {"symmetric", "sun"}
        See :func:`render_view`.
    backend : {"auto", "embree", "numpy"}
        See :func:`render_view`.
    antialias : int
        Odd supersampling factor, see :func:`render_view`.
    crop, min_pixels, min_side_fraction
        Visibility thresholds, see :func:`render_view`.
    variety : {"standard", "wide"}
        The range of viewpoints, see :func:`sample_cameras`.

    Returns
    -------
    list of View
        Views named ``"view_0000"``, ``"view_0001"``, ...

    Shapes
    ------
    - each ``rgb``: ``(H, W, 3)``; ``depth``, ``valid``: ``(H, W)``; ``visible``: ``(P,)``

    Raises
    ------
    ValueError
        If ``n_views < 1`` or ``lighting``/``backend`` is unknown.
    TypeError
        If ``n_views`` or ``seed`` is not an int.
    ShapeError
        If ``size`` is invalid.

    Examples
    --------
    >>> pytest = __import__("pytest"); _ = pytest.importorskip("trimesh")
    >>> from symplane.synthetic import make_scene, render_views
    >>> views = render_views(make_scene("hall", seed=2), 2, size=(24, 40), seed=5)
    >>> [v.name for v in views], views[0].rgb.dtype
    (['view_0000', 'view_0001'], dtype('uint8'))
    """
    cams = sample_cameras(scene, n_views, size=size, seed=seed, backend=backend, variety=variety)
    return [
        render_view(
            scene,
            cam,
            lighting=lighting,
            backend=backend,
            name=f"view_{i:04d}",
            antialias=antialias,
            crop=crop,
            min_pixels=min_pixels,
            min_side_fraction=min_side_fraction,
        )
        for i, cam in enumerate(cams)
    ]


# --------------------------------------------------------------------------- overlays
def _box_plane_polygon(corners: FloatArray, plane: Plane[Any]) -> FloatArray:
    """Polygon where a plane cuts a box given by its 8 corners (index bits = axes)."""
    sd = np.asarray(plane.signed_distance(corners))
    pts = []
    for i in range(8):
        for bit in (1, 2, 4):
            j = i | bit
            if j == i:
                continue
            a, b = sd[i], sd[j]
            if a == 0.0:
                pts.append(corners[i])
            if (a < 0 < b) or (b < 0 < a):
                pts.append(corners[i] + (a / (a - b)) * (corners[j] - corners[i]))
    if len(pts) < 3:
        return np.zeros((0, 3))
    poly = np.unique(np.round(np.array(pts), 12), axis=0)
    c = poly.mean(axis=0)
    n = np.asarray(plane.normal)
    e1 = np.cross(n, [0.0, 0.0, 1.0] if abs(n[2]) < 0.9 else [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    ang = np.arctan2((poly - c) @ e2, (poly - c) @ e1)
    out: FloatArray = poly[np.argsort(ang)]
    return out


def plane_polygons(view: View, scene: Scene, *, near: float = 1e-3) -> list[FloatArray]:
    """Each symmetry plane's cut through the building's bounding box, projected into the image.

    The box is the building's axis-aligned box in its local frame (so it is aligned with the
    planes). The polygon is clipped to the half-space in front of the camera (``z > near *
    scene.scale``) and projected with ``K``; vertices may lie outside the image. Useful to draw
    the ground truth, e.g. ``matplotlib.patches.Polygon(poly)``.

    Parameters
    ----------
    view : View
        A rendered view of ``scene``.
    scene : Scene
        The scene.
    near : float
        Near-plane distance, relative to the scene scale.

    Returns
    -------
    list of ndarray
        One polygon per scene plane, in pixel coordinates ``(u, v)``; empty ``(0, 2)`` when the
        plane's cut is entirely behind the camera.

    Shapes
    ------
    - each polygon: ``(k, 2)``, ``k = 0`` or ``3 <= k <= 8``

    Examples
    --------
    >>> pytest = __import__("pytest"); _ = pytest.importorskip("trimesh")
    >>> from symplane.synthetic import make_scene, plane_polygons, render_views
    >>> scene = make_scene("facade", seed=0)
    >>> view = render_views(scene, 1, size=32, seed=0)[0]
    >>> [p.shape[1] for p in plane_polygons(view, scene)]
    [2]
    """
    lo, hi = scene.local_bounds
    bits = np.array([[(i >> a) & 1 for a in range(3)] for i in range(8)], dtype=np.float64)
    local = lo + bits * (hi - lo)
    m = scene.world_from_local
    corners = local @ m[:3, :3].T + m[:3, 3]
    pose = view.cam_from_world
    z_near = near * scene.scale
    out: list[FloatArray] = []
    for plane in scene.planes.reshape(-1):
        poly = _box_plane_polygon(corners, plane)
        if len(poly) == 0:
            out.append(np.zeros((0, 2)))
            continue
        pc = poly @ pose[:3, :3].T + pose[:3, 3]
        clipped = []
        for i in range(len(pc)):
            a, b = pc[i], pc[(i + 1) % len(pc)]
            if a[2] > z_near:
                clipped.append(a)
            if (a[2] > z_near) != (b[2] > z_near):
                s = (z_near - a[2]) / (b[2] - a[2])
                clipped.append(a + s * (b - a))
        if len(clipped) < 3:
            out.append(np.zeros((0, 2)))
            continue
        c = np.array(clipped) @ view.K.T
        out.append(c[:, :2] / c[:, 2:3])
    return out
