"""Input checks shared by the torch modules: options, tensors, token lists, outputs, targets.

Private module. Every check raises a class from :mod:`symplane.errors` whose message starts with
the public callable's name and names the argument. Type, dtype and shape checks read only
metadata (no device synchronisation); checks of tensor values go through
:func:`symplane._internal.checks.check_finite`, the one place that decides whether such checks run.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from .._internal.checks import (
    check_bool,
    check_finite,
    check_instance,
    check_int,
    check_mapping,
    check_real,
    quote,
    values_finite,
)
from ..errors import (
    ArgumentTypeError,
    InvalidArgumentError,
    NonFiniteInputError,
    ShapeError,
)
from ..options import value_checks_enabled
from ..plane import Plane

__all__ = [
    "SEED_RANGE",
    "check_bool",
    "check_choice",
    "check_dropout",
    "check_fraction_open",
    "check_images",
    "check_int_seq",
    "check_logits_shape",
    "check_mapping",
    "check_module",
    "check_optional_int",
    "check_outputs_finite",
    "check_positive_values",
    "check_query_decoder",
    "check_sequence",
    "check_size_pair",
    "check_state_dict",
    "check_target_maps",
    "check_tensor",
    "check_tensor_list",
    "check_torch_planes",
    "head_outputs",
    "image_hw",
    "memory_layer",
    "optional_count",
    "optional_seed",
    "quote",
    "symmetry_targets",
    "weight",
]


# ------------------------------------------------------------------------------- options
def check_choice(value: Any, func: str, name: str, choices: Sequence[str]) -> str:
    """One of the strings ``choices``."""
    if not isinstance(value, str) or value not in choices:
        listed = ", ".join(repr(c) for c in choices)
        raise InvalidArgumentError(f"{func}: `{name}` must be one of {listed}; got {value!r}")
    return value


def check_optional_int(value: Any, func: str, name: str, *, low: int | None = None) -> int | None:
    """None, or an integer ``>= low``."""
    return None if value is None else check_int(value, func, name, low=low)


def check_fraction_open(value: Any, func: str, name: str) -> float:
    """A probability strictly inside ``(0, 1)``."""
    return check_real(value, func, name, low=0.0, high=1.0, low_open=True, high_open=True)


def check_dropout(value: Any, func: str, name: str = "dropout") -> float:
    """A dropout probability in ``[0, 1]`` (the range :class:`torch.nn.Dropout` accepts)."""
    return check_real(value, func, name, low=0.0, high=1.0)


def check_query_decoder(
    owner: str,
    *,
    memory_dim: Any,
    embed_dim: int,
    decoder_layers: Any,
    num_heads: Any,
    ffn_dim: Any,
    dropout: Any,
) -> dict[str, Any]:
    """The checked options of a head's query decoder (:class:`MemoryQueries`), by name.

    ``embed_dim`` is the head's checked width; it must be a multiple of ``num_heads`` and of 4
    (the 2-D sine/cosine positions split it in four). Returns ``memory_dim``,
    ``decoder_layers``, ``num_heads``, ``ffn_dim`` and ``dropout``.
    """
    out: dict[str, Any] = {
        "memory_dim": check_int(memory_dim, owner, "memory_dim", low=1),
        "decoder_layers": check_int(decoder_layers, owner, "decoder_layers", low=0),
        "num_heads": check_int(num_heads, owner, "num_heads", low=1),
        "ffn_dim": check_int(ffn_dim, owner, "ffn_dim", low=1),
        "dropout": check_dropout(dropout, owner),
    }
    if embed_dim % out["num_heads"] != 0 or embed_dim % 4 != 0:
        raise InvalidArgumentError(
            f"{owner}: `embed_dim` must be a multiple of `num_heads` and of 4; got "
            f"embed_dim = {embed_dim}, num_heads = {out['num_heads']}"
        )
    return out


def check_int_seq(
    value: Any, func: str, name: str, length: int, *, low: int | None = None
) -> tuple[int, ...]:
    """A list or tuple of ``length`` integers, each ``>= low``.

    A wrong length is a :class:`ShapeError` (``"must have 4 entries"``); a non-sequence or a
    non-integer entry an :class:`ArgumentTypeError`.
    """
    if not isinstance(value, list | tuple):
        raise ArgumentTypeError(
            f"{func}: `{name}` must be a list or tuple of {length} integers; got "
            f"{type(value).__name__} {value!r}"
        )
    if len(value) != length:
        raise ShapeError(f"{func}: `{name}` must have {length} entries; got {len(value)}")
    return tuple(check_int(v, func, f"{name}[{i}]", low=low) for i, v in enumerate(value))


def check_size_pair(value: Any, func: str, name: str = "image_size") -> tuple[int, int]:
    """An image size ``(H, W)``: a list or tuple (or ``torch.Size``) of two positive ints."""
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise InvalidArgumentError(
            f"{func}: `{name}` must be a pair (H, W) of positive integers; got {value!r}"
        )
    h, w = (check_int(v, func, name, low=1) for v in value)
    return h, w


def check_module(value: Any, func: str, name: str, *, optional: bool = False) -> nn.Module | None:
    """An :class:`torch.nn.Module` (or None when ``optional``)."""
    if value is None and optional:
        return None
    module: nn.Module = check_instance(value, nn.Module, func, name=name)
    return module


# ------------------------------------------------------------------------------- tensors
def check_tensor(
    x: Any,
    func: str,
    name: str,
    *,
    ndim: int | Iterable[int] | None = None,
    trailing: Sequence[int | None] = (),
    spec: str | None = None,
    real: bool = True,
    floating: bool = False,
) -> Tensor:
    """``x`` itself if it is a tensor of an allowed kind, rank and trailing sizes (metadata only).

    ``ndim`` is the rank or the allowed ranks; ``trailing`` the sizes of the last axes (None:
    any); ``spec`` the expected shape written out for the message. With ``real``, complex
    tensors are refused (their imaginary part would be dropped silently); with ``floating``,
    integer and bool tensors too (else they pass: masks, targets, or inputs the modules cast to
    their weights' dtype).
    """
    q = quote(name)
    if not isinstance(x, Tensor):
        hint = " (convert it with torch.as_tensor)" if isinstance(x, np.ndarray) else ""
        raise ArgumentTypeError(f"{func}: {q} must be a torch.Tensor; got {type(x).__name__}{hint}")
    if floating and not x.is_floating_point():
        raise ArgumentTypeError(f"{func}: {q} must be a floating-point tensor; got dtype {x.dtype}")
    if real and x.is_complex():
        raise ArgumentTypeError(f"{func}: {q} must be real; got dtype {x.dtype}")
    ranks = None if ndim is None else ({ndim} if isinstance(ndim, int) else set(ndim))
    shape = tuple(x.shape)
    bad_rank = ranks is not None and x.ndim not in ranks
    bad_tail = len(shape) < len(trailing) or any(
        want is not None and got != want
        for got, want in zip(shape[len(shape) - len(trailing) :], trailing, strict=True)
    )
    if bad_rank or bad_tail:
        if spec is None:
            spec = f"{sorted(ranks or ())} axes" if not trailing else f"(..., {trailing})"
        raise ShapeError(f"{func}: {q} must have shape {spec}; got shape {shape}")
    return x


def check_tensor_list(seq: Any, func: str, name: str, *, length: int) -> list[Tensor]:
    """A list or tuple of ``length`` real tensors, as a list.

    The message names the item, e.g. ``grid_features[3]``.
    """
    if not isinstance(seq, list | tuple):
        raise InvalidArgumentError(
            f"{func}: `{name}` must be a list of tensors; got {type(seq).__name__}"
        )
    n = len(seq)
    if n != length:
        raise ShapeError(f"{func}: `{name}` must hold {length} tensors; got {n}")
    for i in range(n):
        check_tensor(seq[i], func, f"{name}[{i}]")
    return list(seq)


# ------------------------------------------------------------------------------- outputs
def _input_items(inputs: Mapping[str, Any]) -> Iterable[tuple[str, Tensor]]:
    for name, value in inputs.items():
        if isinstance(value, Tensor):
            yield name, value
        elif isinstance(value, list | tuple):
            for i, v in enumerate(value):
                if isinstance(v, Tensor):
                    yield f"{name}[{i}]", v


def check_outputs_finite(
    func: str, outputs: Mapping[str, Any] | Sequence[Any], inputs: Mapping[str, Any]
) -> None:
    """Raise :class:`NonFiniteInputError` if a floating output holds NaN or inf.

    Only on that path are the ``inputs`` (tensors or lists of them) scanned, to name the first
    one with NaN/inf; if all are finite, the values overflowed inside the network (input values
    far too large for the dtype, or non-finite parameters). One reduction per output on the
    common path; none while :func:`torch.compile` traces (the check would break the graph) or
    while value checks are off (:func:`symplane.options.value_checks`).
    """
    if torch.compiler.is_compiling():
        return
    values = outputs.values() if isinstance(outputs, Mapping) else outputs
    floats = [v.detach() for v in values if isinstance(v, Tensor) and v.is_floating_point()]
    if values_finite(*floats):  # also True, reading nothing, while value checks are off
        return
    for name, value in _input_items(inputs):
        if value.is_floating_point():
            check_finite(value.detach(), func, name)
    names = ", ".join(f"`{n}`" for n in inputs)
    raise NonFiniteInputError(
        f"{func}: the output is not finite although every input is: the values of {names} "
        f"are too large for the computation (overflow), or the module's parameters are not "
        f"finite"
    )


# ------------------------------------------------------------ the losses' and extractors' inputs
#: The seeds ``torch.Generator.manual_seed`` accepts (a signed or unsigned 64-bit integer).
SEED_RANGE = (-(2**63), 2**64 - 1)


# ------------------------------------------------------------------------------------ options
def weight(value: Any, func: str, name: str) -> float:
    """A finite weight ``>= 0`` (a negative weight would reward the error it weighs)."""
    return check_real(value, func, name, low=0.0)


def optional_count(value: Any, func: str, name: str) -> int | None:
    """None, or an integer ``>= 1`` (a number of sampled pixels)."""
    return None if value is None else check_int(value, func, name, low=1)


def optional_seed(value: Any, func: str, name: str = "seed") -> int | None:
    """None, or an integer seed in :data:`SEED_RANGE`."""
    if value is None:
        return None
    return check_int(value, func, name, low=SEED_RANGE[0], high=SEED_RANGE[1])


# ------------------------------------------------------------------------- containers, tensors
def check_state_dict(value: Any, func: str, name: str = "state_dict") -> Mapping[str, Tensor]:
    """``value`` itself if it is a mapping of str keys to tensors (a module's state dict)."""
    state: Mapping[str, Tensor] = check_instance(value, Mapping, func, name=name)
    for key, item in state.items():
        if not isinstance(key, str) or not isinstance(item, Tensor):
            raise ArgumentTypeError(
                f"{func}: `{name}` must map str keys to tensors; got {type(key).__name__} "
                f"{key!r} -> {type(item).__name__}"
            )
    return state


def check_sequence(
    value: Any,
    func: str,
    name: str,
    length: int | None = None,
    what: str = "with one entry per image",
) -> Sequence[Any]:
    """``value`` as a list or tuple (of ``length`` items unless None: one per image)."""
    if isinstance(value, str | bytes | Mapping) or not isinstance(value, Sequence):
        raise ArgumentTypeError(
            f"{func}: {quote(name)} must be a sequence (list or tuple) {what}; got "
            f"{type(value).__name__}"
        )
    if length is not None and len(value) != length:
        raise ShapeError(f"{func}: {quote(name)} must hold B = {length} entries; got {len(value)}")
    return value


def check_torch_planes(value: Any, func: str, name: str) -> Plane[Tensor]:
    """``value`` as a real, tensor-backed :class:`~symplane.Plane` of shape ``(N,)``."""
    if not isinstance(value, Plane):
        raise ArgumentTypeError(
            f"{func}: {quote(name)} must be a Plane of shape (N,); got {type(value).__name__}"
        )
    if not isinstance(value.normal, torch.Tensor):
        raise ArgumentTypeError(
            f"{func}: {quote(name)} must hold torch tensors; got a numpy Plane "
            "(use Plane.as_torch())"
        )
    if value.normal.is_complex() or value.offset.is_complex():
        raise ArgumentTypeError(
            f"{func}: {quote(name)} must be real; got dtype {value.normal.dtype}"
        )
    if value.ndim != 1:
        raise ShapeError(f"{func}: {quote(name)} must be a Plane of shape (N,); got {value.shape}")
    return value


def check_positive_values(x: Tensor, func: str, name: str, why: str) -> None:
    """Raise :class:`InvalidArgumentError` unless every entry of ``x`` is ``> 0`` (NaN is not).

    Reads the data (one synchronisation on an accelerator), so it is skipped while
    :func:`symplane.options.value_checks` is off.
    """
    if value_checks_enabled() and bool((~(x > 0)).any()):
        low = float(torch.nan_to_num(x.detach(), nan=-float("inf")).min())
        raise InvalidArgumentError(
            f"{func}: {quote(name)} must be positive everywhere ({why}); got a minimum of {low:g}"
        )


# ------------------------------------------------------------------------- SymmetryHead I/O
def head_outputs(outputs: Any, func: str) -> tuple[Tensor, Tensor, Tensor]:
    """``(sdf [B, M, H, W], conf [B, M, H, W], logits [B, M])`` of a SymmetryHead output."""
    out = check_mapping(outputs, func, "outputs", keys=("sdf", "conf", "logits"))
    spec = "[B, M, H, W]"
    sdf = check_tensor(out["sdf"], func, "outputs['sdf']", floating=True, ndim=4, spec=spec)
    conf = check_tensor(out["conf"], func, "outputs['conf']", floating=True, ndim=4, spec=spec)
    logits = check_tensor(out["logits"], func, "outputs['logits']", floating=True)
    if tuple(conf.shape) != tuple(sdf.shape):
        raise ShapeError(
            f"{func}: outputs['sdf'] and outputs['conf'] must both have shape [B, M, H, W]; "
            f"got {tuple(sdf.shape)} and {tuple(conf.shape)}"
        )
    b, m = int(sdf.shape[0]), int(sdf.shape[1])
    check_logits_shape(logits, b, m, func=func, source=" (B and M of outputs['sdf'])")
    return sdf, conf, logits


def check_logits_shape(logits: Tensor, b: int, m: int, func: str, source: str = "") -> None:
    """Raise unless the checked tensor ``outputs['logits']`` is ``[B, M]`` (``source``: of what)."""
    if tuple(logits.shape) != (b, m):
        raise ShapeError(
            f"{func}: outputs['logits'] must have shape [{b}, {m}]{source}; got "
            f"{tuple(logits.shape)}"
        )


def symmetry_targets(
    targets: Any, b: int, h: int, w: int, func: str
) -> list[tuple[Tensor, Tensor]]:
    """``(sdf [N, H, W], valid [H, W])`` of each of the ``b`` SymmetryTarget mappings."""
    out = []
    for i, t in enumerate(check_sequence(targets, func, "targets", length=b)):
        item = check_mapping(t, func, f"targets[{i}]", keys=("sdf", "valid"))
        sdf = check_tensor(item["sdf"], func, f"targets[{i}]['sdf']", floating=False)
        valid = check_tensor(item["valid"], func, f"targets[{i}]['valid']", floating=False)
        check_target_maps(
            sdf, valid, h, w=w, func=func, names=(f"targets[{i}]['sdf']", f"targets[{i}]['valid']")
        )
        out.append((sdf, valid))
    return out


def check_target_maps(
    sdf: Tensor, valid: Tensor, h: int, w: int, func: str, names: tuple[str, str]
) -> None:
    """Raise unless one image's checked target tensors are ``sdf [N, H, W]``, ``valid [H, W]``.

    ``names`` are the two arguments' names in the message (an entry of ``targets`` or a
    parameter of :meth:`~symplane.torch.SymmetryMatcher.cost_matrix`).
    """
    if sdf.ndim != 3 or tuple(sdf.shape[1:]) != (h, w):
        raise ShapeError(
            f"{func}: {quote(names[0])} must have shape [N, {h}, {w}]; got {tuple(sdf.shape)}"
        )
    if tuple(valid.shape) != (h, w):
        raise ShapeError(
            f"{func}: {quote(names[1])} must have shape [{h}, {w}]; got {tuple(valid.shape)}"
        )


# ------------------------------------------------------------------- images and tokens
def check_images(
    images: Tensor, func: str, patch_size: int | None = None, *, add_batch: bool = True
) -> Tensor:
    """Check ``images``: a real tensor ``[B, S, 3, H, W]`` or ``[S, 3, H, W]``, as 5 axes.

    Non-empty, with sides multiples of ``patch_size`` (when given: a backbone's own check;
    without it, for wrappers whose backbone checks the sides); only metadata is read. A 4-axis
    tensor gets its batch axis unless ``add_batch`` is False (backbones that add it themselves).
    """
    spec = "[B, S, 3, H, W] or [S, 3, H, W]"
    x = check_tensor(images, func, "images", ndim=(4, 5), trailing=(3, None, None), spec=spec)
    if x.ndim == 4 and add_batch:
        x = x[None]
    h, w = int(x.shape[-2]), int(x.shape[-1])
    if x.numel() == 0:
        raise ShapeError(f"{func}: `images` is empty; got shape {tuple(images.shape)}")
    if patch_size is not None and (h < 1 or w < 1 or h % patch_size or w % patch_size):
        raise ShapeError(
            f"{func}: the height and width of `images` must be positive multiples of "
            f"patch_size = {patch_size}; got {h}×{w}"
        )
    return x


def image_hw(
    images: Tensor | None, image_size: tuple[int, int] | None, patch_size: int, func: str
) -> tuple[int, int]:
    """``(H, W)`` from ``images [.., 3, H, W]`` or ``image_size``; both multiples of the patch."""
    if (images is None) == (image_size is None):
        raise InvalidArgumentError(f"{func}: give exactly one of `images` and `image_size`")
    if image_size is not None:
        name = "image_size"
        h, w = check_size_pair(image_size, func)
    else:
        name = "images"
        # only the shape is read, so any dtype will do
        x = check_tensor(
            images, func, name, ndim=(4, 5), spec="[B, S, 3, H, W] or [S, 3, H, W]", real=False
        )
        h, w = int(x.shape[-2]), int(x.shape[-1])
    if h <= 0 or w <= 0 or h % patch_size or w % patch_size:
        raise ShapeError(
            f"{func}: the height and width of `{name}` must be positive multiples of "
            f"patch_size = {patch_size}; got {h}×{w}"
        )
    return h, w


def memory_layer(tokens: Sequence[Tensor], layer: int, func: str) -> Tensor:
    """The token tensor of layer ``layer`` (a head's ``memory_layer_idx``), range-checked."""
    n = len(tokens)
    if not -n <= layer < n:
        raise ShapeError(
            f"{func}: `aggregated_tokens_list` holds {n} tensors; memory_layer_idx = {layer} is "
            "out of range"
        )
    return tokens[layer]
