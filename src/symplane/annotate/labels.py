"""Per-image training labels of an annotated scene: its planes in each camera, and which it sees.

An annotation holds the scene's symmetry planes in the world frame. A training example is one
image with its planes in that image's camera frame (OpenCV: x right, y down, z forward) and the
visibility flag of each plane by the paper's Alg. 1 (:func:`symplane.visibility.visible_planes`).
:func:`image_labels` computes both for every frame of a :class:`~symplane.annotate.SceneImages`,
from the best geometry the frame carries:

``"depth"``
    A dense depth map (the synthetic scenes, a depth estimator): Alg. 1 exactly, on the valid
    pixels of the central crop.
``"sparse"``
    No depth map, but the structure-from-motion points the image observes
    (:class:`~symplane.annotate.SparseGeometry`): the same rule with each observed 3D point in the
    place of a pixel. The points counted are those in front of the camera whose keypoint lies in
    the image; a point belongs to the central crop when the pixel that holds its keypoint
    (``round(u), round(v)``, pixel centres at integers) is in the crop of
    :func:`~symplane.visibility.plane_side_counts`; each 3D point counts once. The side test is
    unchanged (at least ``min_fraction`` of the crop's points strictly on each side). The count
    test is scaled to the point density of the image: with ``N`` points observed in the whole
    ``H x W`` image, the crop needs ``ceil(min_pixels * N / (H * W))`` points (and at least one),
    i.e. as many points as ``min_pixels`` pixels hold at the image's own density. The dense rule
    asks that ``min_pixels`` of the crop's pixels carry geometry; at a point density ``N / (H W)``
    those pixels would carry that many points, so the sparse rule rejects the same near-empty
    crops. The density is measured over the whole image rather than over the crop on purpose:
    the crop's own density ``n_crop / n_pixels_crop`` makes the test ``n_crop >= min_pixels *
    n_crop / n_pixels_crop`` hold for any non-empty crop of at least ``min_pixels`` pixels, which
    tests nothing. Measured over all pixels (sky included), the density is lower than on the
    surfaces that carry points, so for points spread evenly over them the sparse count test is
    no stricter than the dense one.
``"none"``
    Neither: every plane is labelled not visible.

The planes keep the annotation's sign: ``planes_cam`` is the world plane moved by the pose
(:meth:`symplane.Plane.transform`), so a plane has the same positive side in every image, as
:attr:`symplane.synthetic.View.planes_cam` does. Orient them per image with
``labels.planes_cam.oriented_toward([0, 0, 0])`` (the camera's side) if needed.

``min_pixels=None`` (the default) is the rule the synthetic renderer uses for its ground truth
(:func:`symplane.synthetic.render_view`): the paper's 1000 pixels, scaled with the image area
below one megapixel, ``ceil(1000 * H * W / 10**6)`` clipped to ``[1, 1000]``, so labels of a
rendered scene agree with :attr:`symplane.synthetic.View.visible`, and a photo of a megapixel or
more uses the paper's 1000.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .._internal.checks import check_finite, check_fraction, check_instance, check_int, check_real
from .._internal.types import BoolArray, FloatArray, IntArray
from ..camera import scale_intrinsics
from ..camera._pinhole import check_rigid_pose
from ..errors import ArgumentTypeError, DegenerateInputError, ShapeError
from ..plane import Plane
from ..plane._sets import check_plane
from ..visibility import plane_side_counts
from ._distortion import pixel_rays
from .pipeline import SceneAnnotation
from .scene import Frame, SceneImages, SparseGeometry

__all__ = ["ImageLabels", "VisibilitySource", "frame_labels", "image_labels"]

#: Where a frame's visibility came from.
VisibilitySource = Literal["depth", "sparse", "none"]

# Plane.transform insists on an orthogonal R to 1e-9, poses are accepted as rigid to 1e-5
# (check_rigid_pose): an R visibly off orthogonal (well above float64 rounding, well inside
# Plane.transform's bound) is snapped to its nearest orthogonal matrix first. Exact poses
# (the renderer's, COLMAP's) are left alone, so their planes match View.planes_cam to the bit.
_ORTHO_TOL = 1e-12


@dataclass(frozen=True, eq=False)
class ImageLabels:
    """The labels of one image: the scene's planes in its camera frame and their visibility.

    Attributes
    ----------
    name : str
        The frame's name.
    planes_cam : Plane
        The planes in the camera frame (OpenCV), in the annotation's order and with its sign.
    visible : ndarray of bool
        Alg. 1 visibility of each plane.
    source : {"depth", "sparse", "none"}
        The geometry the visibility was computed from (see the module docstring).
    n_points : int
        Valid depth pixels (``"depth"``) or observed 3D points (``"sparse"``) in the central
        crop; 0 for ``"none"``.
    min_points : int
        The count ``n_points`` had to reach (the pixel threshold, or its sparse scaling); 0 for
        ``"none"``.

    Shapes
    ------
    - ``planes_cam``, ``visible``: ``(P,)``

    Examples
    --------
    >>> lab = ImageLabels("a", Plane([1.0, 0, 0], 0.0).reshape(1), np.array([True]), "depth",
    ...                   5000, 12)
    >>> lab.visible.shape, lab.source
    ((1,), 'depth')
    """

    name: str
    planes_cam: Plane[Any]
    visible: BoolArray
    source: VisibilitySource
    n_points: int
    min_points: int


def _area_min_pixels(height: int, width: int) -> int:
    # The synthetic renderer's default, written the same way so that both round alike.
    return max(1, min(1000, int(np.ceil(1000.0 * height * width / 1e6))))


def _crop_bounds(height: int, width: int, crop: float) -> tuple[int, int, int, int]:
    """Rows ``[r0, r1)`` and columns ``[c0, c1)`` of the central crop, as in Alg. 1's code."""
    # The same expression as symplane.visibility's crop, so a pixel is in both crops or neither.
    r0 = math.floor(height * (1.0 - crop) / 2.0 + 1e-9)
    c0 = math.floor(width * (1.0 - crop) / 2.0 + 1e-9)
    return r0, height - r0, c0, width - c0


def _alg1(
    n: int, pos: Any, neg: Any, min_count: int, min_fraction: float, n_planes: int
) -> BoolArray:
    """Alg. 1 from the counts: the rule of :func:`~symplane.visibility.visible_planes`."""
    need = min_fraction * n
    enough = n >= min_count and n > 0
    out: BoolArray = np.asarray(
        enough & (np.asarray(pos) >= need) & (np.asarray(neg) >= need), dtype=bool
    ).reshape(n_planes)
    return out


def _planes_to_camera(planes: Plane[Any], pose: FloatArray) -> Plane[Any]:
    rot, trans = pose[:3, :3], pose[:3, 3]
    if not float(np.abs(rot @ rot.T - np.eye(3)).max()) <= _ORTHO_TOL:
        u, _, vt = np.linalg.svd(rot)
        rot = u @ vt
    return planes.transform(rot, trans)


def _sparse_arrays(g: SparseGeometry, func: str) -> tuple[FloatArray, FloatArray, IntArray]:
    uv = np.asarray(g.uv, dtype=np.float64)
    xyz = np.asarray(g.xyz, dtype=np.float64)
    ids = np.asarray(g.point_ids)
    n = len(uv)
    if uv.shape != (n, 2) or xyz.shape != (n, 3) or ids.shape != (n,):
        raise ShapeError(
            f"{func}: `frame.sparse` must hold uv (N, 2), xyz (N, 3) and point_ids (N,); "
            f"got {uv.shape}, {xyz.shape} and {ids.shape}"
        )
    return uv, xyz, ids


def _sparse_counts(
    frame: Frame, g: SparseGeometry, planes_cam: Plane[Any], pose: FloatArray, crop: float
) -> tuple[int, int, Any, Any]:
    """``(points in the image, points in the crop, on the positive side, on the negative side)``."""
    uv, xyz, ids = _sparse_arrays(g, "frame_labels")
    with np.errstate(over="ignore", invalid="ignore"):  # non-finite points are dropped below
        x_cam = xyz @ pose[:3, :3].T + pose[:3, 3]
        # The pixel holding the keypoint: its centre is the nearest integer coordinate.
        col = np.floor(uv[:, 0] + 0.5)
        row = np.floor(uv[:, 1] + 0.5)
        ok = np.isfinite(x_cam).all(axis=1) & np.isfinite(uv).all(axis=1) & (x_cam[:, 2] > 0)
        ok &= (col >= 0) & (col < frame.width) & (row >= 0) & (row < frame.height)
    # A 3D point seen through two keypoints of one image is still one point.
    keep = np.flatnonzero(ok)
    keep = keep[np.unique(ids[keep], return_index=True)[1]]
    r0, r1, c0, c1 = _crop_bounds(frame.height, frame.width, crop)
    c, r = col[keep], row[keep]
    in_crop = keep[(r >= r0) & (r < r1) & (c >= c0) & (c < c1)]
    n_cam = np.asarray(planes_cam.normal).reshape(-1, 3)
    with np.errstate(over="ignore", invalid="ignore"):  # a huge point is still on one side
        s = x_cam[in_crop] @ n_cam.T + np.asarray(planes_cam.offset).reshape(-1)
    return len(keep), len(in_crop), (s > 0).sum(axis=0), (s < 0).sum(axis=0)


def _world_planes(value: Any, func: str, name: str) -> Plane[Any]:
    """``value`` as a flat numpy Plane ``(P,)`` of finite, real, unit-normal planes."""
    plane = check_plane(value, func, name)
    for part in (plane.normal, plane.offset):
        if np.iscomplexobj(part) or getattr(part, "is_complex", lambda: False)():
            raise ArgumentTypeError(f"{func}: `{name}` must be real; got dtype {part.dtype}")
    flat = plane.as_numpy().reshape(-1)
    check_finite(flat.normal, func, name)
    check_finite(flat.offset, func, name)
    norm = np.linalg.norm(np.asarray(flat.normal, dtype=np.float64), axis=-1)
    # Plane keeps its normals unit; an unchecked one (Plane.from_unit(validate=False)) may not
    # be, and a zero normal has no side at all. The bound tolerates float32/float16 storage.
    if norm.size and float(np.abs(norm - 1.0).max()) > 1e-3:
        raise DegenerateInputError(
            f"{func}: `{name}` must have unit normals; got norms in "
            f"[{float(norm.min()):.3g}, {float(norm.max()):.3g}]"
        )
    return flat


def _annotation_planes(annotation: Any, func: str) -> Plane[Any]:
    """The world planes of ``annotation``: a :class:`SceneAnnotation`'s, or a checked Plane."""
    if isinstance(annotation, SceneAnnotation):
        return annotation.planes
    if isinstance(annotation, Plane):
        return _world_planes(annotation, func, "annotation")
    raise ArgumentTypeError(
        f"{func}: `annotation` must be a SceneAnnotation or a Plane; got "
        f"{type(annotation).__name__}"
    )


def _check_visibility_thresholds(
    func: str, crop: Any, min_pixels: Any, min_fraction: Any
) -> tuple[float, int | None, float]:
    c = check_fraction(crop, func, "crop")
    mp = None if min_pixels is None else check_int(min_pixels, func, "min_pixels", low=0)
    frac = check_real(min_fraction, func, "min_fraction", low=0.0, high=0.5)
    return c, mp, frac


def frame_labels(
    planes: Plane[Any],
    frame: Frame,
    *,
    crop: float = 0.8,
    min_pixels: int | None = None,
    min_fraction: float = 0.05,
) -> ImageLabels:
    """The labels of one frame: world ``planes`` in its camera frame and their visibility.

    Parameters
    ----------
    planes : Plane
        Planes in the world frame of ``frame.cam_from_world``.
    frame : Frame
        A calibrated frame; its depth map is used when present, else its sparse points.
    crop : float
        Side fraction of the central crop, in ``(0, 1]`` (paper: 0.8).
    min_pixels : int, optional
        Minimum number of valid crop pixels (Alg. 1's 1000); default ``ceil(1000 * H * W /
        10**6)`` clipped to ``[1, 1000]``, the synthetic renderer's rule. For sparse points it
        is scaled to the image's point density (module docstring).
    min_fraction : float
        Minimum fraction of the crop's pixels (points) strictly on each side, in ``[0, 0.5]``.

    Returns
    -------
    ImageLabels
        ``source`` ``"depth"``, ``"sparse"`` or ``"none"``.

    Raises
    ------
    InvalidArgumentError
        If a threshold is out of range.
    ArgumentTypeError
        If ``planes`` is not a Plane (or is complex) or ``frame`` not a Frame.
    DegenerateInputError
        If the frame's pose is not rigid, or a plane's normal is not unit (zero).
    NonFiniteInputError
        If a plane holds NaN or inf.
    ShapeError
        If the depth map is not 2D or its ``valid`` mask has another shape, or the sparse
        arrays disagree in length.

    Shapes
    ------
    - ``planes``: ``(P,)`` (a single plane counts as ``P = 1``); ``planes_cam``, ``visible``:
      ``(P,)``

    Examples
    --------
    >>> from symplane.annotate import Frame
    >>> K = np.array([[50.0, 0, 49.5], [0, 50.0, 49.5], [0, 0, 1]])
    >>> f = Frame("a", K, np.eye(4), 100, 100, depth=np.full((100, 100), 2.0))
    >>> lab = frame_labels(Plane([[1.0, 0, 0], [1.0, 0, 0]], [0.0, -1.5]), f)
    >>> lab.visible, lab.source, lab.n_points, lab.min_points
    (array([ True, False]), 'depth', 6400, 10)
    """
    func = "frame_labels"
    crop_f, mp, frac = _check_visibility_thresholds(
        func, crop, min_pixels, min_fraction=min_fraction
    )
    flat = _world_planes(planes, func, "planes")
    check_instance(frame, Frame, func, name="frame")
    n_planes = int(flat.shape[0])
    pose = check_rigid_pose(frame.cam_from_world, func, "frame.cam_from_world")
    planes_cam = _planes_to_camera(flat, pose)
    if frame.depth is not None:
        h, w = np.shape(frame.depth)  # 2D: plane_side_counts refuses anything else
        if frame.distortion is None:
            k = frame.K  # a map at a uniform downscale of the image has its K scaled to it
            if (h, w) != (frame.height, frame.width):
                k = scale_intrinsics(k, (w / frame.width, h / frame.height))
            # Camera-frame planes with the identity pose: the renderer's own call, to the bit.
            c = plane_side_counts(
                planes_cam,
                depth=frame.depth,
                intrinsics=k,
                cam_from_world=np.eye(4),
                valid=frame.valid,
                crop=crop_f,
            )
        else:  # a distorted lens: each pixel's own ray
            c = plane_side_counts(
                planes_cam, point_map=_camera_points(frame), valid=frame.valid, crop=crop_f
            )
        need = _area_min_pixels(h, w) if mp is None else mp
        vis = _alg1(
            c.n_valid,
            c.n_positive,
            c.n_negative,
            min_count=need,
            min_fraction=frac,
            n_planes=n_planes,
        )
        return ImageLabels(frame.name, planes_cam, vis, "depth", int(c.n_valid), need)
    if frame.sparse is not None and len(frame.sparse):
        n_img, n_crop, pos, neg = _sparse_counts(
            frame, frame.sparse, planes_cam, pose=pose, crop=crop_f
        )
        px = _area_min_pixels(frame.height, frame.width) if mp is None else mp
        need = math.ceil(px * n_img / max(1, frame.height * frame.width))
        vis = _alg1(n_crop, pos, neg, min_count=need, min_fraction=frac, n_planes=n_planes)
        return ImageLabels(frame.name, planes_cam, vis, "sparse", n_crop, need)
    return ImageLabels(frame.name, planes_cam, np.zeros(n_planes, dtype=bool), "none", 0, 0)


def _camera_points(frame: Frame) -> FloatArray:
    """Camera-frame points of the depth map's pixels (NaN where the depth is invalid)."""
    depth = np.asarray(frame.depth, dtype=np.float64)
    h, w = depth.shape
    sx, sy = frame.depth_scale
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    uv = np.stack([(u + 0.5) / sx - 0.5, (v + 0.5) / sy - 0.5], axis=-1)
    rays, ok = pixel_rays(uv, np.asarray(frame.K, dtype=np.float64), frame.distortion)
    ok &= np.isfinite(depth) & (depth > 0)
    pts: FloatArray = np.where(ok[..., None], rays * depth[..., None], np.nan)
    return pts


def image_labels(
    annotation: SceneAnnotation | Plane[Any],
    scene: SceneImages,
    *,
    crop: float = 0.8,
    min_pixels: int | None = None,
    min_fraction: float = 0.05,
) -> list[ImageLabels]:
    """Training labels of every frame: the annotated planes in its camera and their visibility.

    Parameters
    ----------
    annotation : SceneAnnotation or Plane
        The annotation (its planes in document order), or world planes directly.
    scene : SceneImages
        The scene it annotates (same world frame).
    crop, min_pixels, min_fraction
        Alg. 1's thresholds, see :func:`frame_labels`.

    Returns
    -------
    list of ImageLabels
        One per frame, in frame order.

    Raises
    ------
    InvalidArgumentError, DegenerateInputError, ShapeError
        As :func:`frame_labels`, for any frame.

    Shapes
    ------
    - return: ``len(scene.frames)`` labels, each with ``P`` planes (``P`` the annotation's)

    Examples
    --------
    >>> from symplane.annotate import Frame, SceneImages
    >>> K = np.array([[50.0, 0, 49.5], [0, 50.0, 49.5], [0, 0, 1]])
    >>> scene = SceneImages([Frame("a", K, np.eye(4), 100, 100)], np.zeros((0, 3)))
    >>> [(lab.name, lab.source, lab.visible.tolist()) for lab in
    ...  image_labels(Plane([1.0, 0, 0], 0.0), scene)]
    [('a', 'none', [False])]
    """
    func = "image_labels"
    check_instance(scene, SceneImages, func, name="scene")
    planes = _annotation_planes(annotation, func)
    _check_visibility_thresholds(func, crop, min_pixels, min_fraction=min_fraction)
    return [
        frame_labels(planes, f, crop=crop, min_pixels=min_pixels, min_fraction=min_fraction)
        for f in scene.frames
    ]
