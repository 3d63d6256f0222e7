"""Small torch head configurations and Direct-baseline inputs shared by the tests of
symplane.torch (import after ``pytest.importorskip("torch")``)."""

from __future__ import annotations

from typing import Any

import torch

from symplane import Plane

# A DirectPlaneHead small enough for a CPU test.
HEAD_CFG = {
    "dim_in": 8,
    "num_queries": 3,
    "embed_dim": 8,
    "decoder_layers": 1,
    "num_heads": 2,
    "ffn_dim": 16,
    "mlp_hidden": 8,
}

# A DPT head and a SymmetryHead on it, small enough for a CPU test.
HEAD = {"dim_in": 8, "features": 8, "out_channels": (4, 4, 8, 8)}
SYM = {
    **HEAD,
    "intermediate_layer_idx": (0, 1, 2, 3),
    "num_queries": 2,
    "embed_dim": 8,
    "decoder_layers": 1,
    "num_heads": 2,
    "ffn_dim": 8,
    "film_mlp_hidden": 8,
    "cls_hidden": 8,
}


def direct_outputs() -> dict[str, Any]:
    """Two Direct queries (normals x and y through the origin), neutral logits."""
    return {
        "normal": torch.eye(3)[None, :2].clone(),
        "point": torch.zeros(1, 2, 3),
        "offset": torch.zeros(1, 2),
        "logits": torch.zeros(1, 2),
    }


def direct_targets() -> list[Any]:
    """One target plane, x = 0.5 (as -x + 0.5 = 0)."""
    return [Plane(torch.tensor([[-1.0, 0.0, 0.0]]), torch.tensor([0.5]))]
