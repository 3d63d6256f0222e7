"""Building blocks shared by the torch heads: DPT reassembly and fusion, positions, a decoder.

Private module. Every block is written for symplane; module and parameter names follow VGGT's
DPT head (``norm``, ``projects``, ``resize_layers``, ``scratch.layer{1..4}_rn``,
``scratch.refinenet{1..4}``, ``scratch.output_conv1``, ``scratch.output_conv2``) so that its
point-head weights can be loaded by name (:func:`symplane.torch.load_vggt_point_head`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import cast

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from .._internal.checks import check_int
from ..errors import InvalidArgumentError, ShapeError
from ._checks import (
    check_bool,
    check_int_seq,
    check_size_pair,
    check_tensor,
    check_tensor_list,
)

__all__ = [
    "DPT_OPTIONS",
    "DPTBase",
    "FusionBlock",
    "MemoryQueries",
    "QueryDecoder",
    "ResidualConvUnit",
    "channel_layer_norm",
    "check_token_shape",
    "conv1x1",
    "grid_tokens",
    "inv_log",
    "mlp",
    "resize",
    "sincos_grid",
    "value_activation",
    "vggt_memory",
]

# Embeddings by (h, w, channels, dtype, device): every forward pass asks for the same few sizes.
_POS_CACHE: dict[tuple[int, int, int, torch.dtype, str], Tensor] = {}


def sincos_grid(
    h: int, w: int, channels: int, *, dtype: torch.dtype, device: torch.device
) -> Tensor:
    """A 2-D sine/cosine embedding of an ``h × w`` grid, ``[1, channels, h, w]`` (cached).

    Pixel centres are spread over ``[-w/δ, w/δ] × [-h/δ, h/δ]`` with ``δ`` the grid diagonal, so
    the embedding depends on the aspect ratio but not on the resolution. The first half of the
    channels encodes x, the second half y; each half holds sines then cosines of the coordinate
    times the frequencies ``100^(-k/q)``, ``k = 0..q-1``, ``q = channels / 4``.
    """
    if channels % 4 != 0:
        raise InvalidArgumentError(
            f"sincos_grid: `channels` must be a multiple of 4; got {channels}"
        )
    key = (h, w, channels, dtype, str(device))
    hit = _POS_CACHE.get(key)
    if hit is not None:
        return hit
    diag = math.hypot(h, w)
    xs = torch.linspace(-w / diag, w / diag, w, dtype=torch.float64)
    ys = torch.linspace(-h / diag, h / diag, h, dtype=torch.float64)
    q = channels // 4
    # a geometric ladder from 1 down to about 1/100, the base VGGT's DPT embedding uses
    freq = 100.0 ** (-torch.arange(q, dtype=torch.float64) / max(q, 1))
    ex = xs[:, None] * freq[None, :]  # [w, q]
    ey = ys[:, None] * freq[None, :]  # [h, q]
    emb_x = torch.cat([ex.sin(), ex.cos()], dim=1).T[:, None, :].expand(2 * q, h, w)
    emb_y = torch.cat([ey.sin(), ey.cos()], dim=1).T[:, :, None].expand(2 * q, h, w)
    out = torch.cat([emb_x, emb_y], dim=0)[None].to(device=device, dtype=dtype).contiguous()
    if len(_POS_CACHE) > 64:  # a bound on memory for callers that sweep many sizes
        _POS_CACHE.clear()
    _POS_CACHE[key] = out
    return out


def channel_layer_norm(x: Tensor, eps: float = 1e-6) -> Tensor:
    """Normalise each pixel of ``x [N, C, H, W]`` over its channels (no affine parameters).

    Two-pass (centred) statistics, so large means do not cancel the variance; both channel
    means are batched products with a ``1/C`` row, which stream ``x`` contiguously. On a CPU this
    is about 1.8× faster than strided reductions over ``dim=1`` (measured at 8 × 256 × 148²,
    the finest fusion level of 8 instances at VGGT's size), and it is the one per-instance
    operation of ``film_target="path"`` that the multiply-accumulate count does not include.
    ``eps = 1e-6`` is the LayerNorm epsilon of DiT's adaLN, which this normalisation follows.
    """
    n, c, h, w = x.shape
    flat = x.reshape(n, c, h * w)
    row = flat.new_full((1, 1, c), 1.0 / c).expand(n, 1, c)
    centred = flat - torch.bmm(row, flat)
    rstd = torch.rsqrt(torch.bmm(row, centred.square()) + eps)
    if torch.is_grad_enabled() and centred.requires_grad:
        return (centred * rstd).reshape(n, c, h, w)
    return centred.mul_(rstd).reshape(n, c, h, w)  # in place: nothing saved it for backward


def conv1x1(conv: nn.Conv2d, x: Tensor) -> Tensor:
    """Apply the 1×1 convolution ``conv`` to ``x [N, C, H, W]`` as one batched matrix product.

    The same function as ``conv(x)``; on CPUs the batched product is about 1.5–2× faster than the
    convolution kernel for 1×1 filters (measured in ``benchmarks/bench_head.py``'s setting).
    """
    n, c, h, w = x.shape
    co = int(conv.weight.shape[0])
    weight = conv.weight.reshape(1, co, c).expand(n, co, c)
    flat = x.reshape(n, c, h * w)
    if conv.bias is None:
        y = torch.bmm(weight, flat)
    else:
        y = torch.baddbmm(conv.bias.reshape(1, co, 1).expand(n, co, 1), weight, flat)
    return y.reshape(n, co, h, w)


def resize(x: Tensor, size: Sequence[int] | None) -> Tensor:
    """Bilinear resize with ``align_corners=True`` to ``size`` (None: twice the size)."""
    if size is None:
        return F.interpolate(x, scale_factor=2.0, mode="bilinear", align_corners=True)
    return F.interpolate(x, size=tuple(size), mode="bilinear", align_corners=True)


def inv_log(x: Tensor) -> Tensor:
    """``sign(x)·(exp|x| − 1)``: linear near 0, exponential for large values."""
    return torch.sign(x) * torch.expm1(x.abs())


def grid_tokens(tokens: Tensor, start: int, ph: int, pw: int) -> Tensor:
    """Patch tokens ``[B, S, P, C]`` (row-major patches after ``start``) → ``[B·S, C, ph, pw]``."""
    b, s, _, c = tokens.shape
    patches = tokens[:, :, start:]
    return patches.reshape(b * s, ph * pw, c).transpose(1, 2).reshape(b * s, c, ph, pw)


def check_token_shape(
    t: Tensor, start: int, ph: int, pw: int, dim: int, func: str, where: str
) -> None:
    """Raise unless ``t`` is a real tensor ``[B, S, start + ph·pw, dim]``.

    A wrong shape is a :class:`ShapeError`, a wrong type an ``ArgumentTypeError``.
    """
    check_tensor(t, func, f"aggregated_tokens_list{where}")
    want = start + ph * pw
    if t.ndim != 4 or int(t.shape[2]) != want or int(t.shape[3]) != dim:
        raise ShapeError(
            f"{func}: `aggregated_tokens_list{where}` must have shape [B, S, {want}, {dim}] "
            f"(patch_start_idx = {start} plus {ph}×{pw} patches); got {tuple(t.shape)}"
        )


def value_activation(x: Tensor, kind: str) -> Tensor:
    """``"inv_log"``: :func:`inv_log`; ``"exp"``: ``exp``; anything else: the identity."""
    if kind == "inv_log":
        return inv_log(x)
    if kind == "exp":
        return torch.exp(x)
    return x


def mlp(dim: int, hidden: int, out: int) -> nn.Sequential:
    """Linear → ReLU → Linear (parameters ``0.*`` and ``2.*``)."""
    return nn.Sequential(nn.Linear(dim, hidden), nn.ReLU(), nn.Linear(hidden, out))


class ResidualConvUnit(nn.Module):
    """ReLU → 3×3 conv → ReLU → 3×3 conv, plus the rectified input (computed out of place).

    The skip term is ``relu(x)``, not ``x``: that is what VGGT's unit computes (its first ReLU
    acts in place on the input), so pretrained weights see the same function.
    """

    def __init__(self, features: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(features, features, 3, padding=1)
        self.conv2 = nn.Conv2d(features, features, 3, padding=1)

    def forward(self, x: Tensor) -> Tensor:
        r = F.relu(x)
        y: Tensor = self.conv2(F.relu(self.conv1(r), inplace=True))  # in place on a fresh map
        return y + r


class FusionBlock(nn.Module):
    """One DPT fusion step: add a refined skip, refine, 1×1 projection, resize.

    VGGT resizes before the 1×1 ``out_conv``; both are linear and the bilinear weights of every
    output pixel sum to 1, so projecting first gives the same map (up to rounding) at a quarter
    of the cost when the block doubles the resolution.
    """

    def __init__(self, features: int, *, has_residual: bool) -> None:
        super().__init__()
        self.resConfUnit1: ResidualConvUnit | None = (
            ResidualConvUnit(features) if has_residual else None
        )
        self.resConfUnit2 = ResidualConvUnit(features)
        self.out_conv = nn.Conv2d(features, features, 1)

    def refine_skip(self, skip: Tensor) -> Tensor:
        """``resConfUnit1`` on the skip input (blocks built with ``has_residual=True``)."""
        if self.resConfUnit1 is None:
            raise InvalidArgumentError(
                "FusionBlock.refine_skip: this block was built without a skip input"
            )
        out: Tensor = self.resConfUnit1(skip)
        return out

    def finish(self, x: Tensor, size: Sequence[int] | None = None) -> Tensor:
        """``resConfUnit2``, ``out_conv`` and the resize, on ``x`` with the skip already added."""
        return resize(conv1x1(self.out_conv, self.resConfUnit2(x)), size)

    def forward(
        self, x: Tensor, skip: Tensor | None = None, size: Sequence[int] | None = None
    ) -> Tensor:
        if skip is not None:
            x = x + self.refine_skip(skip)
        return self.finish(x, size)


class _Scratch(nn.Module):
    """Container with VGGT's ``scratch`` names: lateral convs, fusion blocks, output convs."""

    def __init__(self, out_channels: Sequence[int], features: int, output_dim: int) -> None:
        super().__init__()
        self.layer1_rn = nn.Conv2d(out_channels[0], features, 3, padding=1, bias=False)
        self.layer2_rn = nn.Conv2d(out_channels[1], features, 3, padding=1, bias=False)
        self.layer3_rn = nn.Conv2d(out_channels[2], features, 3, padding=1, bias=False)
        self.layer4_rn = nn.Conv2d(out_channels[3], features, 3, padding=1, bias=False)
        self.refinenet1 = FusionBlock(features, has_residual=True)
        self.refinenet2 = FusionBlock(features, has_residual=True)
        self.refinenet3 = FusionBlock(features, has_residual=True)
        self.refinenet4 = FusionBlock(features, has_residual=False)
        # VGGT's output stage: F/2 channels, then a 32-channel 3×3 before the 1×1 output
        half = features // 2
        self.output_conv1 = nn.Conv2d(features, half, 3, padding=1)
        self.output_conv2 = nn.Sequential(
            nn.Conv2d(half, 32, 3, padding=1), nn.ReLU(), nn.Conv2d(32, output_dim, 1)
        )


#: The keyword options of :class:`DPTBase` that size a DPT decoder, by the names a head's
#: config gives them (:class:`~symplane.torch.SymmetryHeadConfig` has a field of each name).
DPT_OPTIONS = (
    "dim_in",
    "features",
    "out_channels",
    "intermediate_layer_idx",
    "patch_size",
    "pos_embed",
    "down_ratio",
)


class DPTBase(nn.Module):
    """Token reassembly and DPT fusion shared by :class:`DPTHead` and :class:`SymmetryHead`."""

    def __init__(
        self,
        *,
        dim_in: int,
        features: int,
        out_channels: Sequence[int],
        intermediate_layer_idx: Sequence[int],
        patch_size: int,
        pos_embed: bool,
        down_ratio: int,
        output_dim: int,
        owner: str,
    ) -> None:
        super().__init__()
        dim_in = check_int(dim_in, owner, "dim_in", low=1)
        features = check_int(features, owner, "features", low=1)
        oc = check_int_seq(out_channels, owner, "out_channels", length=4, low=1)
        idx = check_int_seq(intermediate_layer_idx, owner, "intermediate_layer_idx", length=4)
        patch_size = check_int(patch_size, owner, "patch_size", low=1)
        down_ratio = check_int(down_ratio, owner, "down_ratio", low=1)
        pos_embed = check_bool(pos_embed, owner, "pos_embed")
        if features % 4 != 0:
            raise InvalidArgumentError(
                f"{owner}: `features` must be a positive multiple of 4; got {features}"
            )
        if pos_embed and any(c % 4 for c in oc):
            raise InvalidArgumentError(
                f"{owner}: with `pos_embed`, `out_channels` must be multiples of 4; got {oc}"
            )
        self.owner = owner
        self.dim_in = int(dim_in)
        self.features = int(features)
        self.out_channels = oc
        self.intermediate_layer_idx = idx
        self.patch_size = int(patch_size)
        self.pos_embed = bool(pos_embed)
        self.down_ratio = int(down_ratio)
        self.norm = nn.LayerNorm(dim_in)
        self.projects = nn.ModuleList([nn.Conv2d(dim_in, c, 1) for c in oc])
        # patch tokens sit at 1/p of the image; the levels go to 4×, 2×, 1× and 1/2× that
        self.resize_layers = nn.ModuleList(
            [
                nn.ConvTranspose2d(oc[0], oc[0], kernel_size=4, stride=4),
                nn.ConvTranspose2d(oc[1], oc[1], kernel_size=2, stride=2),
                nn.Identity(),
                nn.Conv2d(oc[3], oc[3], kernel_size=3, stride=2, padding=1),
            ]
        )
        self.scratch = _Scratch(oc, features, output_dim)

    # -- input checks -------------------------------------------------------------------------
    def layer_grids(
        self, tokens: Sequence[Tensor], patch_start_idx: int, hw: tuple[int, int], func: str
    ) -> tuple[list[Tensor], int, int, int, int]:
        """Check the token list and return the 4 grid feature maps, B, S, ph, pw.

        Only the layers the head reads are checked (and may be anything but tensors elsewhere).
        """
        if not isinstance(tokens, (list, tuple)):
            raise InvalidArgumentError(
                f"{func}: `aggregated_tokens_list` must be a list of tensors; got "
                f"{type(tokens).__name__}"
            )
        need = max(max(self.intermediate_layer_idx), -min(self.intermediate_layer_idx) - 1) + 1
        if len(tokens) < need:
            raise ShapeError(
                f"{func}: `aggregated_tokens_list` must hold at least {need} tensors for "
                f"intermediate_layer_idx = {self.intermediate_layer_idx}; got {len(tokens)}"
            )
        patch_start_idx = check_int(patch_start_idx, func, "patch_start_idx", low=0)
        ph, pw = hw[0] // self.patch_size, hw[1] // self.patch_size
        grids = []
        i0 = self.intermediate_layer_idx[0]
        first = self.check_tokens(
            tokens[i0], patch_start_idx, ph, pw=pw, func=func, where=f"[{i0}]"
        )
        b, s = int(first.shape[0]), int(first.shape[1])
        for i in self.intermediate_layer_idx:
            t = self.check_tokens(
                tokens[i], patch_start_idx, ph, pw=pw, func=func, where=f"[{i}]", b=b, s=s
            )
            grids.append(grid_tokens(t, patch_start_idx, ph, pw=pw))
        return grids, b, s, ph, pw

    def check_tokens(
        self,
        t: Tensor,
        start: int,
        ph: int,
        pw: int,
        func: str,
        where: str,
        b: int | None = None,
        s: int | None = None,
    ) -> Tensor:
        """Validate one token tensor ``[B, S, start + ph·pw, dim_in]``; cast it to the weights."""
        check_token_shape(t, start, ph, pw=pw, dim=self.dim_in, func=func, where=where)
        if int(t.shape[0]) * int(t.shape[1]) == 0:
            raise ShapeError(
                f"{func}: `aggregated_tokens_list{where}` is empty (B·S = 0); got {tuple(t.shape)}"
            )
        if b is not None and s is not None and (int(t.shape[0]), int(t.shape[1])) != (b, s):
            raise ShapeError(
                f"{func}: all token tensors must share [B, S] = [{b}, {s}]; "
                f"`aggregated_tokens_list{where}` has {tuple(t.shape[:2])}"
            )
        return t.to(self.norm.weight.dtype)

    def check_grids(self, grids: Sequence[Tensor], func: str) -> None:
        """Raise unless ``grids`` are 4 real tensors ``[B·S, dim_in, ph, pw]`` of one shape."""
        check_tensor_list(grids, func, "grid_features", length=4)
        shape0 = tuple(grids[0].shape)
        for k, g in enumerate(grids):
            if g.ndim != 4 or int(g.shape[1]) != self.dim_in or tuple(g.shape) != shape0:
                raise ShapeError(
                    f"{func}: `grid_features[{k}]` must have shape [B·S, {self.dim_in}, ph, pw] "
                    f"like `grid_features[0]` {shape0}; got {tuple(g.shape)}"
                )
        if min(shape0) < 1:
            raise ShapeError(f"{func}: `grid_features` must not be empty; got shape {shape0}")

    def check_pyramid(self, pyramid: Sequence[Tensor], func: str) -> None:
        """Raise unless ``pyramid[k]`` is a real tensor ``[B·S, out_channels[k], h, w]``."""
        check_tensor_list(pyramid, func, "pyramid", length=4)
        n0 = int(pyramid[0].shape[0]) if pyramid[0].ndim == 4 else -1
        for k, p in enumerate(pyramid):
            if (
                p.ndim != 4
                or int(p.shape[1]) != self.out_channels[k]
                or int(p.shape[0]) != n0
                or min(p.shape) < 1
            ):
                raise ShapeError(
                    f"{func}: `pyramid[{k}]` must have shape [B·S, {self.out_channels[k]}, h, w] "
                    f"(all positive) with the batch of `pyramid[0]`; got {tuple(p.shape)}"
                )

    # -- stages ------------------------------------------------------------------------------
    def _pos(self, x: Tensor, ratio: float = 0.1) -> Tensor:
        # VGGT's DPT head adds its image-plane embedding at a tenth of its unit amplitude
        if not self.pos_embed:
            return x
        h, w = int(x.shape[-2]), int(x.shape[-1])
        grid = sincos_grid(h, w, int(x.shape[1]), dtype=x.dtype, device=x.device)
        return torch.add(x, grid, alpha=ratio)

    def reassemble(self, grids: Sequence[Tensor]) -> list[Tensor]:
        """``[B·S, dim_in, ph, pw]`` ×4 → the 4 pyramid levels (before ``layer*_rn``)."""
        out = []
        for k, g in enumerate(grids):
            g = g.to(self.norm.weight.dtype)  # a no-op for tensors already of the weights' dtype
            x = self.norm(g.permute(0, 2, 3, 1)).permute(0, 3, 1, 2)
            x = self._pos(conv1x1(cast(nn.Conv2d, self.projects[k]), x))
            out.append(self.resize_layers[k](x))
        return out

    def laterals(self, pyramid: Sequence[Tensor]) -> list[Tensor]:
        """The 4 pyramid levels → width-``features`` laterals (``scratch.layer*_rn``)."""
        sc = self.scratch
        convs = (sc.layer1_rn, sc.layer2_rn, sc.layer3_rn, sc.layer4_rn)
        return [conv(p.to(self.norm.weight.dtype)) for conv, p in zip(convs, pyramid, strict=True)]

    def fuse_blocks(
        self,
        x: Tensor,
        sizes: Sequence[Sequence[int]],
        block_input: Callable[[Tensor, int, FusionBlock], Tensor],
    ) -> Tensor:
        """VGGT's fusion order: ``refinenet4`` on ``x``, then ``refinenet3``, 2 and 1.

        ``block_input(x, k, block)`` gives the input of the block at level ``k`` (2, 1, 0) from
        the running map ``x`` (plain DPT: ``x + RCU1(L_k)``); block k resizes to ``sizes[k - 1]``
        and the finest one doubles the resolution.
        """
        sc = self.scratch
        x = sc.refinenet4.finish(x, size=sizes[2])
        for k, block in ((2, sc.refinenet3), (1, sc.refinenet2), (0, sc.refinenet1)):
            x = block.finish(block_input(x, k, block), size=sizes[k - 1] if k else None)
        return x

    def fuse(self, lat: Sequence[Tensor], out_hw: tuple[int, int]) -> Tensor:
        """DPT fusion of 4 laterals, ``output_conv1``, upsampling to ``out_hw``, positions."""
        x = self.fuse_blocks(
            lat[3], [t.shape[2:] for t in lat], lambda x, k, blk: x + blk.refine_skip(lat[k])
        )
        return self.output_features(x, out_hw)

    def output_features(self, x: Tensor, out_hw: tuple[int, int]) -> Tensor:
        """``output_conv1``, bilinear upsampling to ``out_hw`` and positions: ``Z``."""
        x = self.scratch.output_conv1(x)
        return self._pos(resize(x, out_hw))

    def output_maps(self, z: Tensor) -> Tensor:
        """``output_conv2`` (3×3, ReLU, 1×1) on the upsampled features ``z``."""
        seq = self.scratch.output_conv2
        first, last = cast(nn.Conv2d, seq[0]), cast(nn.Conv2d, seq[2])
        return conv1x1(last, F.relu(first(z), inplace=True))

    def out_hw(self, image_hw: tuple[int, int]) -> tuple[int, int]:
        """Output resolution for an image of ``image_hw`` (``down_ratio`` applied)."""
        return image_hw[0] // self.down_ratio, image_hw[1] // self.down_ratio


class _DecoderLayer(nn.Module):
    """Pre-norm decoder layer: self-attention, cross-attention, feed-forward (all residual)."""

    def __init__(self, dim: int, heads: int, ffn_dim: int, dropout: float) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(dim)
        self.self_attn = nn.MultiheadAttention(dim, heads, dropout=dropout, batch_first=True)
        self.norm2 = nn.LayerNorm(dim)
        self.cross_attn = nn.MultiheadAttention(dim, heads, dropout=dropout, batch_first=True)
        self.norm3 = nn.LayerNorm(dim)
        self.ffn = nn.Sequential(
            nn.Linear(dim, ffn_dim), nn.ReLU(), nn.Dropout(dropout), nn.Linear(ffn_dim, dim)
        )
        self.drop = nn.Dropout(dropout)

    def forward(self, q: Tensor, q_pos: Tensor, mem: Tensor, mem_pos: Tensor) -> Tensor:
        x = self.norm1(q)
        qk = x + q_pos
        q = q + self.drop(self.self_attn(qk, qk, x, need_weights=False)[0])
        x = self.norm2(q)
        q = q + self.drop(self.cross_attn(x + q_pos, mem + mem_pos, mem, need_weights=False)[0])
        x = self.norm3(q)
        out: Tensor = q + self.drop(self.ffn(x))
        return out


class QueryDecoder(nn.Module):
    """A stack of pre-norm layers; positions enter queries/keys only, never values."""

    def __init__(self, dim: int, layers: int, heads: int, ffn_dim: int, dropout: float) -> None:
        super().__init__()
        self.layers = nn.ModuleList(
            [_DecoderLayer(dim, heads, ffn_dim, dropout) for _ in range(layers)]
        )
        self.norm = nn.LayerNorm(dim)

    def forward(self, q: Tensor, q_pos: Tensor, mem: Tensor, mem_pos: Tensor) -> Tensor:
        for layer in self.layers:
            q = layer(q, q_pos, mem, mem_pos)
        out: Tensor = self.norm(q)
        return out


class MemoryQueries(nn.Module):
    """Memory projection, learned instance queries and their decoder (shared by both heads).

    The arguments are checked: the head checks ``num_queries`` and ``embed_dim`` and the rest
    with :func:`~symplane.torch._checks.check_query_decoder`.
    """

    def __init__(
        self,
        *,
        memory_dim: int,
        num_queries: int,
        embed_dim: int,
        decoder_layers: int,
        num_heads: int,
        ffn_dim: int,
        dropout: float,
    ) -> None:
        super().__init__()
        self.memory_dim = int(memory_dim)
        self.embed_dim = int(embed_dim)
        self.num_queries = int(num_queries)
        self.mem_norm = nn.LayerNorm(memory_dim)
        self.mem_proj = nn.Linear(memory_dim, embed_dim)
        self.query_feat = nn.Embedding(num_queries, embed_dim)
        self.query_pos = nn.Embedding(num_queries, embed_dim)
        self.decoder = QueryDecoder(embed_dim, decoder_layers, num_heads, ffn_dim, dropout)

    def forward(self, memory: Tensor, memory_pos: Tensor | None) -> Tensor:
        """``memory [B, N, memory_dim]`` (+ positions ``[B or 1, N, E]``) → ``[B, M, E]``."""
        mem = self.mem_proj(self.mem_norm(memory.to(self.mem_proj.weight.dtype)))
        b = int(mem.shape[0])
        pos = torch.zeros_like(mem) if memory_pos is None else memory_pos.to(mem.dtype)
        q = self.query_feat.weight[None].expand(b, -1, -1)
        q_pos = self.query_pos.weight[None].expand(b, -1, -1)
        out: Tensor = self.decoder(q, q_pos, mem, pos)
        return out

    def check_inputs(
        self,
        n: int,
        memory: Tensor,
        memory_pos: Tensor | None,
        image_size: tuple[int, int],
        num_frames: int,
        func: str,
    ) -> tuple[tuple[int, int], int]:
        """Check the memory, ``image_size`` and ``num_frames`` against ``n = B·S`` pyramid maps.

        Returns ``(H, W)`` and S.
        """
        self.check_memory(memory, memory_pos, func)
        b = int(memory.shape[0])
        s = check_int(num_frames, func, "num_frames", low=1)
        if n != b * s:
            raise ShapeError(
                f"{func}: the pyramid batch must be B·S = {b}·{s} (B from `memory`, S = "
                f"`num_frames`); got {n}"
            )
        return check_size_pair(image_size, func), s

    def check_memory(self, memory: Tensor, memory_pos: Tensor | None, func: str) -> None:
        """Raise unless ``memory`` is ``[B, N, memory_dim]`` (B, N ≥ 1) and ``memory_pos`` fits.

        ``memory_pos`` is None or ``[B or 1, N, embed_dim]``; both must be real tensors.
        """
        check_tensor(memory, func, "memory")
        if (
            memory.ndim != 3
            or int(memory.shape[2]) != self.memory_dim
            or memory.shape[1] < 1
            or memory.shape[0] < 1
        ):
            raise ShapeError(
                f"{func}: `memory` must have shape [B, N, {self.memory_dim}] with B, N ≥ 1; got "
                f"{tuple(memory.shape)}"
            )
        if memory_pos is None:
            return
        check_tensor(memory_pos, func, "memory_pos")
        if (
            memory_pos.ndim != 3
            or tuple(memory_pos.shape[1:]) != (int(memory.shape[1]), self.embed_dim)
            or int(memory_pos.shape[0]) not in (1, int(memory.shape[0]))
        ):
            raise ShapeError(
                f"{func}: `memory_pos` must have shape [B or 1, {int(memory.shape[1])}, "
                f"{self.embed_dim}]; got {tuple(memory_pos.shape)}"
            )


def vggt_memory(
    tokens: Tensor, start: int, ph: int, pw: int, include_special: bool, embed_dim: int
) -> tuple[Tensor, Tensor]:
    """Decoder memory from one token tensor ``[B, S, P, C]``: ``[B, S·N, C]`` and positions.

    Positions are the 2-D sine/cosine embedding of the patch grid (zeros for special tokens),
    repeated for every frame, shape ``[1, S·N, embed_dim]``.
    """
    b, s, _, c = tokens.shape
    first = 0 if include_special else start
    mem = tokens[:, :, first:].reshape(b, -1, c)
    grid = sincos_grid(ph, pw, embed_dim, dtype=tokens.dtype, device=tokens.device)
    pos = grid[0].reshape(embed_dim, ph * pw).T
    if include_special:
        pos = torch.cat([pos.new_zeros(start, embed_dim), pos], dim=0)
    return mem, pos.repeat(s, 1)[None]
