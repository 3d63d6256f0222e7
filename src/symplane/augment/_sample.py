"""The training sample of :mod:`symplane.augment` and the checks its transforms share."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Generic

import numpy as np

from .._internal.backend import (
    ArrayT,
    asarray,
    is_bool,
    is_floating,
    is_torch,
    is_uint8,
    namespace,
    to_host,
)
from .._internal.checks import as_float
from .._internal.types import BoolArray, FloatArray
from ..camera._pinhole import check_k
from ..errors import ArgumentTypeError, ShapeError
from ..plane import Plane

__all__ = ["DetectionSample", "check_sample", "image_size"]


@dataclass(frozen=True, eq=False, slots=True)
class DetectionSample(Generic[ArrayT]):
    """One training sample of a symmetry detector: an image and its camera-frame geometry.

    Fields are validated on construction. Arrays are not copied: treat them as immutable (the
    transforms in this module never write into their input).

    Parameters
    ----------
    image : ndarray or Tensor
        The image, channels last, ``uint8`` or floating with values in ``[0, 1]``.
    points : ndarray or Tensor
        Camera-frame (OpenCV) 3D point of every pixel; integer input becomes float64.
    valid : ndarray or Tensor of bool
        Pixels whose point is valid.
    planes : Plane
        Symmetry planes in the camera frame (torch planes are converted to numpy).
    visible : ndarray of bool, optional
        Visibility of each plane (:func:`symplane.visible_planes`).
    K : ndarray, optional
        Pinhole intrinsics (OpenCV pixel centres), stored as float64.

    The fields are the parameters, as given (``visible`` as a bool array, ``K`` as float64).

    Raises
    ------
    ShapeError
        If a field has the wrong shape; the message names the field.
    TypeError
        If ``image``, ``points`` and ``valid`` mix numpy and torch, ``image`` is neither
        ``uint8`` nor floating, ``valid`` or ``visible`` is not boolean, or ``planes`` is not a
        :class:`~symplane.Plane`.
    DegenerateInputError
        If ``K`` has a zero focal length or a last row other than ``[0, 0, 1]``.
    NonFiniteInputError
        If ``K`` is not finite.

    Shapes
    ------
    - ``image``: ``(H, W, C)``; ``points``: ``(H, W, 3)``; ``valid``: ``(H, W)``
    - ``planes``: ``(P,)``; ``visible``: ``(P,)``; ``K``: ``(3, 3)``

    Examples
    --------
    >>> s = DetectionSample(np.zeros((2, 3, 3)), np.ones((2, 3, 3)), np.ones((2, 3), bool),
    ...                     Plane([[1.0, 0, 0]], [0.5]))
    >>> s.image.shape, s.planes.shape, s.visible, s.K
    ((2, 3, 3), (1,), None, None)
    """

    image: ArrayT
    points: ArrayT
    valid: ArrayT
    planes: Plane[Any]
    visible: BoolArray | None = None
    K: FloatArray | None = None

    def __post_init__(self) -> None:
        func = "DetectionSample"
        image, points, valid = (
            _host(a, func, name)
            for a, name in ((self.image, "image"), (self.points, "points"), (self.valid, "valid"))
        )
        xp = namespace(func, image, points, valid, names=("image", "points", "valid"))
        if not (is_uint8(image) or is_floating(image)):
            raise ArgumentTypeError(
                f"{func}: `image` must be uint8 or floating; got dtype {image.dtype}"
            )
        if image.ndim != 3:
            raise ShapeError(f"{func}: `image` must have shape (H, W, C); got {tuple(image.shape)}")
        h, w = int(image.shape[0]), int(image.shape[1])
        points = as_float(points, func, "points", xp=xp)
        if tuple(points.shape) != (h, w, 3):
            raise ShapeError(
                f"{func}: `points` must have shape (H, W, 3) = ({h}, {w}, 3) like `image`; got "
                f"{tuple(points.shape)}"
            )
        if not is_bool(valid):
            raise ArgumentTypeError(
                f"{func}: `valid` must have dtype bool; got dtype {valid.dtype}"
            )
        if tuple(valid.shape) != (h, w):
            raise ShapeError(
                f"{func}: `valid` must have shape (H, W) = ({h}, {w}) like `image`; got "
                f"{tuple(valid.shape)}"
            )
        if not isinstance(self.planes, Plane):
            raise ArgumentTypeError(
                f"{func}: `planes` must be a Plane; got {type(self.planes).__name__}"
            )
        planes = self.planes
        if is_torch(planes.normal) and str(planes.normal.dtype) == "torch.bfloat16":
            planes = planes.to(dtype=planes.normal.float().dtype)  # numpy has no bfloat16
        planes = planes.as_numpy()
        if planes.ndim != 1:
            raise ShapeError(f"{func}: `planes` must have shape (P,); got {planes.shape}")
        visible = self.visible
        if visible is not None:
            vis = to_host(_host(visible, func, "visible"), widen_half=True)
            if vis.dtype != np.bool_:
                raise ArgumentTypeError(
                    f"{func}: `visible` must have dtype bool; got dtype {vis.dtype}"
                )
            if vis.shape != planes.shape:
                raise ShapeError(
                    f"{func}: `visible` must have shape (P,) = {planes.shape} like `planes`; got "
                    f"{vis.shape}"
                )
            visible = vis
        k = None if self.K is None else check_k(self.K, func)
        for name, value in (
            ("image", image),
            ("points", points),
            ("valid", valid),
            ("planes", planes),
            ("visible", visible),
            ("K", k),
        ):
            object.__setattr__(self, name, value)


def _host(x: Any, func: str, name: str) -> Any:
    """Tensors unchanged, anything else through :func:`numpy.asarray` (ragged: a ShapeError)."""
    try:
        return asarray(x)
    except (ValueError, TypeError):  # "inhomogeneous shape"
        raise ShapeError(f"{func}: `{name}` must be a rectangular array") from None


def check_sample(sample: Any, func: str) -> None:
    """Raise :class:`TypeError` unless ``sample`` is a :class:`DetectionSample`."""
    if not isinstance(sample, DetectionSample):
        raise ArgumentTypeError(
            f"{func}: `sample` must be a DetectionSample; got {type(sample).__name__}"
        )


def image_size(sample: DetectionSample[Any]) -> tuple[int, int]:
    """The sample's ``(height, width)`` in pixels."""
    return int(sample.image.shape[0]), int(sample.image.shape[1])
