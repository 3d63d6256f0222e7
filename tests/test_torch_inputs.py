"""Typed errors for bad options and inputs of the torch modules (issue 12, hardening).

Each class of fix in ``symplane.torch`` (heads, tiny backbone, frozen-backbone wrapper, weight
loading) is pinned here outside the fuzz suite: every bad value gets a class from
:mod:`symplane.errors` whose message names the argument.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from symplane.errors import (  # noqa: E402
    ArgumentTypeError,
    InvalidArgumentError,
    NonFiniteInputError,
    ShapeError,
    SymplaneError,
)
from symplane.torch import (  # noqa: E402
    DPTHead,
    FrozenBackboneDetector,
    SymmetryHead,
    TinyAggregator,
    TinyVGGT,
    load_vggt_point_head,
)

pytestmark = pytest.mark.usefixtures("one_torch_thread")

HEAD = {"dim_in": 8, "features": 8, "out_channels": (4, 4, 8, 8)}
SYM = {
    **HEAD,
    "intermediate_layer_idx": (0, 1, 2, 3),
    "num_queries": 2,
    "embed_dim": 8,
    "decoder_layers": 1,
    "num_heads": 2,
    "ffn_dim": 8,
    "film_mlp_hidden": 8,
    "cls_hidden": 8,
}
DPT = {**HEAD, "intermediate_layer_idx": (0, 1, 2, 3)}
BAD_NUMBERS = [None, "x", -1, 2.5, math.nan, math.inf, True, 1e300, 1 + 1j]


def _named(err: pytest.ExceptionInfo[BaseException], name: str) -> None:
    assert isinstance(err.value, SymplaneError)
    assert f"`{name}" in str(err.value), str(err.value)


def _tokens(n: int = 4, dim: int = 8, patches: int = 4) -> list[Any]:
    gen = torch.Generator().manual_seed(0)
    return [torch.randn(1, 1, 5 + patches, dim, generator=gen) for _ in range(n)]


@pytest.fixture(scope="module")
def sym_head() -> Any:
    return SymmetryHead(**SYM).eval()


@pytest.fixture(scope="module")
def dpt_head() -> Any:
    return DPTHead(**DPT).eval()


# ------------------------------------------------------------------------- constructor options
@pytest.mark.parametrize("value", BAD_NUMBERS)
@pytest.mark.parametrize(
    "name",
    [
        *("dim_in", "num_queries", "embed_dim", "decoder_layers", "num_heads", "ffn_dim"),
        *("features", "patch_size", "film_mlp_hidden", "cls_hidden", "down_ratio"),
        "memory_layer_idx",
    ],
)
def test_symmetry_head_int_options(name: str, value: Any) -> None:
    if name in ("memory_layer_idx", "decoder_layers") and value == -1:
        return  # valid: the last layer / rejected as -1 < 0 below
    with pytest.raises(InvalidArgumentError) as err:
        SymmetryHead(**{**SYM, name: value})
    _named(err, name)


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("decoder_layers", -1),
        ("dropout", -0.1),
        ("dropout", "x"),
        ("dropout", math.nan),
        ("cls_prior", 1.0),
        ("cls_prior", "x"),
        ("instance_chunk_size", 0),
        ("instance_chunk_size", 2.5),
        ("memory_dim", True),
        ("memory_dim", 0),
        ("out_channels", 8),
        ("out_channels", (4, 4, 8)),
        ("out_channels", (4, 4, 8, math.nan)),
        ("intermediate_layer_idx", None),
        ("intermediate_layer_idx", (0, 1, 2, 2.5)),
        ("pos_embed", "x"),
        ("checkpoint_fusion", 1),
        ("memory_include_special_tokens", None),
        ("sdf_activation", "exp"),
        ("film_init", None),
        ("film_target", 3),
    ],
)
def test_symmetry_head_other_options(name: str, value: Any) -> None:
    with pytest.raises(SymplaneError) as err:  # ShapeError for a wrong length
        SymmetryHead(**{**SYM, name: value})
    _named(err, name)


@pytest.mark.parametrize(
    ("name", "value"),
    [
        *(("output_dim", 1), ("output_dim", 2.5), ("activation", None), ("dim_in", True)),
        *(("features", 6), ("patch_size", 0), ("down_ratio", "x"), ("out_channels", None)),
    ],
)
def test_dpt_head_options(name: str, value: Any) -> None:
    with pytest.raises(InvalidArgumentError) as err:
        DPTHead(**{**DPT, name: value})
    _named(err, name)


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


# --------------------------------------------------------------------------------- tensors
@pytest.mark.parametrize("bad", [None, "abc", {"value": 1}, [[0.0, 1.0]], np.zeros((1, 4, 8))])
def test_non_tensor_memory_is_a_type_error(sym_head: Any, bad: Any) -> None:
    grids = [torch.randn(1, 8, 2, 2) for _ in range(4)]
    with pytest.raises(ArgumentTypeError) as err:
        sym_head.forward_features(grids, bad, (28, 28))
    _named(err, "memory")
    if bad is None:
        return  # no positions: valid
    with pytest.raises(ArgumentTypeError) as err:
        sym_head.forward_features(grids, torch.randn(1, 4, 8), (28, 28), memory_pos=bad)
    _named(err, "memory_pos")


def test_complex_tensors_are_refused(sym_head: Any, dpt_head: Any) -> None:
    t = _tokens()
    t[1] = t[1].to(torch.complex128)
    with pytest.raises(ArgumentTypeError) as err:
        dpt_head(t, image_size=(28, 28))
    _named(err, "aggregated_tokens_list[1]")
    grids = [torch.randn(1, 8, 2, 2) for _ in range(4)]
    memory = torch.randn(1, 4, 8, dtype=torch.complex64)
    with pytest.raises(ArgumentTypeError) as err:
        sym_head.forward_features(grids, memory, (28, 28))
    _named(err, "memory")


@pytest.mark.parametrize("dtype", ["float16", "bfloat16", "float64", "int64", "bool"])
def test_grid_dtypes_are_cast_to_the_weights(dpt_head: Any, dtype: str) -> None:
    grids = [torch.randn(1, 8, 2, 2) for _ in range(4)]
    grids[0] = grids[0].to(getattr(torch, dtype))
    vals, conf = dpt_head.forward_features(grids, (28, 28))
    assert vals.dtype == torch.float32
    assert bool(torch.isfinite(conf).all())


@pytest.mark.parametrize("bad", [None, [[1.0, 2.0]], "abc"])
def test_bad_elements_of_token_lists_are_named(dpt_head: Any, sym_head: Any, bad: Any) -> None:
    t = _tokens()
    t[0] = bad
    with pytest.raises(ArgumentTypeError) as err:
        dpt_head(t, image_size=(28, 28))
    _named(err, "aggregated_tokens_list[0]")
    grids: list[Any] = [torch.randn(1, 8, 2, 2) for _ in range(4)]
    grids[0] = bad
    with pytest.raises(ArgumentTypeError) as err:
        sym_head.forward_features(grids, torch.randn(1, 4, 8), (28, 28))
    _named(err, "grid_features[0]")
    pyramid: list[Any] = [torch.randn(1, c, 4, 4) for c in (4, 4, 8, 8)]
    pyramid[0] = bad
    with pytest.raises(ArgumentTypeError) as err:
        dpt_head.forward_pyramid(pyramid, (28, 28))
    _named(err, "pyramid[0]")


@pytest.mark.parametrize("bad", [None, "x", 28, (28,), (28, -1), (28, 2.5), (28, math.nan)])
def test_bad_image_size(dpt_head: Any, bad: Any) -> None:
    grids = [torch.randn(1, 8, 2, 2) for _ in range(4)]
    with pytest.raises(InvalidArgumentError) as err:
        dpt_head.forward_features(grids, bad)
    _named(err, "image_size")


@pytest.mark.parametrize(
    ("name", "value"), [("num_frames", 0), ("num_frames", 2.5), ("return_film", "x")]
)
def test_bad_forward_options(sym_head: Any, name: str, value: Any) -> None:
    grids = [torch.randn(1, 8, 2, 2) for _ in range(4)]
    with pytest.raises(InvalidArgumentError) as err:
        sym_head.forward_features(grids, torch.randn(1, 4, 8), (28, 28), **{name: value})
    _named(err, name)


def test_images_are_named(sym_head: Any) -> None:
    with pytest.raises(ShapeError, match="multiples of patch_size") as err:
        sym_head(_tokens(), torch.zeros(1, 1, 3, 28, 27))
    _named(err, "images")
    with pytest.raises(ArgumentTypeError) as err:
        sym_head(_tokens(), [[0.0]])
    _named(err, "images")
    with pytest.raises(InvalidArgumentError) as err:
        sym_head(_tokens(), patch_start_idx="x", image_size=(28, 28))
    _named(err, "patch_start_idx")
    agg = TinyAggregator(embed_dim=8, depth=1, num_heads=2)
    for bad in (torch.zeros(1, 1, 3, 28, 27), torch.zeros(0, 1, 3, 28, 28), np.zeros(3)):
        with pytest.raises(SymplaneError) as err:
            agg(bad)
        _named(err, "images")


# --------------------------------------------------------------------------------- values
def test_overflowing_input_is_a_non_finite_error(sym_head: Any, dpt_head: Any) -> None:
    """Huge finite tokens overflow LayerNorm's variance: an error, not a NaN map."""
    huge = [t * 1e30 for t in _tokens()]
    with pytest.raises(NonFiniteInputError, match=r"DPTHead\.forward: the output is not finite"):
        dpt_head(huge, image_size=(28, 28))
    grids = [torch.randn(1, 8, 2, 2) for _ in range(4)]
    with pytest.raises(NonFiniteInputError, match=r"SymmetryHead\.forward_features"):
        sym_head.forward_features(grids, torch.randn(1, 4, 8) * 1e30, (28, 28))
    agg = TinyAggregator(embed_dim=8, depth=1, num_heads=2)
    with pytest.raises(NonFiniteInputError) as err:
        agg(torch.rand(1, 1, 3, 28, 28) * 1e30)
    _named(err, "images")


def test_nan_input_is_named(dpt_head: Any) -> None:
    t = _tokens()
    t[2] = t[2].clone()
    t[2][0, 0, 5, 0] = math.nan
    with pytest.raises(NonFiniteInputError) as err:
        dpt_head(t, image_size=(28, 28))
    _named(err, "aggregated_tokens_list[2]")


# ------------------------------------------------------------------ wrapper and weight loading
def test_frozen_detector_arguments() -> None:
    tiny = TinyVGGT(embed_dim=8, depth=2, num_heads=2, features=8)
    head = SymmetryHead(**{**SYM, **tiny.head_config()})
    for name in ("backbone", "head", "point_head"):
        kwargs: dict[str, Any] = {"backbone": tiny.aggregator, "head": head, name: {"a": 1}}
        with pytest.raises(ArgumentTypeError) as err:
            FrozenBackboneDetector(**kwargs)
        _named(err, name)
    with pytest.raises(ArgumentTypeError) as err:
        FrozenBackboneDetector(tiny.aggregator, head, autocast_dtype="x")
    _named(err, "autocast_dtype")
    model = FrozenBackboneDetector(tiny.aggregator, head, point_head=tiny.point_head)
    for mode in (None, 0, "x"):
        with pytest.raises(ArgumentTypeError) as err:
            model.train(mode)
        _named(err, "mode")
    for bad in (None, np.zeros((1, 1, 3, 28, 28)), torch.zeros(0, 1, 3, 28, 28)):
        with pytest.raises(SymplaneError) as err:
            model(bad)
        _named(err, "images")


def test_load_vggt_point_head_arguments() -> None:
    head = DPTHead(**HEAD)
    state = head.state_dict()
    for bad in (None, "abc", list(state.values())):
        with pytest.raises(ArgumentTypeError) as err:
            load_vggt_point_head(head, bad)
        _named(err, "state_dict")
    with pytest.raises(ArgumentTypeError) as err:
        load_vggt_point_head({"a": 1}, state)
    _named(err, "head")
    with pytest.raises(ArgumentTypeError) as err:
        load_vggt_point_head(head, state, prefix=0)
    _named(err, "prefix")
    assert len(load_vggt_point_head(head, state, prefix="").used) == len(state)
