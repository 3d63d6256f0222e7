"""Checks of the inputs of the matchers, criteria and plane extractors (private).

The losses and extractors take head *outputs* (a mapping of tensors) and *targets* (a sequence
of mappings or planes). Everything here checks metadata only (types, dtypes, shapes), which
costs no device synchronisation, except :func:`check_positive`, which reads the data. Messages
start with the public callable's name and name the argument by its path, e.g.
`outputs['sdf']` or ``targets[0]['valid']``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import torch
from torch import Tensor

from .._internal.checks import check_int, check_real
from ..errors import ArgumentTypeError, InvalidArgumentError, MissingKeyError, ShapeError
from ..options import value_checks_enabled
from ..plane import Plane
from ._inputs import check_tensor, quote

__all__ = [
    "SEED_RANGE",
    "check_mapping",
    "check_positive",
    "check_sequence",
    "check_torch_planes",
    "head_outputs",
    "optional_count",
    "optional_seed",
    "symmetry_targets",
    "weight",
]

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
def check_mapping(value: Any, func: str, name: str, keys: Sequence[str]) -> Mapping[str, Any]:
    """``value`` as a mapping that holds every key of ``keys``."""
    if not isinstance(value, Mapping):
        raise ArgumentTypeError(
            f"{func}: {quote(name)} must be a mapping with keys {', '.join(map(repr, keys))}; got "
            f"{type(value).__name__}"
        )
    for key in keys:
        if key not in value:
            raise MissingKeyError(
                f"{func}: {quote(name)} must contain {key!r}; got the keys "
                f"{sorted(map(str, value))}"
            )
    return value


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


def check_positive(x: Tensor, func: str, name: str, why: str) -> None:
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
    out = check_mapping(outputs, func, "outputs", ("sdf", "conf", "logits"))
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
    if tuple(logits.shape) != (b, m):
        raise ShapeError(
            f"{func}: outputs['logits'] must have shape [{b}, {m}] (B and M of "
            f"outputs['sdf']); got {tuple(logits.shape)}"
        )
    return sdf, conf, logits


def symmetry_targets(
    targets: Any, b: int, h: int, w: int, func: str
) -> list[tuple[Tensor, Tensor]]:
    """``(sdf [N, H, W], valid [H, W])`` of each of the ``b`` SymmetryTarget mappings."""
    out = []
    for i, t in enumerate(check_sequence(targets, func, "targets", b)):
        item = check_mapping(t, func, f"targets[{i}]", ("sdf", "valid"))
        sdf = check_tensor(item["sdf"], func, f"targets[{i}]['sdf']", floating=False)
        valid = check_tensor(item["valid"], func, f"targets[{i}]['valid']", floating=False)
        if sdf.ndim != 3 or tuple(sdf.shape[1:]) != (h, w):
            raise ShapeError(
                f"{func}: targets[{i}]['sdf'] must have shape [N, {h}, {w}]; got {tuple(sdf.shape)}"
            )
        if tuple(valid.shape) != (h, w):
            raise ShapeError(
                f"{func}: targets[{i}]['valid'] must have shape [{h}, {w}]; got "
                f"{tuple(valid.shape)}"
            )
        out.append((sdf, valid))
    return out
