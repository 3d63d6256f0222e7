r"""Dense depth for annotation: a plane sweep against each image's best calibrated neighbours.

The paper lifts the matches with a dense depth map per image. Photos come with the cameras and
the sparse points of structure from motion; :func:`stereo_depth` turns them into a depth map per
image on the CPU, and :func:`dense_depth` is what :func:`~symplane.annotate.annotate_scene`
(``depth=``) and ``symplane annotate --depth`` call: stereo, maps read from a folder
(:mod:`symplane.annotate.depth_io`), or none (sparse lifting).

Method
------
For each image ``i`` (working copy: longest side ``max_size``, undistorted, gray):

1. **Neighbours.** Every other image ``j`` is scored by the SfM points both observe, each point
   weighted by its triangulation angle ``theta`` (the angle between its rays to the two camera
   centres): ``w = min(1, (theta / 4 deg)^2) min(1, (15 deg / theta)^2)`` for
   ``min_angle_deg <= theta <= 45 deg``, else 0. Small angles give little parallax (depth
   resolution), large ones views too different for a window to match (foreshortening); the
   weight is full from 4 to 15 degrees. The ``n_neighbors`` best are used.
2. **Plane families.** Planes ``n . X = d`` (reference camera frame) are swept in families of
   one normal ``n``: the fronto-parallel planes ``n = (0, 0, 1)`` over the z-depths of the
   image's SfM points (0.5th to 99.5th percentile, widened by ``margin`` on both sides); the
   ground, when the cameras agree on an up direction (photos are taken upright) and the SfM
   points hold a plane facing it; and the dominant planes of the remaining points (RANSAC).
   A slanted family is kept when it is more than 30 degrees from the others and the depth
   range meets it in a tenth of the image; its offsets span its points'. Up to
   ``plane_directions`` families. A slanted surface seen obliquely foreshortens a
   fronto-parallel window; its own family does not.
3. **Plane sweep** against each neighbour. Plane ``n . X = d_k`` of the reference camera maps
   its pixel ``p`` to the neighbour's ``H_k p`` with

   .. math::

       H_k = K_j \left(R + \frac{t\, n^T}{d_k}\right) K_i^{-1},

   ``(R, t)`` the pose of ``j`` relative to ``i``, for offsets uniform in ``1 / d`` (uniform in
   parallax: consecutive planes move a pixel by at most ``step_px`` in the neighbour, at most
   ``max_planes`` planes). The neighbour is warped by ``H_k`` and compared with the reference
   by zero-mean normalised cross-correlation over ``window x window`` windows (box filters:
   ``NCC = cov(I, J) / (sigma_I sigma_J)``). Per pixel, the plane of the highest NCC wins; a
   parabola through it and its two neighbours refines it to a fraction of a plane (in ``1 /
   d``), and the depth is ``z = d / (n . K_i^-1 p)``. A pixel keeps this two-view depth
   ``z_ij`` only if the NCC is at least ``min_ncc``, the reference window is textured (gray
   standard deviation at least ``min_texture``), the winner is not the first or last plane,
   the depth is within the fronto-parallel range and the window lies inside both images and in
   front of both cameras. Across families, the higher NCC wins.
4. **Multi-view consistency.** With estimates ``z_ij`` from ``k`` neighbours at a pixel and
   ``m`` their median, the agreeing set is ``A = {j : |z_ij - m| <= tau m}`` (``tau`` =
   ``tolerance``). The pixel is kept when a majority agrees, ``|A| > k / 2``, with the mean of
   ``A`` as its depth; two neighbours must agree to within ``2 tau``, three need two of them.
5. **Left-right (forward-backward) consistency.** Each kept pixel ``p`` of ``i`` is lifted to
   ``X`` and projected into every image ``j`` it was compared with (its neighbours, and the
   images that used it as a neighbour): ``q = pi_j(X)``, with depth ``z_j(X)`` in ``j``. The
   view ``j`` confirms ``p`` when its own map, computed with ``j`` as the reference, holds a
   depth at ``q`` or one of its eight neighbouring pixels (a one-pixel reprojection tolerance)
   with ``|z_j(q) - z_j(X)| <= tau z_j(X)``. Pixels confirmed in fewer than
   ``min_views`` views (the reference counts as one) are dropped. This is the classic
   left-right check of two-view stereo, generalised to any camera pair.
6. The maps are resampled from the undistorted working grid to the image's (distorted) working
   grid and stored as float32, 0 where no consistent depth was found.

Forward motion (walking towards a building, as in the Berlin photos) puts the epipoles inside
the images, where rectified stereo (OpenCV's ``stereoRectify`` with semi-global matching) cannot
rectify; the plane sweep needs no rectification. ``benchmarks/bench_depth.py`` measures both.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .._internal.checks import check_bool, check_callable, check_instance, check_int, check_real
from .._internal.optional import require
from .._internal.types import BoolArray, FloatArray
from ..camera import scale_intrinsics
from ..errors import ArgumentTypeError, InvalidArgumentError
from ._distortion import pixel_rays
from ._settings import ExecutorLike, check_executor, check_workers
from .candidates import ProgressFn, _iterate
from .scene import Frame, SceneImages

__all__ = [
    "DepthMaps",
    "DepthRecord",
    "DepthSettings",
    "DepthSource",
    "stereo_depth",
    "working_size",
]

Float32Array = npt.NDArray[np.float32]

#: What :func:`dense_depth` accepts: ``"stereo"``, ``"sparse"`` or a folder of depth maps.
DepthSource = str | Path

# Triangulation angles between which a shared point counts fully, and above which not at all.
_FULL_ANGLE_DEG = 4.0
_WIDE_ANGLE_DEG = 15.0
_MAX_ANGLE_DEG = 45.0
# Fewest SfM points an image needs for its depth range, and a neighbour's least shared score.
_MIN_RANGE_POINTS = 8
_MIN_SCORE = 4.0
# Side of the coarse grid (working pixels) on which each plane's valid region is computed.
_CELL = 8
# Fewest planes a sweep uses (the parabola needs an interior winner).
_MIN_PLANES = 8
# Slanted plane families: RANSAC trials, the fewest points and share of the points a plane
# needs, the least slant from fronto-parallel, and the seed of the sampling.
_RANSAC_TRIALS = 200
_MIN_PLANE_POINTS = 30
_MIN_PLANE_SHARE = 0.2
_SLANT_DEG = 30.0
_GROUND_TILT_DEG = 15.0
_UP_AGREEMENT = 0.9
# Least share of the image a slanted family must meet within the depth range.
_MIN_SEEN = 0.1
# The pixels of a neighbour's map the left-right check looks at around a projection.
_NEIGHBOURHOOD = tuple((dv, du) for dv in (-1, 0, 1) for du in (-1, 0, 1))
_DIRECTION_SEED = 21
# Below this NCC denominator a window is flat (no correlation defined).
_EPS = 1e-6


@dataclass(frozen=True)
class DepthSettings:
    """Settings of :func:`stereo_depth` (the method is in the module docstring).

    Attributes
    ----------
    max_size : int
        Longest side of the working images and of the maps (the 1024 pixels the time goal
        is set at).
    n_neighbors : int
        Neighbours each image is swept against (at least 2 to fuse two-view estimates).
    window : int
        Side of the NCC window in working pixels (odd).
    min_ncc : float
        Least NCC of a kept two-view depth.
    step_px : float
        Largest displacement, in working pixels of the neighbour, between consecutive planes.
    max_planes : int
        Most planes per sweep (the step grows beyond it).
    tolerance : float
        Relative depth agreement ``tau`` of both consistency checks.
    min_views : int
        Views (the reference included) whose own depth maps must confirm a pixel (1: no
        left-right check).
    margin : float
        Factor by which the SfM points' depth range is widened on both sides.
    min_texture : float
        Least gray standard deviation (in ``[0, 1]`` units) of a reference window.
    plane_directions : int
        Plane families swept per image: the fronto-parallel one and up to
        ``plane_directions - 1`` dominant slanted planes of its SfM points (a ground, a wall
        seen at an angle), where a fronto-parallel window would be foreshortened.
    min_angle_deg : float
        Least triangulation angle of a shared point in the neighbour score.

    Examples
    --------
    >>> DepthSettings().n_neighbors, DepthSettings().max_size
    (2, 1024)
    >>> DepthSettings(window=4)
    Traceback (most recent call last):
    ...
    symplane.errors.InvalidArgumentError: DepthSettings: `window` must be odd; got 4
    """

    max_size: int = 1024
    n_neighbors: int = 2
    window: int = 21
    min_ncc: float = 0.6
    step_px: float = 3.0
    max_planes: int = 256
    tolerance: float = 0.02
    min_views: int = 2
    margin: float = 1.15
    min_texture: float = 0.01
    plane_directions: int = 2
    min_angle_deg: float = 1.0

    def __post_init__(self) -> None:
        func = "DepthSettings"
        check_int(self.max_size, func, "max_size", low=16)
        check_int(self.n_neighbors, func, "n_neighbors", low=1)
        check_int(self.window, func, "window", low=3, high=63)
        if self.window % 2 == 0:
            raise InvalidArgumentError(f"{func}: `window` must be odd; got {self.window}")
        check_real(self.min_ncc, func, "min_ncc", low=-1.0, high=1.0)
        check_real(self.step_px, func, "step_px", low=0.0, low_open=True)
        check_int(self.max_planes, func, "max_planes", low=_MIN_PLANES, high=4096)
        check_real(self.tolerance, func, "tolerance", low=0.0, high=1.0, low_open=True)
        check_int(self.min_views, func, "min_views", low=1)
        check_real(self.margin, func, "margin", low=1.0)
        check_real(self.min_texture, func, "min_texture", low=0.0)
        check_int(self.plane_directions, func, "plane_directions", low=1, high=4)
        check_real(self.min_angle_deg, func, "min_angle_deg", low=0.0, high=_MAX_ANGLE_DEG)


@dataclass(frozen=True)
class DepthRecord:
    """How one frame's depth map was made, and how much of the image it covers.

    Attributes
    ----------
    name : str
        The frame.
    source : str
        ``"stereo"`` (:func:`stereo_depth`), ``"file"`` (read from a folder), ``"given"`` (the
        frame's own map, e.g. a synthetic scene's) or ``"none"`` (no depth could be made).
    size : (int, int)
        ``(h, w)`` of the map.
    coverage : float
        Fraction of the map's pixels (the full image grid) that hold a depth.
    neighbors : tuple of str
        The images it was swept against (stereo).
    seconds : float
        Time spent on this map (the sweeps, or reading the file).
    file : str or None
        The file it was read from.
    scale : float
        The factor the file's depths were multiplied by to align them with the SfM points.
    n_aligned : int
        Points the alignment used.
    align_error : float or None
        Median relative difference ``|s z - z_sfm| / z_sfm`` after the alignment.
    note : str or None
        Why a map is missing or was not aligned on its own points.

    Examples
    --------
    >>> r = DepthRecord("a.jpg", "stereo", (3, 4), 0.5, ("b.jpg",), 1.25)
    >>> r.to_dict()["coverage"], r.to_dict()["neighbors"]
    (0.5, ['b.jpg'])
    """

    name: str
    source: str
    size: tuple[int, int]
    coverage: float
    neighbors: tuple[str, ...] = ()
    seconds: float = 0.0
    file: str | None = None
    scale: float = 1.0
    n_aligned: int = 0
    align_error: float | None = None
    note: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """The record as the ``depth.maps`` entries of ``planes.json``.

        Without ``seconds``: the file holds the same bytes for the same inputs, its
        ``timings`` excepted (the stage's total is ``timings["depth"]``).
        """
        return {
            "name": self.name,
            "source": self.source,
            "size": [int(self.size[0]), int(self.size[1])],
            "coverage": float(self.coverage),
            "neighbors": list(self.neighbors),
            "file": self.file,
            "scale": float(self.scale),
            "n_aligned": int(self.n_aligned),
            "align_error": None if self.align_error is None else float(self.align_error),
            "note": self.note,
        }


@dataclass(frozen=True, eq=False)
class DepthMaps:
    """A dense depth map per frame of a scene, with how each was made.

    Attributes
    ----------
    source : str
        ``"stereo"``, ``"folder"`` or ``"given"``.
    maps : list of ndarray of float32
        One z-depth map per frame, in frame order, in the world frame's units; 0 = no depth.
        Each covers its whole image, at the image's size or a uniform downscale.
    records : list of DepthRecord
        One per frame.
    settings : dict
        The settings (stereo) or the folder (files), for the JSON export.

    Shapes
    ------
    - ``maps[k]``: ``(h_k, w_k)``; ``coverage``: ``(M,)``

    Examples
    --------
    >>> d = DepthMaps("given", [np.ones((2, 2), np.float32)],
    ...               [DepthRecord("a", "given", (2, 2), 1.0)])
    >>> d.coverage, d.median_coverage
    (array([1.]), 1.0)
    """

    source: str
    maps: list[Float32Array]
    records: list[DepthRecord]
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def names(self) -> list[str]:
        """The frames, in order."""
        return [r.name for r in self.records]

    @property
    def coverage(self) -> FloatArray:
        """Coverage of each map, ``(M,)``."""
        return np.array([r.coverage for r in self.records], dtype=np.float64)

    @property
    def median_coverage(self) -> float:
        """The median coverage over the frames (0 for none)."""
        return float(np.median(self.coverage)) if self.records else 0.0

    def apply(self, scene: SceneImages) -> SceneImages:
        """The scene with these maps as its frames' depth (frames keep their sparse points).

        Parameters
        ----------
        scene : SceneImages
            The scene the maps were made for (same frames, same order).

        Returns
        -------
        SceneImages
            A new scene; frames whose map is empty keep no depth map, and frames whose map
            is their own (``source = "given"``) are left as they are.

        Raises
        ------
        InvalidArgumentError
            If the scene's frames are not those of the maps.
        """
        check_instance(scene, SceneImages, "DepthMaps.apply", name="scene")
        if scene.names != self.names:
            raise InvalidArgumentError(
                f"DepthMaps.apply: the maps are of frames {self.names[:3]}...; the scene has "
                f"{scene.names[:3]}..."
            )
        frames = []
        for f, m, r in zip(scene.frames, self.maps, self.records, strict=True):
            if r.source == "given":
                frames.append(f)
                continue
            depth = np.asarray(m, dtype=np.float64) if (m > 0).any() else None
            frames.append(replace(f, depth=depth, valid=None))
        return replace(scene, frames=frames)

    def to_dict(self) -> dict[str, Any]:
        """The ``depth`` section of ``planes.json``."""
        return {
            "source": self.source,
            "median_coverage": self.median_coverage,
            "settings": dict(self.settings),
            "maps": [r.to_dict() for r in self.records],
        }


# --------------------------------------------------------------------------- geometry helpers
def _reference_points(
    scene: SceneImages, k: int
) -> tuple[npt.NDArray[np.int64] | None, FloatArray]:
    """The SfM points frame ``k`` observes (ids, xyz), or the scene points in its view."""
    f = scene.frames[k]
    if f.sparse is not None and len(f.sparse):
        return f.sparse.point_ids, np.asarray(f.sparse.xyz, dtype=np.float64)
    pts = np.asarray(scene.points, dtype=np.float64).reshape(-1, 3)
    if not len(pts):
        return None, np.zeros((0, 3))
    pose = np.asarray(f.cam_from_world, dtype=np.float64)
    xc = pts @ pose[:3, :3].T + pose[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = (xc @ np.asarray(f.K, dtype=np.float64).T)[:, :2] / xc[:, 2:3]
    inside = (xc[:, 2] > 0) & (uv[:, 0] >= 0) & (uv[:, 0] <= f.width - 1)
    inside &= (uv[:, 1] >= 0) & (uv[:, 1] <= f.height - 1)
    idx = np.flatnonzero(inside)
    return idx.astype(np.int64), pts[idx]


def _depths(frame: Frame, xyz: FloatArray) -> FloatArray:
    pose = np.asarray(frame.cam_from_world, dtype=np.float64)
    out: FloatArray = xyz @ pose[2, :3] + pose[2, 3]
    return out


def _neighbour_scores(scene: SceneImages, settings: DepthSettings) -> FloatArray:
    """``(M, M)`` scores: the shared points weighted by their triangulation angles."""
    m = len(scene.frames)
    refs = [_reference_points(scene, k) for k in range(m)]
    centres = [f.center for f in scene.frames]
    lo = math.radians(settings.min_angle_deg)
    full, wide = math.radians(_FULL_ANGLE_DEG), math.radians(_WIDE_ANGLE_DEG)
    hi = math.radians(_MAX_ANGLE_DEG)
    score = np.zeros((m, m))
    for i in range(m):
        ids_i, xyz_i = refs[i]
        if ids_i is None:
            continue
        for j in range(i + 1, m):
            ids_j, _ = refs[j]
            if ids_j is None:
                continue
            _, ia, _ = np.intersect1d(ids_i, ids_j, assume_unique=False, return_indices=True)
            if not len(ia):
                continue
            x = xyz_i[ia]
            a, b = x - centres[i], x - centres[j]
            cos = (a * b).sum(1) / np.maximum(
                np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300
            )
            theta = np.arccos(np.clip(cos, -1.0, 1.0))
            with np.errstate(divide="ignore"):
                w = np.minimum(1.0, (theta / full) ** 2) * np.minimum(1.0, (wide / theta) ** 2)
            w = np.where((theta >= lo) & (theta <= hi), w, 0.0)
            score[i, j] = score[j, i] = float(w.sum())
    return score


def _choose_neighbours(score: FloatArray, n: int) -> list[list[int]]:
    out = []
    for i in range(score.shape[0]):
        order = np.lexsort((np.arange(score.shape[0]), -score[i]))
        out.append([int(j) for j in order if j != i and score[i, j] >= _MIN_SCORE][:n])
    return out


def _depth_range(frame: Frame, xyz: FloatArray, margin: float) -> tuple[float, float] | None:
    z = _depths(frame, xyz)
    z = z[np.isfinite(z) & (z > 0)]
    if len(z) < _MIN_RANGE_POINTS:
        return None
    lo, hi = np.percentile(z, [0.5, 99.5])
    return float(lo / margin), float(hi * margin)


@dataclass(frozen=True)
class _Working:
    """An image prepared for the sweep: gray, undistorted, at the working size."""

    gray: Float32Array
    inside: BoolArray  # pixels whose window lies on the (undistorted) image
    K: FloatArray  # pinhole intrinsics of the working grid
    pose: FloatArray
    size: tuple[int, int]  # (h, w)


def working_size(width: int, height: int, max_size: int) -> tuple[int, int]:
    """``(h, w)`` of an image resized so that its longer side is at most ``max_size``.

    Shapes
    ------
    - not applicable (sizes in pixels; an image no larger than ``max_size`` keeps its size)

    Examples
    --------
    >>> working_size(3264, 2448, 1024)
    (768, 1024)
    """
    s = min(1.0, max_size / max(width, height))
    return max(1, round(height * s)), max(1, round(width * s))


def _prepare(frame: Frame, settings: DepthSettings) -> _Working:
    cv2 = require("cv2", "stereo_depth")
    h, w = working_size(frame.width, frame.height, settings.max_size)
    img = frame.load_image()
    if (h, w) != img.shape[:2]:
        img = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
    gray = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY).astype(np.float32) / np.float32(255.0)
    k = scale_intrinsics(frame.K, (w / frame.width, h / frame.height))
    ones = np.ones((h, w), np.float32)
    if frame.distortion is not None:
        mx, my = cv2.initUndistortRectifyMap(k, frame.distortion, None, k, (w, h), cv2.CV_32FC1)
        gray = cv2.remap(gray, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
        ones = cv2.remap(ones, mx, my, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT)
    kernel = np.ones((settings.window, settings.window), np.uint8)
    inside = cv2.erode(ones, kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0) > 0.5
    pose = np.asarray(frame.cam_from_world, dtype=np.float64)
    return _Working(np.ascontiguousarray(gray), inside, k, pose, (h, w))


def _relative(a: _Working, b: _Working) -> tuple[FloatArray, FloatArray]:
    """``(R, t)`` with ``x_b = R x_a + t`` (camera frames)."""
    r = b.pose[:3, :3] @ a.pose[:3, :3].T
    return r, b.pose[:3, 3] - r @ a.pose[:3, 3]


@dataclass(frozen=True)
class _Direction:
    """A family of planes ``n . X = d`` (reference camera frame) for the sweep to try."""

    normal: FloatArray  # unit, oriented so that n . X > 0 on the scene
    near: float  # the least offset d swept (> 0)
    far: float  # the largest


def _plane_through(x: FloatArray, inl: BoolArray, tol: float) -> tuple[FloatArray, BoolArray]:
    """The total-least-squares plane of ``x[inl]``: its unit normal and its inliers in ``x``."""
    pts = x[inl]
    centre = pts.mean(0)
    n = np.linalg.svd(pts - centre, full_matrices=False)[2][2]
    return n, np.asarray(np.abs((x - centre) @ n) <= tol)


def _ground_plane(
    x: FloatArray, down: FloatArray, tol: float, rng: np.random.Generator
) -> tuple[FloatArray, BoolArray] | None:
    """The plane of the most points among those facing ``down`` (the ground), or None.

    Candidates are the planes of normal ``down`` through sampled points (a 1D search over
    ``down . X``); the best is refined by a fit to its inliers and kept if its normal stays
    within 15 degrees of ``down``.
    """
    h = x @ down
    idx = rng.choice(len(x), min(len(x), _RANSAC_TRIALS), replace=False)
    counts = [int((np.abs(h - h[i]) <= tol).sum()) for i in idx]
    best = int(idx[int(np.argmax(counts))])
    inl = np.abs(h - h[best]) <= tol
    if inl.sum() < _MIN_PLANE_POINTS:
        return None
    n, inl = _plane_through(x, inl, tol)
    if abs(float(n @ down)) < math.cos(math.radians(_GROUND_TILT_DEG)):
        return None
    return n, inl


def _dominant_plane(
    x: FloatArray, tol: float, rng: np.random.Generator
) -> tuple[FloatArray, BoolArray] | None:
    """The plane of the most points within ``tol`` (RANSAC, refined), or None."""
    best: BoolArray | None = None
    for _ in range(_RANSAC_TRIALS):
        a, b, c = x[rng.choice(len(x), 3, replace=False)]
        n = np.cross(b - a, c - a)
        norm = float(np.linalg.norm(n))
        if norm <= 1e-12 * float(np.linalg.norm(b - a)) ** 2:
            continue
        n /= norm
        inl = np.abs((x - a) @ n) <= tol
        if best is None or inl.sum() > best.sum():
            best = inl
    if best is None or best.sum() < max(_MIN_PLANE_POINTS, _MIN_PLANE_SHARE * len(x)):
        return None
    return _plane_through(x, best, tol)


def _directions(
    frame: Frame,
    xyz: FloatArray,
    depth_range: tuple[float, float],
    up: FloatArray | None,
    settings: DepthSettings,
) -> list[_Direction]:
    """The plane families the sweep of a frame tries (module docstring, step 3).

    The fronto-parallel family first; then the ground, if the cameras agree on an up direction
    ``up`` (world frame) and the SfM points hold a plane facing it; then the dominant planes of
    the points not yet explained. Point tolerance: 1 % of the points' median depth.
    """
    out = [_Direction(np.array([0.0, 0.0, 1.0]), depth_range[0], depth_range[1])]
    pose = np.asarray(frame.cam_from_world, dtype=np.float64)
    x = xyz @ pose[:3, :3].T + pose[:3, 3]
    x = x[np.isfinite(x).all(1) & (x[:, 2] > 0)]
    if settings.plane_directions == 1 or len(x) < _MIN_PLANE_POINTS:
        return out
    tol = 0.01 * float(np.median(x[:, 2]))
    rng = np.random.default_rng(_DIRECTION_SEED)
    gu, gv = np.meshgrid(np.linspace(0, frame.width - 1, 16), np.linspace(0, frame.height - 1, 16))
    pix = np.stack([gu.ravel(), gv.ravel()], axis=-1)
    rays = pixel_rays(pix, np.asarray(frame.K, dtype=np.float64), frame.distortion)[0].T
    remaining = np.ones(len(x), dtype=bool)
    if up is not None:
        ground = _ground_plane(x, -(pose[:3, :3] @ up), tol, rng=rng)
        if ground is not None:
            n_ground, on_ground = ground
            _add_family(out, x, n=n_ground, inl=on_ground, rays=rays, margin=settings.margin)
            remaining &= ~ground[1]
    for _ in range(2 * settings.plane_directions):
        if len(out) >= settings.plane_directions or remaining.sum() < _MIN_PLANE_POINTS:
            break
        plane = _dominant_plane(x[remaining], tol, rng)
        if plane is None:
            break
        inl = np.zeros(len(x), dtype=bool)
        inl[np.flatnonzero(remaining)[plane[1]]] = True
        _add_family(out, x, plane[0], inl=inl, rays=rays, margin=settings.margin)
        remaining &= ~inl
    return out


def _add_family(
    out: list[_Direction],
    x: FloatArray,
    n: FloatArray,
    inl: BoolArray,
    rays: FloatArray,
    margin: float,
) -> None:
    """Append the family of the plane ``n`` through ``x[inl]`` when it is worth sweeping.

    That is: in front of the camera, more than 30 degrees from every family already in ``out``
    (the fronto-parallel one first: a plane that faces the camera needs no other), and met
    within the depth range by at least a tenth of the image's ``rays``. Its offsets span those
    of its points, widened by ``margin``.
    """
    d = x[inl] @ n
    if np.median(d) < 0:
        n, d = -n, -d
    lo, hi = np.percentile(d, [0.5, 99.5])
    cos_limit = math.cos(math.radians(_SLANT_DEG))
    if lo <= 0 or any(abs(float(n @ f.normal)) > cos_limit for f in out):
        return
    family = _Direction(n, float(lo / margin), float(hi * margin))
    if _seen_offsets(rays, family, (out[0].near, out[0].far))[0].mean() >= _MIN_SEEN:
        out.append(family)


def _seen_offsets(
    rays: FloatArray, direction: _Direction, zlim: tuple[float, float]
) -> tuple[BoolArray, FloatArray, FloatArray]:
    """Rays (columns) that meet the family within the depth range, and the offsets where.

    Ray ``r`` meets plane ``n . X = d`` at depth ``z = d / (n . r)``; the offsets that put that
    depth in ``zlim`` and in ``[near, far]`` form the interval returned for each ray.
    """
    along = direction.normal @ rays
    lo = np.maximum(direction.near, zlim[0] * along)
    hi = np.minimum(direction.far, zlim[1] * along)
    return (along > 1e-6) & (lo < hi), lo, hi


def _plane_offsets(
    ref: _Working,
    nb: _Working,
    direction: _Direction,
    zlim: tuple[float, float],
    settings: DepthSettings,
) -> FloatArray:
    """Inverse offsets ``1 / d`` of the sweep's planes, uniform, ``step_px`` apart in parallax.

    The parallax is measured on a 9 x 9 grid of pixels, each over the offsets that put its
    depth within ``zlim`` (a ground plane is swept only where it lies in the scene's range).
    """
    h, w = ref.size
    r, t = _relative(ref, nb)
    gu, gv = np.meshgrid(np.linspace(0, w - 1, 9), np.linspace(0, h - 1, 9))
    rays = np.linalg.inv(ref.K) @ np.stack([gu.ravel(), gv.ravel(), np.ones(gu.size)])
    seen, lo, hi = _seen_offsets(rays, direction, zlim)
    length = 0.0
    if seen.any():
        along = direction.normal @ rays[:, seen]
        ends = [r @ (rays[:, seen] * (d[seen] / along)) + t[:, None] for d in (lo, hi)]
        ok = (ends[0][2] > 0) & (ends[1][2] > 0)
        if ok.any():
            px = [(nb.K @ x[:, ok])[:2] / (nb.K @ x[:, ok])[2] for x in ends]
            length = float(np.max(np.linalg.norm(px[0] - px[1], axis=0)))
    n = int(np.clip(math.ceil(length / settings.step_px) + 1, _MIN_PLANES, settings.max_planes))
    out: FloatArray = np.linspace(1.0 / direction.near, 1.0 / direction.far, n)
    return out


def _sweep(
    ref: _Working,
    nb: _Working,
    direction: _Direction,
    inv: FloatArray,
    zlim: tuple[float, float],
    settings: DepthSettings,
) -> tuple[Float32Array, Float32Array]:
    """Best NCC and two-view depth of ``ref`` against ``nb`` over the planes ``n . X = 1 / inv``.

    The depth is NaN (and the score -2) where no plane wins (module docstring, step 3) or the
    depth falls outside ``zlim``.
    """
    cv2 = require("cv2", "stereo_depth")
    h, w = ref.size
    win = (settings.window, settings.window)

    def box(x: Float32Array, dst: Float32Array | None = None) -> Float32Array:
        out: Float32Array = cv2.boxFilter(x, -1, win, dst=dst, borderType=cv2.BORDER_REFLECT)
        return out

    img, other = ref.gray, nb.gray
    m_i = box(img)
    sd_i = np.sqrt(np.maximum(box(img * img) - m_i * m_i, 0.0))
    r, t = _relative(ref, nb)
    kinv = np.linalg.inv(ref.K)
    normal = direction.normal
    best = np.full((h, w), -2.0, np.float32)
    left = np.full((h, w), -2.0, np.float32)
    right = np.full((h, w), -2.0, np.float32)
    arg = np.full((h, w), -1, np.int16)
    plane = np.empty((h, w), np.int16)
    floor = np.full((h, w), -2.0, np.float32)
    # Work arrays of the NCC (OpenCV's arithmetic, in place: it is multi-threaded and makes no
    # temporaries, which takes a third off each plane), two score buffers alternating.
    m_j, tmp, var_j, cov = (np.empty((h, w), np.float32) for _ in range(4))
    scores = [np.empty((h, w), np.float32), np.full((h, w), -2.0, np.float32)]
    # The valid region of each plane (inside the neighbour, in front of it) on a coarse grid.
    gy, gx = np.mgrid[0 : h + _CELL : _CELL, 0 : w + _CELL : _CELL].astype(np.float64)
    grid = np.stack(
        [np.minimum(gx, w - 1).ravel(), np.minimum(gy, h - 1).ravel(), np.ones(gx.size)]
    )
    nh, nw = nb.size
    pad = settings.window // 2 + 1
    cell_kernel = np.ones((3, 3), np.uint8)
    textured = (ref.inside & (sd_i >= settings.min_texture)).astype(np.uint8)
    for k, iz in enumerate(inv):
        hom = nb.K @ (r + np.outer(t, normal) * iz) @ kinv
        warped = cv2.warpPerspective(
            other,
            hom,
            (w, h),
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=0.0,
        )
        q = hom @ grid
        with np.errstate(divide="ignore", invalid="ignore"):
            qu, qv = q[0] / q[2], q[1] / q[2]
            cell = (q[2] > 0) & (qu >= pad) & (qu <= nw - 1 - pad)
            cell &= (qv >= pad) & (qv <= nh - 1 - pad)
        coarse = cv2.erode(cell.reshape(gx.shape).astype(np.uint8), cell_kernel)
        big = (coarse.shape[1] * _CELL, coarse.shape[0] * _CELL)
        fine = cv2.resize(coarse, big, interpolation=cv2.INTER_NEAREST)[:h, :w]
        # ncc = (box(I W) - m_I m_W) / (sigma_I sqrt(box(W^2) - m_W^2) + eps)
        box(warped, m_j)
        cv2.multiply(warped, warped, dst=tmp)
        box(tmp, var_j)
        cv2.multiply(m_j, m_j, dst=tmp)
        cv2.subtract(var_j, tmp, dst=var_j)
        cv2.multiply(img, warped, dst=tmp)
        box(tmp, cov)
        cv2.multiply(m_i, m_j, dst=tmp)
        cv2.subtract(cov, tmp, dst=cov)
        cv2.max(var_j, 0.0, dst=var_j)
        cv2.sqrt(var_j, dst=var_j)
        cv2.multiply(var_j, sd_i, dst=var_j)
        cv2.add(var_j, _EPS, dst=var_j)
        ncc, prev = scores[k % 2], scores[(k + 1) % 2]
        cv2.divide(cov, var_j, dst=ncc)
        cv2.copyTo(floor, cv2.compare(cv2.bitwise_and(fine, textured), 0, cv2.CMP_EQ), ncc)
        # Track the best plane and the scores of its two neighbours (for the parabola).
        cv2.copyTo(ncc, cv2.compare(arg, k - 1, cv2.CMP_EQ), right)
        better = cv2.compare(ncc, best, cv2.CMP_GT)
        cv2.copyTo(ncc, better, best)
        plane.fill(k)
        cv2.copyTo(plane, better, arg)
        cv2.copyTo(prev, better, left)
    n = len(inv)
    interior = (arg > 0) & (arg < n - 1) & (best >= settings.min_ncc)
    a, b, c = left.astype(np.float64), best.astype(np.float64), right.astype(np.float64)
    den = a - 2.0 * b + c
    curved = interior & (den < -1e-9) & (a > -2.0) & (c > -2.0)
    off = np.where(curved, 0.5 * (a - c) / np.where(curved, den, -1.0), 0.0)
    pos = arg.astype(np.float64) + np.clip(off, -0.5, 0.5)
    ivals = np.interp(pos, np.arange(n, dtype=np.float64), inv)
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    along = normal[0] * (kinv[0, 0] * u + kinv[0, 1] * v + kinv[0, 2])
    along += normal[1] * (kinv[1, 1] * v + kinv[1, 2]) + normal[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        z = 1.0 / (ivals * along)
    ok = interior & (along > 1e-6) & (ivals > 0) & (z >= zlim[0]) & (z <= zlim[1])
    depth: Float32Array = np.where(ok, z, np.nan).astype(np.float32)
    score: Float32Array = np.where(ok, best, -2.0).astype(np.float32)
    return score, depth


def _two_view(
    ref: _Working,
    nb: _Working,
    directions: Sequence[_Direction],
    settings: DepthSettings,
) -> tuple[Float32Array, int]:
    """The two-view depth over every plane family (the best NCC wins), and the planes swept."""
    zlim = (directions[0].near, directions[0].far)
    best_score: Float32Array | None = None
    best_depth: Float32Array | None = None
    planes = 0
    for direction in directions:
        inv = _plane_offsets(ref, nb, direction, zlim=zlim, settings=settings)
        planes += len(inv)
        score, depth = _sweep(ref, nb, direction, inv=inv, zlim=zlim, settings=settings)
        if best_score is None or best_depth is None:
            best_score, best_depth = score, depth
        else:
            better = score > best_score
            best_score = np.where(better, score, best_score)
            best_depth = np.where(better, depth, best_depth)
    assert best_depth is not None  # at least the fronto-parallel family
    return best_depth, planes


def _fuse(estimates: Sequence[Float32Array], tol: float) -> Float32Array:
    """The majority-consistent mean of the two-view estimates (NaN where there is none)."""
    if not estimates:
        raise InvalidArgumentError("stereo_depth: no two-view estimate to fuse")
    if len(estimates) == 1:
        return estimates[0]
    z = np.stack(estimates).astype(np.float64)
    have = np.isfinite(z)
    count = have.sum(0)
    with np.errstate(invalid="ignore"):
        med = np.nanmedian(np.where(count[None] > 0, z, 0.0), axis=0)
        agree = have & (np.abs(z - med) <= tol * med)
    n_agree = agree.sum(0)
    keep = (n_agree >= 1) & (2 * n_agree > count)
    mean = np.where(agree, z, 0.0).sum(0) / np.maximum(n_agree, 1)
    out: Float32Array = np.where(keep, mean, np.nan).astype(np.float32)
    return out


@dataclass(frozen=True, eq=False)
class _StereoJob:
    index: int
    frames: tuple[Frame, ...]  # the reference first, then its neighbours
    directions: tuple[_Direction, ...]  # the fronto-parallel family first
    settings: DepthSettings


@dataclass(frozen=True, eq=False)
class _StereoResult:
    index: int
    fused: Float32Array
    planes: tuple[int, ...]
    seconds: float


def _run_stereo(job: _StereoJob) -> _StereoResult:
    t0 = time.perf_counter()
    views = [_prepare(f, job.settings) for f in job.frames]
    ref = views[0]
    estimates, planes = [], []
    for nb in views[1:]:
        depth, n = _two_view(ref, nb, job.directions, settings=job.settings)
        planes.append(n)
        estimates.append(depth)
    fused = _fuse(estimates, job.settings.tolerance)
    return _StereoResult(job.index, fused, tuple(planes), time.perf_counter() - t0)


def _confirm(
    fused: Sequence[Float32Array | None],
    views: Sequence[_Working | None],
    partners: Sequence[Sequence[int]],
    settings: DepthSettings,
) -> list[Float32Array | None]:
    """Step 5: keep the pixels that ``min_views`` views' own maps confirm."""
    out: list[Float32Array | None] = []
    tol = settings.tolerance
    for i, zi in enumerate(fused):
        vi = views[i]
        if zi is None or vi is None:
            out.append(zi)
            continue
        v, u = np.nonzero(np.isfinite(zi))
        z = zi[v, u].astype(np.float64)
        x = (np.linalg.inv(vi.K) @ np.stack([u, v, np.ones_like(u)]).astype(np.float64)) * z
        count = np.ones(len(z), np.int64)
        for j in partners[i]:
            zj, vj = fused[j], views[j]
            if zj is None or vj is None:
                continue
            r, t = _relative(vi, vj)
            xj = r @ x + t[:, None]
            with np.errstate(divide="ignore", invalid="ignore"):
                q = np.rint((vj.K @ xj)[:2] / xj[2])
            hj, wj = vj.size
            agree = np.zeros(len(z), dtype=bool)
            # The map of j at the projection or a pixel next to it (a reprojection tolerance
            # of one pixel: the two grids sample the surface at different places and scales).
            for dv, du in _NEIGHBOURHOOD:
                qu, qv = q[0] + du, q[1] + dv
                ok = (xj[2] > 0) & (qu >= 0) & (qu <= wj - 1) & (qv >= 0) & (qv <= hj - 1)
                iu = np.where(ok, qu, 0).astype(np.int64)
                iv = np.where(ok, qv, 0).astype(np.int64)
                zq = zj[iv, iu].astype(np.float64)
                with np.errstate(invalid="ignore"):
                    agree |= ok & (np.abs(zq - xj[2]) <= tol * xj[2])
            count += agree
        keep = np.full(zi.shape, np.nan, np.float32)
        sel = count >= settings.min_views
        keep[v[sel], u[sel]] = zi[v[sel], u[sel]]
        out.append(keep)
    return out


def _to_image_grid(z: Float32Array, frame: Frame, view: _Working) -> Float32Array:
    """The map on the image's own (distorted) working grid, 0 = no depth."""
    zz = np.nan_to_num(z, nan=0.0)
    if frame.distortion is None:
        return zz.astype(np.float32)
    cv2 = require("cv2", "stereo_depth")
    h, w = view.size
    # The inverse distortion at the nodes (4 a, 4 b) of a coarse grid, interpolated to every
    # pixel: the field is smooth (the error is far below the nearest-pixel sampling's).
    gy, gx = np.mgrid[0 : h + 4 : 4, 0 : w + 4 : 4].astype(np.float64)
    rays, ok = pixel_rays(np.stack([gx, gy], axis=-1), view.K, frame.distortion)
    und = rays[..., :2] @ view.K[:2, :2].T + view.K[:2, 2]
    und[~ok] = -1e6  # sampled outside the map: no depth
    mx = np.ascontiguousarray(_node_interp(und[..., 0], h, w))
    my = np.ascontiguousarray(_node_interp(und[..., 1], h, w))
    # Bilinear where the four pixels around hold a depth (a depth edge or hole nearby: nearest).
    flat = zz.astype(np.float32)
    have = (flat > 0).astype(np.float32)
    border = cv2.BORDER_CONSTANT
    near = cv2.remap(flat, mx, my, cv2.INTER_NEAREST, borderMode=border)
    linear = cv2.remap(flat, mx, my, cv2.INTER_LINEAR, borderMode=border)
    full = cv2.remap(have, mx, my, cv2.INTER_LINEAR, borderMode=border) >= 1.0 - 1e-6
    out: Float32Array = np.where(full, linear, near).astype(np.float32)
    return out


def _node_interp(coarse: FloatArray, h: int, w: int) -> Float32Array:
    """Bilinear interpolation of values at the nodes ``(4 a, 4 b)`` to every pixel ``(v, u)``."""
    v = np.arange(h, dtype=np.float64) / 4.0
    u = np.arange(w, dtype=np.float64) / 4.0
    v0 = np.minimum(np.floor(v).astype(np.int64), coarse.shape[0] - 2)
    u0 = np.minimum(np.floor(u).astype(np.int64), coarse.shape[1] - 2)
    fv, fu = (v - v0)[:, None], (u - u0)[None, :]
    c00 = coarse[v0][:, u0]
    c01 = coarse[v0][:, u0 + 1]
    c10 = coarse[v0 + 1][:, u0]
    c11 = coarse[v0 + 1][:, u0 + 1]
    out: Float32Array = (
        c00 * (1 - fv) * (1 - fu) + c01 * (1 - fv) * fu + c10 * fv * (1 - fu) + c11 * fv * fu
    ).astype(np.float32)
    return out


def stereo_depth(
    scene: SceneImages,
    *,
    settings: DepthSettings | None = None,
    frames: Sequence[int] | None = None,
    executor: ExecutorLike = "serial",
    n_workers: int | None = None,
    progress: bool = False,
    on_progress: ProgressFn | None = None,
) -> DepthMaps:
    """Dense depth maps of a calibrated scene by plane-sweep stereo (module docstring).

    Parameters
    ----------
    scene : SceneImages
        Frames with images, cameras and SfM points (or scene points) for the depth ranges
        and the neighbour scores.
    settings : DepthSettings, optional
        The method's settings.
    frames : sequence of int, optional
        Compute only these frames' maps (default all); the other frames still serve as
        neighbours, and get an empty map here.
    executor : {"serial", "process"} or Executor
        Where the frames' sweeps run (the consistency check runs here).
    n_workers : int, optional
        Pool size for ``"process"``.
    progress : bool
        A progress bar over the frames.
    on_progress : callable, optional
        ``on_progress("depth", done, total)`` as frames finish.

    Returns
    -------
    DepthMaps
        ``source = "stereo"``; float32 maps at the working size, 0 where no consistent depth
        was found. A frame without a neighbour or without SfM points gets an empty map and a
        record saying why.

    Raises
    ------
    ImportError
        Without OpenCV.
    AnnotationInputError
        If an image cannot be read.
    InvalidArgumentError
        On a bad argument (:class:`ArgumentTypeError` for a wrong type).

    Shapes
    ------
    - ``result.maps[k]``: ``(h, w)`` with ``max(h, w) <= settings.max_size``

    Examples
    --------
    >>> pytest = __import__("pytest")
    >>> _ = pytest.importorskip("trimesh"), pytest.importorskip("cv2")
    >>> from dataclasses import replace
    >>> from symplane.synthetic import make_scene, render_views
    >>> from symplane.annotate import scene_from_views
    >>> s = scene_from_views(render_views(make_scene("facade", seed=0), 3, size=(120, 160),
    ...                                   seed=0))
    >>> bare = replace(s, frames=[replace(f, depth=None, valid=None) for f in s.frames])
    >>> d = stereo_depth(bare, settings=DepthSettings(window=7))
    >>> d.source, d.maps[0].shape, d.maps[0].dtype, 0.0 < d.median_coverage <= 1.0
    ('stereo', (120, 160), dtype('float32'), True)
    """
    func = "stereo_depth"
    check_instance(scene, SceneImages, func, name="scene")
    st = settings if settings is not None else DepthSettings()
    check_instance(st, DepthSettings, func, name="settings")
    wanted = _check_frames(frames, len(scene.frames), func)
    check_executor(executor, func)
    check_workers(n_workers, func)
    check_bool(progress, func, "progress")
    if on_progress is not None:
        check_callable(on_progress, func, "on_progress")
    require("cv2", func)
    m = len(scene.frames)
    neighbours = _choose_neighbours(_neighbour_scores(scene, st), st.n_neighbors)
    up = _common_up(scene.frames)
    jobs: list[_StereoJob] = []
    notes: dict[int, str] = {}
    for i in wanted:
        f = scene.frames[i]
        xyz = _reference_points(scene, i)[1]
        rng = _depth_range(f, xyz, st.margin)
        if rng is None:
            notes[i] = f"fewer than {_MIN_RANGE_POINTS} SfM points to bound the depth"
        elif not neighbours[i]:
            notes[i] = "no neighbour shares enough points at a usable angle"
        else:
            frs = (f, *(scene.frames[j] for j in neighbours[i]))
            families = tuple(_directions(f, xyz, rng, up=up, settings=st))
            jobs.append(_StereoJob(i, frs, families, st))
    results = _iterate(
        _run_stereo,
        jobs,
        executor,
        n_workers=n_workers,
        progress=progress,
        desc="depth",
        on_progress=on_progress,
    )
    fused: list[Float32Array | None] = [None] * m
    views: list[_Working | None] = [None] * m
    by_index = {r.index: r for r in results}
    for r in results:
        fused[r.index] = r.fused
    for i in range(m):
        if fused[i] is not None or any(i in neighbours[j] for j in by_index):
            views[i] = _geometry(scene.frames[i], st)
    partners = [
        sorted({*neighbours[i], *(j for j in by_index if i in neighbours[j])} - {i})
        for i in range(m)
    ]
    confirmed = _confirm(fused, views, partners, settings=st)
    maps: list[Float32Array] = []
    records: list[DepthRecord] = []
    for i, f in enumerate(scene.frames):
        size = working_size(f.width, f.height, st.max_size)
        z, view = confirmed[i], views[i]
        if z is None or view is None:
            maps.append(np.zeros(size, np.float32))
            note = notes.get(i, "not computed (not in `frames`)")
            records.append(DepthRecord(f.name, "none", size, 0.0, note=note))
            continue
        out = _to_image_grid(z, f, view)
        maps.append(out)
        res = by_index[i]
        records.append(
            DepthRecord(
                f.name,
                "stereo",
                size,
                float((out > 0).mean()),
                tuple(scene.frames[j].name for j in neighbours[i]),
                res.seconds,
            )
        )
    return DepthMaps("stereo", maps, records, _settings_record(st))


def _common_up(frames: Sequence[Frame]) -> FloatArray | None:
    """The up direction the cameras agree on (world frame), or None when they do not.

    Photos of buildings are taken upright: the mean of the cameras' up axes (``-y`` in OpenCV)
    is the vertical when they agree within about 25 degrees (a resultant of at least 0.9).
    """
    ups = np.stack([-np.asarray(f.cam_from_world, dtype=np.float64)[1, :3] for f in frames])
    mean = ups.mean(0)
    norm = float(np.linalg.norm(mean))
    if len(frames) < 2 or norm < _UP_AGREEMENT:
        return None
    out: FloatArray = mean / norm
    return out


def _geometry(frame: Frame, settings: DepthSettings) -> _Working:
    """The working camera of a frame (no pixels: the consistency check needs the geometry)."""
    h, w = working_size(frame.width, frame.height, settings.max_size)
    k = scale_intrinsics(frame.K, (w / frame.width, h / frame.height))
    pose = np.asarray(frame.cam_from_world, dtype=np.float64)
    return _Working(np.zeros((0, 0), np.float32), np.zeros((0, 0), bool), k, pose, (h, w))


def _settings_record(st: DepthSettings) -> dict[str, Any]:
    return {
        "method": "plane-sweep",
        "max_size": st.max_size,
        "n_neighbors": st.n_neighbors,
        "window": st.window,
        "min_ncc": st.min_ncc,
        "step_px": st.step_px,
        "max_planes": st.max_planes,
        "tolerance": st.tolerance,
        "min_views": st.min_views,
        "margin": st.margin,
        "min_texture": st.min_texture,
        "plane_directions": st.plane_directions,
        "min_angle_deg": st.min_angle_deg,
    }


def _check_frames(frames: Any, m: int, func: str) -> list[int]:
    if frames is None:
        return list(range(m))
    if isinstance(frames, (str, bytes)) or not isinstance(frames, Sequence):
        raise ArgumentTypeError(
            f"{func}: `frames` must be a sequence of frame indices; got {type(frames).__name__}"
        )
    out = []
    for k, i in enumerate(frames):
        idx = check_int(i, func, f"frames[{k}]", low=0)
        if idx >= m:
            raise InvalidArgumentError(
                f"{func}: `frames[{k}]` = {idx} is out of range for {m} frames"
            )
        out.append(idx)
    return sorted(set(out))
