"""Assertions on the library's errors, shared by the tests of every package."""

from __future__ import annotations

import re
from typing import Any

import pytest

from symplane.errors import SymplaneError


def raises_naming(cls: type[Exception], name: str, func: Any, /, *args: Any, **kwargs: Any) -> None:
    """``func(*args, **kwargs)`` raises ``cls``, a SymplaneError whose message names ``name``."""
    with pytest.raises(cls) as info:
        func(*args, **kwargs)
    assert isinstance(info.value, SymplaneError)
    assert name in str(info.value), str(info.value)


def names(err: pytest.ExceptionInfo[BaseException], arg: str) -> bool:
    """Whether the raised error's message names the argument ``arg`` (as `` `arg ``)."""
    return re.search(rf"`{re.escape(arg)}", str(err.value)) is not None
