"""The tiny backbones of ``symplane.torch.backbone``: the checks of their options."""

from __future__ import annotations

import math
from typing import Any

import pytest

torch = pytest.importorskip("torch")

from symplane.errors import SymplaneError  # noqa: E402
from symplane.torch import TinyAggregator, TinyVGGT  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _named(err: pytest.ExceptionInfo[BaseException], name: str) -> None:
    assert isinstance(err.value, SymplaneError)
    assert f"`{name}" in str(err.value), str(err.value)


@pytest.mark.parametrize(
    ("cls", "name", "value"),
    [
        (TinyAggregator, "embed_dim", None),
        (TinyAggregator, "depth", 2.5),
        (TinyAggregator, "num_heads", 0),
        (TinyAggregator, "patch_size", 1e300),
        (TinyAggregator, "mlp_ratio", math.inf),
        (TinyAggregator, "mlp_ratio", 0),
        (TinyAggregator, "mlp_ratio", 1e300),
        (TinyVGGT, "features", 1e300),
        (TinyVGGT, "out_channels", (4, 4, 8)),
        (TinyVGGT, "depth", "x"),
    ],
)
def test_backbone_options(cls: Any, name: str, value: Any) -> None:
    kwargs = {"embed_dim": 8, "depth": 2, "num_heads": 2}
    with pytest.raises(SymplaneError) as err:
        cls(**{**kwargs, name: value})
    _named(err, name)
