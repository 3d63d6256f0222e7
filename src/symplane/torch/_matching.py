"""Pieces shared by the two matchers and criteria (ArchSym's and the Direct baseline's).

Private module: the Hungarian assignment of one image on the host, the labels of the matched
queries and their weighted binary cross-entropy (input checks: ``_checks``).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np
import torch
import torch.nn.functional as F
from scipy.optimize import linear_sum_assignment
from torch import Tensor

__all__ = [
    "INVALID_COST",
    "assign",
    "attached_zero",
    "finite_cost",
    "matched",
    "matched_bce",
    "num_matched",
]

#: Cost given to NaN and +inf entries (and, negated, to -inf): `linear_sum_assignment` rejects
#: non-finite costs, and a value far above any real pair cost leaves such pairs for last.
INVALID_COST = 1e6

Matches = Sequence[tuple[Tensor, Tensor]]


def finite_cost(cost: Tensor) -> Tensor:
    """``cost`` with non-finite entries replaced by ``±INVALID_COST`` (NaN: ``+``)."""
    return torch.nan_to_num(cost, nan=INVALID_COST, posinf=INVALID_COST, neginf=-INVALID_COST)


def assign(cost: Tensor | None) -> tuple[Tensor, Tensor]:
    """Hungarian assignment of one image's ``[M, N]`` cost, solved on the host.

    Non-finite costs are replaced as by :func:`finite_cost`. Returns int64
    ``(pred_idx, tgt_idx)`` on the CPU, each ``[min(M, N)]``; ``None`` (an image with nothing
    to match) gives two empty index tensors.
    """
    if cost is None:
        empty = torch.zeros(0, dtype=torch.int64)
        return empty, empty.clone()
    rows, cols = linear_sum_assignment(finite_cost(cost).cpu().numpy().astype(np.float64))
    return torch.as_tensor(rows, dtype=torch.int64), torch.as_tensor(cols, dtype=torch.int64)


def matched(indices: Matches, device: torch.device) -> Iterator[tuple[int, Tensor, Tensor]]:
    """``(image, pred_idx, tgt_idx)`` of every image with at least one pair, on ``device``."""
    for i, (src, tgt) in enumerate(indices):
        if src.numel() == 0:
            continue
        yield i, src.to(device), tgt.to(device)


def num_matched(indices: Matches) -> int:
    """The number of matched pairs in the batch."""
    return sum(int(src.numel()) for src, _ in indices)


def matched_bce(logits: Tensor, indices: Matches, neg_weight: float) -> Tensor:
    """Mean binary cross-entropy of the checked ``[B, M]`` logits against "matched".

    Matched queries are positives (weight 1), all others negatives (weight ``neg_weight``).
    """
    labels = torch.zeros(logits.shape, dtype=logits.dtype, device=logits.device)
    for i, src, _ in matched(indices, logits.device):
        labels[i, src] = 1.0
    weight = torch.where(labels > 0, torch.ones_like(labels), labels.new_full((), neg_weight))
    return F.binary_cross_entropy_with_logits(logits, labels, weight=weight)


def attached_zero(first: Tensor, second: Tensor) -> Tensor:
    """A zero attached to the graphs of both tensors.

    A batch without any pair still returns a regression loss whose backward pass runs and gives
    every parameter behind ``first`` and ``second`` a (zero) gradient, as distributed
    data-parallel training expects.
    """
    return first.sum() * 0.0 + second.sum() * 0.0
