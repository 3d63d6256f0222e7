"""The optional frozen-VGGT code path: weight loading and a frozen-backbone detector.

VGGT (``facebookresearch/vggt``) is not on PyPI and its weights are not bundled; nothing here
imports it. With VGGT installed, the paper's setup is::

    from vggt.models.vggt import VGGT                      # not a symplane dependency
    vggt = VGGT.from_pretrained("facebook/VGGT-1B")        # downloads ~5 GB
    head = SymmetryHead()                                  # VGGT's defaults
    report = load_vggt_point_head(head, vggt.state_dict()) # optional warm start
    model = FrozenBackboneDetector(vggt.aggregator, head, point_head=vggt.point_head)
    out = model(images)            # [B, 1, 3, 518, 518] in [0, 1]; gradients only in `head`

``images`` must be in ``[0, 1]`` (the aggregator normalises them itself) with sides multiples of
14. The same wrapper runs symplane's small :class:`~symplane.torch.TinyAggregator`, which has
VGGT's output layout, so the examples exercise this exact path on a CPU.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import torch
from torch import Tensor, nn

from .._internal.checks import check_int
from .._internal.optional import require
from ..errors import ArgumentTypeError
from ._checks import check_bool, check_images, check_int_seq, check_module, check_state_dict

__all__ = [
    "FrozenBackboneDetector",
    "VGGTLoadReport",
    "build_vggt",
    "load_vggt_point_head",
    "vggt_head_config",
]


#: How many names of each kind a message lists before "and N more".
_LISTED = 8


def key_differences(
    missing: Sequence[str],
    unexpected: Sequence[str],
    mismatched: Sequence[tuple[str, tuple[int, ...], tuple[int, ...]]],
) -> list[str]:
    """``["missing a, b", "unexpected c", "mis-shaped d (3,) instead of (4,)"]``, kinds present.

    Each kind lists its first :data:`_LISTED` names, then how many more; shared by the load
    reports of a checkpoint and of VGGT weights.
    """

    def listed(names: Sequence[str]) -> str:
        more = len(names) - _LISTED
        return ", ".join(names[:_LISTED]) + (f" and {more} more" if more > 0 else "")

    parts = []
    if missing:
        parts.append(f"missing {listed(missing)}")
    if unexpected:
        parts.append(f"unexpected {listed(unexpected)}")
    if mismatched:
        shown = [f"{n} {tuple(a)} instead of {tuple(b)}" for n, a, b in mismatched]
        parts.append(f"mis-shaped {listed(shown)}")
    return parts


@dataclass(frozen=True, slots=True)
class VGGTLoadReport:
    """What :func:`load_vggt_point_head` did.

    Attributes
    ----------
    used : tuple of str
        Head keys that were loaded (names after prefix stripping).
    ignored : tuple of str
        Keys of the given dict that were not loaded: other modules of VGGT (keys without the
        prefix), and the ``unexpected`` and ``mismatched`` ones.
    missing : tuple of str
        Head keys left at their initial values (decoder, FiLM, classifier, ...).
    unexpected : tuple of str
        Point-head keys (prefix stripped) that the head does not have.
    mismatched : tuple of (str, tuple, tuple)
        ``(name, shape given, shape in the head)`` of point-head tensors of another shape
        (e.g. ``scratch.output_conv2.2.weight``: VGGT's 4 outputs against the head's 2).

    Shapes
    ------
    - each attribute: a tuple of key names (``mismatched``: of triples)

    Examples
    --------
    >>> r = VGGTLoadReport(("a",), ("aggregator.t", "point_head.b"), ("c",), ("b",), ())
    >>> r.describe()
    'loaded 1 tensors; missing c; unexpected b; 1 keys of other modules ignored'
    """

    used: tuple[str, ...]
    ignored: tuple[str, ...]
    missing: tuple[str, ...]
    unexpected: tuple[str, ...] = ()
    mismatched: tuple[tuple[str, tuple[int, ...], tuple[int, ...]], ...] = ()

    def describe(self) -> str:
        """One line: how many tensors loaded, then each kind of difference by name.

        Returns
        -------
        str
            E.g. ``"loaded 60 tensors; missing queries.query_embed.weight, ...; mis-shaped
            scratch.output_conv2.2.weight (4, 32, 1, 1) instead of (2, 32, 1, 1)"``.
        """
        parts = [f"loaded {len(self.used)} tensors"]
        parts += key_differences(self.missing, self.unexpected, self.mismatched)
        other = len(self.ignored) - len(self.unexpected) - len(self.mismatched)
        if other:
            parts.append(f"{other} keys of other modules ignored")
        return "; ".join(parts)


def load_vggt_point_head(
    head: nn.Module, state_dict: Mapping[str, Tensor], *, prefix: str | None = None
) -> VGGTLoadReport:
    """Initialise a head's DPT parts from VGGT point-head weights, matching names and shapes.

    Accepts either the point head's own state dict (``norm.weight``, ``projects.0.weight``,
    ``scratch.refinenet1.out_conv.weight``, ...) or a whole VGGT state dict, whose point-head keys
    start with ``"point_head."`` (detected automatically, or given as ``prefix``). A key is
    loaded when the head has a parameter or buffer of that name and shape; nothing else changes.

    Parameters
    ----------
    head : nn.Module
        A :class:`~symplane.torch.SymmetryHead` or :class:`~symplane.torch.DPTHead`.
    state_dict : mapping of str to Tensor
        The weights.
    prefix : str, optional
        Prefix of the point-head keys (default: ``"point_head."`` if any key has it, else
        none).

    Returns
    -------
    VGGTLoadReport
        Used, ignored and missing keys, and the point-head keys the head lacks (unexpected)
        or has in another shape (mismatched), each by name; ``report.describe()`` says it in
        one line.

    Shapes
    ------
    - loaded tensors keep the head's shapes

    Raises
    ------
    ArgumentTypeError
        If ``head`` is not an ``nn.Module``, ``state_dict`` not a mapping of str to tensors, or
        ``prefix`` neither None nor a str.

    Examples
    --------
    >>> import torch
    >>> from symplane.torch import DPTHead, SymmetryHead, load_vggt_point_head
    >>> cfg = dict(dim_in=8, features=8, out_channels=(4, 4, 8, 8))
    >>> vggt_like = {f"point_head.{k}": v for k, v in DPTHead(**cfg).state_dict().items()}
    >>> vggt_like["aggregator.camera_token"] = torch.zeros(1, 2, 1, 8)
    >>> head = SymmetryHead(**cfg, num_queries=2, embed_dim=8, num_heads=2, ffn_dim=8,
    ...                     film_mlp_hidden=8, cls_hidden=8)
    >>> report = load_vggt_point_head(head, vggt_like)
    >>> len(report.used), len(report.ignored), report.ignored[0]
    (60, 3, 'point_head.scratch.output_conv2.2.weight')
    >>> report.mismatched[0]
    ('scratch.output_conv2.2.weight', (4, 32, 1, 1), (2, 32, 1, 1))
    >>> report.unexpected, len(report.missing) > 0
    ((), True)
    """
    func = "load_vggt_point_head"
    check_module(head, func, "head")
    check_state_dict(state_dict, func)
    if prefix is None:
        prefix = "point_head." if any(k.startswith("point_head.") for k in state_dict) else ""
    elif not isinstance(prefix, str):
        raise ArgumentTypeError(
            f"{func}: `prefix` must be a str or None; got {type(prefix).__name__} {prefix!r}"
        )
    own = head.state_dict()
    used: list[str] = []
    ignored: list[str] = []
    unexpected: list[str] = []
    mismatched: list[tuple[str, tuple[int, ...], tuple[int, ...]]] = []
    updates: dict[str, Tensor] = {}
    for key, value in state_dict.items():
        if not key.startswith(prefix):
            ignored.append(key)
            continue
        name = key[len(prefix) :]
        target = own.get(name)
        if target is None:
            ignored.append(key)
            unexpected.append(name)
            continue
        if tuple(target.shape) != tuple(value.shape):
            ignored.append(key)
            mismatched.append((name, tuple(value.shape), tuple(target.shape)))
            continue
        updates[name] = value
        used.append(name)
    with torch.no_grad():
        for name, value in updates.items():
            own[name].copy_(value.to(own[name].dtype))
    done = set(used)
    missing = tuple(k for k in own if k not in done)
    return VGGTLoadReport(
        tuple(used), tuple(ignored), missing, tuple(unexpected), tuple(mismatched)
    )


def _vggt_layers(depth: int) -> tuple[int, int, int, int]:
    """VGGT's DPT layers (4, 11, 17, 23) of 24, spread alike over ``depth`` blocks."""
    if depth == 24:
        return 4, 11, 17, 23
    idx = [round(k * (depth - 1) / 3) for k in range(4)]
    return idx[0], idx[1], idx[2], idx[3]


def vggt_head_config(
    *,
    embed_dim: int = 1024,
    depth: int = 24,
    features: int = 256,
    out_channels: Sequence[int] = (256, 512, 1024, 1024),
    patch_size: int = 14,
) -> dict[str, Any]:
    """The :class:`~symplane.torch.SymmetryHead` arguments that fit a VGGT of this size.

    Parameters
    ----------
    embed_dim, depth : int
        The aggregator's width and number of blocks (VGGT-1B: 1024 and 24).
    features, out_channels, patch_size
        The point head's (VGGT-1B: 256, ``(256, 512, 1024, 1024)``, 14).

    Returns
    -------
    dict
        ``dim_in``, ``features``, ``out_channels``, ``intermediate_layer_idx``, ``patch_size``.

    Raises
    ------
    InvalidArgumentError
        If a size is not a positive int.

    Shapes
    ------
    - not applicable

    Examples
    --------
    >>> vggt_head_config()["intermediate_layer_idx"]
    (4, 11, 17, 23)
    >>> vggt_head_config(embed_dim=64, depth=4, features=32, out_channels=(16, 32, 64, 64))
    ... # doctest: +NORMALIZE_WHITESPACE
    {'dim_in': 128, 'features': 32, 'out_channels': (16, 32, 64, 64),
     'intermediate_layer_idx': (0, 1, 2, 3), 'patch_size': 14}
    """
    func = "vggt_head_config"
    e = check_int(embed_dim, func, "embed_dim", low=1)
    d = check_int(depth, func, "depth", low=1)
    return {
        "dim_in": 2 * e,
        "features": check_int(features, func, "features", low=1),
        "out_channels": check_int_seq(out_channels, func, "out_channels", length=4, low=1),
        "intermediate_layer_idx": _vggt_layers(d),
        "patch_size": check_int(patch_size, func, "patch_size", low=1),
    }


def build_vggt(
    *,
    img_size: int = 518,
    patch_size: int = 14,
    embed_dim: int = 1024,
    depth: int = 24,
    num_heads: int = 16,
    patch_embed: str = "dinov2_vitl14_reg",
    features: int = 256,
    out_channels: Sequence[int] = (256, 512, 1024, 1024),
) -> nn.Module:
    """VGGT's own aggregator and point head, from the ``vggt`` package, at any size.

    The module has VGGT's ``aggregator`` and ``point_head`` under VGGT's names, so a VGGT
    state dict loads into it (``load_state_dict(state, strict=False)``: the camera, depth and
    track heads' keys are the only unexpected ones) and :class:`FrozenBackboneDetector` runs
    it. The defaults are VGGT-1B's; a small width (``embed_dim=64, depth=4, num_heads=4,
    patch_embed="conv"``) builds the same architecture in a few megabytes, to test the code
    path on a CPU. The DPT layers are VGGT's ``(4, 11, 17, 23)`` of 24 blocks, spread alike
    over ``depth`` (:func:`vggt_head_config`). Nothing is downloaded.

    Parameters
    ----------
    img_size, patch_size, embed_dim, depth, num_heads, patch_embed
        ``vggt.models.aggregator.Aggregator``'s arguments (``patch_embed``: ``"conv"`` or one
        of its DINOv2 names).
    features, out_channels
        ``vggt.heads.dpt_head.DPTHead``'s.

    Returns
    -------
    nn.Module
        With ``aggregator`` and ``point_head``.

    Raises
    ------
    ImportError
        Without the ``vggt`` package (``pip install`` it from its repository).
    InvalidArgumentError
        If a size is not a positive int.

    Shapes
    ------
    - ``aggregator(images [B, S, 3, H, W])`` gives VGGT's tokens and patch start

    Examples
    --------
    >>> pytest = __import__("pytest"); _ = pytest.importorskip("vggt")
    >>> small = build_vggt(img_size=56, embed_dim=64, depth=4, num_heads=4, patch_embed="conv",
    ...                    features=32, out_channels=(16, 32, 64, 64))
    >>> sorted({k.split(".")[0] for k in small.state_dict()})
    ['aggregator', 'point_head']
    """
    func = "build_vggt"
    head_cfg = vggt_head_config(
        embed_dim=embed_dim,
        depth=depth,
        features=features,
        out_channels=out_channels,
        patch_size=patch_size,
    )
    check_int(img_size, func, "img_size", low=patch_size)
    check_int(num_heads, func, "num_heads", low=1)
    if not isinstance(patch_embed, str):
        raise ArgumentTypeError(f"{func}: `patch_embed` must be a str; got {patch_embed!r}")
    aggregator_mod = require("vggt.models.aggregator", func)
    dpt_mod = require("vggt.heads.dpt_head", func)
    model = nn.Module()
    model.aggregator = aggregator_mod.Aggregator(
        img_size=img_size,
        patch_size=patch_size,
        embed_dim=embed_dim,
        depth=depth,
        num_heads=num_heads,
        patch_embed=patch_embed,
    )
    model.point_head = dpt_mod.DPTHead(
        dim_in=head_cfg["dim_in"],
        patch_size=patch_size,
        output_dim=4,
        activation="inv_log",
        conf_activation="expp1",
        features=head_cfg["features"],
        out_channels=list(head_cfg["out_channels"]),
        intermediate_layer_idx=list(head_cfg["intermediate_layer_idx"]),
    )
    return model


class FrozenBackboneDetector(nn.Module):
    """A frozen token backbone (VGGT's aggregator or any module with its layout) plus a head.

    The backbone's parameters get ``requires_grad = False`` and it always runs in ``eval()``
    mode under :func:`torch.no_grad` (``train()`` on this wrapper does not switch it back), so
    gradients reach only the head. The optional point head (frozen the same way) supplies the
    point map the signed distances refer to.

    Parameters
    ----------
    backbone : nn.Module
        Called as ``backbone(images) -> (aggregated_tokens_list, patch_start_idx)``.
    head : nn.Module
        Called as ``head(aggregated_tokens_list, images, patch_start_idx) -> dict``.
    point_head : nn.Module, optional
        Called like ``head``, returning ``(points [B, S, H, W, 3], conf [B, S, H, W])``.
    autocast_dtype : torch.dtype, optional
        Run the backbone under autocast with this dtype (e.g. ``torch.bfloat16`` on a GPU); the
        heads always run in their own dtype.

    Shapes
    ------
    - ``images``: ``[B, S, 3, H, W]`` in ``[0, 1]``
    - returns the head's dict, plus ``"points"`` ``[B, H, W, 3]`` and ``"points_conf"``
      ``[B, H, W]`` (``[B, S, ...]`` when S > 1) when a point head is given

    Raises
    ------
    ArgumentTypeError
        If ``backbone``, ``head`` or ``point_head`` is not an ``nn.Module`` (``point_head`` may
        be None), or ``autocast_dtype`` neither None nor a ``torch.dtype``.

    Examples
    --------
    >>> import torch
    >>> from symplane.torch import FrozenBackboneDetector, SymmetryHead, TinyVGGT
    >>> tiny = TinyVGGT(embed_dim=16, depth=2, num_heads=2, features=8)
    >>> head = SymmetryHead(**tiny.head_config(), num_queries=2, embed_dim=8, decoder_layers=1,
    ...                     num_heads=2, ffn_dim=16, film_mlp_hidden=8, cls_hidden=8)
    >>> model = FrozenBackboneDetector(tiny.aggregator, head, point_head=tiny.point_head)
    >>> out = model(torch.rand(1, 1, 3, 28, 28))
    >>> tuple(out["sdf"].shape), tuple(out["points"].shape)
    ((1, 2, 28, 28), (1, 28, 28, 3))
    >>> any(p.requires_grad for p in model.backbone.parameters())
    False
    """

    def __init__(
        self,
        backbone: nn.Module,
        head: nn.Module,
        point_head: nn.Module | None = None,
        *,
        autocast_dtype: torch.dtype | None = None,
    ) -> None:
        super().__init__()
        func = "FrozenBackboneDetector"
        check_module(backbone, func, "backbone")
        check_module(head, func, "head")
        check_module(point_head, func, "point_head", optional=True)
        if autocast_dtype is not None and not isinstance(autocast_dtype, torch.dtype):
            raise ArgumentTypeError(
                f"{func}: `autocast_dtype` must be a torch.dtype or None; got "
                f"{type(autocast_dtype).__name__} {autocast_dtype!r}"
            )
        self.backbone = backbone
        self.head = head
        self.point_head = point_head
        self.autocast_dtype = autocast_dtype
        for frozen in (backbone, point_head):
            if frozen is not None:
                frozen.requires_grad_(False)
                frozen.eval()

    def train(self, mode: bool = True) -> FrozenBackboneDetector:
        """Set the head's mode; the frozen parts stay in ``eval()``.

        Parameters
        ----------
        mode : bool
            Training mode for the head.

        Returns
        -------
        FrozenBackboneDetector
            ``self``.

        Shapes
        ------
        - not applicable

        Raises
        ------
        ArgumentTypeError
            If ``mode`` is not a bool.
        """
        super().train(check_bool(mode, "FrozenBackboneDetector.train", "mode"))
        self.backbone.eval()
        if self.point_head is not None:
            self.point_head.eval()
        return self

    def backbone_outputs(
        self, images: Tensor
    ) -> tuple[list[Tensor], int, Tensor | None, Tensor | None]:
        """Run the frozen parts: tokens, patch start, and the point map with its confidence.

        Parameters
        ----------
        images : Tensor
            Images in ``[0, 1]``, which the backbone normalises itself.

        Returns
        -------
        (list of Tensor, int, Tensor or None, Tensor or None)
            Tokens, ``patch_start_idx``, points, point confidence (None without a point head).

        Shapes
        ------
        - ``images``: ``[B, S, 3, H, W]``; points ``[B, S, H, W, 3]``; confidence ``[B, S, H, W]``
        """
        images = check_images(images, "FrozenBackboneDetector.backbone_outputs", add_batch=False)
        autocast = torch.autocast(
            images.device.type,
            dtype=self.autocast_dtype,
            enabled=self.autocast_dtype is not None,
        )
        with torch.no_grad():
            with autocast:
                tokens, start = self.backbone(images)
            tokens = [t.float() if t.is_floating_point() else t for t in tokens]
            points = conf = None
            if self.point_head is not None:
                points, conf = self.point_head(tokens, images, start)
        return list(tokens), int(start), points, conf

    def forward(self, images: Tensor) -> dict[str, Tensor]:
        """Frozen backbone (and point head) without gradient, then the trainable head.

        Parameters
        ----------
        images : Tensor
            As in :meth:`backbone_outputs`.

        Returns
        -------
        dict of str to Tensor
            The head's outputs, plus ``"points"`` and ``"points_conf"`` with a point head.

        Shapes
        ------
        - see the class docstring

        Raises
        ------
        ShapeError
            If ``images`` is not ``[B, S, 3, H, W]`` (or ``[S, 3, H, W]``) or is empty
            (``ArgumentTypeError`` if not a real tensor); the backbone and the heads check more.
        """
        images = check_images(images, "FrozenBackboneDetector.forward", add_batch=False)
        tokens, start, points, conf = self.backbone_outputs(images)
        out: dict[str, Tensor] = dict(self.head(tokens, images, start))
        if points is not None and conf is not None:
            if points.shape[1] == 1:
                points, conf = points[:, 0], conf[:, 0]
            out["points"] = points
            out["points_conf"] = conf
        return out
