"""A small backbone with VGGT's output layout, for CPU examples and tests.

:class:`TinyAggregator` mimics VGGT's aggregator at toy scale: a 14-pixel patch embedding, one
camera and 4 register tokens per frame (so ``patch_start_idx = 5``), and alternating frame and
global attention blocks; layer i of its output is the concatenation of the frame- and
global-attention outputs of block i, ``[B, S, 5 + ph·pw, 2·embed_dim]``. :class:`TinyVGGT` adds
a :class:`~symplane.torch.DPTHead` point head predicting a camera-frame point map with a
confidence. It is far too small to replace VGGT on real photographs; it exists so that the
detection pipeline (frozen backbone → head → loss → planes) runs end to end on a CPU.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor, nn

from .._internal.checks import check_int, check_real
from ..errors import InvalidArgumentError
from ._checks import check_images, check_int_seq, check_outputs_finite
from ._layers import sincos_grid
from .head import DPTHead

__all__ = ["TinyAggregator", "TinyVGGT"]

# ImageNet channel statistics: VGGT's aggregator normalises its [0, 1] input with these
_MEAN = (0.485, 0.456, 0.406)
_STD = (0.229, 0.224, 0.225)


def _block(dim: int, heads: int, mlp_ratio: float) -> nn.TransformerEncoderLayer:
    return nn.TransformerEncoderLayer(
        dim,
        heads,
        dim_feedforward=int(dim * mlp_ratio),
        dropout=0.0,
        activation="gelu",
        batch_first=True,
        norm_first=True,
    )


class TinyAggregator(nn.Module):
    """A toy VGGT-layout aggregator: images ``[B, S, 3, H, W]`` in [0, 1] → per-layer tokens.

    Parameters
    ----------
    embed_dim : int
        Token width D (outputs have 2·D channels); a multiple of 4 and of ``num_heads``.
    depth : int
        Number of frame/global block pairs (= number of output tensors).
    num_heads : int
        Attention heads.
    patch_size : int
        Patch size (image sides must be multiples of it).
    mlp_ratio : float
        Feed-forward width relative to D.

    Shapes
    ------
    - input ``[B, S, 3, H, W]`` (or ``[S, 3, H, W]``); output: ``depth`` tensors
      ``[B, S, 5 + (H/p)(W/p), 2·embed_dim]`` and ``patch_start_idx = 5``

    Examples
    --------
    >>> import torch
    >>> from symplane.torch import TinyAggregator
    >>> agg = TinyAggregator(embed_dim=8, depth=3, num_heads=2)
    >>> tokens, start = agg(torch.rand(2, 1, 3, 28, 42))
    >>> len(tokens), tuple(tokens[0].shape), start
    (3, (2, 1, 11, 16), 5)
    """

    mean: Tensor
    std: Tensor

    def __init__(
        self,
        embed_dim: int = 64,
        depth: int = 4,
        num_heads: int = 4,
        patch_size: int = 14,
        mlp_ratio: float = 2.0,
    ) -> None:
        super().__init__()
        owner = "TinyAggregator"
        embed_dim = check_int(embed_dim, owner, "embed_dim", low=4)
        depth = check_int(depth, owner, "depth", low=1)
        num_heads = check_int(num_heads, owner, "num_heads", low=1)
        patch_size = check_int(patch_size, owner, "patch_size", low=1)
        # usual ratios are 2 to 4; the upper bound keeps a typo from allocating terabytes
        mlp_ratio = check_real(mlp_ratio, owner, "mlp_ratio", low=0.0, low_open=True, high=1e4)
        if int(embed_dim * mlp_ratio) < 1:
            raise InvalidArgumentError(
                f"{owner}: `mlp_ratio` gives a feed-forward width int(embed_dim · mlp_ratio) < 1; "
                f"got mlp_ratio = {mlp_ratio} with embed_dim = {embed_dim}"
            )
        if embed_dim % 4 or embed_dim % num_heads:
            raise InvalidArgumentError(
                "TinyAggregator: `embed_dim` must be a multiple of 4 and of `num_heads`, and "
                f"`depth` positive; got embed_dim = {embed_dim}, num_heads = {num_heads}, "
                f"depth = {depth}"
            )
        self.embed_dim = int(embed_dim)
        self.depth = int(depth)
        self.patch_size = int(patch_size)
        self.patch_start_idx = 5  # one camera and 4 register tokens precede the patches
        self.patch_embed = nn.Conv2d(3, embed_dim, patch_size, stride=patch_size)
        # two sets of special tokens, for frame 0 and for the others; std 0.02 is the usual
        # ViT initialisation of learned tokens (small next to the patch embeddings)
        self.camera_token = nn.Parameter(torch.randn(1, 2, 1, embed_dim) * 0.02)
        self.register_token = nn.Parameter(torch.randn(1, 2, 4, embed_dim) * 0.02)
        self.frame_blocks = nn.ModuleList(
            [_block(embed_dim, num_heads, mlp_ratio) for _ in range(depth)]
        )
        self.global_blocks = nn.ModuleList(
            [_block(embed_dim, num_heads, mlp_ratio) for _ in range(depth)]
        )
        self.register_buffer("mean", torch.tensor(_MEAN).reshape(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(_STD).reshape(1, 3, 1, 1), persistent=False)

    def forward(self, images: Tensor) -> tuple[list[Tensor], int]:
        """Tokens per layer and the index of the first patch token.

        Parameters
        ----------
        images : Tensor
            Images in ``[0, 1]`` (normalised internally, as VGGT does).

        Returns
        -------
        (list of Tensor, int)
            ``depth`` token tensors and ``patch_start_idx``.

        Shapes
        ------
        - ``images``: ``[B, S, 3, H, W]`` or ``[S, 3, H, W]``; each token tensor
          ``[B, S, 5 + (H/p)(W/p), 2·embed_dim]``

        Raises
        ------
        ShapeError
            If ``images`` is not ``[B, S, 3, H, W]`` / ``[S, 3, H, W]`` with sides multiples of
            ``patch_size``, or is empty (``ArgumentTypeError`` if not a real tensor).
        NonFiniteInputError
            If the last layer's tokens are not finite (NaN/inf carries through the residual
            stream, so this covers every layer): naming ``images`` when it holds NaN/inf, else
            an overflow of too large values.
        """
        func = "TinyAggregator.forward"
        images = check_images(images, func, self.patch_size)
        b, s, _, h, w = (int(v) for v in images.shape)
        p = self.patch_size
        x = images.reshape(b * s, 3, h, w).to(self.patch_embed.weight.dtype)
        x = self.patch_embed((x - self.mean) / self.std)  # [B·S, D, ph, pw]
        ph, pw = h // p, w // p
        x = x + sincos_grid(ph, pw, self.embed_dim, dtype=x.dtype, device=x.device)
        x = x.flatten(2).transpose(1, 2)  # [B·S, ph·pw, D]
        which = torch.ones(s, dtype=torch.long, device=x.device)
        which[0] = 0  # frame 0 has its own camera/register tokens, as in VGGT
        special = torch.cat([self.camera_token, self.register_token], dim=2)[0, which]
        special = special[None].expand(b, s, 5, self.embed_dim).reshape(b * s, 5, self.embed_dim)
        x = torch.cat([special, x], dim=1)
        n_tok = int(x.shape[1])
        out = []
        for fb, gb in zip(self.frame_blocks, self.global_blocks, strict=True):
            x = fb(x)
            frame = x.reshape(b, s, n_tok, self.embed_dim)
            x = gb(x.reshape(b, s * n_tok, self.embed_dim)).reshape(b * s, n_tok, self.embed_dim)
            glob = x.reshape(b, s, n_tok, self.embed_dim)
            out.append(torch.cat([frame, glob], dim=-1))
        # a residual stream carries NaN/inf to the last layer: checking it covers all layers
        check_outputs_finite(func, out[-1:], {"images": images})
        return out, self.patch_start_idx


class TinyVGGT(nn.Module):
    """:class:`TinyAggregator` plus a :class:`~symplane.torch.DPTHead` point head.

    Parameters
    ----------
    embed_dim, depth, num_heads, patch_size
        Aggregator configuration.
    features : int
        Fusion width of the point head.
    out_channels : sequence of 4 int, optional
        Pyramid widths of the point head (default ``(F/2, F, 2F, 2F)``).

    Shapes
    ------
    - input ``[B, S, 3, H, W]`` in [0, 1]; ``"world_points"`` ``[B, S, H, W, 3]``,
      ``"world_points_conf"`` ``[B, S, H, W]``

    Examples
    --------
    >>> import torch
    >>> from symplane.torch import TinyVGGT
    >>> model = TinyVGGT(embed_dim=16, depth=2, num_heads=2, features=8)
    >>> out = model(torch.rand(1, 1, 3, 28, 28))
    >>> tuple(out["world_points"].shape), len(out["tokens"]), model.head_config()["dim_in"]
    ((1, 1, 28, 28, 3), 2, 32)
    """

    def __init__(
        self,
        embed_dim: int = 64,
        depth: int = 4,
        num_heads: int = 4,
        patch_size: int = 14,
        features: int = 32,
        out_channels: tuple[int, int, int, int] | None = None,
    ) -> None:
        super().__init__()
        owner = "TinyVGGT"
        for name, value in (("embed_dim", embed_dim), ("depth", depth), ("num_heads", num_heads)):
            check_int(value, owner, name, low=1)
        patch_size = check_int(patch_size, owner, "patch_size", low=1)
        features = check_int(features, owner, "features", low=4)
        self.aggregator = TinyAggregator(embed_dim, depth, num_heads, patch_size)
        oc: tuple[int, ...] = (features // 2, features, 2 * features, 2 * features)
        if out_channels is not None:
            oc = check_int_seq(out_channels, owner, "out_channels", length=4, low=1)
        self._head_cfg: dict[str, Any] = {
            "dim_in": 2 * embed_dim,
            "features": features,
            "out_channels": oc,
            "intermediate_layer_idx": self._layers(depth),
            "patch_size": patch_size,
        }
        self.point_head = DPTHead(**self._head_cfg, output_dim=4, activation="inv_log")

    @staticmethod
    def _layers(depth: int) -> tuple[int, int, int, int]:
        """Four evenly spread layers, ending at the last (repeats when depth < 4)."""
        idx = [round(k * (depth - 1) / 3) for k in range(4)]
        return idx[0], idx[1], idx[2], idx[3]

    def head_config(self) -> dict[str, Any]:
        """Keyword arguments that size a head for this backbone's tokens.

        Returns
        -------
        dict
            ``dim_in``, ``features``, ``out_channels``, ``intermediate_layer_idx``,
            ``patch_size``.

        Shapes
        ------
        - not applicable
        """
        return dict(self._head_cfg)

    def forward(self, images: Tensor) -> dict[str, Any]:
        """Tokens and the predicted point map.

        Parameters
        ----------
        images : Tensor
            Images in ``[0, 1]``, ``[B, S, 3, H, W]`` or a single sequence ``[S, 3, H, W]``.

        Returns
        -------
        dict
            ``"tokens"`` (list), ``"patch_start_idx"`` (int), ``"world_points"``,
            ``"world_points_conf"``.

        Shapes
        ------
        - ``images``: ``[B, S, 3, H, W]`` or ``[S, 3, H, W]``; ``"world_points"``:
          ``[B, S, H, W, 3]``; ``"world_points_conf"``: ``[B, S, H, W]``

        Raises
        ------
        ShapeError
            As :meth:`TinyAggregator.forward` and :meth:`DPTHead.forward`.
        """
        images = check_images(images, "TinyVGGT.forward", self.aggregator.patch_size)
        tokens, start = self.aggregator(images)
        points, conf = self.point_head(tokens, images, start)
        return {
            "tokens": tokens,
            "patch_start_idx": start,
            "world_points": points,
            "world_points_conf": conf,
        }
