"""Dense prediction heads: a single-instance DPT head and the multi-instance SymmetryHead.

:class:`SymmetryHead` is the detector of ArchSym: learned instance queries attend to a
backbone's final-layer tokens, each refined query modulates (FiLM after a parameter-free
LayerNorm, as in adaLN) the running fused feature before each of the four fusion blocks of a DPT
decoder (the paper's Eqs. 4–5), and the decoder then runs once per instance, with the instances
folded into the batch, to give a signed-distance map, a confidence map and a classification logit
per query. ``film_target="none"`` is the paper's "w/o FiLM" ablation: one DPT pass per frame with
2·M output channels. :class:`DPTHead` is the same decoder without queries
(one output map), used as a point head for small backbones and as the single-instance reference
in the benchmark.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields, replace
from typing import Any, Literal

import torch
from torch import Tensor, nn
from torch.utils.checkpoint import checkpoint

from .._internal.checks import check_int
from ..errors import ArgumentTypeError, InvalidArgumentError
from ._checks import (
    check_bool,
    check_choice,
    check_fraction_open,
    check_optional_int,
    check_outputs_finite,
    check_query_decoder,
    check_size_pair,
    image_hw,
    memory_layer,
)
from ._film import FiLMTarget, film_block_input, film_mlp, modulate, shared_skips
from ._layers import DPT_OPTIONS, DPTBase, MemoryQueries, value_activation, vggt_memory

__all__ = ["DPTHead", "SymmetryHead", "SymmetryHeadConfig"]

SDFActivation = Literal["linear", "inv_log"]
_FILM_TARGETS = ("path", "skip", "lateral", "none")
ValueActivation = Literal["linear", "inv_log", "exp"]


class DPTHead(DPTBase):
    """A single-instance DPT head (VGGT's point/depth-head layout), written for symplane.

    Maps a backbone's token list to one dense map per frame: ``output_dim - 1`` value channels
    and a confidence ``1 + exp(·)``. Module names follow VGGT's ``DPTHead``.

    Parameters
    ----------
    dim_in : int
        Token width (2048 for VGGT: frame and global attention outputs concatenated).
    output_dim : int
        Channels of the last 1×1 convolution; the last one is the confidence.
    activation : {"inv_log", "linear", "exp"}
        Activation of the value channels.
    features : int
        Fusion width F (multiple of 4).
    out_channels : sequence of 4 int
        Widths of the 4 pyramid levels.
    intermediate_layer_idx : sequence of 4 int
        Token layers feeding the 4 levels.
    patch_size : int
        Patch size of the backbone; image sides must be multiples of it.
    pos_embed : bool
        Add a sine/cosine image-plane embedding (×0.1) to the levels and the upsampled map.
    down_ratio : int
        Output at ``H/down_ratio × W/down_ratio``.

    Shapes
    ------
    - ``aggregated_tokens_list``: L tensors ``[B, S, patch_start_idx + (H/p)(W/p), dim_in]``
    - ``images``: ``[B, S, 3, H, W]`` (used only for its shape)
    - returns ``(values [B, S, H, W, output_dim - 1], conf [B, S, H, W])``

    Raises
    ------
    InvalidArgumentError
        Bad options or inputs, as for :class:`SymmetryHead`; ``NonFiniteInputError`` if an
        output is not finite (see :meth:`SymmetryHead.forward`).

    Examples
    --------
    >>> import torch
    >>> from symplane.torch import DPTHead
    >>> head = DPTHead(dim_in=8, features=8, out_channels=(4, 4, 8, 8),
    ...                intermediate_layer_idx=(0, 1, 2, 3))
    >>> tokens = [torch.randn(1, 1, 5 + 4, 8) for _ in range(4)]
    >>> points, conf = head(tokens, torch.zeros(1, 1, 3, 28, 28), 5)
    >>> tuple(points.shape), tuple(conf.shape), bool((conf >= 1).all())
    ((1, 1, 28, 28, 3), (1, 1, 28, 28), True)
    """

    def __init__(
        self,
        dim_in: int = 2048,
        output_dim: int = 4,
        activation: ValueActivation = "inv_log",
        features: int = 256,
        out_channels: Sequence[int] = (256, 512, 1024, 1024),
        intermediate_layer_idx: Sequence[int] = (4, 11, 17, 23),
        patch_size: int = 14,
        pos_embed: bool = True,
        down_ratio: int = 1,
    ) -> None:
        output_dim = check_int(output_dim, "DPTHead", "output_dim", low=2)
        check_choice(activation, "DPTHead", "activation", choices=("inv_log", "linear", "exp"))
        super().__init__(
            dim_in=dim_in,
            features=features,
            out_channels=out_channels,
            intermediate_layer_idx=intermediate_layer_idx,
            patch_size=patch_size,
            pos_embed=pos_embed,
            down_ratio=down_ratio,
            output_dim=output_dim,
            owner="DPTHead",
        )
        self.activation = activation

    def forward(
        self,
        aggregated_tokens_list: Sequence[Tensor],
        images: Tensor | None = None,
        patch_start_idx: int = 5,
        *,
        image_size: tuple[int, int] | None = None,
    ) -> tuple[Tensor, Tensor]:
        """Dense values and confidence from a VGGT-layout token list.

        Parameters
        ----------
        aggregated_tokens_list : list of Tensor
            The backbone's per-layer tokens.
        images : Tensor, optional
            The input images (shape only); exactly one of ``images`` and ``image_size``.
        patch_start_idx : int
            Index of the first patch token (5 for VGGT: camera + 4 register tokens).
        image_size : (int, int), optional
            ``(H, W)`` instead of ``images``.

        Returns
        -------
        (Tensor, Tensor)
            Values and confidence.

        Shapes
        ------
        - returns ``[B, S, H', W', output_dim - 1]`` and ``[B, S, H', W']``
        """
        func = "DPTHead.forward"
        hw = image_hw(images, image_size, self.patch_size, func=func)
        grids, b, s, _, _ = self.layer_grids(aggregated_tokens_list, patch_start_idx, hw, func)
        vals, conf = self._maps(self.reassemble(grids), hw)
        check_outputs_finite(func, (vals, conf), {"aggregated_tokens_list": aggregated_tokens_list})
        return vals.reshape(b, s, *vals.shape[1:]), conf.reshape(b, s, *conf.shape[1:])

    def forward_features(
        self, grid_features: Sequence[Tensor], image_size: tuple[int, int]
    ) -> tuple[Tensor, Tensor]:
        """From 4 token grids ``[N, dim_in, ph, pw]``: values and confidence.

        Parameters
        ----------
        grid_features : sequence of 4 Tensor
            Patch tokens as image-shaped grids.
        image_size : (int, int)
            ``(H, W)`` of the input image.

        Returns
        -------
        (Tensor, Tensor)
            Values and confidence.

        Shapes
        ------
        - ``grid_features[k]``: ``[N, dim_in, ph, pw]``
        - returns ``[N, H', W', output_dim - 1]`` and ``[N, H', W']``
        """
        func = "DPTHead.forward_features"
        self.check_grids(grid_features, func)
        hw = check_size_pair(image_size, func)
        vals, conf = self._maps(self.reassemble(grid_features), hw)
        check_outputs_finite(func, (vals, conf), {"grid_features": grid_features})
        return vals, conf

    def forward_pyramid(
        self, pyramid: Sequence[Tensor], image_size: tuple[int, int]
    ) -> tuple[Tensor, Tensor]:
        """From a 4-level feature pyramid ``[N, out_channels[k], h_k, w_k]`` (fine to coarse).

        Parameters
        ----------
        pyramid : sequence of 4 Tensor
            Feature maps of any backbone, finest first.
        image_size : (int, int)
            ``(H, W)`` of the output before ``down_ratio``.

        Returns
        -------
        (Tensor, Tensor)
            Values and confidence.

        Shapes
        ------
        - ``pyramid[k]``: ``[N, out_channels[k], h_k, w_k]``
        - returns ``[N, H', W', output_dim - 1]`` and ``[N, H', W']``
        """
        func = "DPTHead.forward_pyramid"
        self.check_pyramid(pyramid, func)
        vals, conf = self._maps(pyramid, check_size_pair(image_size, func))
        check_outputs_finite(func, (vals, conf), {"pyramid": pyramid})
        return vals, conf

    def _maps(
        self, pyramid: Sequence[Tensor], image_size: tuple[int, int]
    ) -> tuple[Tensor, Tensor]:
        """Values and confidence from checked pyramid levels."""
        z = self.fuse(self.laterals(pyramid), self.out_hw(image_size))
        o = self.output_maps(z).permute(0, 2, 3, 1)
        vals = value_activation(o[..., :-1], self.activation)
        conf = 1.0 + torch.exp(o[..., -1])
        return vals, conf


@dataclass(frozen=True)
class SymmetryHeadConfig:
    """The hyper-parameters of :class:`SymmetryHead`, with the paper's defaults in one place.

    As in Hugging Face's model configs: ``SymmetryHead(config)``, or keywords, which override the
    config's fields (``SymmetryHead(config, num_queries=4)``). The defaults are the paper's
    (Sec. 4.2, Suppl. A.2: M = 8 queries, a 3-layer decoder of width 256 on VGGT's final-layer
    tokens, FiLM on the fused path before each fusion block). Values are checked when a head is
    built, not here; :meth:`to_dict` and :meth:`from_dict` give a plain dict for checkpoints.

    Attributes
    ----------
    dim_in : int
        Token width of the backbone (2048 for VGGT).
    num_queries : int
        Number of instance queries M.
    embed_dim : int
        Decoder width E (a multiple of ``num_heads`` and of 4).
    decoder_layers, num_heads, ffn_dim, dropout
        Transformer decoder configuration.
    features : int
        DPT fusion width F (a multiple of 4).
    out_channels : sequence of 4 int
        Widths of the pyramid levels.
    intermediate_layer_idx : sequence of 4 int
        Token layers feeding the pyramid.
    memory_layer_idx : int
        Token layer used as decoder memory (-1: the last).
    memory_include_special_tokens : bool
        Also give the camera/register tokens to the decoder (with zero positions).
    memory_dim : int, optional
        Width of memory tokens given to :meth:`forward_features` / :meth:`forward_pyramid`
        (default ``dim_in``).
    patch_size : int
        Backbone patch size.
    pos_embed : bool
        Sine/cosine image-plane embeddings on the levels and on the upsampled map.
    film_mlp_hidden : int
        Hidden width of the FiLM MLP (unused with ``film_target="none"``).
    film_init : {"zero", "small"}
        Last FiLM layer zero (adaLN-Zero) or ``normal(std=1e-3)`` (unused with ``"none"``).
    film_target : {"path", "skip", "lateral", "none"}
        What FiLM modulates in fusion block k, which computes ``x ← RCU2(x + RCU1(L_k))``:
        ``"path"`` (default; the paper's Eqs. 4–5) the running input, ``FiLM(LN(x)) +
        RCU1(L_k)``; ``"skip"`` the refined skip, ``x + FiLM(LN(RCU1(L_k)))``; ``"lateral"``
        the lateral, ``x + RCU1(FiLM(LN(L_k)))``. The coarsest block (no skip) always sees
        ``FiLM(LN(L_4))``. ``"skip"`` and ``"lateral"`` are variants, not the paper's. With
        ``"path"`` and ``"skip"``, ``RCU1`` runs once per frame and is shared by the instances.
        ``"skip"`` has the same multiply-accumulates as ``"path"`` and, with the per-instance
        ``LN`` of ``"path"`` computed by batched products, about the same time (8.04 s against
        7.79 s for ``"path"`` at M = 8, VGGT's size, chunks of 2, same run, on this project's
        CPU: ``benchmarks/bench_head.py``); ``"lateral"`` runs ``RCU1`` per instance and costs
        more (37 % more multiply-accumulates). ``"none"``: no FiLM, the "w/o FiLM" ablation.
    sdf_activation : {"linear", "inv_log"}
        Activation of the signed-distance channel.
    cls_hidden : int
        Hidden width of the classification MLP.
    cls_prior : float, optional
        Initialise the logit bias to ``log(p / (1 - p))``.
    down_ratio : int
        Output at ``H/down_ratio × W/down_ratio``.
    checkpoint_fusion : bool
        Recompute the per-instance stages in the backward pass (saves memory when training);
        with ``film_target="none"``, the single fusion and output pass.
    instance_chunk_size : int, optional
        Instances per fused batch (None: all M at once). Validated but ignored with
        ``film_target="none"``, which has no per-instance dense work.

    Examples
    --------
    >>> from symplane.torch import SymmetryHeadConfig
    >>> cfg = SymmetryHeadConfig(num_queries=4)
    >>> cfg.num_queries, cfg.embed_dim, cfg.film_target
    (4, 256, 'path')
    >>> SymmetryHeadConfig.from_dict(cfg.to_dict()) == cfg
    True
    """

    dim_in: int = 2048
    num_queries: int = 8
    embed_dim: int = 256
    decoder_layers: int = 3
    num_heads: int = 8
    ffn_dim: int = 2048
    dropout: float = 0.0
    features: int = 256
    out_channels: tuple[int, ...] = (256, 512, 1024, 1024)
    intermediate_layer_idx: tuple[int, ...] = (4, 11, 17, 23)
    memory_layer_idx: int = -1
    memory_include_special_tokens: bool = False
    memory_dim: int | None = None
    patch_size: int = 14
    pos_embed: bool = True
    film_mlp_hidden: int = 256
    film_init: Literal["zero", "small"] = "zero"
    film_target: FiLMTarget = "path"
    sdf_activation: SDFActivation = "linear"
    cls_hidden: int = 128
    cls_prior: float | None = None
    down_ratio: int = 1
    checkpoint_fusion: bool = False
    instance_chunk_size: int | None = None

    def to_dict(self) -> dict[str, Any]:
        """The fields as a dict of plain Python values (tuples as lists), for a checkpoint."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> SymmetryHeadConfig:
        """The config of a dict from :meth:`to_dict`; unknown keys are an error naming them."""
        return cls._resolve(None, values, "SymmetryHeadConfig.from_dict")

    @classmethod
    def _resolve(
        cls, config: SymmetryHeadConfig | None, overrides: Mapping[str, Any], func: str
    ) -> SymmetryHeadConfig:
        """``config`` (default: the defaults) with ``overrides`` by field name."""
        if config is not None and not isinstance(config, SymmetryHeadConfig):
            raise ArgumentTypeError(
                f"{func}: `config` must be a SymmetryHeadConfig; got {type(config).__name__}"
            )
        if not isinstance(overrides, Mapping):
            raise ArgumentTypeError(
                f"{func}: `values` must be a mapping; got {type(overrides).__name__}"
            )
        base = SymmetryHeadConfig() if config is None else config
        known = {f.name for f in fields(cls)}
        unknown = sorted(str(k) for k in overrides if k not in known)
        if unknown:
            raise ArgumentTypeError(
                f"{func}: unknown option(s) {', '.join(map(repr, unknown))}; the options are the "
                f"fields of SymmetryHeadConfig: {', '.join(sorted(known))}"
            )
        values: dict[str, Any] = {
            str(k): tuple(v) if isinstance(v, list) else v for k, v in overrides.items()
        }
        return replace(base, **values)


class SymmetryHead(DPTBase):
    """ArchSym's symmetry head: per instance query, a signed-distance map, confidence and logit.

    The shared part runs once per frame: 4 token layers → ``norm`` → ``projects`` (+ positions)
    → ``resize_layers`` → ``scratch.layer*_rn`` gives laterals ``L_k``. The decoder memory is the
    final-layer patch tokens (``mem_norm``, ``mem_proj``, with 2-D sine/cosine positions on the
    keys); ``num_queries`` learned queries run through a pre-norm transformer decoder; a 2-layer
    MLP (``film``) maps each refined query to 4 (γ, β) pairs, one per fusion block, with its last
    layer zero-initialised so that every instance starts as the same DPT head. With the default
    ``film_target="path"`` (the paper's Eqs. 4–5) each instance modulates the running fused
    feature G entering each fusion block, ``G̃ = (1 + γ_k)·LN(G) + β_k`` with ``LN`` a per-pixel
    LayerNorm over channels without affine parameters, then ``G ← FusionBlock(G̃, L_k)``; the
    coarsest block's input is ``LN(L_4)``. ``"skip"`` and ``"lateral"`` move the modulation to
    the refined skip or to the lateral of each block (see ``film_target``). Instances are folded
    into the batch and pass the DPT fusion and output convolutions together (or
    ``instance_chunk_size`` at a time, optionally with gradient checkpointing; chunking does not
    change the result). Channel 0 of the last convolution is the signed distance, channel 1 the
    confidence ``1 + exp(·) ≥ 1``; the logit is a 2-layer MLP on the global average of the last
    upsampled feature map.

    ``film_target="none"`` is the paper's "w/o FiLM" ablation (Table A2): no ``film`` MLP
    (``self.film is None``), no LayerNorm, one plain DPT fusion per frame over the laterals
    (exactly :class:`DPTHead`'s), and a last convolution with 2·M channels: channel ``i`` is
    the signed distance of query ``i`` and channel ``M + i`` its confidence (``i < M``). The
    queries still run through the decoder; the logit is ``cls(query)``, a 2-layer MLP on each
    refined query (input width ``embed_dim``). The outputs keep the keys, shapes and
    activations of the other modes, except ``"film"``, which does not exist.

    Parameters
    ----------
    config : SymmetryHeadConfig, optional
        The hyper-parameters (default: :class:`SymmetryHeadConfig`'s, the paper's); each field is
        documented there.
    **overrides
        Fields of the config given by name, which replace the config's (``SymmetryHead(dim_in=
        1024)`` is ``SymmetryHead(SymmetryHeadConfig(dim_in=1024))``).

    Shapes
    ------
    - ``aggregated_tokens_list``: L tensors ``[B, S, P, dim_in]``, ``P = patch_start_idx +
      (H/patch_size)·(W/patch_size)``, patches row-major
    - ``"sdf"``, ``"conf"``: ``[B, M, H', W']`` (``[B, S, M, H', W']`` when S > 1)
    - ``"logits"``: ``[B, M]``; ``"queries"``: ``[B, M, E]``; ``"film"``: ``[B, M, 4, 2, F]``
      (not with ``film_target="none"``)

    Raises
    ------
    InvalidArgumentError
        If an option is out of range or not one of its choices (``ArgumentTypeError`` if of the
        wrong type: a float or bool for an int, a non-bool flag); ``ShapeError`` for a sequence
        option without 4 entries.

    Examples
    --------
    >>> import torch
    >>> from symplane.torch import SymmetryHead
    >>> head = SymmetryHead(dim_in=16, num_queries=3, embed_dim=16, decoder_layers=1,
    ...                     num_heads=2, ffn_dim=32, features=8, out_channels=(4, 4, 8, 8),
    ...                     film_mlp_hidden=8, cls_hidden=8)
    >>> tokens = [torch.randn(2, 1, 5 + 2 * 3, 16) for _ in range(24)]   # VGGT layout
    >>> out = head(tokens, torch.zeros(2, 1, 3, 28, 42), patch_start_idx=5)
    >>> tuple(out["sdf"].shape), tuple(out["logits"].shape), bool((out["conf"] >= 1).all())
    ((2, 3, 28, 42), (2, 3), True)
    >>> head.film_target
    'path'
    >>> plain = SymmetryHead(dim_in=16, num_queries=3, embed_dim=16, decoder_layers=1,
    ...                      num_heads=2, ffn_dim=32, features=8, out_channels=(4, 4, 8, 8),
    ...                      cls_hidden=8, film_target="none")     # "w/o FiLM"
    >>> out = plain(tokens, image_size=(28, 42))
    >>> plain.film is None, plain.scratch.output_conv2[2].out_channels, tuple(out["sdf"].shape)
    (True, 6, (2, 3, 28, 42))
    """

    #: The config type (Hugging Face's convention): the keywords of the constructor are its fields.
    config_class = SymmetryHeadConfig

    def __init__(self, config: SymmetryHeadConfig | None = None, /, **overrides: Any) -> None:
        owner = "SymmetryHead"
        cfg = SymmetryHeadConfig._resolve(config, overrides, owner)
        #: The hyper-parameters the head was built with (a checkpoint rebuilds it from them).
        self.config = cfg
        film_target = check_choice(cfg.film_target, owner, "film_target", choices=_FILM_TARGETS)
        num_queries = check_int(cfg.num_queries, owner, "num_queries", low=1)
        # "none" has one (sdf, conf) channel pair per query; the others one pair per instance pass
        super().__init__(
            **{name: getattr(cfg, name) for name in DPT_OPTIONS},
            output_dim=2 * num_queries if film_target == "none" else 2,
            owner=owner,
        )
        self.sdf_activation = check_choice(
            cfg.sdf_activation, owner, "sdf_activation", choices=("linear", "inv_log")
        )
        check_choice(cfg.film_init, owner, "film_init", choices=("zero", "small"))
        film_init = cfg.film_init
        self.instance_chunk_size = check_optional_int(
            cfg.instance_chunk_size, owner, "instance_chunk_size", low=1
        )
        cls_prior = cfg.cls_prior
        if cls_prior is not None:
            cls_prior = check_fraction_open(cls_prior, owner, "cls_prior")
        film_mlp_hidden = check_int(cfg.film_mlp_hidden, owner, "film_mlp_hidden", low=1)
        cls_hidden = check_int(cfg.cls_hidden, owner, "cls_hidden", low=1)
        self.num_queries = num_queries
        self.embed_dim = embed_dim = check_int(cfg.embed_dim, owner, "embed_dim", low=1)
        self.memory_layer_idx = check_int(cfg.memory_layer_idx, owner, "memory_layer_idx")
        self.memory_include_special_tokens = check_bool(
            cfg.memory_include_special_tokens, owner, "memory_include_special_tokens"
        )
        self.film_target: FiLMTarget = cfg.film_target
        self.checkpoint_fusion = check_bool(cfg.checkpoint_fusion, owner, "checkpoint_fusion")
        decoder = check_query_decoder(
            owner,
            memory_dim=self.dim_in if cfg.memory_dim is None else cfg.memory_dim,
            embed_dim=embed_dim,
            decoder_layers=cfg.decoder_layers,
            num_heads=cfg.num_heads,
            ffn_dim=cfg.ffn_dim,
            dropout=cfg.dropout,
        )
        self.queries = MemoryQueries(num_queries=num_queries, embed_dim=embed_dim, **decoder)
        features = self.features
        self.film: nn.Sequential | None = None
        if film_target != "none":
            self.film = film_mlp(embed_dim, film_mlp_hidden, features, init=film_init)
        # the logit reads the pooled map Z (F/2 channels), or the query itself without FiLM
        cls_in = embed_dim if film_target == "none" else features // 2
        cls_out = nn.Linear(cls_hidden, 1)  # created first: see film_mlp on the draw order
        self.cls = nn.Sequential(nn.Linear(cls_in, cls_hidden), nn.ReLU(), cls_out)
        if cls_prior is not None:  # a prior p of positives: sigmoid(bias) = p at the start
            nn.init.constant_(cls_out.bias, float(torch.logit(torch.tensor(cls_prior))))

    # -- entry points ------------------------------------------------------------------------
    def forward(
        self,
        aggregated_tokens_list: Sequence[Tensor],
        images: Tensor | None = None,
        patch_start_idx: int = 5,
        *,
        image_size: tuple[int, int] | None = None,
        return_film: bool = False,
    ) -> dict[str, Tensor]:
        """Run on a VGGT-layout token list, called exactly like VGGT's point head.

        Parameters
        ----------
        aggregated_tokens_list : list of Tensor
            The aggregator's per-layer tokens (24 for VGGT).
        images : Tensor, optional
            Input images ``[B, S, 3, H, W]``, used only for their shape.
        patch_start_idx : int
            Index of the first patch token (5 for VGGT).
        image_size : (int, int), optional
            ``(H, W)`` instead of ``images`` (exactly one of the two).
        return_film : bool
            Also return the FiLM parameters under ``"film"`` (an error with
            ``film_target="none"``).

        Returns
        -------
        dict of str to Tensor
            ``"sdf"``, ``"conf"``, ``"logits"``, ``"queries"`` (and ``"film"``).

        Shapes
        ------
        - ``aggregated_tokens_list[i]``: ``[B, S, patch_start_idx + ph·pw, dim_in]``
        - outputs as in the class docstring

        Raises
        ------
        ShapeError
            If the image size is not a multiple of ``patch_size``, a token tensor that the head
            reads has the wrong shape (the message gives the expected token count) or is empty,
            or the list is too short.
        InvalidArgumentError
            If both or neither of ``images`` and ``image_size`` are given, if
            ``aggregated_tokens_list`` is not a list or tuple, or if ``return_film=True`` with
            ``film_target="none"``, which has no FiLM parameters; ``ArgumentTypeError`` for a
            token that is not a real tensor (complex is refused; other dtypes are cast to the
            weights' dtype) or an option of the wrong type.
        NonFiniteInputError
            If an output is not finite (checked by one reduction per output): naming the input
            with NaN/inf, else reporting an overflow (finite input values far too large).
        """
        func = "SymmetryHead.forward"
        return_film = self._check_return_film(return_film, func)
        hw = image_hw(images, image_size, self.patch_size, func=func)
        grids, b, s, ph, pw = self.layer_grids(aggregated_tokens_list, patch_start_idx, hw, func)
        mi, start = self.memory_layer_idx, int(patch_start_idx)
        mem = memory_layer(aggregated_tokens_list, mi, func)
        mem = self.check_tokens(mem, start, ph, pw, func, f"[{mi}]", b, s)
        memory, memory_pos = vggt_memory(
            mem,
            start,
            ph,
            pw=pw,
            include_special=self.memory_include_special_tokens,
            embed_dim=self.embed_dim,
        )
        out = self._run(
            self.reassemble(grids), memory, hw, s=s, memory_pos=memory_pos, return_film=return_film
        )
        check_outputs_finite(func, out, {"aggregated_tokens_list": aggregated_tokens_list})
        return out

    def forward_features(
        self,
        grid_features: Sequence[Tensor],
        memory: Tensor,
        image_size: tuple[int, int],
        *,
        num_frames: int = 1,
        memory_pos: Tensor | None = None,
        return_film: bool = False,
    ) -> dict[str, Tensor]:
        """Run on 4 image-shaped token grids of any ViT backbone and its memory tokens.

        Parameters
        ----------
        grid_features : sequence of 4 Tensor
            Patch tokens of the 4 intermediate layers, as grids (``B·S`` maps).
        memory, image_size, num_frames, memory_pos, return_film
            As in :meth:`forward_pyramid`.

        Returns
        -------
        dict of str to Tensor
            As :meth:`forward`.

        Shapes
        ------
        - ``grid_features[k]``: ``[B·S, dim_in, ph, pw]``; the others as in
          :meth:`forward_pyramid`
        """
        func = "SymmetryHead.forward_features"
        return_film = self._check_return_film(return_film, func)
        self.check_grids(grid_features, func)
        hw, s = self.queries.check_inputs(
            int(grid_features[0].shape[0]), memory, memory_pos, image_size, num_frames, func
        )
        out = self._run(
            self.reassemble(grid_features),
            memory,
            hw,
            s=s,
            memory_pos=memory_pos,
            return_film=return_film,
        )
        inputs = {"grid_features": grid_features, "memory": memory, "memory_pos": memory_pos}
        check_outputs_finite(func, out, inputs)
        return out

    def forward_pyramid(
        self,
        pyramid: Sequence[Tensor],
        memory: Tensor,
        image_size: tuple[int, int],
        *,
        num_frames: int = 1,
        memory_pos: Tensor | None = None,
        return_film: bool = False,
    ) -> dict[str, Tensor]:
        """Run on a 4-level feature pyramid (finest first) and memory tokens from any backbone.

        Parameters
        ----------
        pyramid : sequence of 4 Tensor
            Feature maps with ``out_channels[k]`` channels; any sizes, finest first.
        memory : Tensor
            Decoder memory tokens.
        image_size : (int, int)
            ``(H, W)`` of the output before ``down_ratio``.
        num_frames : int
            Frames S per batch element (the pyramid holds ``B·S`` maps).
        memory_pos : Tensor, optional
            Positions added to the memory keys (default none).
        return_film : bool
            Also return the FiLM parameters.

        Returns
        -------
        dict of str to Tensor
            As :meth:`forward`.

        Shapes
        ------
        - ``pyramid[k]``: ``[B·S, out_channels[k], h_k, w_k]``; ``memory``: ``[B, N, memory_dim]``;
          ``memory_pos``: ``[B or 1, N, E]``

        Raises
        ------
        ShapeError
            On inconsistent shapes.
        InvalidArgumentError
            If ``return_film=True`` with ``film_target="none"``, or an input has the wrong
            type, as in :meth:`forward`.
        NonFiniteInputError
            If an output is not finite, as in :meth:`forward`.

        Examples
        --------
        >>> import torch
        >>> from symplane.torch import SymmetryHead
        >>> head = SymmetryHead(dim_in=8, num_queries=2, embed_dim=8, decoder_layers=1,
        ...                     num_heads=2, ffn_dim=16, features=8, out_channels=(4, 4, 4, 4),
        ...                     film_mlp_hidden=8, cls_hidden=8, memory_dim=12)
        >>> pyramid = [torch.randn(1, 4, 16 // 2**k, 16 // 2**k) for k in range(4)]
        >>> out = head.forward_pyramid(pyramid, torch.randn(1, 10, 12), (32, 32))
        >>> tuple(out["sdf"].shape), tuple(out["queries"].shape)
        ((1, 2, 32, 32), (1, 2, 8))
        """
        func = "SymmetryHead.forward_pyramid"
        return_film = self._check_return_film(return_film, func)
        self.check_pyramid(pyramid, func)
        hw, s = self.queries.check_inputs(
            int(pyramid[0].shape[0]), memory, memory_pos, image_size, num_frames, func
        )
        out = self._run(pyramid, memory, hw, s=s, memory_pos=memory_pos, return_film=return_film)
        check_outputs_finite(
            func, out, {"pyramid": pyramid, "memory": memory, "memory_pos": memory_pos}
        )
        return out

    def _run(
        self,
        pyramid: Sequence[Tensor],
        memory: Tensor,
        image_size: tuple[int, int],
        s: int,
        memory_pos: Tensor | None,
        return_film: bool,
    ) -> dict[str, Tensor]:
        """The head on checked inputs: pyramid levels, memory, ``(H, W)``, S frames."""
        b = int(memory.shape[0])
        out_hw = self.out_hw(image_size)
        m = self.num_queries
        if self.film is None:  # film_target="none": one plain DPT pass per frame
            l1, l2, l3, l4 = self.laterals(pyramid)
            queries = self.queries(memory, memory_pos)  # [B, M, E]
            # instance_chunk_size has nothing to chunk here; checkpointing covers the one pass
            if self.checkpoint_fusion and torch.is_grad_enabled():
                o: Tensor = checkpoint(
                    self._plain_maps, l1, l2, l3, l4, out_hw, use_reentrant=False
                )
            else:
                o = self._plain_maps(l1, l2, l3, l4=l4, out_hw=out_hw)  # [B·S, 2M, H', W']
            sdf = value_activation(o[:, :m], self.sdf_activation)
            conf = 1.0 + torch.exp(o[:, m:])
            return self._outputs(
                sdf, conf, self.cls(queries)[..., 0], queries=queries, b=b, s=s, out_hw=out_hw
            )
        sc = self.scratch
        blocks = (sc.refinenet1, sc.refinenet2, sc.refinenet3)
        shared = shared_skips(blocks, self.laterals(pyramid), self.film_target)
        queries = self.queries(memory, memory_pos)  # [B, M, E]
        film = self.film(queries).reshape(b, m, 4, 2, self.features)
        film_frames = film[:, None].expand(b, s, m, 4, 2, self.features).reshape(b * s, m, 4, 2, -1)
        chunk = m if self.instance_chunk_size is None else min(self.instance_chunk_size, m)
        sdfs, confs, logits = [], [], []
        for m0 in range(0, m, chunk):
            fp = film_frames[:, m0 : m0 + chunk]
            if self.checkpoint_fusion and torch.is_grad_enabled():
                res = checkpoint(self._instances, fp, *shared, out_hw, use_reentrant=False)
            else:
                res = self._instances(fp, *shared, out_hw)
            sdfs.append(res[0])
            confs.append(res[1])
            logits.append(res[2])
        sdf = torch.cat(sdfs, dim=1)  # [B·S, M, H', W']
        conf = torch.cat(confs, dim=1)
        # one logit per query and image: the mean of its frames' logits
        logit = torch.cat(logits, dim=1).reshape(b, s, m).mean(dim=1)
        out = self._outputs(sdf, conf, logit, queries=queries, b=b, s=s, out_hw=out_hw)
        if return_film:
            out["film"] = film
        return out

    def _outputs(
        self,
        sdf: Tensor,
        conf: Tensor,
        logit: Tensor,
        queries: Tensor,
        b: int,
        s: int,
        out_hw: tuple[int, int],
    ) -> dict[str, Tensor]:
        """The output dict from ``[B·S, M, H', W']`` maps (``[B, S, M, H', W']`` when S > 1)."""
        if s > 1:
            sdf = sdf.reshape(b, s, self.num_queries, *out_hw)
            conf = conf.reshape(b, s, self.num_queries, *out_hw)
        return {"sdf": sdf, "conf": conf, "logits": logit, "queries": queries}

    def _check_return_film(self, return_film: bool, func: str) -> bool:
        if check_bool(return_film, func, "return_film") and self.film is None:
            raise InvalidArgumentError(
                f"{func}: `return_film=True` needs FiLM parameters, but this head was built "
                f"with film_target='none' (no FiLM); pass return_film=False"
            )
        return bool(return_film)

    def _plain_maps(
        self, l1: Tensor, l2: Tensor, l3: Tensor, l4: Tensor, out_hw: tuple[int, int]
    ) -> Tensor:
        """``film_target="none"``: DPT fusion of the laterals and ``output_conv2`` (2·M maps)."""
        return self.output_maps(self.fuse((l1, l2, l3, l4), out_hw))

    # -- per-instance stages -----------------------------------------------------------------
    def _instances(
        self, film: Tensor, s1: Tensor, s2: Tensor, s3: Tensor, s4: Tensor, out_hw: tuple[int, int]
    ) -> tuple[Tensor, Tensor, Tensor]:
        """FiLM, fusion and output for ``Mc`` instances: film ``[N, Mc, 4, 2, F]``."""
        n, mc = int(film.shape[0]), int(film.shape[1])
        shared = (s1, s2, s3, s4)
        target = self.film_target
        x = self.fuse_blocks(
            modulate(film, 3, s4),
            [t.shape[2:] for t in shared],
            lambda x, k, block: film_block_input(target, film, shared, x=x, k=k, block=block),
        )
        z = self.output_features(x, out_hw)  # [N·Mc, F/2, H', W']
        logit = self.cls(z.mean(dim=(2, 3)))[:, 0].reshape(n, mc)
        o = self.output_maps(z)
        sdf = value_activation(o[:, 0], self.sdf_activation).reshape(n, mc, *out_hw)
        conf = (1.0 + torch.exp(o[:, 1])).reshape(n, mc, *out_hw)
        return sdf, conf, logit
