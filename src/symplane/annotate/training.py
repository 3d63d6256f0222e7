"""Training samples from an annotated scene: one detection sample per frame.

ArchSym trains its detector on the images of its annotated scenes: each image with the dense
geometry of its camera and the scene's planes in that camera, labelled visible or not by
Alg. 1. :func:`training_samples` builds exactly that from an annotation
(:class:`~symplane.annotate.SceneAnnotation`, or world planes) and the scene it annotates, as
long as every frame carries a dense depth map (the synthetic scenes; photo scenes after
:func:`~symplane.annotate.annotate_scene` with dense depth, or depth maps read from a folder):

- ``image``: the frame's RGB image, resampled to the depth map's size when the map is a
  uniform downscale of the image (bilinear, pixel centres mapped as
  :func:`~symplane.camera.scale_intrinsics` maps them);
- ``points``: the camera-frame point of every depth pixel, ``z K^-1 (u, v, 1)`` (OpenCV: x
  right, y down, z forward), 0 where the depth is invalid;
- ``valid``: pixels whose depth is finite and positive (and inside the frame's ``valid`` mask);
- ``planes``, ``visible``: :func:`~symplane.annotate.frame_labels` (the annotated planes moved
  into the camera by its pose, in the annotation's order and sign; Alg. 1 on the depth map);
- ``K``: the frame's intrinsics, scaled to the depth map's size.

``symplane export-dataset`` writes these samples as a dataset folder (:mod:`symplane.dataset`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np

from .._internal.checks import check_instance, check_int
from .._internal.types import FloatArray
from ..augment import DetectionSample, resize
from ..augment._transforms import resample_image
from ..camera import scale_intrinsics, unproject_depth
from ..errors import AnnotationInputError
from ..plane import Plane
from .labels import _annotation_planes, _check_visibility_thresholds, frame_labels
from .pipeline import SceneAnnotation
from .scene import Frame, SceneImages

__all__ = ["training_samples"]


def _frame_sample(
    planes: Plane[Any], frame: Frame, crop: float, min_pixels: int | None, min_fraction: float
) -> DetectionSample[Any]:
    """One frame's sample at its depth map's resolution (checked frame: it has a depth map)."""
    depth = np.asarray(frame.depth, dtype=np.float64)
    h, w = depth.shape
    labels = frame_labels(
        planes, frame, crop=crop, min_pixels=min_pixels, min_fraction=min_fraction
    )
    image = frame.load_image()
    k: FloatArray = np.asarray(frame.K, dtype=np.float64)
    if (h, w) != (frame.height, frame.width):
        image = resample_image(image, h, w).astype(np.uint8)
        k = scale_intrinsics(k, (w / frame.width, h / frame.height))
    pm = unproject_depth(depth, k, np.eye(4), valid=frame.valid)
    points = np.where(pm.valid[..., None], pm.points, 0.0)
    return DetectionSample(image, points, pm.valid, labels.planes_cam, labels.visible, k)


def training_samples(
    annotation: SceneAnnotation | Plane[Any],
    scene: SceneImages,
    *,
    max_size: int | None = None,
    crop: float = 0.8,
    min_pixels: int | None = None,
    min_fraction: float = 0.05,
) -> Iterator[DetectionSample[Any]]:
    """One training sample per frame: image, camera-frame points, planes, visibility, ``K``.

    See the module docstring for what each field holds. Every frame is checked for a depth map
    before the first image is read; the samples are then built one at a time, in frame order
    (``scene.frames[k]`` gives the ``k``-th), so a large scene is never held in memory.

    Parameters
    ----------
    annotation : SceneAnnotation or Plane
        The scene's planes in its world frame (an annotation's planes in document order, or
        planes directly).
    scene : SceneImages
        The scene, every frame with a dense depth map.
    max_size : int, optional
        Resample samples whose longer side exceeds this (:func:`symplane.augment.resize`: the
        aspect ratio kept up to rounding, ``K`` scaled); default: the depth map's size.
    crop, min_pixels, min_fraction
        Alg. 1's thresholds, as :func:`~symplane.annotate.frame_labels`.

    Yields
    ------
    DetectionSample
        numpy arrays: ``image`` uint8 ``(H, W, 3)``, ``points`` float64 ``(H, W, 3)``,
        ``valid`` ``(H, W)``, ``planes`` ``(P,)``, ``visible`` ``(P,)``, ``K`` ``(3, 3)``.

    Raises
    ------
    AnnotationInputError
        If a frame has no dense depth map (the message names it and says how to get one), or
        an image cannot be read.
    ArgumentTypeError
        If ``annotation`` is neither a SceneAnnotation nor a Plane, or ``scene`` not a
        SceneImages.
    InvalidArgumentError
        If ``max_size`` is not an int ``>= 1`` or a threshold is out of range.

    Shapes
    ------
    - per sample: ``(H, W)`` the depth map's size (or the resampled one), ``P`` the number of
      planes

    Examples
    --------
    >>> pytest = __import__("pytest"); _ = pytest.importorskip("trimesh")
    >>> from symplane.annotate import scene_from_views
    >>> from symplane.synthetic import make_scene, render_views
    >>> world = make_scene("hall", seed=0)
    >>> scene = scene_from_views(render_views(world, 2, size=28, seed=0))
    >>> samples = list(training_samples(world.planes, scene))
    >>> len(samples), samples[0].points.shape, samples[0].planes.shape, samples[0].visible.dtype
    (2, (28, 28, 3), (2,), dtype('bool'))
    """
    func = "training_samples"
    check_instance(scene, SceneImages, func, name="scene")
    planes = _annotation_planes(annotation, func)
    crop_f, mp, frac = _check_visibility_thresholds(
        func, crop, min_pixels, min_fraction=min_fraction
    )
    limit = None if max_size is None else check_int(max_size, func, "max_size", low=1)
    lacking = [f.name for f in scene.frames if f.depth is None]
    if lacking:
        raise AnnotationInputError(
            f"{func}: {len(lacking)} of {len(scene.frames)} frames have no dense depth map "
            f"(first: {lacking[0]!r}); annotate with dense depth (annotate_scene's default "
            "depth='stereo') or give depth maps (`symplane export-dataset --depth DIR`)"
        )
    return _samples(planes, scene, limit, crop=crop_f, min_pixels=mp, min_fraction=frac)


def _samples(
    planes: Plane[Any],
    scene: SceneImages,
    limit: int | None,
    crop: float,
    min_pixels: int | None,
    min_fraction: float,
) -> Iterator[DetectionSample[Any]]:
    for frame in scene.frames:
        sample = _frame_sample(
            planes, frame, crop, min_pixels=min_pixels, min_fraction=min_fraction
        )
        h, w = sample.image.shape[:2]
        if limit is not None and max(h, w) > limit:
            s = limit / max(h, w)
            size = (max(1, math.floor(h * s + 0.5)), max(1, math.floor(w * s + 0.5)))
            sample = resize(sample, size)
        yield sample
