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
   centres): ``w = min(1, (theta / 5 deg)^2)`` for ``min_angle_deg <= theta <= 45 deg``, else 0
   (no parallax, or too different a view for a window to match). The ``n_neighbors`` best with
   a positive score are used.
2. **Depth range.** The z-depths of the image's SfM points, from the 0.5th to the 99.5th
   percentile, widened by ``margin`` on both sides, sampled by planes ``z = const`` uniform in
   inverse depth (uniform in parallax), so consecutive planes move the pixels of the reference
   by at most ``step_px`` in the neighbour (at most ``max_planes`` planes).
3. **Plane sweep** against each neighbour. Plane ``z = z_k`` of the reference camera maps its
   pixel ``p`` to the neighbour's ``H_k p`` with

   .. math::

       H_k = K_j \left(R + \frac{t\,(0, 0, 1)}{z_k}\right) K_i^{-1},

   ``(R, t)`` the pose of ``j`` relative to ``i``. The neighbour is warped by ``H_k`` and
   compared with the reference by zero-mean normalised cross-correlation over
   ``window x window`` windows (box filters: ``NCC = cov(I, J) / (sigma_I sigma_J)``). Per
   pixel, the plane of the highest NCC wins; a parabola through it and its two neighbours
   refines it to a fraction of a plane (in inverse depth). A pixel keeps this two-view depth
   ``z_ij`` only if the NCC is at least ``min_ncc``, the reference window is textured (gray
   standard deviation at least ``min_texture``), the winner is not the first or last plane,
   and the window lies inside both images and in front of both cameras.
4. **Multi-view consistency.** With estimates ``z_ij`` from ``k`` neighbours at a pixel and
   ``m`` their median, the agreeing set is ``A = {j : |z_ij - m| <= tau m}`` (``tau`` =
   ``tolerance``). The pixel is kept when a majority agrees, ``|A| > k / 2``, with the mean of
   ``A`` as its depth; two neighbours must agree to within ``2 tau``, three need two of them.
5. **Left-right (forward-backward) consistency.** Each kept pixel ``p`` of ``i`` is lifted to
   ``X`` and projected into every image ``j`` it was compared with (its neighbours, and the
   images that used it as a neighbour): ``q = pi_j(X)``, with depth ``z_j(X)`` in ``j``. The
   view ``j`` confirms ``p`` when its own map, computed with ``j`` as the reference, holds a
   depth at ``q`` with ``|z_j(q) - z_j(X)| <= tau z_j(X)``. Pixels confirmed in fewer than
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

from .._checks import check_instance, check_int, check_real
from .._optional import require
from .._types import BoolArray, FloatArray
from ..camera import scale_intrinsics
from ..errors import ArgumentTypeError, InvalidArgumentError
from ._distortion import pixel_rays
from ._options import check_bool, check_callable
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

# Triangulation angle at which a shared point counts fully, and above which it does not count.
_FULL_ANGLE_DEG = 5.0
_MAX_ANGLE_DEG = 45.0
# Fewest SfM points an image needs for its depth range, and a neighbour's least shared score.
_MIN_RANGE_POINTS = 8
_MIN_SCORE = 4.0
# Side of the coarse grid (working pixels) on which each plane's valid region is computed.
_CELL = 8
# Fewest planes a sweep uses (the parabola needs an interior winner).
_MIN_PLANES = 8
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
    window: int = 15
    min_ncc: float = 0.5
    step_px: float = 2.0
    max_planes: int = 256
    tolerance: float = 0.02
    min_views: int = 2
    margin: float = 1.15
    min_texture: float = 0.01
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
        """The record as the ``depth.maps`` entries of ``planes.json``."""
        return {
            "name": self.name,
            "source": self.source,
            "size": [int(self.size[0]), int(self.size[1])],
            "coverage": float(self.coverage),
            "neighbors": list(self.neighbors),
            "seconds": float(self.seconds),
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
        check_instance(scene, SceneImages, "DepthMaps.apply", "scene")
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
    full, hi = math.radians(_FULL_ANGLE_DEG), math.radians(_MAX_ANGLE_DEG)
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
            w = np.where((theta >= lo) & (theta <= hi), np.minimum(1.0, (theta / full) ** 2), 0.0)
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


def _plane_depths(
    ref: _Working, nb: _Working, near: float, far: float, settings: DepthSettings
) -> FloatArray:
    """Inverse depths of the sweep's planes, uniform, ``step_px`` apart in parallax."""
    h, w = ref.size
    r, t = _relative(ref, nb)
    gu, gv = np.meshgrid(np.linspace(0, w - 1, 9), np.linspace(0, h - 1, 9))
    rays = np.linalg.inv(ref.K) @ np.stack([gu.ravel(), gv.ravel(), np.ones(gu.size)])
    ends = []
    for z in (near, far):
        x = r @ (rays * z) + t[:, None]
        ends.append(x)
    front = (ends[0][2] > 0) & (ends[1][2] > 0)
    if front.any():
        px = [(nb.K @ x[:, front])[:2] / (nb.K @ x[:, front])[2] for x in ends]
        length = float(np.max(np.linalg.norm(px[0] - px[1], axis=0)))
    else:
        length = 0.0
    n = int(np.clip(math.ceil(length / settings.step_px) + 1, _MIN_PLANES, settings.max_planes))
    out: FloatArray = np.linspace(1.0 / near, 1.0 / far, n)
    return out


def _sweep(ref: _Working, nb: _Working, inv: FloatArray, settings: DepthSettings) -> Float32Array:
    """Two-view depth of ``ref`` against ``nb`` over the planes ``1 / inv`` (NaN: none)."""
    cv2 = require("cv2", "stereo_depth")
    h, w = ref.size
    win = (settings.window, settings.window)

    def box(x: Float32Array) -> Float32Array:
        out: Float32Array = cv2.boxFilter(x, -1, win, borderType=cv2.BORDER_REFLECT)
        return out

    img, other = ref.gray, nb.gray
    m_i = box(img)
    sd_i = np.sqrt(np.maximum(box(img * img) - m_i * m_i, 0.0))
    r, t = _relative(ref, nb)
    kinv = np.linalg.inv(ref.K)
    best = np.full((h, w), -2.0, np.float32)
    left = np.full((h, w), -2.0, np.float32)
    right = np.full((h, w), -2.0, np.float32)
    prev = np.full((h, w), -2.0, np.float32)
    arg = np.full((h, w), -1, np.int16)
    plane = np.empty((h, w), np.int16)
    # The valid region of each plane (inside the neighbour, in front of it) on a coarse grid.
    gy, gx = np.mgrid[0 : h + _CELL : _CELL, 0 : w + _CELL : _CELL].astype(np.float64)
    grid = np.stack(
        [np.minimum(gx, w - 1).ravel(), np.minimum(gy, h - 1).ravel(), np.ones(gx.size)]
    )
    nh, nw = nb.size
    pad = settings.window // 2 + 1
    cell_kernel = np.ones((3, 3), np.uint8)
    flat_inside = (ref.inside & (sd_i >= settings.min_texture)).astype(np.uint8)
    zaxis = np.array([0.0, 0.0, 1.0])
    for k, iz in enumerate(inv):
        hom = nb.K @ (r + np.outer(t, zaxis) * iz) @ kinv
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
        m_j = box(warped)
        var_j = box(warped * warped) - m_j * m_j
        cov = box(img * warped) - m_i * m_j
        ncc = cov / (sd_i * np.sqrt(np.maximum(var_j, 0.0)) + np.float32(_EPS))
        ncc[(fine & flat_inside) == 0] = -2.0
        # Track the best plane and the scores of its two neighbours (for the parabola).
        cv2.copyTo(ncc, cv2.compare(arg, k - 1, cv2.CMP_EQ), right)
        better = cv2.compare(ncc, best, cv2.CMP_GT)
        cv2.copyTo(ncc, better, best)
        plane.fill(k)
        cv2.copyTo(plane, better, arg)
        cv2.copyTo(prev, better, left)
        prev = ncc
    n = len(inv)
    interior = (arg > 0) & (arg < n - 1) & (best >= settings.min_ncc)
    a, b, c = left.astype(np.float64), best.astype(np.float64), right.astype(np.float64)
    den = a - 2.0 * b + c
    curved = interior & (den < -1e-9) & (a > -2.0) & (c > -2.0)
    off = np.where(curved, 0.5 * (a - c) / np.where(curved, den, -1.0), 0.0)
    pos = arg.astype(np.float64) + np.clip(off, -0.5, 0.5)
    ivals = np.interp(pos, np.arange(n, dtype=np.float64), inv)
    with np.errstate(divide="ignore"):
        z = np.where(interior & (ivals > 0), 1.0 / ivals, np.nan)
    out: Float32Array = z.astype(np.float32)
    return out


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
    near: float
    far: float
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
        inv = _plane_depths(ref, nb, job.near, job.far, job.settings)
        planes.append(len(inv))
        estimates.append(_sweep(ref, nb, inv, job.settings))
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
                q = (vj.K @ xj)[:2] / xj[2]
                qi = np.rint(q)
            hj, wj = vj.size
            ok = (xj[2] > 0) & (qi[0] >= 0) & (qi[0] <= wj - 1) & (qi[1] >= 0) & (qi[1] <= hj - 1)
            qu = np.where(ok, qi[0], 0).astype(np.int64)
            qv = np.where(ok, qi[1], 0).astype(np.int64)
            zq = zj[qv, qu].astype(np.float64)
            with np.errstate(invalid="ignore"):
                count += ok & (np.abs(zq - xj[2]) <= tol * xj[2])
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
    out: Float32Array = cv2.remap(
        zz.astype(np.float32), mx, my, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT
    )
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
    check_instance(scene, SceneImages, func, "scene")
    st = settings if settings is not None else DepthSettings()
    check_instance(st, DepthSettings, func, "settings")
    wanted = _check_frames(frames, len(scene.frames), func)
    check_executor(executor, func)
    check_workers(n_workers, func)
    check_bool(progress, func, "progress")
    if on_progress is not None:
        check_callable(on_progress, func, "on_progress")
    require("cv2", func)
    m = len(scene.frames)
    neighbours = _choose_neighbours(_neighbour_scores(scene, st), st.n_neighbors)
    jobs: list[_StereoJob] = []
    notes: dict[int, str] = {}
    for i in wanted:
        f = scene.frames[i]
        rng = _depth_range(f, _reference_points(scene, i)[1], st.margin)
        if rng is None:
            notes[i] = f"fewer than {_MIN_RANGE_POINTS} SfM points to bound the depth"
        elif not neighbours[i]:
            notes[i] = "no neighbour shares enough points at a usable angle"
        else:
            frs = (f, *(scene.frames[j] for j in neighbours[i]))
            jobs.append(_StereoJob(i, frs, rng[0], rng[1], st))
    results = _iterate(_run_stereo, jobs, executor, n_workers, progress, "depth", on_progress)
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
    confirmed = _confirm(fused, views, partners, st)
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
