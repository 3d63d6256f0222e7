r"""Hungarian matching and the confidence-aware signed-distance loss of ArchSym.

For prediction i (signed distances :math:`\hat s_{ik}`, confidences :math:`c_{ik} \ge 1`) and
ground-truth plane j (target signed distances :math:`s_{jk}`) over the valid pixels k of an
image, the pair cost is

.. math:: L_{ij} = \frac{1}{K} \sum_k \bigl( c_{ik}\, |\hat s_{ik} - s_{jk}| - \alpha \log c_{ik}
   \bigr),

the paper's sum divided by the pixel count K (the same for every pair, so the assignment does
not change, and the loss does not depend on the resolution). :class:`SymmetryMatcher` solves
the assignment per image; :class:`SymmetryCriterion` averages :math:`L_{ij}` over the matched
pairs and adds binary cross-entropy on the logits (matched queries positive). Because
:math:`c \ge 1`, the log term is not positive and the loss can be negative.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from typing import TypedDict

import torch
from torch import Tensor, nn

from .._internal.checks import check_bool, check_instance, values_finite
from ..errors import NonFiniteInputError, ShapeError
from ._checks import (
    check_positive_values,
    check_target_maps,
    check_tensor,
    head_outputs,
    optional_count,
    optional_seed,
    symmetry_targets,
    weight,
)
from ._matching import assign, attached_zero, finite_cost, matched, matched_bce, num_matched

__all__ = ["SymmetryCriterion", "SymmetryMatcher", "SymmetryTarget"]


class SymmetryTarget(TypedDict):
    """Ground truth of one image for :class:`SymmetryMatcher` / :class:`SymmetryCriterion`.

    Keys: ``"sdf"``, the target signed-distance maps of the image's N planes on the predicted
    point map, ``[N, H, W]`` (N may be 0); ``"valid"``, the pixels where the target is defined,
    ``[H, W]`` bool.
    """

    sdf: Tensor
    valid: Tensor


def _check(
    outputs: Mapping[str, Tensor], targets: Sequence[SymmetryTarget], func: str
) -> tuple[Tensor, Tensor, Tensor, list[tuple[Tensor, Tensor]]]:
    """The checked ``sdf``, ``conf``, ``logits`` and per-image ``(sdf, valid)`` targets."""
    sdf, conf, logits = head_outputs(outputs, func)
    b, _, h, w = (int(v) for v in sdf.shape)
    pairs = symmetry_targets(targets, b, h, w=w, func=func)
    # log(c) and c·|ŝ - s| need c > 0 (the head's 1 + exp(·) is >= 1); NaN fails this too
    check_positive_values(conf, func, "outputs['conf']", why="the loss takes its log")
    return sdf, conf, logits, pairs


def _seeded(seed: int | None) -> torch.Generator | None:
    """A CPU generator seeded with ``seed`` (None: use torch's global generator)."""
    return None if seed is None else torch.Generator().manual_seed(seed)


def _pixels(valid: Tensor, num: int | None, generator: torch.Generator | None) -> Tensor:
    """Flat indices of valid pixels, or ``num`` of them drawn without replacement."""
    idx = torch.nonzero(valid.reshape(-1), as_tuple=False)[:, 0]
    if num is not None and idx.numel() > num:
        perm = torch.randperm(idx.numel(), generator=generator, device="cpu")[:num]
        idx = idx[perm.to(idx.device)]
    return idx


class SymmetryMatcher(nn.Module):
    r"""One-to-one matching of predicted instances and GT planes per image (Hungarian).

    Per image, one set of pixels (all valid pixels, or ``num_points`` of them drawn at random) is
    shared by every prediction and target. The cost of prediction i and plane j is
    ``cost_sdf·(mean_k c_ik·|ŝ_ik − s_jk| − alpha·mean_k log c_ik) − cost_class·σ(logit_i)``
    (the paper's :math:`L_{ij}` when ``cost_class = 0``), computed in float32 without gradient
    and solved with :func:`scipy.optimize.linear_sum_assignment` on the host.

    Parameters
    ----------
    alpha : float
        Weight of the confidence regulariser.
    cost_sdf, cost_class : float
        Weights of the signed-distance and classification costs.
    num_points : int, optional
        Pixels sampled per image (None: all valid pixels, deterministic).
    seed : int, optional
        Seed of the pixel sampler (None: torch's global generator).
    sign_invariant : bool
        Score each pair against the better of ``s_j`` and ``-s_j`` (a plane and its flip are
        the same plane), for targets whose sign the image does not determine
        (``sdf_targets(..., orientation="as_given")``). Default False: targets oriented by
        :func:`symplane.sdf_targets`' camera rule carry a sign the image determines.

    Shapes
    ------
    - ``outputs["sdf"]``, ``outputs["conf"]``: ``[B, M, H, W]``; ``outputs["logits"]``:
      ``[B, M]``
    - ``targets[b]["sdf"]``: ``[N_b, H, W]``; ``targets[b]["valid"]``: ``[H, W]``
    - returns B pairs ``(pred_idx, tgt_idx)`` of int64, each ``[min(M, N_b)]``

    Examples
    --------
    >>> import torch
    >>> from symplane.torch import SymmetryMatcher
    >>> g = torch.stack([torch.full((4, 4), 1.0), torch.full((4, 4), -1.0)])
    >>> outputs = {"sdf": -g[None], "conf": torch.ones(1, 2, 4, 4), "logits": torch.zeros(1, 2)}
    >>> SymmetryMatcher(num_points=None)(outputs, [{"sdf": g, "valid": torch.ones(4, 4) > 0}])
    [(tensor([0, 1]), tensor([1, 0]))]
    """

    def __init__(
        self,
        alpha: float = 0.2,
        cost_sdf: float = 1.0,
        cost_class: float = 0.0,
        num_points: int | None = 112 * 112,  # Mask2Former's points per image
        seed: int | None = None,
        sign_invariant: bool = False,
    ) -> None:
        super().__init__()
        owner = "SymmetryMatcher"
        self.sign_invariant = check_bool(sign_invariant, owner, "sign_invariant")
        self.alpha = weight(alpha, owner, "alpha")
        self.cost_sdf = weight(cost_sdf, owner, "cost_sdf")
        self.cost_class = weight(cost_class, owner, "cost_class")
        self.num_points = optional_count(num_points, owner, "num_points")
        self._gen = _seeded(optional_seed(seed, owner))
        self._warned = False  # the "more planes than queries" warning is given once

    @torch.no_grad()
    def cost_matrix(
        self, sdf: Tensor, conf: Tensor, logits: Tensor, target_sdf: Tensor, valid: Tensor
    ) -> Tensor:
        """The ``[M, N]`` matching cost of one image.

        Parameters
        ----------
        sdf, conf : Tensor
            Predictions of one image.
        logits : Tensor
            Its logits.
        target_sdf : Tensor
            Its target maps.
        valid : Tensor
            Its valid pixels.

        Returns
        -------
        Tensor
            Float32 costs (finite).

        Shapes
        ------
        - ``sdf``, ``conf``: ``[M, H, W]``; ``logits``: ``[M]``; ``target_sdf``: ``[N, H, W]``;
          ``valid``: ``[H, W]``; return ``[M, N]``
        """
        func = "SymmetryMatcher.cost_matrix"
        spec = "[M, H, W]"
        sdf = check_tensor(sdf, func, "sdf", floating=True, ndim=3, spec=spec)
        conf = check_tensor(conf, func, "conf", floating=True, ndim=3, spec=spec)
        logits = check_tensor(logits, func, "logits", floating=True, ndim=1, spec="[M]")
        target_sdf = check_tensor(target_sdf, func, "target_sdf", floating=False)
        valid = check_tensor(valid, func, "valid", floating=False)
        m, h, w = (int(v) for v in sdf.shape)
        if tuple(conf.shape) != (m, h, w) or tuple(logits.shape) != (m,):
            raise ShapeError(
                f"{func}: `sdf`, `conf` and `logits` must have shapes [M, H, W], [M, H, W] and "
                f"[M]; got {tuple(sdf.shape)}, {tuple(conf.shape)} and {tuple(logits.shape)}"
            )
        check_target_maps(target_sdf, valid, h, w=w, func=func, names=("target_sdf", "valid"))
        check_positive_values(conf, func, "conf", why="the cost takes its log")
        return self._cost(sdf, conf, logits, target_sdf=target_sdf, valid=valid)

    def _cost(
        self, sdf: Tensor, conf: Tensor, logits: Tensor, target_sdf: Tensor, valid: Tensor
    ) -> Tensor:
        """:meth:`cost_matrix` on checked inputs."""
        idx = _pixels(valid, self.num_points, self._gen)
        m, n = int(sdf.shape[0]), int(target_sdf.shape[0])
        if idx.numel() == 0 or m == 0 or n == 0:
            return sdf.new_zeros((m, n), dtype=torch.float32)
        s = sdf.reshape(m, -1)[:, idx].float()
        c = conf.reshape(m, -1)[:, idx].float()
        g = target_sdf.reshape(n, -1)[:, idx].float()
        data = torch.stack([(c * (s - g[j]).abs()).mean(dim=1) for j in range(n)], dim=1)
        if self.sign_invariant:
            flip = torch.stack([(c * (s + g[j]).abs()).mean(dim=1) for j in range(n)], dim=1)
            data = torch.minimum(data, flip)
        reg = -self.alpha * torch.log(c).mean(dim=1)
        cost = self.cost_sdf * (data + reg[:, None])
        if self.cost_class:
            cost = cost - self.cost_class * torch.sigmoid(logits.float())[:, None]
        return finite_cost(cost)

    @torch.no_grad()
    def forward(
        self, outputs: Mapping[str, Tensor], targets: Sequence[SymmetryTarget]
    ) -> list[tuple[Tensor, Tensor]]:
        """Match every image; an image without GT planes or valid pixels gets empty indices.

        Parameters
        ----------
        outputs : mapping
            Head outputs (``"sdf"``, ``"conf"``, ``"logits"``).
        targets : sequence of SymmetryTarget
            One per image.

        Returns
        -------
        list of (Tensor, Tensor)
            Matched prediction and target indices per image (int64, on the CPU).

        Shapes
        ------
        - see the class docstring

        Raises
        ------
        ArgumentTypeError
            If ``outputs`` or a target is not a mapping, ``targets`` not a list or tuple, an
            entry not a real torch tensor, or an output not floating-point.
        MissingKeyError
            If an output or a target lacks a key.
        ShapeError
            On inconsistent shapes, or a number of targets other than B.
        InvalidArgumentError
            If ``outputs["conf"]`` is not positive everywhere (NaN included).
        """
        sdf, conf, logits, pairs = _check(outputs, targets, "SymmetryMatcher")
        m = int(sdf.shape[1])
        out: list[tuple[Tensor, Tensor]] = []
        for i, (target_sdf, valid) in enumerate(pairs):
            n = int(target_sdf.shape[0])
            if n == 0 or not bool(valid.any()):
                out.append(assign(None))
                continue
            if n > m and not self._warned:
                warnings.warn(
                    f"SymmetryMatcher: an image has {n} target planes but only {m} queries; "
                    f"only {m} are matched",
                    stacklevel=2,
                )
                self._warned = True
            out.append(
                assign(self._cost(sdf[i], conf[i], logits[i], target_sdf=target_sdf, valid=valid))
            )
        return out


class SymmetryCriterion(nn.Module):
    r"""ArchSym's training loss: matched confidence-aware L1 on signed distances plus BCE.

    ``loss_sdf`` is the mean over matched pairs (all images of the batch) of
    :math:`L_{ij} = \mathrm{mean}_k [c_{ik}|\hat s_{ik} - s_{jk}| - \alpha \log c_{ik}]` over the
    image's valid pixels (or ``loss_points`` of them); ``loss_cls`` is the binary cross-entropy
    of every query's logit against "matched" (weight 1 for positives, ``neg_weight`` for
    negatives, mean over B·M). ``loss = weight_sdf·loss_sdf + weight_cls·loss_cls``. A batch
    without any GT plane gives ``loss_sdf = 0`` (still attached to the graph) and a
    classification loss pushing every logit down. ``l1_sdf`` (mean ``|ŝ − s|`` of matched pairs,
    without confidence) is returned for monitoring; it is not part of ``loss``.

    Parameters
    ----------
    matcher : SymmetryMatcher, optional
        The matcher (default ``SymmetryMatcher(alpha=alpha)``).
    alpha : float
        Weight of the confidence regulariser.
    weight_sdf, weight_cls : float
        Loss weights.
    neg_weight : float
        BCE weight of unmatched queries.
    loss_points : int, optional
        Pixels sampled per image for the loss (None: all valid pixels).
    seed : int, optional
        Seed of the loss pixel sampler.

    Shapes
    ------
    - inputs as :class:`SymmetryMatcher`; every returned value is a scalar tensor

    Examples
    --------
    >>> import torch
    >>> from symplane.torch import SymmetryCriterion, SymmetryMatcher
    >>> crit = SymmetryCriterion(SymmetryMatcher(num_points=None))
    >>> outputs = {"sdf": torch.zeros(1, 2, 4, 4), "conf": torch.ones(1, 2, 4, 4),
    ...            "logits": torch.zeros(1, 2)}
    >>> target = {"sdf": torch.ones(1, 4, 4), "valid": torch.ones(4, 4, dtype=torch.bool)}
    >>> losses = crit(outputs, [target])
    >>> round(float(losses["loss_sdf"]), 4), int(losses["num_matched"])
    (1.0, 1)
    >>> round(float(crit(outputs, [{"sdf": torch.zeros(0, 4, 4),
    ...                             "valid": target["valid"]}])["loss_sdf"]), 4)
    0.0
    """

    def __init__(
        self,
        matcher: SymmetryMatcher | None = None,
        alpha: float = 0.2,
        weight_sdf: float = 1.0,
        weight_cls: float = 1.0,
        neg_weight: float = 1.0,
        loss_points: int | None = None,
        seed: int | None = None,
    ) -> None:
        super().__init__()
        owner = "SymmetryCriterion"
        self.alpha = weight(alpha, owner, "alpha")
        self.weight_sdf = weight(weight_sdf, owner, "weight_sdf")
        self.weight_cls = weight(weight_cls, owner, "weight_cls")
        self.neg_weight = weight(neg_weight, owner, "neg_weight")
        self.loss_points = optional_count(loss_points, owner, "loss_points")
        self._gen = _seeded(optional_seed(seed, owner))
        if matcher is None:
            matcher = SymmetryMatcher(alpha=self.alpha)
        self.matcher = check_instance(matcher, SymmetryMatcher, owner, name="matcher")

    def forward(
        self, outputs: Mapping[str, Tensor], targets: Sequence[SymmetryTarget]
    ) -> dict[str, Tensor]:
        """Match with ``self.matcher``, then compute the losses.

        Parameters
        ----------
        outputs, targets
            As in :meth:`SymmetryMatcher.forward`.

        Returns
        -------
        dict of str to Tensor
            ``"loss"``, ``"loss_sdf"``, ``"loss_cls"``, ``"l1_sdf"``, ``"num_matched"``.

        Shapes
        ------
        - see the class docstring
        """
        sdf, conf, logits, pairs = _check(outputs, targets, "SymmetryCriterion")
        indices = self.matcher(outputs, targets)
        total = attached_zero(sdf, conf)
        l1 = total.detach().clone()
        for i, src, tgt in matched(indices, sdf.device):
            target_sdf, valid = pairs[i]
            idx = _pixels(valid.to(sdf.device), self.loss_points, self._gen)
            s = sdf[i, src].reshape(src.numel(), -1)[:, idx]
            c = conf[i, src].reshape(src.numel(), -1)[:, idx]
            g = target_sdf.to(sdf.device, sdf.dtype)[tgt]
            g = g.reshape(tgt.numel(), -1)[:, idx]
            if self.matcher.sign_invariant:
                with torch.no_grad():
                    keep = (c * (s - g).abs()).mean(dim=1) <= (c * (s + g).abs()).mean(dim=1)
                g = torch.where(keep[:, None], g, -g)
            err = (s - g).abs()
            total = total + (c * err - self.alpha * torch.log(c)).mean(dim=1).sum()
            l1 = l1 + err.detach().mean(dim=1).sum()
        count = num_matched(indices)
        denom = max(count, 1)
        loss_sdf = total / denom
        loss_cls = matched_bce(logits, indices, self.neg_weight)
        loss = self.weight_sdf * loss_sdf + self.weight_cls * loss_cls
        if not values_finite(loss):  # finite (checked) inputs: the sums overflowed
            raise NonFiniteInputError(
                f"SymmetryCriterion: the loss overflows {loss.dtype}; `outputs.sdf`, "
                "`outputs.conf` or the targets' `sdf` hold values too large"
            )
        return {
            "loss": loss,
            "loss_sdf": loss_sdf,
            "loss_cls": loss_cls,
            "l1_sdf": l1 / denom,
            "num_matched": torch.tensor(count),
        }
