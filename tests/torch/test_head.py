"""SymmetryHead, DPTHead, the tiny backbone and the frozen-VGGT code path."""

from __future__ import annotations

import math
import subprocess
import sys
from typing import Any

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from support.torch_heads import HEAD, SYM  # noqa: E402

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
    SymmetryCriterion,
    SymmetryHead,
    SymmetryMatcher,
    TinyAggregator,
    extract_planes,
    load_vggt_point_head,
)
from symplane.torch._layers import (  # noqa: E402
    ResidualConvUnit,
    channel_layer_norm,
    conv1x1,
    grid_tokens,
    sincos_grid,
)

FILM_TARGETS = ("lateral", "skip", "path")  # the modes with FiLM; "none" is tested on its own


pytestmark = pytest.mark.usefixtures("one_torch_thread")


DIM = 32
SMALL: dict[str, Any] = {
    "dim_in": DIM,
    "embed_dim": 16,
    "decoder_layers": 1,
    "num_heads": 2,
    "ffn_dim": 32,
    "features": 16,
    "out_channels": (8, 8, 16, 16),
    "film_mlp_hidden": 16,
    "cls_hidden": 8,
}


def tokens(b: int, s: int, h: int, w: int, dim: int = DIM, n: int = 24, seed: int = 0) -> list[Any]:
    g = torch.Generator().manual_seed(seed)
    p = 5 + (h // 14) * (w // 14)
    return [torch.randn(b, s, p, dim, generator=g) for _ in range(n)]


def randomise_film(head: SymmetryHead, seed: int = 0) -> None:
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        last = head.film[2]
        last.weight.copy_(torch.randn(last.weight.shape, generator=g) * 0.05)
        last.bias.copy_(torch.randn(last.bias.shape, generator=g) * 0.1)


@pytest.mark.parametrize(("b", "s"), [(1, 1), (2, 1), (1, 2)])
@pytest.mark.parametrize(("h", "w"), [(56, 56), (70, 42)])
@pytest.mark.parametrize("m", [1, 8])
def test_output_shapes(b: int, s: int, h: int, w: int, m: int) -> None:
    head = SymmetryHead(**SMALL, num_queries=m)
    out = head(tokens(b, s, h, w), torch.zeros(b, s, 3, h, w), 5, return_film=True)
    dense = (b, m, h, w) if s == 1 else (b, s, m, h, w)
    assert tuple(out["sdf"].shape) == dense
    assert tuple(out["conf"].shape) == dense
    assert tuple(out["logits"].shape) == (b, m)
    assert tuple(out["queries"].shape) == (b, m, 16)
    assert tuple(out["film"].shape) == (b, m, 4, 2, 16)
    assert bool((out["conf"] >= 1).all())
    assert bool((out["film"] == 0).all())  # adaLN-Zero initialisation


def test_down_ratio_and_image_size() -> None:
    head = SymmetryHead(**SMALL, num_queries=2, down_ratio=2)
    out = head(tokens(1, 1, 56, 28), image_size=(56, 28))
    assert tuple(out["sdf"].shape) == (1, 2, 28, 14)


def test_sdf_activation_and_sign() -> None:
    t = tokens(1, 1, 28, 28)
    lin = SymmetryHead(**SMALL, num_queries=2)
    randomise_film(lin)
    with torch.no_grad():
        lin.scratch.output_conv2[2].bias[0] -= float(lin(t, image_size=(28, 28))["sdf"].mean())
    inv = SymmetryHead(**SMALL, num_queries=2, sdf_activation="inv_log")
    inv.load_state_dict(lin.state_dict())
    a = lin(t, image_size=(28, 28))["sdf"]
    assert bool((a < 0).any())
    assert bool((a > 0).any())
    b = inv(t, image_size=(28, 28))["sdf"]
    torch.testing.assert_close(b, torch.sign(a) * torch.expm1(a.abs()))


@pytest.mark.parametrize("film_target", FILM_TARGETS)
def test_zero_film_gives_identical_instances_small_film_does_not(film_target: str) -> None:
    t = tokens(1, 1, 42, 42)
    head = SymmetryHead(**SMALL, num_queries=3, film_target=film_target)
    out = head(t, image_size=(42, 42))
    assert torch.equal(out["sdf"][:, 0], out["sdf"][:, 1])
    assert torch.equal(out["logits"][:, 0], out["logits"][:, 2])
    randomise_film(head)
    out = head(t, image_size=(42, 42))
    assert not torch.allclose(out["sdf"][:, 0], out["sdf"][:, 1])


@pytest.mark.parametrize("film_target", FILM_TARGETS)
@pytest.mark.parametrize("chunk", [1, 3])
def test_chunked_equals_folded(chunk: int, film_target: str) -> None:
    t = tokens(2, 1, 42, 56)
    torch.manual_seed(0)
    folded = SymmetryHead(**SMALL, num_queries=7, film_target=film_target)
    randomise_film(folded)
    chunked = SymmetryHead(
        **SMALL, num_queries=7, instance_chunk_size=chunk, film_target=film_target
    )
    chunked.load_state_dict(folded.state_dict())
    a = folded(t, image_size=(42, 56))
    c = chunked(t, image_size=(42, 56))
    for key in ("sdf", "conf", "logits", "queries"):
        torch.testing.assert_close(a[key], c[key], atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("film_target", FILM_TARGETS)
def test_checkpointing_gives_the_same_values_and_gradients(film_target: str) -> None:
    t = tokens(1, 1, 28, 42)
    torch.manual_seed(1)
    cfg = {**SMALL, "num_queries": 4, "instance_chunk_size": 2, "film_target": film_target}
    plain = SymmetryHead(**cfg)
    randomise_film(plain)
    ckpt = SymmetryHead(**cfg, checkpoint_fusion=True)
    ckpt.load_state_dict(plain.state_dict())
    grads = []
    for head in (plain, ckpt):
        out = head(t, image_size=(28, 42))
        (out["sdf"].square().mean() + out["conf"].mean() + out["logits"].sum()).backward()
        grads.append({n: p.grad.clone() for n, p in head.named_parameters()})
    for name in grads[0]:
        torch.testing.assert_close(grads[0][name], grads[1][name], atol=1e-5, rtol=1e-4)


def test_permuting_queries_permutes_outputs() -> None:
    t = tokens(1, 1, 28, 28)
    head = SymmetryHead(**SMALL, num_queries=4)
    randomise_film(head)
    out = head(t, image_size=(28, 28))
    perm = torch.tensor([2, 0, 3, 1])
    with torch.no_grad():
        head.queries.query_feat.weight.copy_(head.queries.query_feat.weight[perm])
        head.queries.query_pos.weight.copy_(head.queries.query_pos.weight[perm])
    out2 = head(t, image_size=(28, 28))
    torch.testing.assert_close(out2["sdf"], out["sdf"][:, perm], atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(out2["logits"], out["logits"][:, perm], atol=1e-5, rtol=1e-5)


def test_gradients_reach_every_head_parameter_and_no_frozen_one() -> None:
    torch.manual_seed(0)
    backbone = TinyAggregator(embed_dim=16, depth=4, num_heads=2)
    point_head = DPTHead(
        dim_in=32, features=8, out_channels=(4, 4, 8, 8), intermediate_layer_idx=(0, 1, 2, 3)
    )
    cfg = {**SMALL, "intermediate_layer_idx": (0, 1, 2, 3)}
    head = SymmetryHead(**cfg, num_queries=3, film_init="small")
    model = FrozenBackboneDetector(backbone, head, point_head=point_head)
    model.train()
    assert not backbone.training
    assert not point_head.training
    assert head.training
    images = torch.rand(2, 1, 3, 28, 42)
    out = model(images)
    assert tuple(out["points"].shape) == (2, 28, 42, 3)
    g = torch.Generator().manual_seed(0)
    targets = [
        {"sdf": torch.randn(2, 28, 42, generator=g), "valid": torch.ones(28, 42, dtype=torch.bool)},
        {
            "sdf": torch.randn(1, 28, 42, generator=g),
            "valid": torch.rand(28, 42, generator=g) > 0.3,
        },
    ]
    losses = SymmetryCriterion(SymmetryMatcher(num_points=200, seed=0))(out, targets)
    losses["loss"].backward()
    for name, p in head.named_parameters():
        assert p.grad is not None, name
        assert bool(p.grad.abs().sum() > 0), name
    for p in (*backbone.parameters(), *point_head.parameters()):
        assert not p.requires_grad
        assert p.grad is None


def test_the_classification_loss_reaches_the_queries_through_film() -> None:
    # The logit is an MLP on the pooled last map: its BCE gradient reaches the queries only
    # through FiLM. With the zero-initialised FiLM layer it reaches that layer (so that the
    # first step makes it non-zero) but not yet the decoder; once FiLM is non-zero it does.
    torch.manual_seed(0)
    targets = [{"sdf": torch.randn(1, 28, 42), "valid": torch.ones(28, 42, dtype=torch.bool)}]
    for init, reaches in (("zero", False), ("small", True)):
        head = SymmetryHead(**SMALL, num_queries=3, film_init=init)
        out = head(tokens(1, 1, 28, 42), image_size=(28, 42))
        losses = SymmetryCriterion(SymmetryMatcher(num_points=None))(out, targets)
        losses["loss_cls"].backward()
        assert bool(head.cls[0].weight.grad.abs().sum() > 0)
        film_last = [m for m in head.film.modules() if isinstance(m, torch.nn.Linear)][-1]
        assert bool(film_last.weight.grad.abs().sum() > 0)
        q = head.queries.query_feat.weight.grad
        assert (q is not None and bool(q.abs().sum() > 0)) == reaches, init


def test_vggt_layout_is_accepted() -> None:
    """24 token tensors [B, S, P, 2048] with 5 special tokens, as VGGT's aggregator returns."""
    cfg = {**SMALL, "dim_in": 2048}
    head = SymmetryHead(**cfg, num_queries=8)
    toks = tokens(1, 1, 28, 42, dim=2048)
    assert len(toks) == 24
    assert tuple(toks[0].shape) == (1, 1, 5 + 2 * 3, 2048)
    out = head(toks, torch.zeros(1, 1, 3, 28, 42), patch_start_idx=5)
    assert tuple(out["sdf"].shape) == (1, 8, 28, 42)
    with_special = SymmetryHead(**cfg, num_queries=2, memory_include_special_tokens=True)
    assert tuple(with_special(toks, image_size=(28, 42))["logits"].shape) == (1, 2)
    # bf16 tokens (VGGT under autocast) are cast to the head's dtype
    out16 = head([t.bfloat16() for t in toks], image_size=(28, 42))
    assert out16["sdf"].dtype == torch.float32


def test_forward_features_and_pyramid_entry_points() -> None:
    head = SymmetryHead(**SMALL, num_queries=2, memory_dim=12)
    grids = [torch.randn(2, DIM, 3, 4) for _ in range(4)]
    out = head.forward_features(grids, torch.randn(2, 7, 12), (42, 56))
    assert tuple(out["sdf"].shape) == (2, 2, 42, 56)
    pyr = [torch.randn(2, c, 24 // 2**k, 20 // 2**k) for k, c in enumerate((8, 8, 16, 16))]
    out = head.forward_pyramid(pyr, torch.randn(1, 5, 12), (50, 40), num_frames=2)
    assert tuple(out["sdf"].shape) == (1, 2, 2, 50, 40)
    assert tuple(out["logits"].shape) == (1, 2)


def test_bad_inputs_raise_typed_errors() -> None:
    head = SymmetryHead(**SMALL, num_queries=2)
    t = tokens(1, 1, 28, 28)
    with pytest.raises(ShapeError, match=r"\[B, S, 9, 32\]"):
        head([x[:, :, :-1] for x in t], image_size=(28, 28))
    with pytest.raises(ShapeError, match="multiples of patch_size"):
        head(t, image_size=(30, 28))
    with pytest.raises(ShapeError, match="at least 24 tensors"):
        head(t[:10], image_size=(28, 28))
    with pytest.raises(ShapeError, match=r"\[B, S, 9, 32\]"):
        head([x[..., :16] for x in t], image_size=(28, 28))
    with pytest.raises(ValueError, match="exactly one"):
        head(t, torch.zeros(1, 1, 3, 28, 28), image_size=(28, 28))
    with pytest.raises(ValueError, match="exactly one"):
        head(t)
    with pytest.raises(ShapeError, match="memory"):
        head.forward_features([torch.randn(1, DIM, 2, 2)] * 4, torch.randn(1, 4, 5), (28, 28))
    with pytest.raises(ShapeError, match="pyramid"):
        head.forward_pyramid([torch.randn(1, 3, 2, 2)] * 4, torch.randn(1, 4, DIM), (28, 28))
    with pytest.raises(ShapeError, match="4 entries"):
        SymmetryHead(**{**SMALL, "out_channels": (8, 8, 16)})
    with pytest.raises(ValueError, match="num_heads"):
        SymmetryHead(**{**SMALL, "embed_dim": 18})
    with pytest.raises(ValueError, match="instance_chunk_size"):
        SymmetryHead(**SMALL, instance_chunk_size=0)
    with pytest.raises(ValueError, match="film_target"):
        SymmetryHead(**SMALL, film_target="both")
    with pytest.raises(InvalidArgumentError, match=r"`film_target`.*'none'.*got 'skips'"):
        SymmetryHead(**SMALL, film_target="skips")
    with pytest.raises(InvalidArgumentError, match="must be a list of tensors; got generator"):
        head((x for x in t), image_size=(28, 28))


def test_default_film_target_is_the_papers_path() -> None:
    """Eqs. 4–5 modulate the running fused feature: ``"path"`` is the default."""
    head = SymmetryHead(**SMALL, num_queries=2)
    assert head.film_target == "path"
    randomise_film(head)
    path = SymmetryHead(**SMALL, num_queries=2, film_target="path")
    path.load_state_dict(head.state_dict())
    t = tokens(1, 1, 28, 28)
    a, b = head(t, image_size=(28, 28)), path(t, image_size=(28, 28))
    for key in ("sdf", "conf", "logits"):
        assert torch.equal(a[key], b[key]), key


# -- a literal reference: VGGT's order of operations, plain convolutions, one instance at a time --
def _vggt_block(block: Any, x: Any, size: Any) -> Any:
    """VGGT's fusion tail: RCU2, bilinear resize, then the 1×1 ``out_conv`` (a plain conv)."""
    x = block.resConfUnit2(x)
    if size is None:
        x = torch.nn.functional.interpolate(
            x, scale_factor=2.0, mode="bilinear", align_corners=True
        )
    else:
        x = torch.nn.functional.interpolate(
            x, size=tuple(size), mode="bilinear", align_corners=True
        )
    return block.out_conv(x)


def _reference_maps(head: Any, lat: list[Any], out_hw: Any, mod: Any, mode: str) -> Any:
    """One instance (``mod(x, k)`` its FiLM; ``mode="none"``: DPTHead) through the decoder."""
    sc = head.scratch
    ln = channel_layer_norm if mode != "none" else (lambda x: x)
    x = _vggt_block(sc.refinenet4, mod(ln(lat[3]), 3), lat[2].shape[2:])
    for k, block in ((2, sc.refinenet3), (1, sc.refinenet2), (0, sc.refinenet1)):
        size = lat[k - 1].shape[2:] if k else None
        if mode in ("lateral", "none"):
            x = x + block.resConfUnit1(mod(ln(lat[k]), k))
        elif mode == "skip":
            x = x + mod(ln(block.resConfUnit1(lat[k])), k)
        else:
            x = mod(ln(x), k) + block.resConfUnit1(lat[k])
        x = _vggt_block(block, x, size)
    z = torch.nn.functional.interpolate(
        sc.output_conv1(x), size=out_hw, mode="bilinear", align_corners=True
    )
    z = z + 0.1 * sincos_grid(*out_hw, z.shape[1], dtype=z.dtype, device=z.device)
    return z, sc.output_conv2(z)


def test_conv1x1_is_the_convolution() -> None:
    conv = torch.nn.Conv2d(6, 5, 1)
    x = torch.randn(3, 6, 4, 7)
    torch.testing.assert_close(conv1x1(conv, x), conv(x), atol=1e-6, rtol=1e-5)
    plain = torch.nn.Conv2d(6, 5, 1, bias=False)
    torch.testing.assert_close(conv1x1(plain, x), plain(x), atol=1e-6, rtol=1e-5)


def test_dpt_head_equals_vggts_order_of_operations() -> None:
    """Projecting before the resize (and 1×1 convs as products) changes nothing but rounding."""
    torch.manual_seed(3)
    head = DPTHead(dim_in=16, features=8, out_channels=(4, 4, 8, 8)).double()
    t = [x.double() for x in tokens(2, 1, 28, 42, dim=16)]
    points, conf = head(t, image_size=(28, 42))
    grids = [grid_tokens(t[i], 5, 2, 3) for i in head.intermediate_layer_idx]
    pyramid = []
    for k, g in enumerate(grids):
        x = head.norm(g.permute(0, 2, 3, 1)).permute(0, 3, 1, 2)
        pyramid.append(head.resize_layers[k](head._pos(head.projects[k](x))))
    lat = head.laterals(pyramid)
    _, o = _reference_maps(head, lat, (28, 42), lambda x, k: x, "none")
    o = o.permute(0, 2, 3, 1)
    ref_points = torch.sign(o[..., :3]) * torch.expm1(o[..., :3].abs())
    torch.testing.assert_close(points[:, 0], ref_points, atol=1e-10, rtol=1e-10)
    torch.testing.assert_close(conf[:, 0], 1 + torch.exp(o[..., 3]), atol=1e-10, rtol=1e-10)


@pytest.mark.parametrize("grad", [True, False])
@pytest.mark.parametrize("film_target", FILM_TARGETS)
def test_symmetry_head_equals_a_loop_over_instances(film_target: str, grad: bool) -> None:
    """Folded instances, shared skips and reordered convs equal the literal per-instance loop.

    With and without autograd: inference modulates fresh maps in place.
    """
    torch.manual_seed(4)
    head = SymmetryHead(**SMALL, num_queries=3, film_target=film_target, instance_chunk_size=2)
    randomise_film(head)
    head = head.double()
    t = [x.double() for x in tokens(1, 1, 42, 28)]
    with torch.set_grad_enabled(grad):
        out = head(t, image_size=(42, 28), return_film=True)
    grids = [grid_tokens(t[i], 5, 3, 2) for i in head.intermediate_layer_idx]
    lat = head.laterals(head.reassemble(grids))
    for i in range(3):
        f = out["film"][0, i]

        def mod(x: Any, k: int, f: Any = f) -> Any:
            return (1 + f[k, 0, :, None, None]) * x + f[k, 1, :, None, None]

        z, o = _reference_maps(head, lat, (42, 28), mod, film_target)
        close = {"atol": 1e-10, "rtol": 1e-10}
        torch.testing.assert_close(out["sdf"][0, i], o[0, 0], **close)
        torch.testing.assert_close(out["conf"][0, i], 1 + torch.exp(o[0, 1]), **close)
        logit = head.cls(z.mean(dim=(2, 3)))[0, 0]
        torch.testing.assert_close(out["logits"][0, i], logit, **close)


def test_residual_unit_is_out_of_place() -> None:
    unit = ResidualConvUnit(4)
    x = torch.randn(1, 4, 5, 5)
    x0 = x.clone()
    y = unit(x)
    assert torch.equal(x, x0)
    expected = unit.conv2(torch.relu(unit.conv1(torch.relu(x)))) + torch.relu(x)
    torch.testing.assert_close(y, expected)


def test_dpt_head_matches_vggt_layout() -> None:
    head = DPTHead(dim_in=16, features=8, out_channels=(4, 4, 8, 8))
    points, conf = head(tokens(2, 1, 28, 42, dim=16), torch.zeros(2, 1, 3, 28, 42), 5)
    assert tuple(points.shape) == (2, 1, 28, 42, 3)
    assert tuple(conf.shape) == (2, 1, 28, 42)
    assert bool((conf >= 1).all())


# -- film_target="none": the paper's "w/o FiLM" ablation (Table A2) ------------------------------
NO_FILM: dict[str, Any] = {**SMALL, "film_target": "none"}


@pytest.mark.parametrize(("b", "s"), [(1, 1), (2, 1), (1, 2)])
def test_no_film_output_shapes(b: int, s: int) -> None:
    m = 3
    head = SymmetryHead(**NO_FILM, num_queries=m)
    assert head.film is None
    assert head.scratch.output_conv2[2].out_channels == 2 * m
    assert head.cls[0].in_features == SMALL["embed_dim"]
    out = head(tokens(b, s, 42, 56), torch.zeros(b, s, 3, 42, 56), 5)
    assert set(out) == {"sdf", "conf", "logits", "queries"}
    dense = (b, m, 42, 56) if s == 1 else (b, s, m, 42, 56)
    assert tuple(out["sdf"].shape) == dense
    assert tuple(out["conf"].shape) == dense
    assert tuple(out["logits"].shape) == (b, m)
    assert tuple(out["queries"].shape) == (b, m, 16)
    assert bool((out["conf"] >= 1).all())


def test_no_film_is_one_dpt_pass_with_2m_channels_and_query_logits() -> None:
    """Channel i is query i's signed distance, channel M + i its confidence; no LayerNorm."""
    torch.manual_seed(5)
    m = 3
    head = SymmetryHead(**NO_FILM, num_queries=m, sdf_activation="inv_log").double()
    t = [x.double() for x in tokens(1, 2, 42, 28)]
    out = head(t, image_size=(42, 28))
    grids = [grid_tokens(t[i], 5, 3, 2) for i in head.intermediate_layer_idx]
    lat = head.laterals(head.reassemble(grids))
    _, o = _reference_maps(head, lat, (42, 28), lambda x, k: x, "none")  # DPTHead's fusion
    o = o.reshape(1, 2, 2 * m, 42, 28)
    close = {"atol": 1e-10, "rtol": 1e-10}
    ref_sdf = o[:, :, :m]
    torch.testing.assert_close(
        out["sdf"], torch.sign(ref_sdf) * torch.expm1(ref_sdf.abs()), **close
    )
    torch.testing.assert_close(out["conf"], 1 + torch.exp(o[:, :, m:]), **close)
    torch.testing.assert_close(out["logits"], head.cls(out["queries"])[..., 0], **close)
    # the M maps are genuinely different output channels
    for i in range(m):
        for j in range(i):
            assert not torch.allclose(out["sdf"][:, :, i], out["sdf"][:, :, j])
            assert not torch.allclose(out["conf"][:, :, i], out["conf"][:, :, j])


def test_no_film_gradients_reach_queries_through_logits_and_the_output_conv() -> None:
    torch.manual_seed(0)
    head = SymmetryHead(**NO_FILM, num_queries=3)
    out = head(tokens(1, 1, 28, 42), image_size=(28, 42))
    out["logits"].sum().backward()
    q = head.queries
    for p in (q.query_feat.weight, q.query_pos.weight, q.mem_proj.weight, *q.decoder.parameters()):
        assert p.grad is not None
        assert bool(p.grad.abs().sum() > 0)
    assert head.scratch.output_conv2[2].weight.grad is None  # the maps do not see the queries
    head.zero_grad(set_to_none=True)
    out = head(tokens(1, 1, 28, 42), image_size=(28, 42))
    (out["sdf"].square().mean() + out["conf"].mean()).backward()
    last = head.scratch.output_conv2[2].weight.grad
    assert last is not None
    assert bool((last.abs().sum(dim=(1, 2, 3)) > 0).all())  # every one of the 2·M channels
    assert q.query_feat.weight.grad is None


def test_no_film_trains_with_the_criterion_and_extracts_planes() -> None:
    """The loss, matcher and extract_planes take the "none" outputs unchanged."""
    torch.manual_seed(0)
    backbone = TinyAggregator(embed_dim=16, depth=4, num_heads=2)
    point_head = DPTHead(
        dim_in=32, features=8, out_channels=(4, 4, 8, 8), intermediate_layer_idx=(0, 1, 2, 3)
    )
    head = SymmetryHead(**NO_FILM, num_queries=3, intermediate_layer_idx=(0, 1, 2, 3))
    model = FrozenBackboneDetector(backbone, head, point_head=point_head)
    model.train()
    out = model(torch.rand(2, 1, 3, 28, 42))
    g = torch.Generator().manual_seed(0)
    targets = [
        {"sdf": torch.randn(2, 28, 42, generator=g), "valid": torch.ones(28, 42, dtype=torch.bool)},
        {"sdf": torch.randn(1, 28, 42, generator=g), "valid": torch.ones(28, 42, dtype=torch.bool)},
    ]
    SymmetryCriterion(SymmetryMatcher(num_points=200, seed=0))(out, targets)["loss"].backward()
    for name, p in head.named_parameters():
        assert p.grad is not None, name
        assert bool(p.grad.abs().sum() > 0), name
    planes = extract_planes(
        {k: v.detach() for k, v in out.items()},
        out["points"].detach(),
        logit_threshold=-1e9,
        conf_threshold=0.0,
    )
    assert len(planes) == 2
    assert all(tuple(pl.shape) == (3,) for pl in planes)


def test_no_film_checkpointing_is_exact_and_chunk_size_is_ignored() -> None:
    t = tokens(1, 1, 28, 42)
    torch.manual_seed(1)
    plain = SymmetryHead(**NO_FILM, num_queries=4)
    ckpt = SymmetryHead(**NO_FILM, num_queries=4, instance_chunk_size=3, checkpoint_fusion=True)
    ckpt.load_state_dict(plain.state_dict())
    grads, outs = [], []
    for head in (plain, ckpt):
        out = head(t, image_size=(28, 42))
        (out["sdf"].square().mean() + out["conf"].mean() + out["logits"].sum()).backward()
        outs.append(out)
        grads.append({n: p.grad.clone() for n, p in head.named_parameters()})
    for key in ("sdf", "conf", "logits"):
        torch.testing.assert_close(outs[0][key], outs[1][key], atol=1e-6, rtol=1e-6)
    for name in grads[0]:
        torch.testing.assert_close(grads[0][name], grads[1][name], atol=1e-5, rtol=1e-4)
    with pytest.raises(ValueError, match="instance_chunk_size"):
        SymmetryHead(**NO_FILM, instance_chunk_size=0)


def test_no_film_return_film_raises() -> None:
    head = SymmetryHead(**NO_FILM, num_queries=2, memory_dim=12)
    with pytest.raises(InvalidArgumentError, match=r"SymmetryHead\.forward: `return_film=True`"):
        head(tokens(1, 1, 28, 28), image_size=(28, 28), return_film=True)
    grids = [torch.randn(1, DIM, 2, 2) for _ in range(4)]
    with pytest.raises(InvalidArgumentError, match="film_target='none'"):
        head.forward_features(grids, torch.randn(1, 4, 12), (28, 28), return_film=True)
    pyr = [torch.randn(1, c, 8 // 2**k, 8 // 2**k) for k, c in enumerate((8, 8, 16, 16))]
    with pytest.raises(InvalidArgumentError, match="forward_pyramid"):
        head.forward_pyramid(pyr, torch.randn(1, 4, 12), (16, 16), return_film=True)


def test_no_film_loads_the_vggt_point_head_but_its_output_conv() -> None:
    head = SymmetryHead(**NO_FILM, num_queries=3)
    assert set(VGGT_POINT_HEAD_KEYS) <= set(head.state_dict())
    assert not any(k.startswith("film.") for k in head.state_dict())
    donor = DPTHead(dim_in=DIM, output_dim=4, features=16, out_channels=(8, 8, 16, 16))
    sd = {f"point_head.{k}": v.clone() for k, v in donor.state_dict().items()}
    report = load_vggt_point_head(head, sd)
    assert len(report.used) == 60
    assert set(report.ignored) == {
        "point_head.scratch.output_conv2.2.weight",
        "point_head.scratch.output_conv2.2.bias",
    }
    assert "scratch.output_conv2.2.weight" in report.missing
    assert "cls.0.weight" in report.missing


# VGGT point-head key names (DPTHead(dim_in=2048, output_dim=4)), 62 tensors in all.
VGGT_POINT_HEAD_KEYS = (
    ["norm.weight", "norm.bias"]
    + [f"projects.{i}.{p}" for i in range(4) for p in ("weight", "bias")]
    + [f"resize_layers.{i}.{p}" for i in (0, 1, 3) for p in ("weight", "bias")]
    + [f"scratch.layer{i}_rn.weight" for i in range(1, 5)]
    + [
        f"scratch.refinenet{i}.{part}.{p}"
        for i in (1, 2, 3)
        for part in (
            "out_conv",
            "resConfUnit1.conv1",
            "resConfUnit1.conv2",
            "resConfUnit2.conv1",
            "resConfUnit2.conv2",
        )
        for p in ("weight", "bias")
    ]
    + [
        f"scratch.refinenet4.{part}.{p}"
        for part in ("out_conv", "resConfUnit2.conv1", "resConfUnit2.conv2")
        for p in ("weight", "bias")
    ]
    + [f"scratch.output_conv1.{p}" for p in ("weight", "bias")]
    + [f"scratch.output_conv2.{i}.{p}" for i in (0, 2) for p in ("weight", "bias")]
)


def test_head_key_names_follow_vggt() -> None:
    assert len(VGGT_POINT_HEAD_KEYS) == 62
    dpt_keys = set(DPTHead(dim_in=16, features=8, out_channels=(4, 4, 8, 8)).state_dict())
    assert dpt_keys == set(VGGT_POINT_HEAD_KEYS)
    sym_keys = set(SymmetryHead(**SMALL).state_dict())
    assert set(VGGT_POINT_HEAD_KEYS) <= sym_keys


def test_load_vggt_point_head_reports_used_and_ignored_keys() -> None:
    head = SymmetryHead(**SMALL, num_queries=2)
    before = {k: v.clone() for k, v in head.state_dict().items()}
    donor = DPTHead(dim_in=DIM, output_dim=4, features=16, out_channels=(8, 8, 16, 16))
    g = torch.Generator().manual_seed(3)
    sd = {
        f"point_head.{k}": torch.randn(v.shape, generator=g) for k, v in donor.state_dict().items()
    }
    sd["aggregator.patch_embed.cls_token"] = torch.zeros(1, 1, 8)
    sd["camera_head.trunk.0.weight"] = torch.zeros(4, 4)
    report = load_vggt_point_head(head, sd)
    assert len(report.used) == 60
    assert set(report.ignored) == {
        "point_head.scratch.output_conv2.2.weight",
        "point_head.scratch.output_conv2.2.bias",
        "aggregator.patch_embed.cls_token",
        "camera_head.trunk.0.weight",
    }
    after = head.state_dict()
    for name in report.used:
        assert torch.equal(after[name], sd[f"point_head.{name}"]), name
    assert "film.2.weight" in report.missing
    assert "scratch.output_conv2.2.weight" in report.missing
    for name in report.missing:
        assert torch.equal(after[name], before[name]), name
    # the point head's own dict (no prefix) works too
    own = {k[len("point_head.") :]: v for k, v in sd.items() if k.startswith("point_head.")}
    assert (
        len(
            load_vggt_point_head(
                DPTHead(dim_in=DIM, features=16, out_channels=(8, 8, 16, 16)), own
            ).used
        )
        == 62
    )


def test_import_symplane_does_not_import_torch() -> None:
    code = "import sys, symplane; print('torch' in sys.modules)"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "False"


def test_symplane_torch_without_torch_names_the_extra() -> None:
    code = (
        "import sys; sys.modules['torch'] = None\n"
        "try:\n    import symplane.torch\nexcept ImportError as e:\n    print(e)\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "symplane[torch]" in res.stdout


# ------------------------------------------------------------------- the config dataclass
def test_config_and_keywords_build_the_same_head() -> None:
    from symplane.torch import SymmetryHeadConfig

    cfg = SymmetryHeadConfig(**SMALL, num_queries=3)
    torch.manual_seed(0)
    by_config = SymmetryHead(cfg)
    torch.manual_seed(0)
    by_keywords = SymmetryHead(**SMALL, num_queries=3)
    assert by_config.config == by_keywords.config == cfg
    a, b = by_config.state_dict(), by_keywords.state_dict()
    assert list(a) == list(b)
    assert all(torch.equal(a[k], b[k]) for k in a)
    # keywords override a given config's fields
    assert SymmetryHead(cfg, num_queries=2).num_queries == 2


def test_config_defaults_are_the_papers_and_the_heads() -> None:
    import inspect

    from symplane.torch import SymmetryHeadConfig

    cfg = SymmetryHeadConfig()
    assert (cfg.num_queries, cfg.decoder_layers, cfg.embed_dim, cfg.film_target) == (
        8,
        3,
        256,
        "path",
    )
    assert cfg.memory_layer_idx == -1  # the final layer's tokens (Eq. 3)
    # one source of defaults: the head's constructor has none of its own
    params = inspect.signature(SymmetryHead).parameters
    assert list(params) == ["config", "overrides"]


def test_config_round_trips_through_a_plain_dict() -> None:
    import json

    from symplane.torch import SymmetryHeadConfig

    cfg = SymmetryHeadConfig(**SMALL, num_queries=3, cls_prior=0.1)
    assert SymmetryHeadConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg


def test_unknown_options_are_named() -> None:
    from symplane.errors import ArgumentTypeError
    from symplane.torch import SymmetryHeadConfig

    with pytest.raises(ArgumentTypeError, match="'num_querys'"):
        SymmetryHead(num_querys=3)
    with pytest.raises(ArgumentTypeError, match="`config`"):
        SymmetryHead({"num_queries": 3})  # type: ignore[arg-type]
    with pytest.raises(ArgumentTypeError, match="'bogus'"):
        SymmetryHeadConfig.from_dict({"bogus": 1})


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
