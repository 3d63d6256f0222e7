"""The check of per-frame feature lists, shared by pair ranking and the candidate fits."""

from __future__ import annotations

from typing import Any

from .._internal.checks import check_items
from ..errors import ArgumentTypeError, ShapeError
from .matchers import Features

__all__ = ["check_feature_list"]


def check_feature_list(value: Any, m: int, func: str, name: str) -> list[Features]:
    """``value`` as a list of ``m`` :class:`Features`, one per frame."""
    items = check_items(value, func, name)
    if len(items) != m:
        raise ShapeError(
            f"{func}: `{name}` must hold one Features per frame ({m}); got {len(items)}"
        )
    for k, f in enumerate(items):
        if not isinstance(f, Features):
            raise ArgumentTypeError(
                f"{func}: `{name}[{k}]` must be a Features; got {type(f).__name__}"
            )
    return items
