"""FiLM for :class:`~symplane.torch.SymmetryHead`: the modulation MLP and the modulated fusion.

Private module. Each instance query gives, per fusion block k, a pair ``(γ_k, β_k)`` that
modulates a per-pixel LayerNorm-ed map, ``(1 + γ_k)·LN(x) + β_k`` (adaLN). The functions here
build the MLP that produces the pairs, compute what the instances share per block, and form the
input of each fusion block for a chunk of instances folded into the batch, for each
``film_target`` (``"path"``, ``"skip"``, ``"lateral"``; see the head's docstring).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import torch
from torch import Tensor, nn

from ._layers import FusionBlock, channel_layer_norm

__all__ = ["FiLMTarget", "film_block_input", "film_mlp", "modulate", "shared_skips"]

#: Where FiLM acts in each fusion block (``"none"``: no FiLM; such a head never calls this module).
FiLMTarget = Literal["path", "skip", "lateral", "none"]


def film_mlp(
    embed_dim: int, hidden: int, features: int, init: Literal["zero", "small"]
) -> nn.Sequential:
    """Linear → GELU → Linear from a query ``[.., E]`` to 4 blocks × (γ, β) × F values.

    The last layer starts at zero (adaLN-Zero: every instance begins as the same DPT head) or,
    with ``init="small"``, at ``normal(std=1e-3)``: a small perturbation of that start, so that
    the instances differ from the first step.
    """
    # creation order decides which random numbers each layer draws: `last` first keeps seeded
    # initialisations the same across versions
    last = nn.Linear(hidden, 8 * features)
    seq = nn.Sequential(nn.Linear(embed_dim, hidden), nn.GELU(), last)
    if init == "zero":
        nn.init.zeros_(last.weight)
    else:
        nn.init.normal_(last.weight, std=1e-3)
    nn.init.zeros_(last.bias)
    return seq


def shared_skips(
    blocks: Sequence[FusionBlock], lat: Sequence[Tensor], target: FiLMTarget
) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """What the instances share, per fusion block (finest first), for ``target``.

    ``blocks`` are ``refinenet1..3``, ``lat`` the 4 laterals ``L_k``. ``"lateral"``: ``LN(L_k)``.
    ``"skip"``: ``LN(RCU1_k(L_k))``. ``"path"``: ``RCU1_k(L_k)`` unmodulated. The coarsest block,
    which has no skip, always gets ``LN(L_4)``.
    """
    if target == "lateral":
        n1, n2, n3 = (channel_layer_norm(x) for x in lat[:3])
    elif target == "skip":
        refined = (blk.refine_skip(x) for blk, x in zip(blocks, lat[:3], strict=True))
        n1, n2, n3 = (channel_layer_norm(r) for r in refined)
    else:
        n1, n2, n3 = (blk.refine_skip(x) for blk, x in zip(blocks, lat[:3], strict=True))
    return n1, n2, n3, channel_layer_norm(lat[3])


def modulate(film: Tensor, k: int, x: Tensor, add: Tensor | None = None) -> Tensor:
    """``(1 + γ_k)·x + β_k (+ add)`` for ``film [N, Mc, 4, 2, F]``, folded to ``[N·Mc, F, h, w]``.

    ``x`` and ``add`` are ``[N, F, h, w]`` (shared by the instances) or ``[N, Mc, F, h, w]``.
    """
    n, mc = int(film.shape[0]), int(film.shape[1])
    gamma = film[:, :, k, 0, :, None, None]
    beta = film[:, :, k, 1, :, None, None]
    x5 = x[:, None] if x.ndim == 4 else x
    if add is None:
        y = torch.addcmul(beta, x5, 1.0 + gamma)  # one pass over the folded maps
    else:
        a5 = add[:, None] if add.ndim == 4 else add
        y = torch.addcmul(a5 + beta, x5, 1.0 + gamma)
    return y.reshape(n * mc, *x.shape[-3:])


def film_block_input(
    target: FiLMTarget,
    film: Tensor,
    skips: Sequence[Tensor],
    x: Tensor,
    k: int,
    block: FusionBlock,
) -> Tensor:
    """The input of fusion block ``k`` for the running map ``x [N·Mc, F, h, w]``.

    ``skips`` is :func:`shared_skips`' output; ``film`` is ``[N, Mc, 4, 2, F]``.
    """
    n, mc = int(film.shape[0]), int(film.shape[1])
    if target == "lateral":
        return x + block.refine_skip(modulate(film, k, skips[k]))
    if target == "skip":
        return modulate(film, k, skips[k], add=x.reshape(n, mc, *x.shape[1:]))
    x5 = channel_layer_norm(x).reshape(n, mc, *x.shape[1:])
    if torch.is_grad_enabled() and x5.requires_grad:
        return modulate(film, k, x5, add=skips[k])
    # inference: modulate the fresh normalised map in place (no full-size temporaries)
    x5.mul_(1.0 + film[:, :, k, 0, :, None, None]).add_(film[:, :, k, 1, :, None, None])
    return x5.add_(skips[k][:, None]).reshape(n * mc, *x.shape[1:])
