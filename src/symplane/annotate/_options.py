"""Argument checks of the annotation pipeline that the shared ``_checks`` does not cover.

Paths, flags, callables, mappings, pixel arrays and images: each check raises a class from
:mod:`symplane.errors` whose message starts with the public function's name and names the
argument, so that a bad option is refused before any slow step (feature extraction, matching,
structure from motion) starts. Nothing here imports another module of the annotation package,
so every module of it can use these checks.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._internal.backend import is_torch
from .._internal.checks import as_float, check_bool, check_finite, check_int, check_real
from .._internal.types import FloatArray, ImageArray
from ..errors import ArgumentTypeError, InvalidArgumentError, MissingKeyError, ShapeError

__all__ = [
    "check_bool",
    "check_callable",
    "check_image",
    "check_items",
    "check_mapping",
    "check_path",
    "optional_int",
    "optional_path",
    "optional_real",
    "real_array",
    "require_keys",
]

#: Largest value of an 8-bit pixel.
_U8_MAX = 255


def _show(value: Any) -> str:
    """``type value`` for a message, the value's repr cut short (an array can be long)."""
    text = repr(value)
    return f"{type(value).__name__} {text if len(text) <= 60 else text[:57] + '...'}"


def check_path(value: Any, func: str, name: str) -> Path:
    """``value`` as a Path: a non-empty ``str`` or ``os.PathLike`` without NUL characters.

    An empty string would silently mean the current folder (``Path("") == Path(".")``), so it
    is refused rather than guessed.
    """
    if isinstance(value, bool) or not isinstance(value, (str, os.PathLike)):
        raise ArgumentTypeError(
            f"{func}: `{name}` must be a path (str or os.PathLike); got {_show(value)}"
        )
    try:
        text = os.fspath(value)
    except TypeError as err:  # a PathLike whose __fspath__ returns something odd
        raise ArgumentTypeError(f"{func}: `{name}` is not a usable path ({err})") from None
    if not isinstance(text, str):
        raise ArgumentTypeError(f"{func}: `{name}` must be a text path; got {_show(text)}")
    if text == "":
        raise InvalidArgumentError(
            f"{func}: `{name}` is an empty path; pass '.' for the current folder"
        )
    if "\0" in text:
        raise InvalidArgumentError(f"{func}: `{name}` contains a NUL character: {text!r}")
    return Path(text)


def optional_path(value: Any, func: str, name: str) -> Path | None:
    """None, or ``value`` checked by :func:`check_path`."""
    return None if value is None else check_path(value, func, name)


def check_callable(value: Any, func: str, name: str) -> Any:
    """``value`` itself if it can be called."""
    if not callable(value):
        raise ArgumentTypeError(f"{func}: `{name}` must be callable; got {_show(value)}")
    return value


def check_mapping(value: Any, func: str, name: str) -> Mapping[Any, Any]:
    """``value`` itself if it is a mapping (a dict)."""
    if not isinstance(value, Mapping):
        raise ArgumentTypeError(f"{func}: `{name}` must be a mapping (dict); got {_show(value)}")
    return value


def require_keys(value: Any, keys: Sequence[str], func: str, name: str) -> Mapping[Any, Any]:
    """``value`` itself if it is a mapping holding every key of ``keys``."""
    m = check_mapping(value, func, name)
    for key in keys:
        if key not in m:
            raise MissingKeyError(f"{func}: `{name}` has no key {key!r} (needs {list(keys)})")
    return m


def check_items(value: Any, func: str, name: str) -> list[Any]:
    """The items of a sequence argument as a list; a str, bytes or mapping is no sequence."""
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Sequence):
        raise ArgumentTypeError(
            f"{func}: `{name}` must be a sequence (list or tuple); got {_show(value)}"
        )
    return list(value)


def optional_int(value: Any, func: str, name: str, *, low: int | None = None) -> int | None:
    """None, or an integer ``>= low``."""
    return None if value is None else check_int(value, func, name, low=low)


def optional_real(
    value: Any, func: str, name: str, *, low: float | None = None, low_open: bool = False
) -> float | None:
    """None, or a finite real number above ``low``."""
    return None if value is None else check_real(value, func, name, low=low, low_open=low_open)


def _numeric(x: Any, func: str, name: str) -> np.ndarray[Any, Any]:
    """``x`` as a numpy array of real numbers (bool, int or float), or a typed error."""
    if is_torch(x):
        raise ArgumentTypeError(
            f"{func}: `{name}` must be a numpy array (or nested lists); got a torch tensor "
            "(convert it with .detach().cpu().numpy())"
        )
    try:
        arr = np.asarray(x)
    except (ValueError, TypeError) as err:  # ragged nested lists, objects numpy refuses
        raise ShapeError(
            f"{func}: `{name}` must be a rectangular array of numbers; got {_show(x)} "
            f"({' '.join(str(err).split())[:80]})"
        ) from None
    if arr.dtype.kind == "c":
        raise ArgumentTypeError(f"{func}: `{name}` must be real; got dtype {arr.dtype}")
    if arr.dtype.kind not in "biuf":
        raise ArgumentTypeError(
            f"{func}: `{name}` must be an array of real numbers; got {_show(x)} (dtype {arr.dtype})"
        )
    return arr


def real_array(x: Any, func: str, name: str) -> FloatArray:
    """``x`` as a float64 numpy array: rectangular, real (complex refused), not a tensor."""
    arr: FloatArray = as_float(_numeric(x, func, name), func, name, np).astype(
        np.float64, copy=False
    )
    return arr


def check_image(image: Any, func: str, name: str) -> ImageArray:
    """An 8-bit image ``(H, W)`` or ``(H, W, 3)``, non-empty, as a contiguous uint8 array.

    Other real dtypes are cast when every value is a finite pixel value in ``[0, 255]``;
    anything else (NaN, 1e300, -5) would wrap or saturate silently in the cast, so it is an
    error naming the argument.
    """
    arr = _numeric(image, func, name)
    if not (arr.ndim == 2 or (arr.ndim == 3 and arr.shape[2] == 3)):
        raise ShapeError(f"{func}: `{name}` must have shape (H, W) or (H, W, 3); got {arr.shape}")
    if arr.size == 0:
        raise ShapeError(f"{func}: `{name}` is empty (shape {arr.shape}); an image has pixels")
    if arr.dtype != np.uint8:
        if arr.dtype.kind == "f":
            check_finite(arr, func, name)
        lo, hi = float(arr.min()), float(arr.max())
        if lo < 0 or hi > _U8_MAX:
            raise InvalidArgumentError(
                f"{func}: `{name}` must hold 8-bit pixel values in [0, 255]; got values in "
                f"[{lo:g}, {hi:g}] (dtype {arr.dtype})"
            )
    out: ImageArray = np.ascontiguousarray(arr, dtype=np.uint8)
    return out
