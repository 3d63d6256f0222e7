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

from ..errors import DegenerateInputError, ShapeError
from ..options import value_checks_enabled
from .backend import as_float64, cat, full, is_torch, xp_of

__all__ = ["CrossMoments", "Moments", "cross_moments", "moments"]

# Points per chunk: a chunk buffer of k + 1 float64 rows stays cache-sized (320 KiB for k = 4),
# the chunk's one matrix product small enough to stay single-threaded (see below), and below
# 2 chunks the dense two-pass path is as fast.
_CHUNK = 8192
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
            return _moments_chunked(blocks, weights, batch, n=n, func=func)
        return _moments_dense(blocks, weights, batch, func=func)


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
    w, weight = _dense_weights(weights, x, batch, n=int(x.shape[-2]), func=func)
    mean = _weighted_mean(x, w, weight)
    xc = x - mean[..., None, :]
    scatter = (xc if w is None else xc * w).swapaxes(-1, -2) @ xc
    return Moments(weight, mean, scatter)


def _shift_of(a: npt.NDArray[Any], n: int) -> _F64:
    # The mean of ~64 strided rows lands inside the data: enough to remove a far-away origin.
    step = max(1, n // 64)
    return np.asarray(a[::step].mean(axis=0, dtype=np.float64), dtype=np.float64)


# The chunk loops. Each chunk is copied, shifted and converted to float64 into a buffer laid
# out *transposed*, a row per coordinate, plus a last row of ones (weights, when weighted):
#
#     Z = [z₁ - c₁; ...; z_k - c_k; 1]   (k + 1, m)        Z Z[:k]ᵀ = [Σ z zᵀ; Σ zᵀ]
#
# so that one matrix product per chunk gives the scatter *and* the sums (the weight row turns
# both into weighted ones). That product is the only BLAS call in the loop: vector reductions
# there (``vdot``, ``ones @ z``) would be BLAS level 1 and 2, which OpenBLAS runs on all its
# threads, and on a machine whose cores are busy with other work each such call can wait
# milliseconds for its threads, tens of times per fit (``benchmarks/bench_contended.py``). The
# product is small enough (m k² < 2.6e5) for OpenBLAS to keep it on the calling thread, and
# ``Σ |s - t|²`` is an einsum. Rows of the transposed layout are contiguous, which makes the
# copies and the product several times faster than in the (m, k) layout of the input.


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
    z = np.ones((k + 1, _CHUNK))
    wz = np.empty((k + 1, _CHUNK))
    for idx in np.ndindex(*batch):
        arrs = [v[idx] for v in views]
        shift = np.concatenate([_shift_of(a, n) for a in arrs])
        g = np.zeros((k + 1, k))  # [Σ w z zᵀ; Σ w zᵀ] of the shifted data
        weight = 0.0
        wi = None if wview is None else wview[idx]
        for start in range(0, n, _CHUNK):
            stop = min(start + _CHUNK, n)
            m = stop - start
            for a, lo, hi in zip(arrs, bounds[:-1], bounds[1:], strict=True):
                np.subtract(a[start:stop].T, shift[lo:hi, None], out=z[lo:hi, :m])
            if wi is None:
                g += z[:, :m] @ z[:k, :m].T
                weight += m
            else:
                w = np.asarray(wi[start:stop], dtype=np.float64)
                np.multiply(z[:, :m], w, out=wz[:, :m])
                g += wz[:, :m] @ z[:k, :m].T
                weight += float(w.sum())
        out_w[idx] = weight
        if not weight > 0:
            _check_weight(np.asarray(weight), func)
        delta = g[k] / weight
        out_mean[idx] = shift + delta
        out_scatter[idx] = g[:k] - weight * np.outer(delta, delta)
    return Moments(out_w, out_mean, out_scatter)


def cross_moments(src: Any, dst: Any, weights: Any, func: str) -> CrossMoments:
    """Moments of paired points for the reflection fit (see :class:`CrossMoments`)."""
    batch = _batch_shape([src, dst], weights, func)
    n = int(src.shape[-2])
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        if not is_torch(src) and n >= 2 * _CHUNK:  # as in `moments`
            return _cross_chunked(src, dst, weights, batch=batch, n=n, func=func)
        return _cross_dense(src, dst, weights, batch=batch, n=n, func=func)


def _cross_dense(
    src: Any, dst: Any, weights: Any, batch: tuple[int, ...], n: int, func: str
) -> CrossMoments:
    s = _f64_broadcast(src, (*batch, n, 3))
    t = _f64_broadcast(dst, (*batch, n, 3))
    w, weight = _dense_weights(weights, s, batch, n=n, func=func)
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
    a = np.ones((4, _CHUNK))  # [s - c; 1], transposed as in _moments_chunked
    b = np.ones((4, _CHUNK))  # [t - c; 1]
    wa = np.empty((4, _CHUNK))
    u = np.empty((3, _CHUNK))
    for idx in np.ndindex(*batch):
        s, t = sview[idx], tview[idx]
        shift = 0.5 * (_shift_of(s, n) + _shift_of(t, n))[:, None]
        g = np.zeros((4, 4))  # [Σ w a bᵀ, Σ w a; Σ w bᵀ, Σ w]
        sq = 0.0
        wi = None if wview is None else wview[idx]
        for start in range(0, n, _CHUNK):
            stop = min(start + _CHUNK, n)
            m = stop - start
            np.subtract(s[start:stop].T, shift, out=a[:3, :m])
            np.subtract(t[start:stop].T, shift, out=b[:3, :m])
            um = np.subtract(a[:3, :m], b[:3, :m], out=u[:, :m])  # s - t: no cancellation
            if wi is None:
                g += a[:, :m] @ b[:, :m].T
                sq += float(np.einsum("ij,ij->", um, um))
            else:
                w = np.asarray(wi[start:stop], dtype=np.float64)
                np.multiply(a[:, :m], w, out=wa[:, :m])
                g += wa[:, :m] @ b[:, :m].T
                sq += float(np.einsum("j,ij,ij->", w, um, um))
        weight = float(g[3, 3])
        if not weight > 0:
            _check_weight(np.asarray(weight), func)
        da, db = g[:3, 3] / weight, g[3, :3] / weight
        out["weight"][idx] = weight
        out["mean_s"][idx] = shift[:, 0] + da
        out["mean_t"][idx] = shift[:, 0] + db
        out["cross"][idx] = g[:3, :3] - weight * np.outer(da, db)
        out["sq_diff"][idx] = sq
    return CrossMoments(**out)
