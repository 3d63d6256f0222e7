"""Inputs of the annotation pipeline: calibrated frames with dense or sparse geometry.

A :class:`SceneImages` is what every source is converted to: a list of :class:`Frame` (image,
intrinsics ``K`` and OpenCV ``cam_from_world``, see :mod:`symplane.camera`) that carry either a
dense z-depth map (the synthetic scenes, or any depth estimator) or the sparse triangulated
keypoints of a structure-from-motion reconstruction (:class:`SparseGeometry`), plus scene points
for the scene scale and for drawing. Sources:

- :func:`scene_from_views`: rendered :class:`symplane.synthetic.View` objects in memory;
- :func:`load_synthetic`: a saved synthetic scene folder (the layout of
  :mod:`symplane.synthetic.io`: ``scene.json``, ``rgb/``, ``depth/``, ``valid/``);
- :func:`symplane.annotate.colmap.read_colmap` and :func:`~symplane.annotate.colmap.run_sfm`:
  COLMAP reconstructions (pycolmap).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import errors
from .._internal.checks import check_int, check_items, check_mapping
from .._internal.images import image_header
from .._internal.io import check_image_size, check_path, read_png, require_file, within
from .._internal.optional import require
from .._internal.types import BoolArray, FloatArray, ImageArray, IntArray
from ..camera import Camera, camera_center, unproject_depth
from ..errors import AnnotationInputError, ArgumentTypeError, FileFormatError
from ..plane import Plane
from ..plane._sets import check_plane
from ..synthetic.io import load_scene

__all__ = [
    "IMAGE_SUFFIXES",
    "AnnotationInputError",
    "Frame",
    "SceneImages",
    "SparseGeometry",
    "is_resized_size",
    "is_synthetic_folder",
    "list_images",
    "load_synthetic",
    "read_image",
    "scene_from_views",
]


#: File name suffixes (lower case) treated as images when listing a folder.
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".tif", ".tiff", ".bmp", ".webp")


@dataclass(frozen=True, eq=False)
class SparseGeometry:
    """Keypoints of one image that carry a triangulated 3D point.

    Attributes
    ----------
    uv : ndarray
        Keypoint pixel coordinates (OpenCV centres, full image resolution).
    xyz : ndarray
        The 3D point of each keypoint, world frame.
    point_ids : ndarray of int64
        Identifier of each 3D point (the same point seen in two images has the same id).

    Shapes
    ------
    - ``uv``: ``(N, 2)``; ``xyz``: ``(N, 3)``; ``point_ids``: ``(N,)``

    Examples
    --------
    >>> g = SparseGeometry(np.zeros((2, 2)), np.ones((2, 3)), np.array([4, 7]))
    >>> len(g)
    2
    """

    uv: FloatArray
    xyz: FloatArray
    point_ids: IntArray

    def __len__(self) -> int:
        return int(self.uv.shape[0])


@dataclass(frozen=True, eq=False)
class Frame:
    """One calibrated image with its geometry.

    Attributes
    ----------
    name : str
        Image name (unique within a scene).
    K : ndarray
        Intrinsics, OpenCV pixel centres, full resolution.
    cam_from_world : ndarray
        OpenCV pose ``x_cam = R x_world + t``.
    width, height : int
        Image size in pixels.
    image : ndarray of uint8 or None
        RGB pixels, or None to read them from ``path`` on demand.
    path : Path or None
        Image file.
    depth : ndarray or None
        z-depth map (0 or non-finite = invalid), in the world frame's units. It covers the whole
        image, at the image's size or at a uniformly scaled one (a map ``(h, w)`` holds the
        depth at the image pixel ``((u' + 0.5) W / w - 0.5, (v' + 0.5) H / h - 0.5)`` of its
        pixel ``(u', v')``, the pixel centres of a resize; see :func:`depth_scale`).
    valid : ndarray of bool or None
        Valid-depth mask, the depth map's size.
    sparse : SparseGeometry or None
        Triangulated keypoints.
    distortion : ndarray or None
        Lens distortion, OpenCV's coefficients ``(k1, k2, p1, p2[, k3[, k4, k5, k6]])`` (None:
        a pinhole camera). Pixel ``(u, v)`` sees the ray through the undistorted normalised
        point of ``K^-1 (u, v, 1)``; lifting from a depth map and visibility use it.

    Shapes
    ------
    - ``K``: ``(3, 3)``; ``cam_from_world``: ``(4, 4)``; ``image``: ``(H, W, 3)``;
      ``depth``, ``valid``: ``(H, W)`` or a uniform downscale ``(h, w)``; ``distortion``:
      ``(4,)``, ``(5,)`` or ``(8,)``

    Examples
    --------
    >>> f = Frame("a", np.eye(3), np.eye(4), 4, 3, image=np.zeros((3, 4, 3), np.uint8))
    >>> f.load_image().shape, f.has_depth, f.center
    ((3, 4, 3), False, array([0., 0., 0.]))
    >>> f.camera.height, f.camera.width
    (3, 4)
    """

    name: str
    K: FloatArray
    cam_from_world: FloatArray
    width: int
    height: int
    image: ImageArray | None = None
    path: Path | None = None
    depth: FloatArray | None = None
    valid: BoolArray | None = None
    sparse: SparseGeometry | None = None
    distortion: FloatArray | None = None

    @property
    def has_depth(self) -> bool:
        """Whether a dense depth map is attached."""
        return self.depth is not None

    @property
    def depth_scale(self) -> tuple[float, float]:
        """``(w / W, h / H)``, the depth map's size relative to the image's.

        ``(1, 1)`` without a depth map, or for one of the image's size.
        """
        shape = np.shape(self.depth) if self.depth is not None else ()
        if len(shape) != 2 or self.width <= 0 or self.height <= 0:
            return 1.0, 1.0  # none, or not a map (refused by whatever reads it)
        return shape[1] / self.width, shape[0] / self.height

    @property
    def camera(self) -> Camera:
        """The frame's :class:`~symplane.camera.Camera` (``K``, pose and image size), validated.

        Raises
        ------
        ShapeError, NonFiniteInputError, DegenerateInputError, InvalidArgumentError
            If the fields do not make a valid pinhole camera (see :class:`~symplane.camera.Camera`).
        """
        return Camera(self.K, self.cam_from_world, self.height, self.width)

    @property
    def center(self) -> FloatArray:
        """The camera centre in world coordinates, ``(3,)``."""
        return camera_center(self.cam_from_world)

    def load_image(self) -> ImageArray:
        """The RGB image, ``(H, W, 3)`` uint8 (read from ``path`` when not held in memory).

        Raises
        ------
        AnnotationInputError
            If the file cannot be read or its size differs from ``(height, width)``.
        """
        if self.image is not None:
            return self.image
        if self.path is None:
            raise AnnotationInputError(f"Frame {self.name!r}: has neither `image` nor `path`")
        img = read_image(self.path)
        if img.shape[:2] != (self.height, self.width):
            raise AnnotationInputError(
                f"Frame {self.name!r}: {str(self.path)!r} is {img.shape[1]}x{img.shape[0]} "
                f"pixels, but its camera is {self.width}x{self.height}"
            )
        return img


@dataclass(frozen=True, eq=False)
class SceneImages:
    """A scene ready for annotation: frames, scene points and optional reference planes.

    Attributes
    ----------
    frames : list of Frame
        The calibrated images; image pairs and candidates refer to them by index.
    points : ndarray
        Scene points (sparse SfM points, or a subsample of the depth maps), world frame.
    colors : ndarray of uint8
        RGB colour of each point.
    source : str
        ``"synthetic"``, ``"colmap"`` or ``"arrays"``.
    reference_planes : Plane or None
        Known planes (the synthetic ground truth), never used by the pipeline itself.
    metadata : dict
        Source-specific information (scene kind and scale, SfM statistics).

    Shapes
    ------
    - ``points``: ``(P, 3)``; ``colors``: ``(P, 3)``

    Examples
    --------
    >>> f = Frame("a", np.eye(3), np.eye(4), 4, 3)
    >>> s = SceneImages([f], np.array([[0.0, 0.0, 2.0], [0.0, 0.0, 4.0]]))
    >>> s.names, s.scale()
    (['a'], 3.0)
    """

    frames: list[Frame]
    points: FloatArray
    colors: ImageArray = field(default_factory=lambda: np.zeros((0, 3), np.uint8))
    source: str = "arrays"
    reference_planes: Plane[Any] | None = None
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def names(self) -> list[str]:
        """Frame names, in order."""
        return [f.name for f in self.frames]

    def __len__(self) -> int:
        return len(self.frames)

    def scale(self) -> float:
        """The scene scale: the median distance from a camera centre to the points it sees.

        Points seen by a frame are its sparse keypoints' 3D points, or (for depth maps) its
        scene points in front of it; without per-frame geometry, the distance from every camera to
        every scene point. SfM reconstructions have an arbitrary scale, so every tolerance of the
        pipeline (RANSAC threshold, clustering offset radius) is relative to this number.

        Returns
        -------
        float
            A positive, finite scale (``1.0`` when there is no geometry at all).

        Raises
        ------
        AnnotationInputError
            If a distance is not finite (a NaN point or pose) or the median is 0: never a
            silent fallback (the loaders refuse such files first).
        """
        dists: list[FloatArray] = []
        for f in self.frames:
            c = f.center
            if f.sparse is not None and len(f.sparse):
                dists.append(np.linalg.norm(f.sparse.xyz - c, axis=1))
            elif f.depth is not None:
                z = np.asarray(f.depth)
                ok = np.isfinite(z) & (z > 0)
                if f.valid is not None:
                    ok &= f.valid
                if ok.any():
                    # z-depth underestimates the distance off-axis; the median is what matters.
                    dists.append(z[ok][:: max(1, int(ok.sum()) // 5000)])
        if not dists and len(self.points):
            dists = [
                np.linalg.norm(self.points[None] - f.center[None, None], axis=2).ravel()
                for f in self.frames
            ]
        if not dists:
            return 1.0
        every = np.concatenate(dists)
        if not np.isfinite(every).all():
            # A NaN point or camera centre: the median would be NaN (once silently 1.0, and
            # every tolerance relative to it wrong). The loaders refuse such input; a scene
            # built by hand gets this error instead.
            raise AnnotationInputError(
                f"SceneImages.scale: {int((~np.isfinite(every)).sum())} of {every.size} "
                "camera-to-point distances are not finite (NaN or infinite points or poses)"
            )
        med = float(np.median(every))
        if not med > 0:
            raise AnnotationInputError(
                "SceneImages.scale: the median camera-to-point distance is 0 (every point "
                "sits at a camera centre); the scene has no scale"
            )
        return med


def is_resized_size(h: int, w: int, height: int, width: int) -> bool:
    """Whether ``(h, w)`` is the size of an ``(height, width)`` image resized by one factor.

    A resize by ``s`` rounds each side, ``w = round(width s)`` and ``h = round(height s)``, so
    ``|w height - h width| <= (height + width) / 2``; any other size is a different picture.

    Shapes
    ------
    - not applicable (sizes in pixels)

    Examples
    --------
    >>> is_resized_size(768, 1024, 2448, 3264), is_resized_size(1024, 768, 2448, 3264)
    (True, False)
    """
    return h >= 1 and w >= 1 and 2 * abs(w * height - h * width) <= height + width


def read_image(path: str | Path) -> ImageArray:
    """Read an image file as RGB uint8 (OpenCV; EXIF orientation ignored, as COLMAP does).

    Parameters
    ----------
    path : str or Path
        The image file: PNG, JPEG, TIFF, BMP or WebP (OpenCV decodes all but 8-bit PNG).

    Returns
    -------
    ndarray of uint8
        The pixels.

    Raises
    ------
    AnnotationInputError
        If the file does not exist or cannot be decoded.
    InvalidArgumentError
        If ``path`` is not a path (:class:`ArgumentTypeError`) or is the empty string.
    FileFormatError
        If the file is empty, larger than :data:`symplane.errors.MAX_FILE_BYTES`, not a PNG,
        JPEG, TIFF, BMP or WebP file (recognised by its first bytes; other formats are refused
        because their size cannot be checked before decoding), truncated or corrupt, declares
        more than :data:`symplane.errors.MAX_IMAGE_PIXELS` pixels (checked from its header,
        before anything is decoded or allocated), or is a symbolic link that leads out of its
        folder.

    Shapes
    ------
    - return: ``(H, W, 3)``

    Examples
    --------
    >>> import tempfile, os
    >>> from symplane.synthetic import write_png
    >>> p = os.path.join(tempfile.mkdtemp(), "x.png")
    >>> write_png(p, np.full((2, 3, 3), 7, np.uint8))
    >>> read_image(p).shape
    (2, 3, 3)
    """
    func = "read_image"
    p = check_path(path, func, "path")
    within(p.parent, p, func)  # a link that leads out of the file's folder is not followed
    require_file(p, func, AnnotationInputError)  # a FIFO or a folder is never opened
    where = f"{func}: {str(p)!r}"
    if p.stat().st_size > errors.MAX_FILE_BYTES:
        raise FileFormatError(
            f"{where} is {p.stat().st_size} bytes, more than symplane.errors.MAX_FILE_BYTES = "
            f"{errors.MAX_FILE_BYTES}"
        )
    raw = p.read_bytes()
    # The header is read (and the file checked for completeness) before any decoder runs, so
    # a damaged photo is an error naming it, and a decompression bomb allocates nothing.
    kind, size = image_header(raw, where)
    check_image_size(*size, where)
    if kind == "PNG":
        img = read_png(p)
        return np.ascontiguousarray(np.stack([img] * 3, -1) if img.ndim == 2 else img)
    cv2 = require("cv2", func)
    flags = cv2.IMREAD_COLOR | cv2.IMREAD_IGNORE_ORIENTATION
    try:
        bgr = cv2.imdecode(np.frombuffer(raw, np.uint8), flags)
    except cv2.error as err:  # a header that passed, and a body OpenCV refuses
        raise FileFormatError(f"{where} cannot be decoded as {kind} ({err})") from None
    if bgr is None:
        raise AnnotationInputError(f"{func}: cannot decode {str(p)!r} as an image")
    check_image_size(bgr.shape[0], bgr.shape[1], where)
    return np.ascontiguousarray(bgr[:, :, ::-1])


def list_images(folder: str | Path) -> list[Path]:
    """The image files directly in ``folder`` (by suffix, see :data:`IMAGE_SUFFIXES`), sorted.

    Parameters
    ----------
    folder : str or Path
        The folder to list (not recursively).

    Returns
    -------
    list of Path
        Sorted by name.

    Raises
    ------
    AnnotationInputError
        If ``folder`` is not a directory or holds no image.
    InvalidArgumentError
        If ``folder`` is not a path (:class:`ArgumentTypeError`) or is the empty string.
    FileFormatError
        If an image file is a symbolic link that leads outside ``folder`` (nothing outside
        the folder is read; links to files inside it are fine). FIFOs, sockets and folders
        are not images and are left out.

    Shapes
    ------
    - return: a list of ``M >= 1`` paths

    Examples
    --------
    >>> import tempfile
    >>> list_images(tempfile.mkdtemp())
    Traceback (most recent call last):
    ...
    symplane.errors.AnnotationInputError: list_images: ... holds no image files ...
    """
    return image_files(folder, "list_images", "folder")


def image_files(folder: Any, func: str, name: str) -> list[Path]:
    """:func:`list_images` for the argument ``name`` of the public function ``func``."""
    root = check_path(folder, func, name, file=False)
    if not root.is_dir():
        raise AnnotationInputError(f"{func}: {str(root)!r} is not a directory (`{name}`)")
    # Regular files only (is_file follows links and skips FIFOs, sockets and folders); a link
    # that leads out of the folder is refused, never followed.
    files = sorted(p for p in root.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
    for p in files:
        within(root, p, func)
    if not files:
        raise AnnotationInputError(
            f"{func}: {str(root)!r} holds no image files "
            f"(suffixes {', '.join(IMAGE_SUFFIXES)}; `{name}`)"
        )
    return files


def is_synthetic_folder(folder: str | Path) -> bool:
    """Whether ``folder`` is a saved synthetic scene (it has a ``scene.json``).

    Parameters
    ----------
    folder : str or Path
        The folder to test.

    Returns
    -------
    bool
        True for the layout of :mod:`symplane.synthetic.io`.

    Raises
    ------
    InvalidArgumentError
        If ``folder`` is not a path (:class:`ArgumentTypeError`) or is the empty string.

    Shapes
    ------
    - return: a Python bool

    Examples
    --------
    >>> import tempfile
    >>> is_synthetic_folder(tempfile.mkdtemp())
    False
    """
    return (
        check_path(folder, "is_synthetic_folder", "folder", file=False) / "scene.json"
    ).is_file()


def _depth_points(frames: Sequence[Frame], stride: int) -> tuple[FloatArray, ImageArray]:
    pts: list[FloatArray] = []
    cols: list[ImageArray] = []
    for f in frames:
        if f.depth is None:
            continue
        pm = unproject_depth(f.depth, f.K, f.cam_from_world, valid=f.valid)
        sl = (slice(stride // 2, None, stride), slice(stride // 2, None, stride))
        ok = pm.valid[sl]
        pts.append(pm.points[sl][ok])
        cols.append(f.load_image()[sl][ok])
    if not pts:
        return np.zeros((0, 3)), np.zeros((0, 3), np.uint8)
    return np.concatenate(pts), np.concatenate(cols)


# What scene_from_views reads from each view.
_VIEW_FIELDS = ("rgb", "depth", "valid", "K", "cam_from_world")


def scene_from_views(
    views: Sequence[Any],
    *,
    reference_planes: Plane[Any] | None = None,
    point_stride: int = 4,
    metadata: dict[str, Any] | None = None,
) -> SceneImages:
    """Wrap rendered views as a scene.

    Views are anything with ``rgb``, ``depth``, ``valid``, ``K``, ``cam_from_world`` and
    ``name``, such as :class:`symplane.synthetic.View`.

    Parameters
    ----------
    views : sequence of View
        The views.
    reference_planes : Plane, optional
        Ground-truth planes, kept for reporting only.
    point_stride : int
        Scene points are every ``point_stride``-th pixel of each depth map in each direction.
    metadata : dict, optional
        Stored as :attr:`SceneImages.metadata`.

    Returns
    -------
    SceneImages
        ``source = "synthetic"``.

    Raises
    ------
    AnnotationInputError
        If ``views`` is empty.
    InvalidArgumentError
        If ``point_stride`` is not an integer >= 1; :class:`ArgumentTypeError` if ``views`` is
        not a sequence of views, ``reference_planes`` not a Plane or ``metadata`` not a dict.

    Shapes
    ------
    - per view: ``rgb`` ``(H, W, 3)``; ``depth``, ``valid`` ``(H, W)``

    Examples
    --------
    >>> pytest = __import__("pytest"); _ = pytest.importorskip("trimesh")
    >>> from symplane.synthetic import make_scene, render_views
    >>> scene = make_scene("facade", seed=0)
    >>> s = scene_from_views(render_views(scene, 2, size=32, seed=0))
    >>> len(s), s.frames[0].has_depth, s.points.shape[1]
    (2, True, 3)
    """
    func = "scene_from_views"
    items = check_items(views, func, "views")
    if not items:
        raise AnnotationInputError(f"{func}: `views` is empty")
    for i, v in enumerate(items):
        missing = [a for a in _VIEW_FIELDS if not hasattr(v, a)]
        if missing:
            raise ArgumentTypeError(
                f"{func}: `views[{i}]` must be a View (with {', '.join(_VIEW_FIELDS)}); got "
                f"{type(v).__name__} without {missing[0]}"
            )
    if reference_planes is not None:
        check_plane(reference_planes, func, "reference_planes")
    stride = check_int(point_stride, func, "point_stride", low=1)
    meta = {} if metadata is None else dict(check_mapping(metadata, func, "metadata"))
    frames = []
    for i, v in enumerate(items):
        rgb = np.asarray(v.rgb, dtype=np.uint8)
        frames.append(
            Frame(
                name=str(getattr(v, "name", f"view_{i:04d}")),
                K=np.asarray(v.K, dtype=np.float64),
                cam_from_world=np.asarray(v.cam_from_world, dtype=np.float64),
                width=int(rgb.shape[1]),
                height=int(rgb.shape[0]),
                image=rgb,
                depth=np.asarray(v.depth, dtype=np.float64),
                valid=np.asarray(v.valid, dtype=bool),
            )
        )
    pts, cols = _depth_points(frames, stride)
    return SceneImages(frames, pts, cols, "synthetic", reference_planes, meta)


def load_synthetic(path: str | Path, *, point_stride: int = 4) -> SceneImages:
    """Load a saved synthetic scene folder (``scene.json``, ``rgb/``, ``depth/``, ``valid/``).

    The layout is the one written by :func:`symplane.synthetic.save_scene`; the folder's
    ground-truth planes become :attr:`SceneImages.reference_planes`.

    Parameters
    ----------
    path : str or Path
        The scene folder.
    point_stride : int
        See :func:`scene_from_views`.

    Returns
    -------
    SceneImages
        The scene, with ``metadata`` holding ``kind``, ``seed`` and ``scale`` from
        ``scene.json``.

    Raises
    ------
    AnnotationInputError
        If the folder, its ``scene.json`` or a view's file is missing.
    InvalidArgumentError
        If ``path`` is not a path or ``point_stride`` not an integer >= 1.
    FileFormatError
        If ``scene.json`` is of another format or version, or a file is truncated or corrupt
        (as :func:`symplane.synthetic.load_scene`).

    Shapes
    ------
    - as :func:`scene_from_views`

    Examples
    --------
    >>> import tempfile
    >>> load_synthetic(tempfile.mkdtemp())
    Traceback (most recent call last):
    ...
    symplane.errors.AnnotationInputError: load_synthetic: cannot load ...: ... no scene.json ...
    >>> pytest = __import__("pytest"); _ = pytest.importorskip("trimesh")
    >>> from symplane.synthetic import make_scene, render_views, save_scene
    >>> scene = make_scene("hall", seed=0)
    >>> root = save_scene(tempfile.mkdtemp() + "/h", scene, render_views(scene, 2, size=32, seed=0))
    >>> s = load_synthetic(root)
    >>> s.metadata["kind"], s.reference_planes.shape
    ('hall', (2,))
    """
    func = "load_synthetic"
    path = check_path(path, func, "path")
    check_int(point_stride, func, "point_stride", low=1)
    try:
        saved = load_scene(path)
    except FileFormatError:
        raise  # names the file and the field already
    except (FileNotFoundError, ValueError, KeyError, OSError) as err:
        raise AnnotationInputError(f"load_synthetic: cannot load {str(path)!r}: {err}") from err
    meta = {
        "kind": saved.kind,
        "seed": saved.seed,
        "scale": float(saved.metadata.get("scale", float("nan"))),
        "root": str(saved.root),
    }
    return scene_from_views(
        saved.views, reference_planes=saved.planes, point_stride=point_stride, metadata=meta
    )
