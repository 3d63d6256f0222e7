"""Input checks shared by the torch modules: options, tensors, token lists, outputs.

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
    check_real,
    values_finite,
)
from ..errors import ArgumentTypeError, InvalidArgumentError, NonFiniteInputError, ShapeError

__all__ = [
    "check_bool",
    "check_choice",
    "check_dropout",
    "check_fraction_open",
    "check_int_seq",
    "check_module",
    "check_optional_int",
    "check_outputs_finite",
    "check_size_pair",
    "check_tensor",
    "check_tensor_list",
    "quote",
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
    module: nn.Module = check_instance(value, nn.Module, func, name)
    return module


# ------------------------------------------------------------------------------- tensors
def quote(name: str) -> str:
    """An argument name for a message, in backticks unless it is an entry of a mapping.

    A path such as ``outputs['sdf']`` is self-delimiting, and the form the messages always used.
    """
    return name if "['" in name else f"`{name}`"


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


def check_tensor_list(
    seq: Any,
    func: str,
    name: str,
    *,
    length: int | None = None,
    min_length: int | None = None,
    which: Iterable[int] | None = None,
) -> list[Tensor]:
    """A list or tuple of tensors (of ``length`` or at least ``min_length`` items).

    The items at ``which`` (default: all) must be real tensors; the message names the item, e.g.
    ``aggregated_tokens_list[3]``. Returns the sequence as a list.
    """
    if not isinstance(seq, list | tuple):
        raise InvalidArgumentError(
            f"{func}: `{name}` must be a list of tensors; got {type(seq).__name__}"
        )
    n = len(seq)
    if length is not None and n != length:
        raise ShapeError(f"{func}: `{name}` must hold {length} tensors; got {n}")
    if min_length is not None and n < min_length:
        raise ShapeError(f"{func}: `{name}` must hold at least {min_length} tensors; got {n}")
    for i in range(n) if which is None else which:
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
