"""Photometric augmentation (colour jitter) and VGGT's scale normalisation of a sample.

Implementation module of :mod:`symplane.augment`, which re-exports the public names.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, cast

import numpy as np

from .._internal.backend import ArrayT, to_host, to_like
from .._internal.checks import as_generator, check_amount
from .._internal.types import FloatArray
from ..errors import DegenerateInputError, NonFiniteInputError
from ..plane import Plane
from ._sample import DetectionSample, check_sample

__all__ = ["apply_jitter", "color_jitter", "jitter_factors", "normalize_scale"]

# ITU-R 601 luma, as in torchvision's rgb_to_grayscale.
_LUMA = np.array([0.299, 0.587, 0.114])


def jitter_factors(
    gen: np.random.Generator, amounts: tuple[float, float, float]
) -> tuple[float, float, float]:
    """Brightness, contrast and saturation factors ``~ U[max(0, 1 - x), 1 + x]``."""
    b, c, s = (float(gen.uniform(max(0.0, 1.0 - x), 1.0 + x)) for x in amounts)
    return b, c, s


def apply_jitter(
    sample: DetectionSample[ArrayT], factors: tuple[float, float, float]
) -> DetectionSample[ArrayT]:
    if all(f == 1.0 for f in factors):
        return sample
    b, c, s = factors
    img = to_host(sample.image, widen_half=True)
    top = 255.0 if img.dtype == np.uint8 else 1.0
    x = img.astype(np.float64)
    channels = x.shape[-1]

    def gray(a: FloatArray) -> FloatArray:
        g = a @ _LUMA if channels == 3 else a.mean(axis=-1)
        return np.asarray(g)[..., None]

    if b != 1.0:
        x = np.clip(x * b, 0.0, top)
    if c != 1.0:
        m = float(gray(x).mean()) if x.size else 0.0
        x = np.clip((x - m) * c + m, 0.0, top)
    if s != 1.0:
        g = gray(x)
        x = np.clip((x - g) * s + g, 0.0, top)
    if img.dtype == np.uint8:
        x = np.rint(x)
    return replace(sample, image=to_like(x, sample.image))


def color_jitter(
    sample: DetectionSample[ArrayT],
    rng: int | np.random.Generator,
    *,
    brightness: float = 0.2,
    contrast: float = 0.2,
    saturation: float = 0.2,
) -> DetectionSample[ArrayT]:
    """Random brightness, contrast and saturation changes of the image (geometry untouched).

    Factors are drawn from ``U[max(0, 1 - x), 1 + x]`` in that order and applied in that
    order, each followed by clipping to the valid range (``[0, 1]`` for floating images,
    ``[0, 255]`` for ``uint8``, rounded back): brightness scales the image; contrast blends it
    with its mean grey level; saturation blends each pixel with its grey value (ITU-R 601 luma
    for 3 channels, the channel mean otherwise). A factor of exactly 1 is skipped, so zero
    amounts return the sample unchanged. The dtype is kept. Computed on the host; torch in,
    torch out.

    Parameters
    ----------
    sample : DetectionSample
        The sample; only its image changes.
    rng : int or numpy.random.Generator
        Seed or generator; it draws the brightness, contrast and saturation factors in turn.
    brightness, contrast, saturation : float
        Jitter amounts, ``>= 0`` (ArchSym-style default 0.2).

    Returns
    -------
    DetectionSample
        The sample with a new image.

    Raises
    ------
    InvalidArgumentError
        If an amount is negative or not finite.
    TypeError
        If ``rng`` is neither an int nor a Generator.

    Shapes
    ------
    - ``image``: ``(H, W, C)``, unchanged

    Examples
    --------
    >>> s = DetectionSample(np.full((2, 2, 3), 0.5), np.ones((2, 2, 3)), np.ones((2, 2), bool),
    ...                     Plane([[1.0, 0, 0]], [0.0]))
    >>> j = color_jitter(s, 0, brightness=0.5, contrast=0.0, saturation=0.0)
    >>> j.image.dtype, bool((j.image != 0.5).all()), j.points is s.points
    (dtype('float64'), True, True)
    """
    func = "color_jitter"
    check_sample(sample, func)
    amounts = (
        check_amount(brightness, func, "brightness"),
        check_amount(contrast, func, "contrast"),
        check_amount(saturation, func, "saturation"),
    )
    return apply_jitter(sample, jitter_factors(as_generator(rng, func, allow_none=False), amounts))


def normalize_scale(sample: DetectionSample[ArrayT]) -> tuple[DetectionSample[ArrayT], float]:
    """VGGT's scale normalisation: divide points and plane offsets by the mean point norm.

    ``s`` is the mean of ``||p||`` over the valid pixels (computed in float64 on the host).
    Points (valid or not) are divided by ``s``, plane offsets too (normals are unchanged), so
    every signed distance is divided by ``s``; image, mask, visibility and ``K`` are unchanged.

    Parameters
    ----------
    sample : DetectionSample
        The sample; its valid points give the scale.

    Returns
    -------
    (DetectionSample, float)
        The normalised sample and ``s``.

    Raises
    ------
    DegenerateInputError
        If no pixel is valid or the valid points all sit at the origin (``s = 0``).
    NonFiniteInputError
        If a valid point is not finite.
    TypeError
        If ``sample`` is not a :class:`DetectionSample`.

    Shapes
    ------
    - every field keeps its shape (only ``points`` and the plane offsets change)

    Examples
    --------
    >>> pts = np.zeros((1, 2, 3)); pts[..., 2] = [2.0, 6.0]
    >>> s = DetectionSample(np.zeros((1, 2, 3)), pts, np.ones((1, 2), bool),
    ...                     Plane([[0.0, 0, 1]], [-4.0]))
    >>> out, scale = normalize_scale(s)
    >>> scale, out.points[0, :, 2].tolist(), out.planes.offset.tolist()
    (4.0, [0.5, 1.5], [-1.0])
    """
    func = "normalize_scale"
    check_sample(sample, func)
    pts = to_host(sample.points, widen_half=True).astype(np.float64)[to_host(sample.valid)]
    if len(pts) == 0:
        raise DegenerateInputError(
            f"{func}: `sample.valid` selects no pixel; the scale is undefined"
        )
    if not np.isfinite(pts).all():
        raise NonFiniteInputError(f"{func}: the valid points of `sample.points` must be finite")
    scale = float(np.linalg.norm(pts, axis=-1).mean())
    if not scale > 0.0:
        raise DegenerateInputError(
            f"{func}: the valid points all lie at the origin; got mean norm {scale!r}"
        )
    planes = sample.planes
    out = replace(
        sample,
        points=cast(Any, sample.points) / scale,
        planes=Plane.from_unit(planes.normal, planes.offset / scale, validate=False),
    )
    return out, scale
