"""Similarity alignment (Umeyama) and the paper's self-consistent signed-distance targets."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Generic, Literal, cast

import numpy as np

from ._internal.backend import ArrayT, astype, cat, is_torch, namespace, to_numpy64, zeros
from ._internal.checks import (
    as_float,
    check_finite,
    check_pairs,
    check_real,
    check_shape,
    raise_nonfinite,
    values_finite,
)
from ._internal.moments import moments
from .errors import (
    ArgumentTypeError,
    DegenerateInputError,
    InvalidArgumentError,
    NonFiniteInputError,
    ShapeError,
)
from .plane import Plane
from .plane._sets import check_plane
from .sdf import sdf_map

__all__ = ["SDFTargets", "Similarity", "align_similarity", "sdf_targets"]

#: Sign rules for :func:`sdf_targets`: orient each plane towards the camera, or keep its sign.
Orientation = Literal["camera", "as_given"]


@dataclass(frozen=True, eq=False, slots=True)
class Similarity(Generic[ArrayT]):
    """A batch of similarity transforms ``x' = s R x + t`` with ``det R = +1``, ``s > 0``.

    Attributes
    ----------
    scale : ndarray or Tensor
        Scale factors ``s``, shape ``(...)``.
    rotation : ndarray or Tensor
        Rotations ``R``, shape ``(..., 3, 3)``.
    translation : ndarray or Tensor
        Translations ``t``, shape ``(..., 3)``.

    Examples
    --------
    >>> import numpy as np
    >>> from symplane import Similarity
    >>> sim = Similarity(np.array(2.0), np.eye(3), np.array([0.0, 0.0, 1.0]))
    >>> sim.apply([[1.0, 1.0, 1.0]])
    array([[2., 2., 3.]])
    >>> sim.inverse().apply(sim.apply([[1.0, 1.0, 1.0]]))
    array([[1., 1., 1.]])
    """

    scale: ArrayT
    rotation: ArrayT
    translation: ArrayT

    @property
    def shape(self) -> tuple[int, ...]:
        """The batch shape."""
        return tuple(self.scale.shape)

    def apply(self, points: Any) -> Any:
        """Transform points: ``s R x + t``.

        Shapes
        ------
        - ``points``: ``(..., N, 3)`` (batch dims broadcast against the transform's);
          return: ``(..., N, 3)``
        """
        func = "Similarity.apply"
        xp = namespace(func, self.rotation, points, names=("self", "points"))
        p = as_float(points, func, "points", xp=xp, like=self.rotation)
        check_shape(p, func, "points", spec="(..., N, 3)", trailing=(None, 3))
        _check_batch(tuple(p.shape[:-2]), self.shape, func, name="points")
        check_finite(p, func, "points")
        r = astype(self.rotation, p.dtype)
        s = astype(self.scale, p.dtype)
        t = astype(self.translation, p.dtype)
        return s[..., None, None] * (p @ r.swapaxes(-1, -2)) + t[..., None, :]

    def apply_to_plane(self, plane: Plane[Any]) -> Plane[Any]:
        """Move planes with the transform (see :meth:`Plane.transform`)."""
        func = "Similarity.apply_to_plane"
        plane = check_plane(plane, func)
        namespace(func, self.rotation, plane.normal, names=("self", "plane"))
        _check_batch(plane.shape, self.shape, func, name="plane")
        check_finite(plane.normal, func, "plane")
        check_finite(plane.offset, func, "plane")
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # checked below
            out = plane.transform(self.rotation, self.translation, self.scale)
        if not values_finite(out.normal, out.offset):
            raise DegenerateInputError(
                f"{func}: `plane` has a zero normal, or an offset too large to move (the moved "
                "planes are not finite)"
            )
        return out

    def inverse(self) -> Similarity[ArrayT]:
        """The inverse transform ``x = R^T (x' - t) / s``."""
        rt = self.rotation.swapaxes(-1, -2)
        inv_s = 1.0 / self.scale
        t = -(rt @ self.translation[..., None])[..., 0] * inv_s[..., None]
        return Similarity(inv_s, rt, t)

    @property
    def matrix(self) -> ArrayT:
        """The homogeneous 4×4 matrices (column vectors), shape ``(..., 4, 4)``."""
        xp = namespace("Similarity.matrix", self.rotation)
        top = cat([self.scale[..., None, None] * self.rotation, self.translation[..., None]], -1)
        bottom = xp.zeros_like(top[..., :1, :])
        bottom[..., 0, 3] = 1.0
        return cast(ArrayT, cat([top, bottom], -2))


def _check_batch(batch: tuple[int, ...], own: tuple[int, ...], func: str, name: str) -> None:
    """The batch shape of ``name`` must broadcast against the transform's batch shape."""
    try:
        np.broadcast_shapes(batch, own)
    except ValueError:
        raise ShapeError(
            f"{func}: the batch shape {batch} of `{name}` does not broadcast against the "
            f"similarity's batch shape {own}"
        ) from None


def align_similarity(
    src: ArrayT,
    dst: ArrayT,
    *,
    weights: Any = None,
    estimate_scale: bool = True,
    rtol: float = 1e-10,
) -> Similarity[ArrayT]:
    r"""Least-squares similarity mapping ``src`` onto ``dst`` (Umeyama), reflections excluded.

    Minimises :math:`\sum_k w_k \lVert d_k - (s R x_k + t) \rVert^2` over rotations ``R``
    (``det R = +1``; reflections are never returned), scales ``s > 0`` (or ``s = 1`` with
    ``estimate_scale=False``) and translations ``t``. With the centred weighted cross-covariance
    :math:`\Sigma = U D V^\top`, :math:`R = U\,\mathrm{diag}(1, 1, \det U V^\top)\,V^\top`,
    :math:`s = \mathrm{tr}(D\,\mathrm{diag}(1, 1, \det UV^\top)) / \sigma_x^2`, and
    :math:`t = \bar d - s R \bar x`.

    Parameters
    ----------
    src, dst : array_like or Tensor
        Corresponding points.
    weights : array_like or Tensor, optional
        Non-negative weights per correspondence (e.g. a validity mask).
    estimate_scale : bool
        Fit the scale (True) or fix it to 1 (a rigid fit).
    rtol : float
        Relative tolerance of the degeneracy check on the singular values.

    Returns
    -------
    Similarity
        The transforms, of the input's kind and dtype.

    Shapes
    ------
    - ``src``, ``dst``: ``(..., N, 3)``; ``weights``: ``(..., N)``
    - return: ``Similarity`` of batch shape ``(...)``

    Raises
    ------
    DegenerateInputError
        If ``src`` has no spread, or the points are collinear (rotation about the line
        undetermined), or the total weight is zero.

    Examples
    --------
    >>> import numpy as np
    >>> from symplane import align_similarity
    >>> x = np.random.default_rng(0).normal(size=(50, 3))
    >>> rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    >>> sim = align_similarity(x, 3.0 * x @ rot.T + [1.0, 2.0, 3.0])
    >>> round(float(sim.scale), 12), bool(np.allclose(sim.rotation, rot))
    (3.0, True)
    """
    func = "align_similarity"
    rtol = check_real(rtol, func, "rtol", low=0.0)
    namespace(func, src, dst, weights, names=("src", "dst", "weights"))
    xp, x, y, w = check_pairs(src, dst, weights, func=func)
    mom = moments([x, y], w, func)
    if not values_finite(mom.scatter, mom.mean):
        raise_nonfinite(func, src=x, dst=y, weights=w)
    weight = mom.weight
    cov = mom.scatter[..., 3:, :3] / weight[..., None, None]  # Σ_dst,src
    var_src = (mom.scatter[..., 0, 0] + mom.scatter[..., 1, 1] + mom.scatter[..., 2, 2]) / weight
    u, sing, vt = xp.linalg.svd(cov)
    # diag(1, 1, det(U Vᵀ)) keeps the rotation proper; built without writing into an array.
    sign = astype(xp.where(xp.linalg.det(u @ vt) < 0, -1.0, 1.0), cov.dtype)
    fix = cat([xp.ones_like(sing[..., :2]), sign[..., None]], -1)
    var_h = to_numpy64(var_src)
    sing_h = to_numpy64(sing)
    if bool((var_h <= 0).any()):
        raise DegenerateInputError(f"{func}: `src` points all coincide (zero spread)")
    if bool((sing_h[..., 1] <= rtol * np.maximum(sing_h[..., 0], 1e-300)).any()):
        raise DegenerateInputError(
            f"{func}: the points are collinear or coincide (σ₂/σ₁ of the cross-covariance < "
            f"rtol = {rtol:g}); the rotation about their line is undetermined"
        )
    rot = (u * fix[..., None, :]) @ vt
    scale = (sing * fix).sum(axis=-1) / var_src if estimate_scale else xp.ones_like(var_src)
    trans = mom.mean[..., 3:] - scale[..., None] * (rot @ mom.mean[..., :3, None])[..., 0]
    dtype = x.dtype
    return Similarity(astype(scale, dtype), astype(rot, dtype), astype(trans, dtype))


@dataclass(frozen=True, eq=False, slots=True)
class SDFTargets(Generic[ArrayT]):
    """Result of :func:`sdf_targets`.

    Attributes
    ----------
    sdf : ndarray or Tensor
        Target signed-distance maps on the predicted points, ``(..., M, H, W)``; invalid pixels 0.
    planes : Plane
        The ground-truth planes moved into the predicted frame, ``(..., M)``.
    similarity : Similarity
        The alignment from ground-truth to predicted points, ``(...)``.

    Examples
    --------
    >>> import numpy as np
    >>> from symplane import Plane, sdf_targets
    >>> gt = np.random.default_rng(0).normal(size=(3, 3, 3))
    >>> out = sdf_targets(2.0 * gt, gt, Plane([0.0, 0.0, 1.0], 0.0))
    >>> out.sdf.shape, round(float(out.similarity.scale), 6)
    ((1, 3, 3), 2.0)
    """

    sdf: ArrayT
    planes: Plane[ArrayT]
    similarity: Similarity[ArrayT]


def _check_planes_values(planes: Plane[Any], func: str) -> None:
    """The ground-truth planes: a real dtype and finite values (their zero normals show later)."""
    for part in (planes.normal, planes.offset):
        dtype = part.dtype
        if part.is_complex() if is_torch(part) else np.iscomplexobj(part):
            raise ArgumentTypeError(f"{func}: `gt_planes` must be real; got dtype {dtype}")
    check_finite(planes.normal, func, "gt_planes")
    check_finite(planes.offset, func, "gt_planes")


# align_similarity's argument names as sdf_targets calls it: the GT points onto the predicted.
_ALIGN_NAMES = (("`src`", "`gt_points`"), ("`dst`", "`pred_points`"), ("`weights`", "`valid`"))


def _align(flat_gt: Any, flat_pred: Any, weights: Any, func: str) -> Similarity[Any]:
    """:func:`align_similarity` of the GT points onto the predicted ones, errors renamed."""
    try:
        return align_similarity(flat_gt, flat_pred, weights=weights)
    except (NonFiniteInputError, DegenerateInputError) as err:
        msg = str(err).replace(
            "align_similarity:", f"{func}: aligning `gt_points` to `pred_points`:"
        )
        for old, new in _ALIGN_NAMES:
            msg = msg.replace(old, new)
        raise type(err)(msg) from None


def _check_centre_batch(centre: tuple[int, ...], batch: tuple[int, ...], func: str) -> None:
    try:
        ok = tuple(np.broadcast_shapes(centre, batch)) == batch
    except ValueError:
        ok = False
    if not ok:
        raise ShapeError(
            f"{func}: `camera_center` must have shape (..., 3) with a batch shape broadcasting to "
            f"the image batch {batch} of `pred_points`; got batch shape {centre}"
        )


def sdf_targets(
    pred_points: ArrayT,
    gt_points: ArrayT,
    gt_planes: Plane[Any],
    *,
    valid: Any = None,
    orientation: Orientation = "camera",
    camera_center: Any = None,
) -> SDFTargets[ArrayT]:
    """The paper's self-consistent signed-distance targets on a predicted point map.

    A predicted point map lives in its own frame and scale. The ground-truth points of the same
    pixels are aligned to the predicted ones by a similarity (:func:`align_similarity` over the
    valid pixels), the ground-truth planes are moved by that similarity, and their signed distance
    is evaluated on the *predicted* points, so that planes fitted later from predicted points and
    predicted distances land in the same frame.

    **Sign.** A plane ``(n, d)`` and its flip ``(-n, -d)`` are the same plane, but their signed
    distance maps are opposite; the paper does not say which one is the target. With
    ``orientation="camera"`` (default) each moved plane is oriented so that the camera centre
    lies on its positive side (:meth:`Plane.oriented_toward`; a plane through the camera, within
    ``1e-9`` times the largest coordinate of the predicted points, has its normal point to the
    image's right, +x). This sign is determined by the image alone: the same plane seen from
    two cameras on opposite sides gets opposite world-frame signs, as it should, and flipping any
    ground-truth plane's sign leaves the targets unchanged. ``orientation="as_given"`` keeps the
    annotation's sign (an arbitrary one, which a single image cannot determine); use it with a
    sign-invariant loss (``SymmetryMatcher(sign_invariant=True)``) or for planes whose stored
    sign is meaningful.

    Parameters
    ----------
    pred_points : array_like or Tensor
        Predicted point maps.
    gt_points : array_like or Tensor
        Ground-truth point maps of the same pixels.
    gt_planes : Plane
        Ground-truth planes per image (or one set shared by all images).
    valid : array_like or Tensor of bool, optional
        Pixels where the ground-truth point is valid.
    orientation : {"camera", "as_given"}
        The sign rule for the targets (see above).
    camera_center : array_like or Tensor, optional
        The camera centre in the *predicted* frame, ``(..., 3)`` (default the origin, as for
        VGGT's camera-frame point maps).

    Returns
    -------
    SDFTargets
        ``.sdf``, ``.planes`` (oriented by ``orientation``), ``.similarity``.

    Shapes
    ------
    - ``pred_points``, ``gt_points``: ``(..., H, W, 3)``; ``valid``: ``(..., H, W)``
    - ``gt_planes``: ``(..., M)`` or ``(M,)``
    - ``.sdf``: ``(..., M, H, W)``

    Examples
    --------
    >>> import numpy as np
    >>> from symplane import Plane, sdf_targets
    >>> gt = np.random.default_rng(0).normal(size=(4, 5, 3))
    >>> pred = 0.5 * gt + 1.0                                   # same scene, other frame
    >>> planes = Plane([[1.0, 0, 0], [0, 1.0, 0]], [0.0, 0.0])
    >>> out = sdf_targets(pred, gt, planes, orientation="as_given")
    >>> out.sdf.shape, bool(np.allclose(out.sdf[0], 0.5 * gt[..., 0]))
    ((2, 4, 5), True)
    >>> out = sdf_targets(pred, gt, planes)          # the camera (origin) on the positive side
    >>> out.planes.equation.tolist()
    [[-1.0, -0.0, -0.0, 1.0], [-0.0, -1.0, -0.0, 1.0]]
    >>> bool(np.allclose(out.sdf, -sdf_targets(pred, gt, planes, orientation="as_given").sdf))
    True
    """
    func = "sdf_targets"
    if orientation not in ("camera", "as_given"):
        raise InvalidArgumentError(
            f"{func}: `orientation` must be 'camera' or 'as_given'; got {orientation!r}"
        )
    check_plane(gt_planes, func, "gt_planes")
    names = ("pred_points", "gt_points", "valid", "gt_planes")
    xp = namespace(func, pred_points, gt_points, valid, gt_planes.normal, names=names)
    _check_planes_values(gt_planes, func)
    pred = as_float(pred_points, func, "pred_points", xp=xp)
    gt = as_float(gt_points, func, "gt_points", xp=xp, like=pred)
    check_shape(pred, func, "pred_points", spec="(..., H, W, 3)", trailing=(None, None, 3))
    if tuple(gt.shape) != tuple(pred.shape):
        raise ShapeError(
            f"{func}: `gt_points` must have the shape of `pred_points` {tuple(pred.shape)}; got "
            f"{tuple(gt.shape)}"
        )
    h, w = int(pred.shape[-3]), int(pred.shape[-2])
    flat_pred = pred.reshape(*pred.shape[:-3], h * w, 3)
    flat_gt = gt.reshape(*gt.shape[:-3], h * w, 3)
    weights = None
    mask = None
    if valid is not None:
        mask = as_float(valid, func, "valid", xp=xp, like=pred)
        if tuple(mask.shape[-2:]) != (h, w):
            raise ShapeError(
                f"{func}: `valid` must have shape (..., {h}, {w}); got {tuple(mask.shape)}"
            )
        weights = mask.reshape(*mask.shape[:-2], h * w)
    sim = _align(flat_gt, flat_pred, weights, func=func)
    batched = Similarity(
        sim.scale[..., None], sim.rotation[..., None, :, :], sim.translation[..., None, :]
    )
    try:
        planes = batched.apply_to_plane(gt_planes)
    except DegenerateInputError:
        raise DegenerateInputError(
            f"{func}: `gt_planes` has a zero normal, or offsets too large to move (the moved "
            "planes are not finite)"
        ) from None
    if orientation == "camera":
        centre = zeros((3,), like=pred)
        if camera_center is not None:
            centre = as_float(camera_center, func, "camera_center", xp=xp, like=pred)
            check_shape(centre, func, "camera_center", spec="(..., 3)", trailing=(3,))
            _check_centre_batch(tuple(centre.shape[:-1]), tuple(pred.shape[:-3]), func)
            centre = centre[..., None, :]
        n_values = int(np.prod(flat_pred.shape))
        extent = float(xp.abs(flat_pred).max()) if n_values else 0.0
        planes = planes.oriented_toward(centre, atol=1e-9 * extent)
    sdf = sdf_map(
        pred[..., None, :, :, :], planes, valid=None if mask is None else mask[..., None, :, :] > 0
    )
    return SDFTargets(sdf, planes, sim)
