r"""The paper's *Direct* baseline: regress a normal and a point on the plane per query.

:class:`DirectPlaneHead` shares :class:`~symplane.torch.SymmetryHead`'s query decoder over the
backbone's final-layer tokens, and maps each refined query to a unit normal
:math:`\hat n`, a point :math:`\hat p` on the plane (so :math:`\hat d = -\hat n \cdot \hat p`)
and a logit. :class:`DirectMatcher` and :class:`DirectCriterion` match and supervise it against
GT planes :math:`(n, d)` in the same (predicted point-map) frame with

.. math:: C_{ij} = w_n \bigl(1 - |\hat n_i \cdot n_j|\bigr) + w_p\, |n_j \cdot \hat p_i + d_j|

(sign-invariant orientation and the distance of the predicted point to the GT plane), plus
binary cross-entropy on the logits.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import torch
from torch import Tensor, nn

from .._internal.checks import check_bool, check_finite, check_instance, check_int, check_real
from ..errors import NonFiniteInputError, ShapeError
from ..plane import Plane
from ..plane._sets import check_duplicate_tol
from ._checks import (
    check_logits_shape,
    check_mapping,
    check_query_decoder,
    check_sequence,
    check_tensor,
    check_torch_planes,
    image_hw,
    memory_layer,
    weight,
)
from ._layers import MemoryQueries, check_token_shape, mlp, vggt_memory
from ._matching import assign, attached_zero, matched, matched_bce, num_matched
from .extract import DEFAULT_LOGIT_THRESHOLD, duplicate_survivors

__all__ = ["DirectCriterion", "DirectMatcher", "DirectPlaneHead", "extract_direct_planes"]


class DirectPlaneHead(nn.Module):
    """Direct plane regression: per query a unit normal, a point on the plane and a logit.

    Parameters
    ----------
    dim_in : int
        Token width of the backbone (2048 for VGGT).
    num_queries : int
        Number of queries M.
    embed_dim, decoder_layers, num_heads, ffn_dim, dropout
        Query decoder configuration (as :class:`~symplane.torch.SymmetryHead`).
    memory_layer_idx : int
        Token layer used as memory.
    memory_include_special_tokens : bool
        Also attend to camera/register tokens.
    memory_dim : int, optional
        Width of tokens given to :meth:`forward_memory` (default ``dim_in``).
    patch_size : int
        Backbone patch size.
    mlp_hidden : int
        Hidden width of the normal, point and logit MLPs.

    Shapes
    ------
    - ``"normal"``, ``"point"``: ``[B, M, 3]``; ``"offset"``, ``"logits"``: ``[B, M]``;
      ``"queries"``: ``[B, M, E]``

    Examples
    --------
    >>> import torch
    >>> from symplane.torch import DirectPlaneHead
    >>> head = DirectPlaneHead(dim_in=16, num_queries=3, embed_dim=8, decoder_layers=1,
    ...                        num_heads=2, ffn_dim=16, mlp_hidden=8)
    >>> tokens = [torch.randn(1, 1, 5 + 4, 16) for _ in range(24)]
    >>> out = head(tokens, torch.zeros(1, 1, 3, 28, 28), 5)
    >>> tuple(out["normal"].shape), bool(torch.allclose(out["normal"].norm(dim=-1), torch.ones(1)))
    ((1, 3, 3), True)
    """

    def __init__(
        self,
        dim_in: int = 2048,
        num_queries: int = 8,
        embed_dim: int = 256,
        decoder_layers: int = 3,
        num_heads: int = 8,
        ffn_dim: int = 2048,
        dropout: float = 0.0,
        memory_layer_idx: int = -1,
        memory_include_special_tokens: bool = False,
        memory_dim: int | None = None,
        patch_size: int = 14,
        mlp_hidden: int = 256,
    ) -> None:
        super().__init__()
        owner = "DirectPlaneHead"
        self.dim_in = check_int(dim_in, owner, "dim_in", low=1)
        num_queries = check_int(num_queries, owner, "num_queries", low=1)
        self.embed_dim = embed_dim = check_int(embed_dim, owner, "embed_dim", low=1)
        decoder = check_query_decoder(
            owner,
            memory_dim=self.dim_in if memory_dim is None else memory_dim,
            embed_dim=embed_dim,
            decoder_layers=decoder_layers,
            num_heads=num_heads,
            ffn_dim=ffn_dim,
            dropout=dropout,
        )
        self.patch_size = check_int(patch_size, owner, "patch_size", low=1)
        mlp_hidden = check_int(mlp_hidden, owner, "mlp_hidden", low=1)
        self.memory_layer_idx = check_int(memory_layer_idx, owner, "memory_layer_idx")
        self.memory_include_special_tokens = check_bool(
            memory_include_special_tokens, owner, "memory_include_special_tokens"
        )
        self.queries = MemoryQueries(num_queries=num_queries, embed_dim=embed_dim, **decoder)
        self.normal_head = mlp(embed_dim, mlp_hidden, 3)
        self.point_head = mlp(embed_dim, mlp_hidden, 3)
        self.cls = mlp(embed_dim, mlp_hidden, 1)

    def forward(
        self,
        aggregated_tokens_list: Sequence[Tensor],
        images: Tensor | None = None,
        patch_start_idx: int = 5,
        *,
        image_size: tuple[int, int] | None = None,
    ) -> dict[str, Tensor]:
        """Run on a VGGT-layout token list (called like VGGT's point head).

        Parameters
        ----------
        aggregated_tokens_list, images, patch_start_idx, image_size
            As in :meth:`~symplane.torch.SymmetryHead.forward`; only the
            tensor at ``memory_layer_idx`` is read.

        Returns
        -------
        dict of str to Tensor
            ``"normal"``, ``"point"``, ``"offset"``, ``"logits"``, ``"queries"``.

        Shapes
        ------
        - ``aggregated_tokens_list[memory_layer_idx]``: ``[B, S, patch_start_idx + (H/p)(W/p),
          memory_dim]``; the outputs as in the class docstring

        Raises
        ------
        ShapeError
            On a wrong image size or token shape.
        InvalidArgumentError
            If both or neither of ``images`` and ``image_size`` are given.
        """
        func = "DirectPlaneHead.forward"
        h, w = image_hw(images, image_size, self.patch_size, func=func)
        ph, pw = h // self.patch_size, w // self.patch_size
        start = check_int(patch_start_idx, func, "patch_start_idx", low=0)
        mi = self.memory_layer_idx
        t = _memory_tokens(aggregated_tokens_list, mi, func)
        check_token_shape(
            t, start, ph, pw=pw, dim=self.queries.memory_dim, func=func, where=f"[{mi}]"
        )
        memory, pos = vggt_memory(
            t,
            start,
            ph,
            pw=pw,
            include_special=self.memory_include_special_tokens,
            embed_dim=self.embed_dim,
        )
        return self._run(memory, pos, func, source="aggregated_tokens_list")

    def forward_memory(self, memory: Tensor, memory_pos: Tensor | None = None) -> dict[str, Tensor]:
        """Run on memory tokens of any backbone.

        Parameters
        ----------
        memory : Tensor
            Memory tokens.
        memory_pos : Tensor, optional
            Positions added to the keys.

        Returns
        -------
        dict of str to Tensor
            As :meth:`forward`.

        Shapes
        ------
        - ``memory``: ``[B, N, memory_dim]``; ``memory_pos``: ``[B or 1, N, E]``
        """
        func = "DirectPlaneHead.forward_memory"
        memory = check_tensor(memory, func, "memory", floating=True, ndim=3, spec="[B, N, C]")
        if memory_pos is not None:
            memory_pos = check_tensor(
                memory_pos, func, "memory_pos", floating=True, ndim=3, spec="[B or 1, N, E]"
            )
        self.queries.check_memory(memory, memory_pos, func)
        return self._run(memory, memory_pos, func, source="memory")

    def _run(
        self, memory: Tensor, memory_pos: Tensor | None, func: str, source: str
    ) -> dict[str, Tensor]:
        """The head on checked memory tokens (from the argument ``source``).

        Non-finite outputs raise :class:`NonFiniteInputError` (see :func:`_check_outputs`).
        """
        q = self.queries(memory, memory_pos)
        raw = self.normal_head(q)
        # the floor only keeps a zero raw normal finite; trained heads are far above it
        normal = raw / raw.norm(dim=-1, keepdim=True).clamp_min(1e-6)
        point = self.point_head(q)
        offset = -(normal * point).sum(dim=-1)
        logits = self.cls(q)[..., 0]
        # the positions are the caller's only in forward_memory (forward computes them)
        pos = memory_pos if source == "memory" else None
        _check_outputs(
            (normal, point, logits), func, (source, memory), positions=("memory_pos", pos)
        )
        return {"normal": normal, "point": point, "offset": offset, "logits": logits, "queries": q}


def _check_outputs(
    outputs: tuple[Tensor, ...],
    func: str,
    tokens: tuple[str, Tensor],
    positions: tuple[str, Tensor | None],
) -> None:
    """Raise :class:`NonFiniteInputError` naming an input if an output is NaN or infinite.

    ``tokens`` and ``positions`` are ``(argument name, tensor)`` pairs. One pass over the
    (small) outputs; the inputs are scanned only on failure. Finite tokens can still overflow
    (the layer norm squares them), which the message then says.
    """
    try:
        check_finite(torch.cat([o.detach().reshape(-1) for o in outputs]), func, "outputs")
    except NonFiniteInputError:
        name, x = tokens
        check_finite(x, func, name)
        if positions[1] is not None:
            check_finite(positions[1], func, positions[0])
        raise NonFiniteInputError(
            f"{func}: the outputs overflowed; the values of `{name}` (up to "
            f"{float(x.detach().abs().max()):.3g} in magnitude) are too large for {x.dtype}"
        ) from None


def _memory_tokens(tokens: Any, layer: int, func: str) -> Tensor:
    """The token tensor of layer ``layer`` of ``aggregated_tokens_list``, checked."""
    name = "aggregated_tokens_list"
    check_sequence(tokens, func, name, what="of tensors, one per layer")
    return check_tensor(memory_layer(tokens, layer, func), func, f"{name}[{layer}]", floating=True)


def _check_io(
    outputs: Mapping[str, Tensor], targets: Sequence[Plane[Tensor]], func: str
) -> tuple[Tensor, Tensor, Tensor, list[Plane[Tensor]]]:
    """The checked ``normal [B, M, 3]``, ``point [B, M, 3]``, ``logits [B, M]`` and planes."""
    out = check_mapping(outputs, func, "outputs", keys=("normal", "point", "logits"))
    spec = "[B, M, 3]"
    normal = check_tensor(out["normal"], func, "outputs['normal']", floating=True)
    point = check_tensor(out["point"], func, "outputs['point']", floating=True)
    logits = check_tensor(out["logits"], func, "outputs['logits']", floating=True)
    if normal.ndim != 3 or normal.shape[-1] != 3 or tuple(point.shape) != tuple(normal.shape):
        raise ShapeError(
            f"{func}: outputs['normal'] and outputs['point'] must have shape {spec}; got "
            f"{tuple(normal.shape)} and {tuple(point.shape)}"
        )
    b, m = int(normal.shape[0]), int(normal.shape[1])
    check_logits_shape(logits, b, m, func=func)
    planes = [
        check_torch_planes(t, func, f"targets[{i}]")
        for i, t in enumerate(check_sequence(targets, func, "targets", length=b))
    ]
    return normal, point, logits, planes


def _pair_cost(
    normal: Tensor, point: Tensor, gt_n: Tensor, gt_d: Tensor, w_n: float, w_p: float
) -> Tensor:
    ang = 1.0 - (normal @ gt_n.T).abs()  # [M, N]
    dist = (point @ gt_n.T + gt_d[None]).abs()
    return w_n * ang + w_p * dist


class DirectMatcher(nn.Module):
    """Hungarian matching for :class:`DirectPlaneHead` on the module docstring's cost.

    Parameters
    ----------
    cost_normal, cost_point, cost_class : float
        Weights of the orientation, point-to-plane and classification costs.

    Shapes
    ------
    - ``outputs["normal"]``, ``outputs["point"]``: ``[B, M, 3]``; ``targets[b]``: Plane ``(N_b,)``
    - returns B pairs ``(pred_idx, tgt_idx)``, int64 ``[min(M, N_b)]``

    Examples
    --------
    >>> import torch
    >>> from symplane import Plane
    >>> from symplane.torch import DirectMatcher
    >>> out = {"normal": torch.eye(3)[None, :2], "point": torch.zeros(1, 2, 3),
    ...        "logits": torch.zeros(1, 2)}
    >>> DirectMatcher()(out, [Plane(torch.tensor([[0.0, -1.0, 0.0]]), torch.zeros(1))])
    [(tensor([1]), tensor([0]))]
    """

    def __init__(
        self, cost_normal: float = 1.0, cost_point: float = 1.0, cost_class: float = 0.0
    ) -> None:
        super().__init__()
        owner = "DirectMatcher"
        self.cost_normal = weight(cost_normal, owner, "cost_normal")
        self.cost_point = weight(cost_point, owner, "cost_point")
        self.cost_class = weight(cost_class, owner, "cost_class")

    @torch.no_grad()
    def forward(
        self, outputs: Mapping[str, Tensor], targets: Sequence[Plane[Tensor]]
    ) -> list[tuple[Tensor, Tensor]]:
        """Match every image.

        Parameters
        ----------
        outputs : mapping
            :class:`DirectPlaneHead` outputs.
        targets : sequence of Plane
            GT planes per image, in the predicted frame.

        Returns
        -------
        list of (Tensor, Tensor)
            Matched indices per image.

        Shapes
        ------
        - see the class docstring

        Raises
        ------
        ArgumentTypeError
            If ``outputs`` is not a mapping, an output not a floating-point torch tensor,
            ``targets`` not a list or tuple, or a target not a real, tensor-backed Plane.
        MissingKeyError
            If an output lacks a key.
        ShapeError
            On inconsistent shapes, or a number of targets other than B.
        """
        normal, point, logits, planes = _check_io(outputs, targets, "DirectMatcher")
        return [
            assign(self._cost(normal[i], point[i], logits[i], t=t)) for i, t in enumerate(planes)
        ]

    def _cost(
        self, normal: Tensor, point: Tensor, logits: Tensor, t: Plane[Tensor]
    ) -> Tensor | None:
        """The ``[M, N]`` cost of one image (None without GT planes)."""
        if t.shape[0] == 0:
            return None
        n = normal.float()
        gt_n = t.normal.to(n.device, torch.float32)
        gt_d = t.offset.to(n.device, torch.float32)
        cost = _pair_cost(
            n, point.float(), gt_n, gt_d=gt_d, w_n=self.cost_normal, w_p=self.cost_point
        )
        if self.cost_class:
            cost = cost - self.cost_class * torch.sigmoid(logits.float())[:, None]
        return cost


class DirectCriterion(nn.Module):
    r"""Loss of :class:`DirectPlaneHead`: matched normal and point-to-plane terms plus BCE.

    Per matched pair, ``loss_normal = min(|n̂ − n|₁, |n̂ + n|₁)`` (sign-invariant) and
    ``loss_point = |n·p̂ + d|``, each averaged over matched pairs; ``loss_cls`` is BCE on every
    logit against "matched". ``loss = weight_normal·loss_normal + weight_point·loss_point +
    weight_cls·loss_cls``.

    Parameters
    ----------
    matcher : DirectMatcher, optional
        The matcher (default ``DirectMatcher()``).
    weight_normal, weight_point, weight_cls : float
        Loss weights.
    neg_weight : float
        BCE weight of unmatched queries.

    Shapes
    ------
    - ``outputs``, ``targets``: as :class:`DirectMatcher`'s; each returned value is a scalar

    Examples
    --------
    >>> import torch
    >>> from symplane import Plane
    >>> from symplane.torch import DirectCriterion
    >>> gt = Plane(torch.tensor([[-1.0, 0.0, 0.0]]), torch.tensor([0.5]))
    >>> out = {"normal": torch.eye(3)[None, :1], "point": torch.zeros(1, 1, 3),
    ...        "logits": torch.zeros(1, 1)}
    >>> losses = DirectCriterion()(out, [gt])
    >>> float(losses["loss_normal"]), float(losses["loss_point"])
    (0.0, 0.5)
    """

    def __init__(
        self,
        matcher: DirectMatcher | None = None,
        weight_normal: float = 1.0,
        weight_point: float = 1.0,
        weight_cls: float = 1.0,
        neg_weight: float = 1.0,
    ) -> None:
        super().__init__()
        owner = "DirectCriterion"
        matcher = DirectMatcher() if matcher is None else matcher
        self.matcher = check_instance(matcher, DirectMatcher, owner, name="matcher")
        self.weight_normal = weight(weight_normal, owner, "weight_normal")
        self.weight_point = weight(weight_point, owner, "weight_point")
        self.weight_cls = weight(weight_cls, owner, "weight_cls")
        self.neg_weight = weight(neg_weight, owner, "neg_weight")

    def forward(
        self, outputs: Mapping[str, Tensor], targets: Sequence[Plane[Tensor]]
    ) -> dict[str, Tensor]:
        """Match with ``self.matcher``, then compute the losses.

        Parameters
        ----------
        outputs, targets
            As in :meth:`DirectMatcher.forward` (an image may have no GT plane).

        Returns
        -------
        dict of str to Tensor
            ``"loss"``, ``"loss_normal"``, ``"loss_point"``, ``"loss_cls"``, ``"num_matched"``.

        Shapes
        ------
        - see the class docstring
        """
        normal, point, logits, planes = _check_io(outputs, targets, "DirectCriterion")
        indices = self.matcher(outputs, targets)
        l_n = l_p = attached_zero(normal, point)
        for i, src, tgt in matched(indices, normal.device):
            gt_n = planes[i].normal.to(normal.device, normal.dtype)[tgt]
            gt_d = planes[i].offset.to(normal.device, normal.dtype)[tgt]
            n = normal[i, src]
            diff = torch.minimum((n - gt_n).abs().sum(-1), (n + gt_n).abs().sum(-1))
            l_n = l_n + diff.sum()
            l_p = l_p + ((point[i, src] * gt_n).sum(-1) + gt_d).abs().sum()
        count = num_matched(indices)
        denom = max(count, 1)
        loss_cls = matched_bce(logits, indices, self.neg_weight)
        loss_normal, loss_point = l_n / denom, l_p / denom
        loss = (
            self.weight_normal * loss_normal
            + self.weight_point * loss_point
            + self.weight_cls * loss_cls
        )
        return {
            "loss": loss,
            "loss_normal": loss_normal,
            "loss_point": loss_point,
            "loss_cls": loss_cls,
            "num_matched": torch.tensor(count),
        }


def extract_direct_planes(
    outputs: Mapping[str, Tensor],
    *,
    logit_threshold: float = DEFAULT_LOGIT_THRESHOLD,
    duplicate_tol: tuple[float, float] | None = None,
) -> list[Plane[Tensor]]:
    """The planes of the queries with ``logit > logit_threshold``, per image.

    Parameters
    ----------
    outputs : mapping
        :class:`DirectPlaneHead` outputs.
    logit_threshold : float
        Query threshold on the raw logit (default :data:`DEFAULT_LOGIT_THRESHOLD`, as for
        :func:`extract_planes`).
    duplicate_tol : (float, float), optional
        ``(angle_deg, offset)``: suppress near-duplicate planes, keeping the one with the
        highest logit, exactly as :func:`extract_planes` does (None keeps every plane).

    Returns
    -------
    list of Plane
        Planes ``(K_b,)`` per image (empty ``(0,)`` when none passes).

    Shapes
    ------
    - ``outputs["normal"]``: ``[B, M, 3]``; ``outputs["offset"]``, ``outputs["logits"]``:
      ``[B, M]``

    Examples
    --------
    >>> import torch
    >>> from symplane.torch import extract_direct_planes
    >>> out = {"normal": torch.eye(3)[None, :2], "offset": torch.zeros(1, 2),
    ...        "logits": torch.tensor([[1.0, -1.0]])}
    >>> [p.shape for p in extract_direct_planes(out)]
    [(1,)]
    """
    func = "extract_direct_planes"
    out_map = check_mapping(outputs, func, "outputs", keys=("normal", "offset", "logits"))
    normal = check_tensor(out_map["normal"], func, "outputs['normal']", floating=True)
    offset = check_tensor(out_map["offset"], func, "outputs['offset']", floating=True)
    logits = check_tensor(out_map["logits"], func, "outputs['logits']", floating=True)
    # an infinite threshold is meaningful (keep every query / none); NaN is not
    check_real(logit_threshold, func, "logit_threshold", allow_inf=True)
    tol = check_duplicate_tol(duplicate_tol, func, positive=True)
    if normal.ndim != 3 or normal.shape[-1] != 3:
        raise ShapeError(
            f"{func}: outputs['normal'] must have shape [B, M, 3]; got {tuple(normal.shape)}"
        )
    for name, x in (("offset", offset), ("logits", logits)):
        if tuple(x.shape) != tuple(normal.shape[:2]):
            raise ShapeError(
                f"{func}: outputs[{name!r}] must have shape [B, M] = {list(normal.shape[:2])}; "
                f"got {tuple(x.shape)}"
            )
    out = []
    for i in range(int(normal.shape[0])):
        keep = logits[i] > logit_threshold
        plane: Plane[Tensor] = Plane(normal[i][keep], offset[i][keep])
        survivors = None if tol is None else duplicate_survivors(plane, logits[i][keep], tol)
        out.append(plane if survivors is None else plane[survivors])
    return out
