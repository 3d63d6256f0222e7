"""Fitting planes: best-fit planes through points and symmetry planes from correspondences."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Generic

import numpy as np
import numpy.typing as npt

from ._internal.backend import (
    ArrayT,
    as_backend,
    astype,
    clamp_min,
    eigh64,
    eps,
    namespace,
    result_dtype,
    to_numpy64,
)
from ._internal.checks import (
    as_generator,
    check_finite,
    check_int,
    check_pairs,
    check_points,
    check_real,
    check_weights,
    raise_nonfinite,
    values_finite,
)
from ._internal.moments import cross_moments, moments
from .errors import DegenerateInputError, InvalidArgumentError, ShapeError
from .plane import Plane
from .plane._sets import check_plane

__all__ = [
    "RansacReflectionFit",
    "ReflectionFit",
    "fit_plane",
    "fit_reflection",
    "fit_reflection_ransac",
    "reflection_objective",
]


def _cast_plane(normal: Any, offset: Any, dtype: Any) -> Plane[Any]:
    return Plane.from_unit(astype(normal, dtype), astype(offset, dtype), validate=False).canonical()


# ---------------------------------------------------------------------------------- fit_plane
def fit_plane(points: ArrayT, *, weights: Any = None, rtol: float = 1e-6) -> Plane[ArrayT]:
    r"""Best-fit plane through points (total least squares).

    Minimises :math:`\sum_k w_k (n \cdot x_k + d)^2` over unit normals ``n`` and offsets ``d``:
    ``d = -n·x̄`` for the weighted centroid ``x̄`` and ``n`` is the eigenvector of the smallest
    eigenvalue of the centred weighted scatter matrix (computed in float64, centred before it is
    accumulated). The normal's sign is arbitrary and returned canonical (largest-magnitude
    component positive).

    Parameters
    ----------
    points : array_like or Tensor
        Points.
    weights : array_like or Tensor, optional
        Non-negative weights per point.
    rtol : float
        Collinearity tolerance on σ₂/σ₁, the ratio of the two largest singular values of the
        centred points. The scatter matrix resolves this ratio only down to about √ε ≈ 1e-8 in
        float64, hence the default 1e-6. Separately, the normal is reported not unique when the
        two smallest scatter eigenvalues agree to 1e3·ε relative to the largest.

    Returns
    -------
    Plane
        The best-fit planes, of the input's kind and floating dtype.

    Shapes
    ------
    - ``points``: ``(..., N, 3)``; ``weights``: ``(..., N)``
    - return: ``Plane`` of shape ``(...)``

    Raises
    ------
    ShapeError
        If ``points`` is not ``(..., N, 3)`` or ``weights`` does not match.
    DegenerateInputError
        If fewer than 3 points carry weight, the points are collinear (σ₂/σ₁ below ``rtol``), the
        best-fit normal is not unique, or the total weight is zero.
    NonFiniteInputError
        If ``points`` or ``weights`` has NaN or infinite values.

    Examples
    --------
    >>> import numpy as np
    >>> from symplane import fit_plane
    >>> pts = np.array([[0, 0, 1], [1, 0, 1], [0, 1, 1], [1, 1, 1.0]])
    >>> fit_plane(pts)
    Plane(normal=[0. 0. 1.], offset=-1.0)
    >>> fit_plane([[0.0, 0, 0], [1, 1, 1], [2, 2, 2]])
    Traceback (most recent call last):
    ...
    symplane.errors.DegenerateInputError: fit_plane: `points` are collinear: ...
    """
    func = "fit_plane"
    rtol = check_real(rtol, func, "rtol", low=0.0)
    xp = namespace(func, points, weights, names=("points", "weights"))
    p = check_points(points, func, "points", xp=xp)
    n_pts = int(p.shape[-2])
    w = check_weights(weights, n_pts, func, xp=xp, like=p)
    if n_pts < 3:
        raise DegenerateInputError(f"{func}: `points` must hold at least 3 points; got N = {n_pts}")
    mom = moments([p], w, func)
    if not values_finite(mom.scatter, mom.mean):
        raise_nonfinite(func, points=p, weights=w)
    evals, evecs = eigh64(mom.scatter)
    _check_plane_spectrum(evals, func, rtol)
    normal = evecs[..., :, 0]
    offset = -(normal * mom.mean).sum(axis=-1)
    return _cast_plane(normal, offset, p.dtype)


def _check_plane_spectrum(evals: Any, func: str, rtol: float) -> None:
    ev = to_numpy64(evals)
    top = np.maximum(ev[..., 2], np.finfo(np.float64).tiny)
    ratio = np.sqrt(np.clip(ev[..., 1], 0.0, None) / top)
    if ev.size and bool((ev[..., 2] <= 0).any()):
        raise DegenerateInputError(f"{func}: `points` all coincide (zero spread)")
    if ratio.size and bool((ratio < rtol).any()):
        worst = float(ratio.min())
        raise DegenerateInputError(
            f"{func}: `points` are collinear: σ₂/σ₁ = {worst:.3g} < rtol = {rtol:g}"
        )
    gap = (ev[..., 1] - ev[..., 0]) / top
    gap_tol = 1e3 * np.finfo(np.float64).eps
    if gap.size and bool((gap < gap_tol).any()):
        raise DegenerateInputError(
            f"{func}: the best-fit normal is not unique: the two smallest scatter eigenvalues "
            f"agree to {float(gap.min()):.3g} (relative) < {gap_tol:.3g}"
        )


# ------------------------------------------------------------------------------ fit_reflection
@dataclass(frozen=True, eq=False, slots=True)
class ReflectionFit(Generic[ArrayT]):
    """Result of :func:`fit_reflection`.

    Attributes
    ----------
    plane : Plane
        The symmetry plane (canonical sign).
    rms : ndarray or Tensor
        Weighted root-mean-square residual ``sqrt(Σ w |src - R(dst)|² / Σ w)``, shape ``(...)``.

    Examples
    --------
    >>> from symplane import fit_reflection
    >>> fit = fit_reflection([[1.0, 0.0, 0.0]], [[-1.0, 0.0, 0.0]])
    >>> fit.plane, float(fit.rms)
    (Plane(normal=[1. 0. 0.], offset=0.0), 0.0)
    """

    plane: Plane[ArrayT]
    rms: ArrayT


@dataclass(frozen=True, eq=False, slots=True)
class RansacReflectionFit(ReflectionFit[ArrayT]):
    """Result of :func:`fit_reflection_ransac`: a :class:`ReflectionFit` plus the consensus set.

    Attributes
    ----------
    inliers : ndarray or Tensor
        Boolean mask of the correspondences within ``threshold`` of the final plane, shape
        ``(N,)``; ``plane`` and ``rms`` are the closed-form fit on exactly these.
    n_trials : int
        Number of hypotheses drawn.

    Examples
    --------
    >>> import numpy as np
    >>> from symplane import fit_reflection_ransac
    >>> dst = np.random.default_rng(0).normal(size=(30, 3))
    >>> src = dst * [-1.0, 1.0, 1.0]                       # mirror x = 0
    >>> src[:5] += 3.0                                      # five wrong matches
    >>> fit = fit_reflection_ransac(src, dst, threshold=0.01, rng=0)
    >>> fit.inliers[:6].tolist(), fit.plane
    ([False, False, False, False, False, True], Plane(normal=[1. 0. 0.], offset=0.0))
    """

    inliers: ArrayT
    n_trials: int


def _reflection_system(mom: Any) -> tuple[Any, Any]:
    """The 3×3 matrix ``A`` with objective ``Σw|u|² + nᵀAn`` at the optimal offset, and mid."""
    cross = mom.cross
    du = mom.mean_s - mom.mean_t
    a = 2.0 * (cross + cross.swapaxes(-1, -2)) - mom.weight[..., None, None] * (
        du[..., :, None] * du[..., None, :]
    )
    mid = 0.5 * (mom.mean_s + mom.mean_t)
    return a, mid


def fit_reflection(
    src: ArrayT, dst: ArrayT, *, weights: Any = None, rtol: float = 1e-10
) -> ReflectionFit[ArrayT]:
    r"""The symmetry plane that best maps ``dst`` onto ``src``, in closed form.

    Returns the global minimiser over unit normals ``n`` and offsets ``d`` of

    .. math::

        E(n, d) = \sum_k w_k \,\lVert \mathrm{src}_k - R_{n,d}(\mathrm{dst}_k) \rVert^2,
        \qquad R_{n,d}(x) = x - 2 (n \cdot x + d)\, n ,

    over the rows of ``src`` and ``dst`` and the ``weights`` ``w_k``. With
    ``u_k = src_k - dst_k`` and midpoints ``m_k``, the residual splits into the part of ``u_k``
    orthogonal to ``n`` and twice the distance of ``m_k`` to the plane, so the optimal offset is
    ``d = -n·m̄`` and :math:`E = \sum w|u|^2 + n^\top A n` with
    :math:`A = 2 (S + S^\top) - W \bar u \bar u^\top`, where ``S`` is the centred cross-scatter of
    ``src`` and ``dst`` and ``W`` the total weight. ``n`` is the eigenvector of the smallest
    eigenvalue of ``A``. See the docs page "Fitting symmetry planes" for the derivation. The
    problem is symmetric in ``src`` and ``dst``.

    Parameters
    ----------
    src, dst : array_like or Tensor
        Corresponding points: ``src[k]`` should be the mirror image of ``dst[k]``.
    weights : array_like or Tensor, optional
        Non-negative weight per correspondence.
    rtol : float
        Relative tolerance of the uniqueness check on the eigen-gap of ``A``.

    Returns
    -------
    ReflectionFit
        ``.plane`` (canonical sign) and ``.rms``; numpy or torch as the input (gradients flow
        through the torch path).

    Shapes
    ------
    - ``src``, ``dst``: ``(..., N, 3)`` (batch dims broadcast); ``weights``: ``(..., N)``
    - ``.plane``: ``(...)``; ``.rms``: ``(...)``

    Raises
    ------
    ShapeError
        On mismatched shapes.
    DegenerateInputError
        If there are no correspondences, the total weight is zero, ``src`` and ``dst`` coincide
        (no displacement determines no plane), or the optimum is not unique (eigen-gap below
        ``rtol``, e.g. two pairs displaced along orthogonal directions from one midpoint).
    NonFiniteInputError
        If ``src``, ``dst`` or ``weights`` has NaN or infinite values.

    Examples
    --------
    >>> import numpy as np
    >>> from symplane import Plane, fit_reflection
    >>> plane = Plane([1.0, 0.0, 0.0], -0.5)                 # the plane x = 0.5
    >>> dst = np.random.default_rng(0).normal(size=(100, 3))
    >>> fit = fit_reflection(plane.reflect(dst), dst)
    >>> bool(fit.plane.isclose(plane)), float(fit.rms) < 1e-12
    (True, True)
    """
    func = "fit_reflection"
    rtol = check_real(rtol, func, "rtol", low=0.0)
    namespace(func, src, dst, weights, names=("src", "dst", "weights"))
    _, s, t, w = check_pairs(src, dst, weights, func=func)
    with np.errstate(over="ignore", invalid="ignore"):  # overflow is reported just below
        mom = cross_moments(s, t, w, func=func)
        a, mid = _reflection_system(mom)
    if not values_finite(a, mom.sq_diff, mid):
        raise_nonfinite(func, src=s, dst=t, weights=w)
    dtype = result_dtype(s, t)
    # The moments are float64 whatever the input (differences of float32 values are exact in
    # float64): pairs coincide only within float64 rounding, not within the input's (float32
    # pairs 30 ulps apart at 1e6 from the origin fit accurately).
    _check_coincide(mom, func, eps(np.float64))
    evals, evecs = eigh64(a)
    _check_gap(evals, mom.sq_diff, func, rtol=rtol)
    normal = evecs[..., :, 0]
    offset = -(normal * mid).sum(axis=-1)
    objective = clamp_min(mom.sq_diff + evals[..., 0], 0.0)  # rounding can push it below 0
    rms = (objective / mom.weight) ** 0.5
    return ReflectionFit(_cast_plane(normal, offset, dtype), astype(rms, dtype))


def _check_coincide(mom: Any, func: str, eps: float) -> None:
    q = to_numpy64(mom.sq_diff)
    weight = to_numpy64(mom.weight)
    mag2 = (
        (to_numpy64(mom.mean_s) ** 2).sum(-1)
        + (to_numpy64(mom.mean_t) ** 2).sum(-1)
        + np.abs(np.trace(to_numpy64(mom.cross), axis1=-2, axis2=-1)) / weight
    )
    bad = q <= (16 * eps) ** 2 * weight * np.maximum(mag2, np.finfo(np.float64).tiny)
    if bool(np.any(bad)):
        raise DegenerateInputError(
            f"{func}: `src` and `dst` coincide (Σ w |src - dst|² = {float(q[bad].flat[0]):.3g}); "
            "a reflection needs displaced pairs to determine a plane"
        )


def _check_gap(evals: Any, sq_diff: Any, func: str, rtol: float) -> None:
    ev = to_numpy64(evals)
    scale = np.maximum(np.abs(ev).max(axis=-1), to_numpy64(sq_diff))
    gap = (ev[..., 1] - ev[..., 0]) / np.maximum(scale, np.finfo(np.float64).tiny)
    if bool(np.any(gap < rtol)):
        raise DegenerateInputError(
            f"{func}: the symmetry plane is not unique: the two smallest eigenvalues of the "
            f"normal equations agree to {float(gap.min()):.3g} (relative) < rtol = {rtol:g}"
        )


def reflection_objective(src: Any, dst: Any, plane: Plane[Any], *, weights: Any = None) -> Any:
    r"""The objective of a plane: the sum of ``w_k |src_k - R(dst_k)|²`` over the pairs.

    Parameters
    ----------
    src, dst : array_like or Tensor
        Corresponding points.
    plane : Plane
        Candidate mirror planes.
    weights : array_like or Tensor, optional
        Weights per correspondence.

    Returns
    -------
    ndarray or Tensor
        The weighted sum of squared residuals.

    Shapes
    ------
    - ``src``, ``dst``: ``(..., N, 3)``; ``plane``: ``(...)``; ``weights``: ``(..., N)``
    - return: ``(...)``

    Examples
    --------
    >>> from symplane import Plane, reflection_objective
    >>> float(reflection_objective([[1.0, 0, 0]], [[-1.0, 0, 0]], Plane([1.0, 0, 0], 0.0)))
    0.0
    """
    func = "reflection_objective"
    # Mixing numpy points with a torch plane (or the reverse) is an ArgumentTypeError.
    normal = check_plane(plane, func).normal
    namespace(func, src, dst, weights, normal, names=("src", "dst", "weights", "plane"))
    _, s, t, w = check_pairs(src, dst, weights, func=func)
    check_finite(s, func, "src")
    check_finite(t, func, "dst")
    check_finite(plane.normal, func, "plane")
    check_finite(plane.offset, func, "plane")
    with np.errstate(over="ignore", invalid="ignore"):  # overflow is reported just below
        r = s - plane.reflect(t)
        sq = (r * r).sum(axis=-1)
        out = (sq if w is None else sq * w).sum(axis=-1)
    if not values_finite(out):
        raise_nonfinite(func, src=s, dst=t, weights=w)
    return out


# ----------------------------------------------------------------------- fit_reflection_ransac
# Hypotheses drawn and scored per round: scoring is vectorised over a round, and the adaptive
# stop is tested once per round, so it overshoots the needed trials by fewer than 64.
_BATCH = 64


@dataclass(frozen=True, slots=True)
class _Pairs:
    """Correspondences on the host in float64, with what every hypothesis is scored on.

    ``u = s - t`` are the displacements, ``mid`` the midpoints relative to ``centre``, ``u_sq``
    their ``|u|²`` and ``displaced`` the indices of the pairs with a usable displacement.
    """

    s64: npt.NDArray[np.float64]
    t64: npt.NDArray[np.float64]
    centre: npt.NDArray[np.float64]
    u: npt.NDArray[np.float64]
    mid: npt.NDArray[np.float64]
    u_sq: npt.NDArray[np.float64]
    displaced: npt.NDArray[np.intp]


def _host_pairs(s: Any, t: Any, func: str) -> _Pairs:
    s64, t64 = to_numpy64(s), to_numpy64(t)
    if not (np.isfinite(s64).all() and np.isfinite(t64).all()):
        raise_nonfinite(func, src=s64, dst=t64)
    # Midpoints relative to the centre of the data keep the offsets well conditioned for data
    # far from the origin.
    with np.errstate(over="ignore", invalid="ignore"):  # overflow is reported just below
        centre = 0.5 * (s64.mean(axis=0) + t64.mean(axis=0))
        u = s64 - t64
        mid = 0.5 * (s64 + t64) - centre
        u_sq = (u * u).sum(axis=1)
        mid_sq = (mid * mid).sum(axis=1)
    if not (np.isfinite(u_sq).all() and np.isfinite(mid_sq).all()):
        raise_nonfinite(func, src=s64, dst=t64)
    # 1e-300: a positive scale even for all-zero data.
    scale2 = max(float(u_sq.max()), float(mid_sq.max()), 1e-300)
    # A displacement below 1e-12 of the data's extent is rounding noise; its direction, which
    # would be the hypothesis' normal, means nothing.
    displaced = np.flatnonzero(u_sq > (1e-12) ** 2 * scale2)
    if displaced.size == 0:
        raise DegenerateInputError(
            f"{func}: `src` and `dst` coincide for every pair; a reflection needs displaced pairs"
        )
    return _Pairs(s64, t64, centre, u, mid, u_sq, displaced)


def _residual_sq(
    normals: npt.NDArray[np.float64],
    offsets: npt.NDArray[np.float64],
    u: npt.NDArray[np.float64],
    mid: npt.NDArray[np.float64],
    u_sq: npt.NDArray[np.float64],
) -> npt.NDArray[np.float64]:
    """Squared residuals ``|src - R(dst)|² = |u|² - (n·u)² + 4 (n·m + d)²``, shape (K, N)."""
    nu = normals @ u.T
    dm = normals @ mid.T + offsets[:, None]
    return np.asarray(u_sq[None, :] - nu * nu + 4.0 * dm * dm, dtype=np.float64)


def fit_reflection_ransac(
    src: ArrayT,
    dst: ArrayT,
    *,
    threshold: float,
    rng: np.random.Generator | int | None = None,
    max_trials: int = 2000,
    confidence: float = 0.999,
    sample_size: int = 1,
    min_inliers: int = 3,
    refine_iterations: int = 5,
) -> RansacReflectionFit[ArrayT]:
    """Robust symmetry plane from correspondences with outliers (RANSAC, then closed-form refit).

    A single correspondence ``(s, t)`` with ``s != t`` already determines a mirror plane: the
    perpendicular bisector of the segment ``st``. Hypotheses are drawn from minimal samples of
    ``sample_size`` correspondences (1 by default; larger samples use :func:`fit_reflection`),
    scored by the truncated quadratic (MSAC) cost of the residuals ``|src - R(dst)|``, and the
    number of trials adapts to the inlier ratio found so far. The best hypothesis is refined by
    alternating the closed-form fit on its inliers and re-selecting the inliers, and the result is
    the closed-form fit on the final inlier set.

    Parameters
    ----------
    src, dst : array_like or Tensor
        Corresponding points.
    threshold : float
        Inlier threshold on the residual ``|src - R(dst)|``, in the data's units.
    rng : numpy.random.Generator or int, optional
        Random generator or seed; the result is deterministic for a given seed.
    max_trials : int
        Upper bound on the number of hypotheses.
    confidence : float
        Probability of drawing at least one all-inlier sample, used to stop early.
    sample_size : int
        Correspondences per hypothesis.
    min_inliers : int
        Fewest inliers accepted for the final plane.
    refine_iterations : int
        Rounds of refit/re-select on the best hypothesis.

    Returns
    -------
    RansacReflectionFit
        ``.plane``, ``.rms`` (over the inliers), ``.inliers`` (``(N,)`` bool) and ``.n_trials``.

    Shapes
    ------
    - ``src``, ``dst``: ``(N, 3)`` (no batch dims)
    - ``.inliers``: ``(N,)``

    Raises
    ------
    ShapeError
        If the inputs are not ``(N, 3)`` arrays of equal length.
    DegenerateInputError
        If no correspondence is displaced, or fewer than ``min_inliers`` correspondences agree
        with any hypothesis.
    ValueError
        If ``threshold``, ``confidence``, ``max_trials``, ``sample_size`` are out of range.

    Examples
    --------
    >>> import numpy as np
    >>> from symplane import Plane, fit_reflection_ransac
    >>> rng = np.random.default_rng(0)
    >>> plane = Plane([0.0, 1.0, 0.0], 0.2)
    >>> dst = rng.normal(size=(200, 3))
    >>> src = plane.reflect(dst)
    >>> src[:120] = rng.normal(size=(120, 3))                  # 60 % outliers
    >>> fit = fit_reflection_ransac(src, dst, threshold=0.05, rng=0)
    >>> bool(fit.plane.isclose(plane)), int(fit.inliers.sum())
    (True, 80)
    """
    func = "fit_reflection_ransac"
    s, t = _check_ransac_args(
        src,
        dst,
        threshold,
        confidence=confidence,
        max_trials=max_trials,
        sample_size=sample_size,
        min_inliers=min_inliers,
        refine_iterations=refine_iterations,
    )
    gen = as_generator(rng, func)
    pairs = _host_pairs(s, t, func)
    if pairs.u.shape[0] < sample_size:
        raise DegenerateInputError(
            f"{func}: needs at least `sample_size` = {sample_size} correspondences; "
            f"got N = {pairs.u.shape[0]}"
        )
    # a threshold beyond 1e154 squares past float64: every residual is then within it
    th2 = threshold * threshold if threshold < 1e154 else math.inf
    best, best_cost, trials = _search(
        gen, pairs, th2, sample_size=sample_size, max_trials=max_trials, confidence=confidence
    )
    if best is None:
        raise DegenerateInputError(f"{func}: no valid hypothesis in {trials} trials")
    inliers = _refine(
        best,
        best_cost,
        pairs,
        th2=th2,
        min_inliers=min_inliers,
        refine_iterations=refine_iterations,
    )
    count = int(inliers.sum())
    if count < min_inliers:
        raise DegenerateInputError(
            f"{func}: the best hypothesis has {count} inlier(s) within threshold {threshold:g}, "
            f"fewer than `min_inliers` = {min_inliers}"
        )
    mask = as_backend(inliers, like=s)
    final = fit_reflection(s[mask], t[mask])
    return RansacReflectionFit(final.plane, final.rms, mask, trials)


def _check_ransac_args(
    src: Any,
    dst: Any,
    threshold: float,
    confidence: float,
    max_trials: int,
    sample_size: int,
    min_inliers: int,
    refine_iterations: int,
) -> tuple[Any, Any]:
    """The float ``(N, 3)`` points of :func:`fit_reflection_ransac`, its options checked."""
    func = "fit_reflection_ransac"
    xp = namespace(func, src, dst, names=("src", "dst"))
    s = check_points(src, func, "src", xp=xp)
    t = check_points(dst, func, "dst", xp=xp, like=s)
    if s.ndim != 2 or t.ndim != 2 or s.shape != t.shape:
        raise ShapeError(
            f"{func}: `src` and `dst` must both have shape (N, 3); got {tuple(s.shape)} and "
            f"{tuple(t.shape)}"
        )
    thr = check_real(threshold, func, "threshold", allow_inf=True)  # a real number, not NaN
    if not (math.isfinite(thr) and thr > 0):
        raise InvalidArgumentError(
            f"{func}: `threshold` must be positive and finite; got {threshold}"
        )
    check_real(confidence, func, "confidence", low=0.0, high=1.0, low_open=True, high_open=True)
    for value, name in ((max_trials, "max_trials"), (sample_size, "sample_size")):
        check_int(value, func, name, low=1)
    check_int(min_inliers, func, "min_inliers", low=1)
    check_int(refine_iterations, func, "refine_iterations", low=0)
    return s, t


def _search(
    gen: np.random.Generator,
    pairs: _Pairs,
    th2: float,
    sample_size: int,
    max_trials: int,
    confidence: float,
) -> tuple[tuple[npt.NDArray[np.float64], float] | None, float, int]:
    """The lowest-cost hypothesis ``(normal, offset)`` (or None), its cost, and the trials run.

    Rounds of :data:`_BATCH` hypotheses until ``max_trials``, or until enough trials were run
    for the best inlier ratio so far (:func:`_trials_needed`).
    """
    best_cost = np.inf
    best: tuple[npt.NDArray[np.float64], float] | None = None
    trials = 0
    needed = float(max_trials)
    while trials < min(needed, max_trials):
        k = int(min(_BATCH, max_trials - trials))
        normals, offsets = _hypotheses(gen, k, sample_size, pairs=pairs)
        trials += k
        if normals.shape[0] == 0:
            continue
        costs, counts = _score(normals, offsets, pairs, th2=th2)
        i = int(np.argmin(costs))
        if costs[i] < best_cost:
            best_cost = float(costs[i])
            best = (normals[i], float(offsets[i]))
            ratio = int(counts[i]) / pairs.u.shape[0]
            needed = _trials_needed(ratio, confidence, sample_size, needed=needed)
    return best, best_cost, trials


def _trials_needed(ratio: float, confidence: float, sample_size: int, needed: float) -> float:
    """Trials needed to draw one all-inlier sample with probability ``confidence``.

    ``log(1 - confidence) / log(1 - ratio^sample_size)`` at inlier ratio ``ratio``; 0 when every
    pair is an inlier, and the previous estimate ``needed`` when none is.
    """
    if ratio >= 1.0:
        return 0.0
    if ratio > 0:
        return math.log(1.0 - confidence) / math.log1p(-(ratio**sample_size))
    return needed


def _refine(
    best: tuple[npt.NDArray[np.float64], float],
    best_cost: float,
    pairs: _Pairs,
    th2: float,
    min_inliers: int,
    refine_iterations: int,
) -> npt.NDArray[np.bool_]:
    """The inliers of ``best`` after rounds of closed-form refit and re-selection.

    A round stops the refinement when the inliers are too few or degenerate, the refit's cost
    is higher than the best so far, or the inliers no longer change.
    """
    inliers = _inliers(*best, pairs, th2)
    for _ in range(refine_iterations):
        if inliers.sum() < min_inliers:
            break
        try:
            refit = fit_reflection(pairs.s64[inliers], pairs.t64[inliers])
        except DegenerateInputError:
            break
        rn = np.asarray(refit.plane.normal)
        # The refit's offset is for the original frame; the residuals use midpoints relative
        # to the centre, for which the same plane has offset d + n·centre.
        ro = float(refit.plane.offset) + float(rn @ pairs.centre)
        cost, _ = _score(rn[None], np.array([ro]), pairs, th2=th2)
        if cost[0] > best_cost:
            break
        best_cost = float(cost[0])
        new_inliers = _inliers(rn, ro, pairs, th2=th2)
        if np.array_equal(new_inliers, inliers):
            break
        inliers = new_inliers
    return inliers


def _hypotheses(
    gen: np.random.Generator, k: int, sample_size: int, pairs: _Pairs
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """``k`` hypotheses (fewer when samples are degenerate): unit normals and offsets."""
    u, mid = pairs.u, pairs.mid
    if sample_size == 1:
        # One displaced pair determines its perpendicular bisector.
        idx = pairs.displaced[gen.integers(0, pairs.displaced.size, size=k)]
        uu = u[idx]
        normals = uu / np.linalg.norm(uu, axis=1, keepdims=True)
        offsets = -(normals * mid[idx]).sum(axis=1)
        return normals, offsets
    n = u.shape[0]
    idx = np.stack([gen.choice(n, size=sample_size, replace=False) for _ in range(k)])
    mom = cross_moments(pairs.s64[idx], pairs.t64[idx], None, func="fit_reflection_ransac")
    a, _ = _reflection_system(mom)
    evals, evecs = np.linalg.eigh(a)
    scale = np.maximum(np.abs(evals).max(axis=-1), mom.sq_diff)
    # Keep samples whose plane is unique: fit_reflection's default eigen-gap test (rtol 1e-10),
    # with 1e-300 keeping the scale positive for all-zero samples.
    ok = (evals[:, 1] - evals[:, 0]) > 1e-10 * np.maximum(scale, 1e-300)
    normals = evecs[ok, :, 0]
    mids = mid[idx].mean(axis=1)[ok]
    offsets = -(normals * mids).sum(axis=1)
    return normals, offsets


def _score(
    normals: npt.NDArray[np.float64],
    offsets: npt.NDArray[np.float64],
    pairs: _Pairs,
    th2: float,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    """MSAC cost and inlier count of each hypothesis, over chunks of the data."""
    k = normals.shape[0]
    costs = np.zeros(k)
    counts = np.zeros(k, dtype=np.int64)
    # Residual blocks of at most 2**22 entries (32 MiB of float64), whatever K and N.
    step = max(1, 2**22 // max(k, 1))
    for start in range(0, pairs.u.shape[0], step):
        sl = slice(start, start + step)
        r2 = _residual_sq(normals, offsets, pairs.u[sl], mid=pairs.mid[sl], u_sq=pairs.u_sq[sl])
        costs += np.minimum(r2, th2).sum(axis=1)
        counts += (r2 < th2).sum(axis=1)
    return costs, counts


def _inliers(
    normal: npt.NDArray[np.float64], offset: float, pairs: _Pairs, th2: float
) -> npt.NDArray[np.bool_]:
    r2 = _residual_sq(normal[None], np.array([offset]), pairs.u, mid=pairs.mid, u_sq=pairs.u_sq)[0]
    return np.asarray(r2 < th2)
