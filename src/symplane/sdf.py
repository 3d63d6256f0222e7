"""Planes from signed distances: the exact constrained fit and signed-distance maps."""

from __future__ import annotations

from typing import Any, cast

import numpy as np
import numpy.typing as npt

from ._internal.backend import (
    ArrayT,
    as_bool,
    astype,
    eigh64,
    expand_batch,
    follow,
    is_float32,
    namespace,
    result_dtype,
    scalar_like,
    to_like,
    to_numpy64,
)
from ._internal.checks import (
    as_float,
    check_finite,
    check_points,
    check_real,
    check_shape,
    check_weights,
    full_range,
    raise_nonfinite,
    values_finite,
)
from ._internal.moments import moments
from .errors import DegenerateInputError, NonFiniteInputError, ShapeError
from .plane import Plane
from .plane._sets import check_plane

__all__ = ["fit_plane_to_sdf", "sdf_map", "sdf_objective", "solve_sphere_quadratic"]

_F64 = npt.NDArray[np.float64]


def solve_sphere_quadratic(
    c: npt.ArrayLike, b: npt.ArrayLike
) -> tuple[_F64, _F64, npt.NDArray[np.bool_]]:
    r"""Global minimiser of :math:`n^\top C n - 2 b^\top n` over the unit sphere, exactly.

    The Lagrange conditions are :math:`(C - \lambda I) n = b`, :math:`|n| = 1`, and the global
    minimum is the solution with :math:`\lambda \le \lambda_1` (the smallest eigenvalue of
    ``C``). With :math:`C = Q \Lambda Q^\top`, :math:`\beta = Q^\top b` and
    :math:`\mu = \lambda_1 - \lambda \ge 0`, ``μ`` is the unique root of the secular equation

    .. math:: \varphi(\mu) = \sum_i \frac{\beta_i^2}{(\lambda_i - \lambda_1 + \mu)^2} = 1

    on :math:`[|\beta_1|, |b|]`, found to machine precision by a safeguarded Newton iteration on
    :math:`1/\sqrt{\varphi} - 1` (nearly linear in μ, so it converges in a few steps) with
    bisection as the fallback. In the *hard case* (``b`` orthogonal to the eigenspace of
    :math:`\lambda_1` and :math:`\varphi(0) \le 1`), :math:`\mu = 0` and
    :math:`n = \sum_{i>1} \beta_i/(\lambda_i - \lambda_1)\, q_i \pm \tau q_1` with
    :math:`\tau = \sqrt{1 - \varphi(0)}`; both signs are optimal and the ``+`` sign with the
    canonical orientation of :math:`q_1` (largest-magnitude component positive) is returned.

    Parameters
    ----------
    c : array_like
        Symmetric positive semi-definite matrices.
    b : array_like
        Linear terms.

    Returns
    -------
    normal : ndarray
        Unit minimisers, float64.
    multiplier : ndarray
        The Lagrange multipliers λ.
    hard : ndarray of bool
        True where the hard case occurred (the minimiser is then one of two).

    Shapes
    ------
    - ``c``: ``(..., 3, 3)``; ``b``: ``(..., 3)``
    - ``normal``: ``(..., 3)``; ``multiplier``, ``hard``: ``(...)``

    Examples
    --------
    >>> import numpy as np
    >>> from symplane.sdf import solve_sphere_quadratic
    >>> n, lam, hard = solve_sphere_quadratic(np.diag([1.0, 2.0, 3.0]), [0.0, 0.0, 0.5])
    >>> np.round(n, 6), bool(hard)     # hard case: b ⟂ q1, so n tilts out of the q1 axis
    (array([0.968246, 0.      , 0.25    ]), True)
    """
    cm = np.asarray(c, dtype=np.float64)
    bv = np.asarray(b, dtype=np.float64)
    batch = np.broadcast_shapes(cm.shape[:-2], bv.shape[:-1])
    cm = np.broadcast_to(cm, (*batch, 3, 3))
    bv = np.broadcast_to(bv, (*batch, 3))
    # The minimiser does not change when C and b are scaled together, so solve the problem
    # scaled to O(1): every tolerance below then compares like with like, and neither β² nor
    # the eigen-solver overflows or underflows at any data scale (λ is scaled back at the end).
    scale = np.maximum(
        np.maximum(np.abs(cm).max(axis=(-2, -1)), np.abs(bv).max(axis=-1)),
        np.finfo(np.float64).tiny,
    )
    cm = cm / scale[..., None, None]
    bv = bv / scale[..., None]
    evals, q = np.linalg.eigh(0.5 * (cm + np.swapaxes(cm, -1, -2)))
    beta = np.einsum("...ji,...j->...i", q, bv)
    delta = np.maximum(evals - evals[..., :1], 0.0)
    lam_scale = np.maximum(np.abs(evals).max(axis=-1), np.finfo(np.float64).tiny)
    b_norm = np.sqrt((bv * bv).sum(axis=-1))
    eig_tol = 64 * np.finfo(np.float64).eps * lam_scale
    in_first = delta <= eig_tol[..., None]  # the eigenspace of λ1 (may be 2- or 3-dimensional)
    beta_first = np.sqrt(np.where(in_first, beta * beta, 0.0).sum(axis=-1))
    b_tol = 64 * np.finfo(np.float64).eps * (b_norm + lam_scale)
    safe_delta = np.where(in_first, 1.0, delta)
    phi0 = np.where(in_first, 0.0, beta * beta / (safe_delta * safe_delta)).sum(axis=-1)
    hard = (beta_first <= b_tol) & (phi0 <= 1.0)

    mu = _secular_root(beta, delta, beta_first, hi=b_norm)
    coef = beta / np.where(delta + mu[..., None] > 0, delta + mu[..., None], 1.0)
    normal = np.einsum("...ij,...j->...i", q, coef)
    if bool(hard.any()):
        hard_coef = np.where(in_first, 0.0, beta / safe_delta)
        q1 = q[..., :, 0]
        idx = np.abs(q1).argmax(axis=-1)
        sign = np.where(np.take_along_axis(q1, idx[..., None], axis=-1)[..., 0] < 0, -1.0, 1.0)
        tau = np.sqrt(np.clip(1.0 - phi0, 0.0, None)) * sign
        hard_normal = np.einsum("...ij,...j->...i", q, hard_coef) + tau[..., None] * q1
        normal = np.where(hard[..., None], hard_normal, normal)
        mu = np.where(hard, 0.0, mu)
    normal = normal / np.sqrt((normal * normal).sum(axis=-1, keepdims=True))
    return normal, (evals[..., 0] - mu) * scale, hard


def _secular_root(beta: _F64, delta: _F64, lo: _F64, hi: _F64) -> _F64:
    """Root μ of Σ β²/(δ + μ)² = 1 on [lo, hi], batched safeguarded Newton on 1/√φ - 1."""
    beta2 = beta * beta
    lo = lo.copy()
    hi = np.maximum(hi.copy(), lo)
    mu = 0.5 * (lo + hi)
    # Start from the one-term (μ = |β1|) or the all-terms (μ = |b|) estimate, whichever is valid.
    mu = np.where(lo > 0, lo, mu)
    for _ in range(100):
        den = delta + mu[..., None]
        safe = np.where(den > 0, den, 1.0)
        phi = np.where(den > 0, beta2 / (safe * safe), 0.0).sum(axis=-1)
        dphi = np.where(den > 0, -2.0 * beta2 / (safe * safe * safe), 0.0).sum(axis=-1)
        ok = phi > 0
        phi_s = np.where(ok, phi, 1.0)
        h = np.where(ok, 1.0 / np.sqrt(phi_s) - 1.0, np.inf)
        # h is increasing in μ: h < 0 means μ is below the root.
        lo = np.where(h < 0, mu, lo)
        hi = np.where(h > 0, mu, hi)
        dh = np.where(ok, -0.5 * dphi / (phi_s * np.sqrt(phi_s)), 0.0)
        newton = mu - np.where(dh > 0, h / np.where(dh > 0, dh, 1.0), np.inf)
        inside = (newton > lo) & (newton < hi) & np.isfinite(newton)
        new_mu = np.where(inside, newton, 0.5 * (lo + hi))
        done = (np.abs(new_mu - mu) <= 4 * np.finfo(np.float64).eps * np.abs(mu)) | (h == 0)
        mu = new_mu
        if bool(done.all()):
            break
    return np.asarray(mu, dtype=np.float64)


def fit_plane_to_sdf(
    points: ArrayT, sdf: ArrayT, *, weights: Any = None, rtol: float = 1e-6
) -> Plane[ArrayT]:
    r"""The plane whose signed distances best match given values, exactly, with ``|n| = 1``.

    Returns the global minimiser of

    .. math::

        \sum_k w_k \,(n \cdot \mathrm{points}_k + d - \mathrm{sdf}_k)^2
        \quad \text{subject to} \quad |n| = 1 ,

    over the rows of ``points`` and ``sdf`` and the ``weights`` ``w_k``. The offset is eliminated
    in closed form, ``d = mean(sdf) - n·mean(points)`` (weighted means), which leaves
    :math:`n^\top C n - 2 b^\top n + c_0` with ``C`` the centred weighted scatter of the points and
    ``b`` their centred cross-moment with the signed distances: a quadratic on the sphere, solved
    exactly by :func:`solve_sphere_quadratic` (eigendecomposition and the secular equation,
    including the hard case). No iterative optimiser over ``(n, d)`` is involved.

    Unlike :func:`fit_plane`, the orientation is determined by the data: negating ``sdf`` returns
    the flipped plane.

    On torch the result is differentiable: the multiplier λ is found on the host and re-attached
    to the graph by one Newton step of the secular equation, so gradients are those of the exact
    minimiser (implicit differentiation) without differentiating through an eigensolver. In the
    hard case, where the minimiser is not unique, gradients are not defined.

    Parameters
    ----------
    points : array_like or Tensor
        Points (for example a predicted point map, flattened).
    sdf : array_like or Tensor
        Target signed distances per point.
    weights : array_like or Tensor, optional
        Non-negative weights (for example predicted confidences times a validity mask).
    rtol : float
        Collinearity tolerance on σ₂/σ₁ of the centred points (see :func:`fit_plane`).

    Returns
    -------
    Plane
        The fitted planes, of the input's kind and dtype.

    Shapes
    ------
    - ``points``: ``(..., N, 3)``; ``sdf``: ``(..., N)``; ``weights``: ``(..., N)``; batch dims
      broadcast, so one point set ``(N, 3)`` serves M signed-distance maps ``(M, N)``.
    - return: ``Plane`` of the broadcast batch shape.

    Raises
    ------
    ShapeError
        On mismatched shapes.
    DegenerateInputError
        If fewer than 3 points, zero total weight, or collinear points (a continuum of minimisers).
    NonFiniteInputError
        If ``points``, ``sdf`` or ``weights`` has NaN or infinite values.

    Examples
    --------
    >>> import numpy as np
    >>> from symplane import Plane, fit_plane_to_sdf
    >>> pts = np.random.default_rng(0).normal(size=(500, 3))
    >>> truth = Plane([1.0, -2.0, 2.0], 0.3)
    >>> fit_plane_to_sdf(pts, truth.signed_distance(pts)).isclose(truth).item()
    True
    >>> batch = Plane(np.eye(3), [0.0, 1.0, 2.0])       # three SDF maps of one point set
    >>> fit_plane_to_sdf(pts, batch.signed_distance(pts)).isclose(batch).tolist()
    [True, True, True]
    """
    func = "fit_plane_to_sdf"
    rtol = check_real(rtol, func, "rtol", low=0.0)
    xp = namespace(func, points, sdf, weights, names=("points", "sdf", "weights"))
    p = check_points(points, func, "points", xp=xp)
    s = _check_sdf(sdf, p, func, xp=xp)
    n_pts = int(p.shape[-2])
    w = check_weights(weights, n_pts, func, xp=xp, like=p)
    if n_pts < 3:
        raise DegenerateInputError(f"{func}: `points` must hold at least 3 points; got N = {n_pts}")
    mom = moments([p, s[..., None]], w, func)
    if not values_finite(mom.scatter, mom.mean):
        raise_nonfinite(func, points=p, sdf=s, weights=w)
    scatter = mom.scatter
    c = scatter[..., :3, :3]
    b = scatter[..., :3, 3]
    _check_spread(c, func, rtol)
    normal: Any
    normal, lam, hard = solve_sphere_quadratic(to_numpy64(c), to_numpy64(b))
    if xp is not np:  # torch only: put the host solution back on the autograd graph
        normal = _torch_normal(c, b, normal, lam=lam, hard=hard)
    dtype = result_dtype(p, s)
    offset = mom.mean[..., 3] - (normal * mom.mean[..., :3]).sum(axis=-1)
    return Plane.from_unit(astype(normal, dtype), astype(offset, dtype), validate=False)


def _check_sdf(sdf: Any, p: Any, func: str, xp: Any) -> Any:
    """``sdf`` as floats of shape ``(..., N)`` matching the points ``(..., N, 3)``."""
    s = as_float(sdf, func, "sdf", xp=xp, like=p)
    n_pts = int(p.shape[-2])
    if s.ndim == 0 or s.shape[-1] != n_pts:
        raise ShapeError(
            f"{func}: `sdf` must have shape (..., N) with N = {n_pts} (from `points` of shape "
            f"{tuple(p.shape)}); got shape {tuple(s.shape)}"
        )
    return s


def _check_spread(c: Any, func: str, rtol: float) -> None:
    ev = to_numpy64(eigh64(c)[0])
    top = ev[..., 2]
    if bool((top <= 0).any()):
        raise DegenerateInputError(f"{func}: `points` all coincide (zero spread)")
    ratio = np.sqrt(np.clip(ev[..., 1], 0.0, None) / top)
    if bool((ratio < rtol).any()):
        raise DegenerateInputError(
            f"{func}: `points` are collinear: σ₂/σ₁ = {float(ratio.min()):.3g} < rtol = {rtol:g}; "
            "the normal's component across the line is undetermined"
        )


def _torch_normal(c: Any, b: Any, normal64: _F64, lam: _F64, hard: npt.NDArray[np.bool_]) -> Any:
    """Re-attach the exact minimiser to the autograd graph by one Newton step on λ.

    In the hard case (for example a constant predicted distance, so ``b = 0``) the minimiser is
    not a differentiable function of ``C`` and ``b``; those instances get the host solution
    with a zero gradient, and their matrices are swapped for a harmless system so that no NaN
    reaches the other instances of the batch through the backward pass.
    """
    import torch

    n0 = torch.as_tensor(normal64, device=c.device, dtype=c.dtype)
    if not (c.requires_grad or b.requires_grad):
        return n0
    hard_t = torch.as_tensor(hard, device=c.device)
    anchor = 0.0 * (c.sum(dim=(-2, -1)) + b.sum(-1))  # keeps every output on the graph
    if bool(hard.all()):
        return n0 + anchor[..., None]
    eye = torch.eye(3, dtype=c.dtype, device=c.device)
    lam0 = torch.as_tensor(lam, device=c.device, dtype=c.dtype)
    c_s = torch.where(hard_t[..., None, None], 2.0 * eye, c)
    b_s = torch.where(hard_t[..., None], torch.ones_like(b), b)
    lam_s = torch.where(hard_t, torch.zeros_like(lam0), lam0)
    m = c_s - lam_s[..., None, None] * eye
    x = torch.linalg.solve(m, b_s)
    f = (x * x).sum(-1) - 1.0
    y = torch.linalg.solve(m, x)
    fprime = 2.0 * (x * y).sum(-1)
    lam1 = lam_s - f / fprime
    n = torch.linalg.solve(c_s - lam1[..., None, None] * eye, b_s)
    return torch.where(hard_t[..., None], n0 + anchor[..., None], n)


def sdf_objective(points: Any, sdf: Any, plane: Plane[Any], *, weights: Any = None) -> Any:
    r"""The objective of a plane: the sum of ``w_k (n·points_k + d - sdf_k)²`` over the points.

    Shapes
    ------
    - ``points``: ``(..., N, 3)``; ``sdf``, ``weights``: ``(..., N)``; ``plane``: ``(...)``
    - return: ``(...)``

    Examples
    --------
    >>> from symplane import Plane
    >>> from symplane.sdf import sdf_objective
    >>> float(sdf_objective([[0, 0, 2.0]], [1.0], Plane([0, 0, 1.0], -1.0)))
    0.0
    """
    func = "sdf_objective"
    normal = check_plane(plane, func).normal
    xp = namespace(func, points, sdf, weights, normal, names=("points", "sdf", "weights", "plane"))
    p = check_points(points, func, "points", xp=xp)
    s = _check_sdf(sdf, p, func, xp=xp)
    # Non-finite points are refused here, before any arithmetic: ``0 * inf`` inside the signed
    # distance would otherwise make a NaN (and a RuntimeWarning) of a point at infinity.
    check_finite(p, func, "points")
    check_finite(s, func, "sdf")
    w = None if weights is None else check_weights(weights, int(p.shape[-2]), func, xp=xp, like=p)
    # Finite but huge input can still overflow (a square beyond the float range): that is
    # reported just below, as a NonFiniteInputError, not as a warning.
    with np.errstate(over="ignore", invalid="ignore"):
        try:
            r = plane.signed_distance(p) - s
        except (ValueError, RuntimeError):
            raise ShapeError(
                f"{func}: the plane batch {plane.shape} does not broadcast against `points` of "
                f"shape {tuple(p.shape)}"
            ) from None
        sq = r * r if w is None else r * r * w
        out = sq.sum(axis=-1)
    if not values_finite(out):  # finite inputs: the squares overflowed
        raise_nonfinite(func, points=p, sdf=s, weights=w)
    return out


def sdf_map(
    point_map: ArrayT, plane: Plane[Any], *, valid: Any = None, fill_value: float = 0.0
) -> ArrayT:
    """Signed distance of every pixel's 3D point to each plane.

    Parameters
    ----------
    point_map : array_like or Tensor
        A 3D point per pixel (channels last).
    plane : Plane
        Planes; their batch dims broadcast against the point map's batch dims, so planes of shape
        ``(M,)`` and one point map ``(H, W, 3)`` give ``(M, H, W)``.
    valid : array_like or Tensor of bool, optional
        Pixels with a valid point; the others are set to ``fill_value`` (never NaN).
    fill_value : float
        Value of invalid pixels, a finite number.

    Returns
    -------
    ndarray or Tensor
        Signed-distance maps.

    Shapes
    ------
    - ``point_map``: ``(..., H, W, 3)``; ``plane``: ``(...)``; ``valid``: ``(..., H, W)``
    - return: ``(..., H, W)``

    Raises
    ------
    ShapeError
        If ``point_map`` is not ``(..., H, W, 3)`` or ``valid`` does not broadcast.

    Examples
    --------
    >>> import numpy as np
    >>> from symplane import Plane, sdf_map
    >>> pm = np.zeros((2, 2, 3)); pm[..., 2] = [[1.0, 2.0], [3.0, 4.0]]
    >>> sdf_map(pm, Plane([0.0, 0.0, 1.0], -2.0))
    array([[-1.,  0.],
           [ 1.,  2.]])
    >>> sdf_map(pm, Plane([0.0, 0.0, 1.0], -2.0), valid=[[True, False], [True, True]])
    array([[-1.,  0.],
           [ 1.,  2.]])
    >>> sdf_map(pm, Plane(np.eye(3), np.zeros(3))).shape
    (3, 2, 2)
    """
    func = "sdf_map"
    check_plane(plane, func)
    fill = check_real(fill_value, func, "fill_value")
    xp = namespace(func, point_map, plane.normal, valid, names=("point_map", "plane", "valid"))
    pm = as_float(point_map, func, "point_map", xp=xp, like=plane.normal)
    check_shape(pm, func, "point_map", spec="(..., H, W, 3)", trailing=(None, None, 3))
    # torch follows the point map; numpy promotes it with the planes, except that a float32
    # point map gives float32 maps.
    planes = (plane.normal, plane.offset)
    if is_float32(pm):
        with np.errstate(over="ignore"):  # reported just below, with its reason
            n, d = (to_like(a, pm) for a in planes)
    else:
        n, d = follow(pm, *planes)
    if plane.ndim:
        n = expand_batch(n, 2, vector=True)
        d = expand_batch(d, 2, vector=False)
    if is_float32(pm) and not values_finite(d):  # offsets beyond float32's range
        raise NonFiniteInputError(
            f"{func}: a plane offset overflows the float32 of `point_map`; pass a float64 "
            "point map for planes this far from the origin"
        )
    out = full_range(lambda x, c: (x * n).sum(axis=-1) + c, pm, d, func=func, name="point_map")
    if valid is None:
        return cast(ArrayT, out)
    try:
        mask = as_bool(valid, like=pm)
    except (ValueError, TypeError):  # ragged nested lists, strings, objects
        raise ShapeError(f"{func}: `valid` must be a rectangular boolean array") from None
    if mask.ndim < 2:
        raise ShapeError(
            f"{func}: `valid` must have shape (..., H, W); got shape {tuple(mask.shape)}"
        )
    filled: Any
    try:
        filled = xp.where(mask, out, scalar_like(fill, out))
    except (ValueError, RuntimeError):
        raise ShapeError(
            f"{func}: `valid` of shape {tuple(mask.shape)} does not broadcast against the "
            f"signed-distance maps of shape {tuple(out.shape)} (from `point_map` of shape "
            f"{tuple(pm.shape)} and `plane`)"
        ) from None
    return cast(ArrayT, filled)
