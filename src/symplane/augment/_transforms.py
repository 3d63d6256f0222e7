"""The geometric transforms of a training sample (documented in :mod:`symplane.augment`)."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, cast

import numpy as np

from .._internal.backend import ArrayT, copy, flip, to_host, to_like
from .._internal.checks import (
    as_generator,
    check_amount,
    check_fraction,
    check_int,
    check_real,
    check_size,
)
from .._internal.types import BoolArray, FloatArray
from ..camera import flip_intrinsics, scale_intrinsics
from ..errors import InvalidArgumentError
from ..plane import Plane
from ..visibility import visible_planes
from ._photometric import apply_jitter, jitter_factors
from ._sample import DetectionSample, check_sample, image_size

__all__ = [
    "PATCH_SIZE",
    "augment",
    "center_crop",
    "fit_size",
    "hflip",
    "patch_size",
    "random_center_crop",
    "resize",
]

#: VGGT's patch size: image sides the backbone accepts are multiples of it.
PATCH_SIZE = 14


_MIRROR = (-1.0, 1.0, 1.0)  # D = diag(-1, 1, 1), the mirror through the camera's yz plane


# --------------------------------------------------------------------------- transforms
def hflip(sample: DetectionSample[ArrayT]) -> DetectionSample[ArrayT]:
    r"""Flip a sample left-right: the photo of the mirrored world, with its mirrored camera.

    The image, point map and mask are mirrored left-right, the points' ``x`` coordinates change
    sign (:math:`x' = D x`, :math:`D = \mathrm{diag}(-1, 1, 1)`), plane normals become
    :math:`(-n_x, n_y, n_z)` with the offsets unchanged, ``K`` becomes
    :func:`~symplane.camera.flip_intrinsics` ``(K, W)`` and the visibility is unchanged. Signed
    distances move with their pixels (see the module docstring), and ``hflip(hflip(s))`` is
    ``s`` exactly. numpy and torch (on its device).

    Parameters
    ----------
    sample : DetectionSample
        The sample.

    Returns
    -------
    DetectionSample
        The flipped sample (new arrays; the input is not modified).

    Raises
    ------
    TypeError
        If ``sample`` is not a :class:`DetectionSample`.

    Shapes
    ------
    - every field keeps its shape (``image``, ``points`` and ``valid`` are mirrored along ``W``)

    Examples
    --------
    >>> pts = np.array([[[1.0, 0, 2], [2.0, 0, 2]]])
    >>> s = DetectionSample(np.zeros((1, 2, 3)), pts, np.ones((1, 2), bool),
    ...                     Plane([[1.0, 0, 0]], [-1.0]))
    >>> f = hflip(s)
    >>> f.points[0].tolist(), f.planes.normal.tolist(), f.planes.offset.tolist()
    ([[-2.0, 0.0, 2.0], [-1.0, 0.0, 2.0]], [[-1.0, 0.0, 0.0]], [-1.0])
    """
    check_sample(sample, "hflip")
    _, w = image_size(sample)
    pts = flip(sample.points, 1)
    planes = sample.planes
    mirrored = Plane.from_unit(
        planes.normal * to_like(np.array(_MIRROR), planes.normal), planes.offset, validate=False
    )
    return DetectionSample(
        flip(sample.image, 1),
        pts * to_like(np.array(_MIRROR), pts),
        flip(sample.valid, 1),
        mirrored,
        None if sample.visible is None else sample.visible.copy(),
        None if sample.K is None else flip_intrinsics(sample.K, w),
    )


def _crop_window(h: int, w: int, fh: float, fw: float) -> tuple[int, int, int, int]:
    """Rows ``[r0, r0 + ch)`` and columns ``[c0, c0 + cw)`` of the centred crop."""
    ch = min(h, max(1, math.floor(fh * h + 0.5)))
    cw = min(w, max(1, math.floor(fw * w + 0.5)))
    return (h - ch) // 2, (w - cw) // 2, ch, cw


def _recompute_visibility(sample: DetectionSample[Any]) -> BoolArray | None:
    """Alg. 1 on the sample as if it were a photo of its size (camera-frame point map)."""
    if sample.visible is None:
        return None
    pts = to_host(sample.points, widen_half=True)
    ok = to_host(sample.valid) & (pts[..., 2] > 0)
    return visible_planes(sample.planes, point_map=pts, valid=ok)


def _crop(
    sample: DetectionSample[ArrayT], fh: float, fw: float, *, update_visibility: bool
) -> DetectionSample[ArrayT]:
    h, w = image_size(sample)
    return _crop_pixels(sample, *_crop_window(h, w, fh, fw=fw), update_visibility=update_visibility)


def _crop_pixels(
    sample: DetectionSample[ArrayT],
    r0: int,
    c0: int,
    ch: int,
    cw: int,
    *,
    update_visibility: bool,
) -> DetectionSample[ArrayT]:
    """Rows ``[r0, r0 + ch)`` and columns ``[c0, c0 + cw)``; the sample itself if that is all."""
    if (ch, cw) == image_size(sample):
        return sample
    rows, cols = slice(r0, r0 + ch), slice(c0, c0 + cw)
    k = None
    if sample.K is not None:
        k = sample.K.copy()
        k[0, 2] -= c0
        k[1, 2] -= r0
    out = DetectionSample(
        copy(sample.image[rows, cols]),
        copy(sample.points[rows, cols]),
        copy(sample.valid[rows, cols]),
        sample.planes,
        sample.visible,
        k,
    )
    if update_visibility and out.visible is not None:
        out = replace(out, visible=_recompute_visibility(out))
    return out


def center_crop(
    sample: DetectionSample[ArrayT], fraction: float | tuple[float, float]
) -> DetectionSample[ArrayT]:
    """Keep the central ``fraction`` of the image's height and width.

    The crop keeps ``round(fh H)`` rows and ``round(fw W)`` columns (rounded half up, at least
    one), starting at row ``r0 = (H - round(fh H)) // 2`` and column ``c0`` likewise. Points and
    planes are unchanged (the camera frame does not move); ``K``'s principal point moves by the
    crop origin, ``cx -> cx - c0``, ``cy -> cy - r0``.

    When ``sample.visible`` is given it is recomputed with :func:`symplane.visible_planes`
    (ArchSym Alg. 1, with its defaults: an 80 % central crop, 1000 pixels, 5 % per side) applied
    to the *cropped* sample as it would be to a photo of that size. The geometry used is the
    cropped camera-frame point map: a pixel counts where ``valid`` is true and its depth, the
    point's ``z``, is positive. This equals Alg. 1 on the depth map ``points[..., 2]`` with the
    cropped ``K`` and the identity pose when the points were unprojected from that depth. A crop
    that keeps every pixel returns the sample unchanged, its visibility included. numpy and torch
    (on its device; the visibility update runs on the host).

    Parameters
    ----------
    sample : DetectionSample
        The sample.
    fraction : float or (float, float)
        Kept fraction of both sides, or ``(fh, fw)``; each in ``(0, 1]``.

    Returns
    -------
    DetectionSample
        The cropped sample.

    Raises
    ------
    InvalidArgumentError
        If a fraction is outside ``(0, 1]``.
    TypeError
        If ``sample`` is not a :class:`DetectionSample`.

    Shapes
    ------
    - ``image``: ``(H, W, C) -> (h, w, C)``; ``points``: ``(h, w, 3)``; ``valid``: ``(h, w)``
      with ``h = round(fh H)``, ``w = round(fw W)``; planes, visibility and ``K`` keep their shape

    Examples
    --------
    >>> K = np.array([[10.0, 0, 4.5], [0, 10.0, 4.5], [0, 0, 1]])
    >>> s = DetectionSample(np.zeros((10, 10, 3)), np.ones((10, 10, 3)), np.ones((10, 10), bool),
    ...                     Plane([[1.0, 0, 0]], [0.0]), K=K)
    >>> c = center_crop(s, 0.8)
    >>> c.image.shape, c.K[:2, 2].tolist()
    ((8, 8, 3), [3.5, 3.5])
    """
    func = "center_crop"
    check_sample(sample, func)
    if isinstance(fraction, (tuple, list)):
        if len(fraction) != 2:
            raise InvalidArgumentError(
                f"{func}: `fraction` must be a number or a pair (fh, fw); got {fraction!r}"
            )
        fh, fw = (check_fraction(f, func, "fraction") for f in fraction)
    else:
        fh = fw = check_fraction(fraction, func, "fraction")
    return _crop(sample, fh, fw, update_visibility=True)


def random_center_crop(
    sample: DetectionSample[ArrayT],
    rng: int | np.random.Generator,
    *,
    min_fraction: float = 0.8,
) -> DetectionSample[ArrayT]:
    """A :func:`center_crop` with one fraction for both sides drawn from ``U[min_fraction, 1]``.

    Parameters
    ----------
    sample : DetectionSample
        The sample.
    rng : int or numpy.random.Generator
        Seed or generator (one uniform number is drawn).
    min_fraction : float
        Smallest kept fraction, in ``(0, 1]`` (ArchSym: 0.8).

    Returns
    -------
    DetectionSample
        The cropped sample (aspect ratio kept up to rounding).

    Raises
    ------
    InvalidArgumentError
        If ``min_fraction`` is outside ``(0, 1]``.
    TypeError
        If ``rng`` is neither an int nor a Generator.

    Shapes
    ------
    - as :func:`center_crop`

    Examples
    --------
    >>> s = DetectionSample(np.zeros((10, 10, 3)), np.ones((10, 10, 3)), np.ones((10, 10), bool),
    ...                     Plane([[1.0, 0, 0]], [0.0]))
    >>> random_center_crop(s, 0, min_fraction=0.5).image.shape
    (8, 8, 3)
    """
    func = "random_center_crop"
    check_sample(sample, func)
    lo = check_fraction(min_fraction, func, "min_fraction")
    f = float(as_generator(rng, func, allow_none=False).uniform(lo, 1.0))
    return _crop(sample, f, f, update_visibility=True)


def _linear_taps(n_in: int, n_out: int) -> tuple[Any, Any, FloatArray]:
    """Bilinear taps: output centre ``i`` samples input ``(i + 0.5) n_in / n_out - 0.5``."""
    src = (np.arange(n_out) + 0.5) * (n_in / n_out) - 0.5
    src = np.clip(src, 0.0, n_in - 1.0)
    i0 = np.floor(src).astype(np.intp)
    i1 = np.minimum(i0 + 1, n_in - 1)
    return i0, i1, src - i0


def _nearest_taps(n_in: int, n_out: int) -> Any:
    """The input pixel whose centre is nearest to each output centre (exact integer floor)."""
    idx = ((2 * np.arange(n_out) + 1) * n_in) // (2 * n_out)
    return np.minimum(idx, n_in - 1)


def resample_image(img: Any, ho: int, wo: int) -> FloatArray:
    """An ``(H, W, C)`` host image resampled bilinearly to ``(ho, wo)`` (see :func:`resize`).

    Returns float64 values; a ``uint8`` image's are rounded and clipped to ``[0, 255]``.
    """
    h, w = int(img.shape[0]), int(img.shape[1])
    y0, y1, wy = _linear_taps(h, ho)
    x0, x1, wx = _linear_taps(w, wo)
    f = img.astype(np.float64)
    f = f[y0] * (1.0 - wy)[:, None, None] + f[y1] * wy[:, None, None]
    f = f[:, x0] * (1.0 - wx)[None, :, None] + f[:, x1] * wx[None, :, None]
    if img.dtype == np.uint8:
        f = np.clip(np.rint(f), 0.0, 255.0)
    out: FloatArray = f
    return out


def resize(sample: DetectionSample[ArrayT], size: int | tuple[int, int]) -> DetectionSample[ArrayT]:
    """Resample a sample to ``size`` pixels: bilinear image, nearest-neighbour geometry.

    Pixel centres map as ``u' = (u + 0.5) W' / W - 0.5`` (and likewise for rows), the
    convention of :func:`symplane.camera.scale_intrinsics`, which gives the new ``K`` (with a
    separate factor per axis when the aspect ratio changes). The image is interpolated
    bilinearly at those positions (edge pixels repeated, no antialiasing: meant for the modest
    rescaling of the training recipe); ``uint8`` images are rounded back to ``uint8``. Points and
    mask take the input pixel nearest to each output centre, so that no point is blended across
    a depth edge; a resized point therefore projects to within half an input pixel of its new
    pixel centre (exactly onto it for odd integer downsampling factors). Planes and visibility
    are unchanged (resampling does not change what the image shows). A resize to the current
    size returns the sample unchanged. Computed on the host; torch in, torch out.

    Parameters
    ----------
    sample : DetectionSample
        The sample.
    size : int or (int, int)
        Output ``(height, width)``, or one int for a square output.

    Returns
    -------
    DetectionSample
        The resized sample.

    Raises
    ------
    InvalidArgumentError
        If ``size`` is not a positive int or a pair of them.
    TypeError
        If ``sample`` is not a :class:`DetectionSample`.

    Shapes
    ------
    - ``image``: ``(H, W, C) -> (H', W', C)``; ``points``: ``(H', W', 3)``; ``valid``:
      ``(H', W')``

    Examples
    --------
    >>> K = np.array([[10.0, 0, 2.5], [0, 10.0, 2.5], [0, 0, 1]])
    >>> s = DetectionSample(np.zeros((6, 6, 3)), np.ones((6, 6, 3)), np.ones((6, 6), bool),
    ...                     Plane([[1.0, 0, 0]], [0.0]), K=K)
    >>> r = resize(s, (3, 6))  # rows halved, columns kept: only fy and cy change
    >>> r.points.shape, r.K[:2].tolist()
    ((3, 6, 3), [[10.0, 0.0, 2.5], [0.0, 5.0, 1.0]])
    >>> resize(s, 3).K[0].tolist()
    [5.0, 0.0, 1.0]
    """
    func = "resize"
    check_sample(sample, func)
    ho, wo = check_size(size, func)
    h, w = image_size(sample)
    if (ho, wo) == (h, w):
        return sample
    f = resample_image(to_host(sample.image, widen_half=True), ho, wo)
    rows, cols = _nearest_taps(h, ho), _nearest_taps(w, wo)
    pts = to_host(sample.points, widen_half=True)[rows][:, cols]
    val = to_host(sample.valid)[rows][:, cols]
    k = None if sample.K is None else scale_intrinsics(sample.K, (wo / w, ho / h))
    return DetectionSample(
        to_like(f, sample.image),
        to_like(pts, sample.points),
        to_like(val, sample.valid),
        sample.planes,
        sample.visible,
        k,
    )


def patch_size(
    height: int, width: int, long_side: int, *, multiple: int = PATCH_SIZE
) -> tuple[int, int]:
    """The ``(h, w)`` of an image scaled to ``long_side``, each side a multiple of ``multiple``.

    The longer side becomes ``long_side`` rounded down to a multiple of ``multiple``, the
    shorter one keeps the aspect ratio, rounded to the nearest multiple (at least one
    ``multiple``). This is the size :func:`fit_size` with an int ``size`` produces: VGGT's
    images are multiples of its 14-pixel patches.

    Parameters
    ----------
    height, width : int
        The image size, each ``>= 1``.
    long_side : int
        The longer output side, ``>= multiple``.
    multiple : int
        The granularity of both sides (default :data:`PATCH_SIZE`, 14).

    Returns
    -------
    (int, int)
        ``(h, w)``, both multiples of ``multiple``.

    Raises
    ------
    InvalidArgumentError
        If a side is not a positive int, or ``long_side < multiple``.

    Shapes
    ------
    - not applicable

    Examples
    --------
    >>> patch_size(2448, 3264, 518)
    (392, 518)
    >>> patch_size(100, 100, 60)
    (56, 56)
    """
    func = "patch_size"
    h, w = check_size((height, width), func)
    m = check_int(multiple, func, "multiple", low=1)
    top = check_int(long_side, func, "long_side", low=m) // m * m
    short = min(h, w) * top / max(h, w)
    other = max(m, math.floor(short / m + 0.5) * m)
    return (top, other) if h >= w else (other, top)


def fit_size(
    sample: DetectionSample[ArrayT],
    size: int | tuple[int, int],
    *,
    multiple: int = PATCH_SIZE,
) -> DetectionSample[ArrayT]:
    """Scale a sample to cover ``size``, then centre-crop it to exactly ``size``; aspect kept.

    With ``s = max(h / H, w / W)``, the sample is resized (:func:`resize`: bilinear image,
    nearest-neighbour points and mask, ``K`` by :func:`~symplane.camera.scale_intrinsics`) to
    ``(max(h, round(H s)), max(w, round(W s)))``, whose aspect ratio is the input's up to
    rounding, and the central ``(h, w)`` pixels are kept (the principal point moves by the crop
    origin). The image is never stretched by more than the rounding and never padded, so ``K``,
    the point map and the planes stay consistent: the planes are unchanged (the camera frame
    does not move), and ``visible`` is recomputed when the crop removed pixels, as in
    :func:`center_crop`. A sample of that size already is returned unchanged.

    Parameters
    ----------
    sample : DetectionSample
        The sample.
    size : int or (int, int)
        The output ``(height, width)``, each a multiple of ``multiple``; an int is the longer
        side, the shorter one following the aspect ratio (:func:`patch_size`).
    multiple : int
        What both output sides must be multiples of (default 14, VGGT's patch; 1 for any size).

    Returns
    -------
    DetectionSample
        The sample at ``size``.

    Raises
    ------
    InvalidArgumentError
        If ``size`` is not a positive int or pair, a side is not a multiple of ``multiple``, or
        ``multiple`` is not an int ``>= 1``.
    TypeError
        If ``sample`` is not a :class:`DetectionSample`.

    Shapes
    ------
    - ``image``: ``(H, W, C) -> (h, w, C)``; ``points``: ``(h, w, 3)``; ``valid``: ``(h, w)``

    Examples
    --------
    >>> K = np.array([[40.0, 0, 29.5], [0, 40.0, 19.5], [0, 0, 1]])
    >>> s = DetectionSample(np.zeros((40, 60, 3)), np.ones((40, 60, 3)), np.ones((40, 60), bool),
    ...                     Plane([[1.0, 0, 0]], [0.0]), K=K)
    >>> f = fit_size(s, (28, 28))  # resized to 28 x 42, then its centre 28 x 28
    >>> f.image.shape, f.K[0].tolist(), f.K[1].tolist()
    ((28, 28, 3), [28.0, 0.0, 13.5], [0.0, 28.0, 13.5])
    >>> fit_size(s, 56).image.shape  # the longer side 56, the aspect ratio kept
    (42, 56, 3)
    """
    func = "fit_size"
    check_sample(sample, func)
    m = check_int(multiple, func, "multiple", low=1)
    h_in, w_in = image_size(sample)
    if isinstance(size, (tuple, list)):
        h, w = check_size(size, func)
    else:
        side = check_size(size, func)[0]
        if side % m:
            raise InvalidArgumentError(
                f"{func}: `size` must be a multiple of `multiple` = {m}; got {side}"
            )
        h, w = patch_size(h_in, w_in, side, multiple=m)
    if h % m or w % m:
        raise InvalidArgumentError(
            f"{func}: both sides of `size` must be multiples of `multiple` = {m}; got {(h, w)}"
        )
    if (h, w) == (h_in, w_in):
        return sample
    s = max(h / h_in, w / w_in)
    hr = max(h, math.floor(h_in * s + 0.5))
    wr = max(w, math.floor(w_in * s + 0.5))
    out = resize(sample, (hr, wr))
    return _crop_pixels(out, (hr - h) // 2, (wr - w) // 2, ch=h, cw=w, update_visibility=True)


def augment(
    sample: DetectionSample[ArrayT],
    rng: int | np.random.Generator,
    *,
    flip_probability: float = 0.5,
    crop_min_fraction: float = 0.8,
    jitter: float | tuple[float, float, float] = (0.2, 0.2, 0.2),
    size: int | tuple[int, int] | None = None,
) -> DetectionSample[ArrayT]:
    """ArchSym's training augmentation: random centre crop, resize, random flip, colour jitter.

    In this order, from one generator: a centre crop keeping a fraction ``U[crop_min_fraction,
    1]`` of both sides (:func:`center_crop`), a :func:`resize` to ``size`` (default: the input
    size), a horizontal flip (:func:`hflip`) with probability ``flip_probability``, and
    :func:`color_jitter`. The random numbers are drawn up front, in a fixed order (crop fraction,
    flip coin, three jitter factors), so the same seed always gives the same output. When a crop
    happened and ``sample.visible`` is given, the visibility is recomputed (as in
    :func:`center_crop`) on the final, resized geometry.

    Parameters
    ----------
    sample : DetectionSample
        The sample.
    rng : int or numpy.random.Generator
        Seed or generator.
    flip_probability : float
        Probability of the horizontal flip, in ``[0, 1]``.
    crop_min_fraction : float
        Smallest kept fraction of each side, in ``(0, 1]``; 1 disables the crop.
    jitter : float or (float, float, float)
        Brightness, contrast and saturation amounts (one number for all three), each ``>= 0``.
    size : int or (int, int), optional
        Output ``(height, width)``; default the input size.

    Returns
    -------
    DetectionSample
        The augmented sample.

    Raises
    ------
    InvalidArgumentError
        If ``flip_probability`` is outside ``[0, 1]``, ``crop_min_fraction`` outside ``(0, 1]``,
        ``jitter`` not one or three finite amounts ``>= 0``, or ``size`` not a positive int or a
        pair of them.
    TypeError
        If ``rng`` is neither an int nor a Generator.

    Shapes
    ------
    - ``image``: ``(H, W, C) -> size + (C,)``; ``points``, ``valid`` likewise; planes,
      visibility and ``K`` keep their shape

    Examples
    --------
    >>> s = DetectionSample(np.zeros((10, 10, 3)), np.ones((10, 10, 3)), np.ones((10, 10), bool),
    ...                     Plane([[1.0, 0, 0]], [0.0]))
    >>> a = augment(s, 0)
    >>> a.image.shape, bool((augment(s, 0).points == a.points).all())
    ((10, 10, 3), True)
    """
    func = "augment"
    check_sample(sample, func)
    p = check_real(flip_probability, func, "flip_probability", low=0.0, high=1.0)
    lo = check_fraction(crop_min_fraction, func, "crop_min_fraction")
    if isinstance(jitter, (tuple, list)):
        if len(jitter) != 3:
            raise InvalidArgumentError(
                f"{func}: `jitter` must be a number or a triple (brightness, contrast, "
                f"saturation); got {jitter!r}"
            )
        amounts = tuple(check_amount(x, func, "jitter") for x in jitter)
    else:
        amounts = (check_amount(jitter, func, "jitter"),) * 3
    target = image_size(sample) if size is None else check_size(size, func)
    gen = as_generator(rng, func, allow_none=False)
    fraction = float(gen.uniform(lo, 1.0))
    flip = bool(gen.random() < p)
    factors = jitter_factors(gen, cast(tuple[float, float, float], amounts))

    out = _crop(sample, fraction, fraction, update_visibility=False)
    cropped = out is not sample
    out = resize(out, target)
    if cropped and out.visible is not None:
        out = replace(out, visible=_recompute_visibility(out))
    if flip:
        out = hflip(out)
    return apply_jitter(out, factors)
