"""Symmetry planes from a SymmetryHead's outputs: threshold, weight, exact batched plane fit."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import torch
from torch import Tensor

from .._internal.checks import check_int, check_real
from ..cluster import cluster_planes
from ..errors import (
    DegenerateInputError,
    InvalidArgumentError,
    NonFiniteInputError,
    ShapeError,
)
from ..plane import Plane
from ..plane._sets import check_duplicate_tol
from ..sdf import fit_plane_to_sdf
from ._checks import check_tensor, head_outputs

__all__ = [
    "DEFAULT_CONF_THRESHOLD",
    "DEFAULT_LOGIT_THRESHOLD",
    "PlaneDetections",
    "extract_detections",
    "extract_planes",
]

#: Default confidence threshold of Eq. 9 (pixels with ``conf >= 2``). With the loss
#: ``c·|ŝ - s| - α log c`` the optimal confidence of a pixel is ``c = α / |ŝ - s|`` (clipped at
#: 1), so ``c >= 2`` keeps the pixels whose predicted error is below ``α / 2`` (0.1 point-map
#: units with α = 0.2). Chosen on validation scenes; see the docs page on detection.
DEFAULT_CONF_THRESHOLD = 2.0

#: Default logit threshold of Eq. 9: queries with ``logit > -0.5`` (probability above 0.38)
#: are kept. The paper gives no value. Chosen on the validation scenes of the docs' study, for
#: heads trained with plain binary cross-entropy (``neg_weight=1``): among the thresholds whose
#: F@5 is within the seed spread of the best, the one that predicts as many planes per image as
#: there are GT planes; see the docs page on detection.
DEFAULT_LOGIT_THRESHOLD = -0.5

#: How the kept pixels are weighted in the plane fit.
Weighting = Literal["uniform", "confidence"]


@dataclass(frozen=True, eq=False, slots=True)
class PlaneDetections:
    """The planes detected in one image, with their scores.

    Attributes
    ----------
    planes : Plane
        Fitted planes, in the frame of the point map, ``(K,)`` (K may be 0).
    scores : Tensor
        ``sigmoid(logit)`` of each kept query, ``[K]``.
    query_index : Tensor
        Which query each plane came from, int64 ``[K]``.
    num_pixels : Tensor
        Confident valid pixels used by each fit, int64 ``[K]``.

    Shapes
    ------
    - ``planes``: ``(K,)``; ``scores``, ``query_index``, ``num_pixels``: ``[K]``
    """

    planes: Plane[Tensor]
    scores: Tensor
    query_index: Tensor
    num_pixels: Tensor


def duplicate_survivors(
    planes: Plane[Tensor], scores: Tensor, tol: tuple[float, float]
) -> Tensor | None:
    """Indices of the planes kept by duplicate suppression, in increasing order.

    Planes within ``tol = (angle_deg, offset)`` of each other (sign-invariant, the exact
    neighbourhood of :func:`symplane.cluster_planes`, here with ``min_samples=1``, so that the
    groups are the connected components of the "within tolerance" graph) form one group; each
    group keeps its highest-scoring plane (ties: the first). None when nothing is dropped.
    """
    k = int(scores.numel())
    if k < 2:
        return None
    eq = torch.cat([planes.normal, planes.offset[:, None]], dim=1).detach().cpu().double()
    labels = cluster_planes(
        eq.numpy(), angle_eps_deg=tol[0], offset_eps=tol[1], min_samples=1, scale=1.0
    ).labels
    if len(set(labels.tolist())) == k:
        return None
    best: dict[int, int] = {}
    host = scores.detach().cpu().double().tolist()
    for i, lab in enumerate(labels.tolist()):
        if lab not in best or host[i] > host[best[lab]]:
            best[lab] = i
    return torch.tensor(sorted(best.values()), dtype=torch.int64, device=scores.device)


def _suppress(det: PlaneDetections, tol: tuple[float, float] | None) -> PlaneDetections:
    keep = None if tol is None else duplicate_survivors(det.planes, det.scores, tol)
    if keep is None:
        return det
    return PlaneDetections(
        det.planes[keep], det.scores[keep], det.query_index[keep], det.num_pixels[keep]
    )


def _empty(like: Tensor) -> PlaneDetections:
    z = torch.zeros(0, dtype=torch.int64, device=like.device)
    plane: Plane[Tensor] = Plane(like.new_zeros((0, 3)), like.new_zeros((0,)))
    return PlaneDetections(plane, like.new_zeros((0,)), z, z.clone())


def _fit_queries(
    pts: Tensor, sdf: Tensor, weights: Tensor, chosen: Tensor
) -> tuple[Plane[Tensor], Tensor] | None:
    """Fit the chosen queries of one image together, or one by one if the batch is degenerate.

    Returns the planes of the queries whose fit is defined and their indices (a subset of
    ``chosen``), or None when no fit is. ``pts [P, 3]`` is shared; ``sdf``, ``weights``:
    ``[K, P]``.
    """
    try:
        return fit_plane_to_sdf(pts, sdf, weights=weights), chosen
    except DegenerateInputError:
        pass  # at least one query's pixels are collinear: find which
    fitted, kept = [], []
    for j in range(int(chosen.numel())):
        try:
            fitted.append(fit_plane_to_sdf(pts, sdf[j], weights=weights[j]))
            kept.append(j)
        except DegenerateInputError:
            continue
    if not kept:
        return None
    return Plane.stack(fitted), chosen[torch.tensor(kept, device=chosen.device)]


def extract_detections(
    outputs: Mapping[str, Tensor],
    point_map: Tensor,
    *,
    logit_threshold: float = DEFAULT_LOGIT_THRESHOLD,
    conf_threshold: float = DEFAULT_CONF_THRESHOLD,
    valid: Tensor | None = None,
    min_pixels: int = 16,
    weighting: Weighting = "uniform",
    duplicate_tol: tuple[float, float] | None = None,
) -> list[PlaneDetections]:
    """Like :func:`extract_planes`, also returning scores, query indices and pixel counts.

    Same selection, fit, duplicate suppression and errors as :func:`extract_planes`.

    Parameters
    ----------
    outputs, point_map, logit_threshold, conf_threshold, valid, min_pixels, weighting
        As in :func:`extract_planes`.
    duplicate_tol : (float, float), optional
        As in :func:`extract_planes`.

    Returns
    -------
    list of PlaneDetections
        One per image.

    Shapes
    ------
    - inputs as in :func:`extract_planes`; image b gives ``K_b ≤ M`` detections

    Examples
    --------
    >>> import torch
    >>> from symplane import Plane, sdf_map
    >>> from symplane.torch import extract_detections
    >>> pm = torch.randn(1, 8, 8, 3, dtype=torch.float64)
    >>> truth = Plane(torch.tensor([[0.0, 0.6, 0.8]], dtype=torch.float64),
    ...               torch.tensor([0.3], dtype=torch.float64))
    >>> outputs = {"sdf": sdf_map(pm[0], truth)[None], "conf": torch.full((1, 1, 8, 8), 3.0),
    ...            "logits": torch.tensor([[2.0]])}
    >>> det = extract_detections(outputs, pm)[0]
    >>> det.query_index.tolist(), det.num_pixels.tolist(), bool(det.planes.isclose(truth).all())
    ([0], [64], True)
    """
    return _detect(
        outputs,
        point_map,
        (logit_threshold, conf_threshold, min_pixels, weighting, duplicate_tol),
        valid=valid,
        func="extract_detections",
    )


def _check_inputs(
    outputs: Mapping[str, Tensor],
    point_map: Tensor,
    valid: Tensor | None,
    options: tuple[float, float, int, str],
    func: str,
) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor | None]:
    """The checked ``sdf``, ``conf``, ``logits``, ``point_map`` and ``valid``."""
    logit_threshold, conf_threshold, min_pixels, weighting = options
    if not isinstance(weighting, str) or weighting not in ("uniform", "confidence"):
        raise InvalidArgumentError(
            f"{func}: `weighting` must be 'uniform' or 'confidence'; got {weighting!r}"
        )
    # an infinite threshold is meaningful (keep everything / nothing); NaN is not
    check_real(logit_threshold, func, "logit_threshold", allow_inf=True)
    check_real(conf_threshold, func, "conf_threshold", allow_inf=True)
    check_int(min_pixels, func, "min_pixels", low=1)
    sdf, conf, logits = head_outputs(outputs, func)
    b, _, h, w = (int(v) for v in sdf.shape)
    point_map = check_tensor(point_map, func, "point_map", floating=False)
    if tuple(point_map.shape) != (b, h, w, 3):
        raise ShapeError(
            f"{func}: `point_map` must have shape [{b}, {h}, {w}, 3] to match outputs['sdf']; "
            f"got {tuple(point_map.shape)}"
        )
    if valid is not None:
        valid = check_tensor(valid, func, "valid", floating=False)
        if tuple(valid.shape) != (b, h, w):
            raise ShapeError(
                f"{func}: `valid` must have shape [{b}, {h}, {w}]; got {tuple(valid.shape)}"
            )
    return sdf, conf, logits, point_map, valid


def _detect(
    outputs: Mapping[str, Tensor],
    point_map: Tensor,
    options: tuple[float, float, int, Weighting, tuple[float, float] | None],
    valid: Tensor | None,
    func: str,
) -> list[PlaneDetections]:
    """:func:`extract_detections` on behalf of the public function ``func``.

    ``options``: ``(logit_threshold, conf_threshold, min_pixels, weighting, duplicate_tol)``.
    """
    logit_threshold, conf_threshold, min_pixels, weighting, dup = options
    tol = check_duplicate_tol(dup, func, positive=True)
    sdf, conf, logits, point_map, valid = _check_inputs(
        outputs, point_map, valid, options=options[:4], func=func
    )
    b, m = int(sdf.shape[0]), int(sdf.shape[1])
    n_px = int(sdf.shape[2]) * int(sdf.shape[3])
    dtype = torch.promote_types(point_map.dtype, sdf.dtype)  # floating: `sdf` is
    result = []
    for i in range(b):
        pts = point_map[i].reshape(-1, 3).to(dtype)
        ok = torch.isfinite(pts).all(dim=1)
        if valid is not None:
            ok = ok & valid[i].reshape(-1).to(torch.bool)
        keep = (conf[i].reshape(m, n_px) >= conf_threshold) & ok[None]
        counts = keep.sum(dim=1)
        chosen = torch.nonzero((logits[i] > logit_threshold) & (counts >= max(min_pixels, 3)))[:, 0]
        if chosen.numel() == 0:
            result.append(_empty(pts))
            continue
        s = sdf[i].reshape(m, n_px)[chosen].to(dtype)
        kept_px = keep[chosen]
        if weighting == "confidence":
            wgt = torch.where(kept_px, conf[i].reshape(m, n_px)[chosen].to(dtype), 0.0)
        else:
            wgt = kept_px.to(dtype)
        # dropped pixels get weight 0; zeroing their values too keeps NaN/inf out of the sums
        s = torch.where(keep[chosen], s, 0.0)
        safe_pts = torch.where(ok[:, None], pts, 0.0)
        try:
            fit = _fit_queries(safe_pts, s, wgt, chosen=chosen)
        except NonFiniteInputError:
            # only finite values enter the fit, so its sums overflowed: they are too large
            raise NonFiniteInputError(
                f"{func}: the plane fit overflowed; the values of `point_map` or outputs['sdf'] "
                "are too large"
            ) from None
        if fit is None:
            result.append(_empty(pts))
            continue
        planes, good = fit
        det = PlaneDetections(
            planes, torch.sigmoid(logits[i, good]), good, counts[good].to(torch.int64)
        )
        result.append(_suppress(det, tol))
    return result


def extract_planes(
    outputs: Mapping[str, Tensor],
    point_map: Tensor,
    *,
    logit_threshold: float = DEFAULT_LOGIT_THRESHOLD,
    conf_threshold: float = DEFAULT_CONF_THRESHOLD,
    valid: Tensor | None = None,
    min_pixels: int = 16,
    weighting: Weighting = "uniform",
    duplicate_tol: tuple[float, float] | None = None,
) -> list[Plane[Tensor]]:
    """Fit one plane per confident query of each image, exactly, from its signed-distance map.

    This is the paper's Eq. 9: for image b, the queries with ``logit > logit_threshold`` are
    kept; for each, the valid pixels with ``conf >= conf_threshold`` enter
    :func:`symplane.fit_plane_to_sdf`, an unweighted constrained least squares
    ``min_{|n|=1, d} Σ (n·x̂ + d - ŝ)²`` over the kept pixels (``weighting="confidence"``
    weights them by ``conf`` instead). All kept queries of an image go in one batched call, one
    point set shared by the M maps. Queries with fewer than ``min_pixels`` kept pixels, or
    whose pixels are collinear, are dropped; an image with no valid query gives an empty
    ``Plane`` of shape ``(0,)``. The fit is differentiable (torch) when the inputs require
    gradients.

    **Duplicate suppression** (``duplicate_tol=(angle_deg, offset)``, off by default; not in
    the paper): planes of one image whose normals are within ``angle_deg`` (up to sign) and
    whose offsets, signs aligned, are within ``offset`` point-map units are grouped, with the
    exact neighbourhood of :func:`symplane.cluster_planes` (``min_samples=1``: the groups are
    the connected components of that relation); each group keeps its highest-scoring plane.

    Parameters
    ----------
    outputs : mapping
        A :class:`SymmetryHead` output: ``"sdf"``, ``"conf"``, ``"logits"``.
    point_map : Tensor
        The point map the signed distances refer to (for example the backbone's own).
    logit_threshold : float
        Keep queries with ``logit > logit_threshold`` (default
        :data:`DEFAULT_LOGIT_THRESHOLD`, -0.5 ↔ probability 0.38; 0 ↔ probability 0.5).
    conf_threshold : float
        Keep pixels with ``conf >= conf_threshold`` (1 keeps all: the head's ``conf`` is ≥ 1).
    valid : Tensor, optional
        Pixels with a usable point (non-finite points are always dropped).
    min_pixels : int
        A query needs at least this many kept pixels (and 3 non-collinear points).
    weighting : {"uniform", "confidence"}
        The paper's unweighted fit (Eq. 9), or weights ``conf`` on the kept pixels.
    duplicate_tol : (float, float), optional
        ``(angle_deg, offset)``: suppress near-duplicate planes (see above); ``offset`` in
        point-map units (``inf``: normals only). None keeps every plane.

    Returns
    -------
    list of Plane
        Per image, planes of shape ``(K_b,)`` in the point map's frame (float64 if either input
        is float64), in query order.

    Shapes
    ------
    - ``outputs["sdf"]``, ``outputs["conf"]``: ``[B, M, H, W]``; ``outputs["logits"]``:
      ``[B, M]``; ``point_map``: ``[B, H, W, 3]``; ``valid``: ``[B, H, W]``
    - returns B planes of shapes ``(K_b,)``, ``K_b ≤ M``

    Raises
    ------
    ShapeError
        On inconsistent shapes.
    ArgumentTypeError
        If ``outputs`` is not a mapping, an input is not a torch tensor, a head output is not a
        floating-point tensor or an input is complex.
    InvalidArgumentError
        If ``weighting`` is unknown, a threshold is not a number (or NaN), ``min_pixels`` is
        not a positive integer or ``duplicate_tol`` is out of range.
    MissingKeyError
        If an output is missing (also a :class:`KeyError`).
    NonFiniteInputError
        If the plane fit overflows (values far too large).

    Examples
    --------
    >>> import torch
    >>> from symplane import Plane, sdf_map
    >>> from symplane.torch import extract_planes
    >>> pm = torch.randn(2, 6, 6, 3, dtype=torch.float64)
    >>> truth = Plane(torch.eye(3, dtype=torch.float64)[:2], torch.zeros(2, dtype=torch.float64))
    >>> outputs = {"sdf": sdf_map(pm[:, None], truth), "conf": torch.full((2, 2, 6, 6), 3.0),
    ...            "logits": torch.tensor([[1.0, 1.0], [1.0, -1.0]])}
    >>> [p.shape for p in extract_planes(outputs, pm)]
    [(2,), (1,)]
    """
    dets = _detect(
        outputs,
        point_map,
        (logit_threshold, conf_threshold, min_pixels, weighting, duplicate_tol),
        valid=valid,
        func="extract_planes",
    )
    return [d.planes for d in dets]
