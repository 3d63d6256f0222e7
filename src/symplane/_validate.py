"""Argument validation shared by the fitting functions."""

from __future__ import annotations

from typing import Any

import numpy as np

from ._backend import all_finite, as_float, check_shape, is_torch, namespace
from .errors import DegenerateInputError, NonFiniteInputError, ShapeError

__all__ = ["check_pairs", "check_points", "check_weights", "raise_nonfinite"]


def check_points(x: Any, func: str, name: str, xp: Any, like: Any = None) -> Any:
    """Float array ``(..., N, 3)`` with at least one point."""
    arr = as_float(x, func, name, xp, like=like)
    check_shape(arr, func, name, "(..., N, 3)", trailing=(None, 3))
    if arr.shape[-2] == 0:
        raise DegenerateInputError(
            f"{func}: `{name}` is empty (N = 0); at least one point is needed"
        )
    return arr


def check_pairs(src: Any, dst: Any, weights: Any, func: str) -> tuple[Any, Any, Any, Any]:
    """Validate corresponding points ``(..., N, 3)`` and their weights ``(..., N)``.

    Returns the backend and the float ``src``, ``dst`` and ``weights`` (None stays None).
    """
    xp = namespace(func, src, dst, weights)
    s = check_points(src, func, "src", xp)
    t = check_points(dst, func, "dst", xp, like=s)
    if s.shape[-2] != t.shape[-2]:
        raise ShapeError(
            f"{func}: `src` and `dst` must hold the same number of points N; got shapes "
            f"{tuple(s.shape)} and {tuple(t.shape)}"
        )
    w = check_weights(weights, int(s.shape[-2]), func, xp, like=s)
    return xp, s, t, w


def check_weights(weights: Any, n: int, func: str, xp: Any, like: Any) -> Any:
    """Validate ``(..., N)`` weights: finite and non-negative (the sum is checked later)."""
    if weights is None:
        return None
    w = as_float(weights, func, "weights", xp, like=like)
    if w.ndim == 0 or w.shape[-1] != n:
        raise ShapeError(
            f"{func}: `weights` must have shape (..., N) with N = {n}; got shape {tuple(w.shape)}"
        )
    if not all_finite(w):
        raise NonFiniteInputError(f"{func}: `weights` must be finite; got NaN or infinite values")
    negative = bool((w < 0).any())
    if negative:
        low = float(w.min())
        raise DegenerateInputError(
            f"{func}: `weights` must be non-negative; got a minimum of {low:g}"
        )
    return w


def raise_nonfinite(func: str, **arrays: Any) -> None:
    """Raise a :class:`NonFiniteInputError` naming the first argument with NaN/inf values.

    Called after a reduction came out non-finite; scanning the inputs only on that path keeps the
    common path at one pass over the data.
    """
    for name, arr in arrays.items():
        if arr is None:
            continue
        if not all_finite(arr):
            if is_torch(arr):
                import torch

                count = int((~torch.isfinite(arr)).sum())
            else:
                count = int((~np.isfinite(arr)).sum())
            raise NonFiniteInputError(
                f"{func}: `{name}` must be finite; got {count} NaN or infinite value(s)"
            )
    raise NonFiniteInputError(f"{func}: the data overflowed float64 (values too large)")
