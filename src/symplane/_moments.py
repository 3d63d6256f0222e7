"""Weighted first and second moments, centred before they are accumulated.

Every fit in symplane reduces its data to a few 3×3 or 4×4 moment matrices and then solves a small
eigenproblem in float64. This module computes those moments:

- exactly centred (two passes) for torch tensors and for small numpy problems, vectorised over the
  batch;
- for large numpy problems, in cache-sized chunks of data that are shifted by a representative
  point (the mean of a strided subsample) and converted to float64 inside the chunk, then
  corrected for the remaining shift. This keeps data far from the origin (or in float32) accurate
  while reading each input array from memory once.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ._backend import as_float64, cat, full, is_torch, xp_of
from .errors import DegenerateInputError, ShapeError
from .options import value_checks_enabled

__all__ = ["CrossMoments", "Moments", "cross_moments", "moments"]

# Rows per chunk: with k float64 columns a chunk stays cache-sized (1 MiB at most for k <= 8),
# and below 2 chunks the dense two-pass path is as fast.
_CHUNK = 16384  # a multiple of 128 (see _colsum)
_F64 = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Moments:
    """Total weight ``W (...)``, weighted mean ``(..., k)`` and centred scatter ``(..., k, k)``."""

    weight: Any
    mean: Any
    scatter: Any


@dataclass(frozen=True, slots=True)
class CrossMoments:
    """Moments of paired data ``(s, t)``.

    ``cross`` is the centred cross-scatter ``Σ w (s - s̄)(t - t̄)ᵀ`` and ``sq_diff`` is
    ``Σ w |s - t|²``, computed from the differences themselves (no cancellation when s ≈ t).
    """

    weight: Any
    mean_s: Any
    mean_t: Any
    cross: Any
    sq_diff: Any


def _batch_shape(arrays: Sequence[Any], weights: Any, func: str) -> tuple[int, ...]:
    shapes = [tuple(a.shape[:-2]) for a in arrays]
    if weights is not None:
        shapes.append(tuple(weights.shape[:-1]))
    try:
        return tuple(np.broadcast_shapes(*shapes))
    except ValueError:
        raise ShapeError(
            f"{func}: the batch dimensions of the inputs do not broadcast: "
            + ", ".join(str(s) for s in shapes)
        ) from None


def _check_weight(weight: Any, func: str) -> None:
    # reads values (a device sync on CUDA), so it is one of the checks value_checks(False) skips
    if value_checks_enabled() and not bool((weight > 0).all()):
        raise DegenerateInputError(
            f"{func}: `weights` must have a positive sum over the points; got a total weight of 0"
        )


def moments(blocks: Sequence[Any], weights: Any, func: str) -> Moments:
    """Weighted moments of the column-wise concatenation of ``blocks``.

    Parameters
    ----------
    blocks
        Arrays ``(..., N, k_i)`` of one backend; their batch dims broadcast.
    weights
        ``(..., N)`` non-negative weights, or None for unit weights.
    func
        The public function's name, for error messages.
    """
    batch = _batch_shape(blocks, weights, func)
    n = int(blocks[0].shape[-2])
    # Non-finite input propagates into the moments, which the callers check (one pass, no scan).
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        # Chunking saves memory traffic on the host; tensors take the dense path on their device.
        if not is_torch(blocks[0]) and n >= 2 * _CHUNK:
            return _moments_chunked(blocks, weights, batch, n, func)
        return _moments_dense(blocks, weights, batch, func)


def _f64_broadcast(x: Any, shape: tuple[int, ...]) -> Any:
    """``x`` in float64, broadcast to ``shape`` (a view where possible)."""
    return xp_of(x).broadcast_to(as_float64(x), shape)


def _dense_weights(
    weights: Any, like: Any, batch: tuple[int, ...], n: int, func: str
) -> tuple[Any, Any]:
    """Weights as ``(..., N, 1)`` float64 (None for unit weights) and their totals ``(...)``."""
    if weights is None:
        return None, full(batch, float(n), like)
    w = _f64_broadcast(weights, (*batch, n))[..., :, None]
    total = w.sum(axis=-2)[..., 0]
    _check_weight(total, func)
    return w, total


def _weighted_mean(x: Any, w: Any, total: Any) -> Any:
    return x.mean(axis=-2) if w is None else (w * x).sum(axis=-2) / total[..., None]


def _moments_dense(
    blocks: Sequence[Any], weights: Any, batch: tuple[int, ...], func: str
) -> Moments:
    x = cat([_f64_broadcast(b, (*batch, *b.shape[-2:])) for b in blocks], -1)
    w, weight = _dense_weights(weights, x, batch, int(x.shape[-2]), func)
    mean = _weighted_mean(x, w, weight)
    xc = x - mean[..., None, :]
    scatter = (xc if w is None else xc * w).swapaxes(-1, -2) @ xc
    return Moments(weight, mean, scatter)


def _shift_of(a: npt.NDArray[Any], n: int) -> _F64:
    # The mean of ~64 strided rows lands inside the data: enough to remove a far-away origin.
    step = max(1, n // 64)
    return np.asarray(a[::step].mean(axis=0, dtype=np.float64), dtype=np.float64)


# Inside the chunk loops the only BLAS call is one matrix product per chunk (``zᵀ z`` or
# ``aᵀ b``, a 3×3 or 4×4 result). Vector reductions there (``Σ z``, ``Σ |u|²``, ``Σ w``) are
# numpy's own loops, never BLAS level 1 or 2 (``vdot``, ``ones @ z``): OpenBLAS runs those on
# all its threads, and on a machine whose cores are busy with other work each such call can wait
# milliseconds for its threads, tens of times per fit (``benchmarks/bench_core.py --contended``).
# Every buffer has ``_CHUNK`` rows; the last chunk is zero-padded (zero rows, zero weights), so
# the reductions always see the same shape.


def _colsum(z: _F64) -> _F64:
    """Column sums of a ``(_CHUNK, k)`` buffer: a contiguous pairwise sum, then 128 rows."""
    k = z.shape[1]
    rows = z.reshape(-1, 128 * k).sum(axis=0).reshape(128, k)
    return np.asarray(rows.sum(axis=0), dtype=np.float64)


def _load(dst: _F64, src: npt.NDArray[Any], shift: _F64, start: int, stop: int) -> None:
    """``dst[:m] = src[start:stop] - shift`` in float64, zeros below (``m = stop - start``)."""
    m = stop - start
    np.subtract(src[start:stop], shift, out=dst[:m])
    if m < len(dst):
        dst[m:] = 0.0


def _load_weights(dst: _F64, w: Any, start: int, stop: int) -> _F64:
    m = stop - start
    dst[:m] = w[start:stop]
    dst[m:] = 0.0
    return dst


def _moments_chunked(
    blocks: Sequence[Any], weights: Any, batch: tuple[int, ...], n: int, func: str
) -> Moments:
    widths = [int(b.shape[-1]) for b in blocks]
    k = sum(widths)
    bounds = np.cumsum([0, *widths])
    views = [np.broadcast_to(b, (*batch, n, w)) for b, w in zip(blocks, widths, strict=True)]
    wview = None if weights is None else np.broadcast_to(weights, (*batch, n))
    out_w = np.empty(batch)
    out_mean = np.empty((*batch, k))
    out_scatter = np.empty((*batch, k, k))
    z = np.empty((_CHUNK, k))
    wz = np.empty((_CHUNK, k))
    wc = np.empty(_CHUNK)
    for idx in np.ndindex(*batch):
        arrs = [v[idx] for v in views]
        shift = np.concatenate([_shift_of(a, n) for a in arrs])
        gram = np.zeros((k, k))
        total = np.zeros(k)
        weight = 0.0
        wi = None if wview is None else wview[idx]
        for start in range(0, n, _CHUNK):
            stop = min(start + _CHUNK, n)
            for a, lo, hi in zip(arrs, bounds[:-1], bounds[1:], strict=True):
                _load(z[:, lo:hi], a, shift[lo:hi], start, stop)
            if wi is None:
                gram += z.T @ z
                total += _colsum(z)
                weight += stop - start
            else:
                np.multiply(z, _load_weights(wc, wi, start, stop)[:, None], out=wz)
                gram += wz.T @ z
                total += _colsum(wz)
                weight += float(wc.sum())
        out_w[idx] = weight
        if not weight > 0:
            _check_weight(np.asarray(weight), func)
        delta = total / weight
        out_mean[idx] = shift + delta
        out_scatter[idx] = gram - weight * np.outer(delta, delta)
    return Moments(out_w, out_mean, out_scatter)


def cross_moments(src: Any, dst: Any, weights: Any, func: str) -> CrossMoments:
    """Moments of paired points for the reflection fit (see :class:`CrossMoments`)."""
    batch = _batch_shape([src, dst], weights, func)
    n = int(src.shape[-2])
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        if not is_torch(src) and n >= 2 * _CHUNK:  # as in `moments`
            return _cross_chunked(src, dst, weights, batch, n, func)
        return _cross_dense(src, dst, weights, batch, n, func)


def _cross_dense(
    src: Any, dst: Any, weights: Any, batch: tuple[int, ...], n: int, func: str
) -> CrossMoments:
    s = _f64_broadcast(src, (*batch, n, 3))
    t = _f64_broadcast(dst, (*batch, n, 3))
    w, weight = _dense_weights(weights, s, batch, n, func)
    mean_s = _weighted_mean(s, w, weight)
    mean_t = _weighted_mean(t, w, weight)
    sc = s - mean_s[..., None, :]
    tc = t - mean_t[..., None, :]
    u = s - t
    uu = u * u  # Σ w |u|² from the differences themselves: no cancellation when s ≈ t
    if w is not None:
        sc = sc * w
        uu = uu * w
    cross = sc.swapaxes(-1, -2) @ tc
    sq = uu.sum(axis=(-2, -1))
    return CrossMoments(weight, mean_s, mean_t, cross, sq)


def _cross_chunked(
    src: Any, dst: Any, weights: Any, batch: tuple[int, ...], n: int, func: str
) -> CrossMoments:
    sview = np.broadcast_to(src, (*batch, n, 3))
    tview = np.broadcast_to(dst, (*batch, n, 3))
    wview = None if weights is None else np.broadcast_to(weights, (*batch, n))
    out = {
        "weight": np.empty(batch),
        "mean_s": np.empty((*batch, 3)),
        "mean_t": np.empty((*batch, 3)),
        "cross": np.empty((*batch, 3, 3)),
        "sq_diff": np.empty(batch),
    }
    a = np.empty((_CHUNK, 3))
    b = np.empty((_CHUNK, 3))
    u = np.empty((_CHUNK, 3))
    wa = np.empty((_CHUNK, 3))
    wc = np.empty(_CHUNK)
    for idx in np.ndindex(*batch):
        s, t = sview[idx], tview[idx]
        shift = 0.5 * (_shift_of(s, n) + _shift_of(t, n))
        gram = np.zeros((3, 3))
        sum_a = np.zeros(3)
        sum_b = np.zeros(3)
        sq = 0.0
        weight = 0.0
        wi = None if wview is None else wview[idx]
        for start in range(0, n, _CHUNK):
            stop = min(start + _CHUNK, n)
            _load(a, s, shift, start, stop)
            _load(b, t, shift, start, stop)
            np.subtract(a, b, out=u)  # s - t: Σ w |s - t|² without cancellation
            if wi is None:
                gram += a.T @ b
                sum_a += _colsum(a)
                sum_b += _colsum(b)
                sq += float(np.einsum("ij,ij->", u, u))
                weight += stop - start
            else:
                w = _load_weights(wc, wi, start, stop)
                np.multiply(a, w[:, None], out=wa)
                gram += wa.T @ b
                sum_a += _colsum(wa)
                sum_b += _colsum(np.multiply(b, w[:, None], out=wa))
                sq += float(np.einsum("i,ij,ij->", w, u, u))
                weight += float(w.sum())
        if not weight > 0:
            _check_weight(np.asarray(weight), func)
        da, db = sum_a / weight, sum_b / weight
        out["weight"][idx] = weight
        out["mean_s"][idx] = shift + da
        out["mean_t"][idx] = shift + db
        out["cross"][idx] = gram - weight * np.outer(da, db)
        out["sq_diff"][idx] = sq
    return CrossMoments(**out)
