"""Rendered views of synthetic scenes: shading, per-view ground truth and plane overlays.

Cameras come from :func:`sample_cameras` (module ``_cameras``) and are
:class:`symplane.camera.Camera` objects; rays are cast by the private module ``_raycast``. Both
are re-exported here, so ``symplane.synthetic.render.X`` keeps working for every public ``X``.

Conventions (OpenCV): the camera frame has x right, y down, z forward; pixel ``(u, v)`` has its
centre at integer coordinates (column ``u``, row ``v``); ``cam_from_world`` maps world points to
camera points, ``x_cam = R x_world + t``; ``depth`` is the z coordinate in the camera frame
(not the distance along the ray); invalid pixels (sky) have ``depth == 0`` and ``valid == False``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from .._internal.checks import check_fraction, check_instance, check_int, check_real
from .._internal.types import BoolArray, FloatArray
from ..camera import Camera
from ..camera._pinhole import cam_to_pixels, invert_rigid, transform_points
from ..camera._planes import clip_polygon_near
from ..errors import ArgumentTypeError, InvalidArgumentError, ShapeError
from ..plane import Plane
from ..visibility import visible_planes
from . import texture as tx
from ._cameras import Variety, sample_cameras
from ._raycast import Backend, cast, has_embree, resolve_backend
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

Lighting = Literal["symmetric", "sun"]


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
        """The view's :class:`~symplane.camera.Camera` (``K``, pose and image size), validated."""
        return Camera(self.K, self.cam_from_world, self.height, self.width)

    @property
    def world_from_cam(self) -> FloatArray:
        """The inverse pose, ``(4, 4)`` (:attr:`symplane.camera.Camera.world_from_cam`)."""
        return self.camera.world_from_cam

    def points_cam(self) -> FloatArray:
        """Unproject the depth map: camera-frame points ``depth * K^-1 [u, v, 1]``.

        Invalid pixels (depth 0) give the camera centre (zeros); this is
        :meth:`symplane.camera.Camera.unproject_cam` of :attr:`camera`.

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
        return self.camera.unproject_cam(self.depth)

    def points_world(self) -> FloatArray:
        """The unprojected depth map in world coordinates (invalid pixels: the camera centre).

        The points of :meth:`symplane.camera.Camera.unproject` of :attr:`camera`.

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
        return self.camera.unproject(self.depth).points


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
    albedo = tx.surface_albedo(q, n_q, scene.face_material[fh], appearance=scene.appearance)
    light = tx.shade(nrm, _lights(scene, lighting), scene.appearance.ambient)
    rgb[hit] = albedo * light[:, None]
    return rgb


def _check_view_options(
    func: str,
    lighting: Any,
    antialias: Any,
    crop: Any,
    min_pixels: Any,
    min_side_fraction: Any,
) -> None:
    """The rendering and visibility options of :func:`render_view`, checked before any work."""
    if lighting not in ("symmetric", "sun"):
        raise InvalidArgumentError(
            f"{func}: `lighting` must be 'symmetric' or 'sun'; got {lighting!r}"
        )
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
    check_fraction(crop, func, "crop")
    if min_pixels is not None:
        check_int(min_pixels, func, "min_pixels", low=0)
    check_real(min_side_fraction, func, "min_side_fraction", low=0.0, high=0.5)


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
    InvalidArgumentError
        If ``lighting`` or ``backend`` is unknown, ``antialias`` is not an odd int in [1, 9],
        ``crop`` is outside (0, 1], ``min_pixels`` negative or ``min_side_fraction`` outside
        [0, 0.5] (checked before anything is rendered).
    ArgumentTypeError
        If ``scene`` or ``camera`` is not a Scene / Camera, ``name`` not a str, or an option
        not a number (``min_pixels`` an int).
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
    check_instance(scene, Scene, func, name="scene")
    check_instance(camera, Camera, func, name="camera")
    if not isinstance(name, str):
        raise ArgumentTypeError(f"{func}: `name` must be a str; got {type(name).__name__}")
    _check_view_options(
        func,
        lighting,
        antialias,
        crop=crop,
        min_pixels=min_pixels,
        min_side_fraction=min_side_fraction,
    )
    kind = resolve_backend(backend, func, has_embree)  # this module's name, patchable in tests
    h, w = camera.height, camera.width
    k = np.asarray(camera.K, dtype=np.float64)
    pose = np.asarray(camera.cam_from_world, dtype=np.float64)
    rot, trans = pose[:3, :3], pose[:3, 3]
    origin = invert_rigid(pose)[:3, 3]  # the camera centre
    s = int(antialias)
    c = (s - 1) / 2
    # Sub-pixel grid: sub-pixel u' = s u + c has its centre at pixel coordinate u + (k - c) / s.
    # (This is scale_intrinsics(k, s) written as a product, which leaves k's bits alone at s = 1.)
    k_sub = np.array([[s, 0.0, c], [0.0, s, c], [0.0, 0.0, 1.0]]) @ k
    face_s, t_s, dirs_s = cast(scene, k_sub, pose, h=h * s, w=w * s, backend=kind)
    rgb_s = _shade(scene, face_s, t_s, dirs=dirs_s, origin=origin, lighting=lighting)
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
        planes_cam=planes_cam,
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
    func = "render_views"
    check_instance(scene, Scene, func, name="scene")
    _check_view_options(
        func,
        lighting,
        antialias,
        crop=crop,
        min_pixels=min_pixels,
        min_side_fraction=min_side_fraction,
    )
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
    check_instance(scene, Scene, "plane_polygons", name="scene")
    check_instance(view, View, "plane_polygons", name="view")
    near = check_real(near, "plane_polygons", "near", low=0.0)
    lo, hi = scene.local_bounds
    bits = np.array([[(i >> a) & 1 for a in range(3)] for i in range(8)], dtype=np.float64)
    local = lo + bits * (hi - lo)
    corners = transform_points(local, scene.world_from_local)
    z_near = near * scene.scale
    out: list[FloatArray] = []
    for plane in scene.planes.reshape(-1):
        poly = _box_plane_polygon(corners, plane)
        if len(poly) == 0:
            out.append(np.zeros((0, 2)))
            continue
        pc = transform_points(poly, view.cam_from_world)
        clipped = clip_polygon_near(pc, z_near, keep_on_plane=False)
        out.append(cam_to_pixels(clipped, view.K) if len(clipped) >= 3 else np.zeros((0, 2)))
    return out
