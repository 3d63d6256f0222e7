"""The Direct baseline (``symplane.torch.direct``): its head, matcher, loss and plane extraction."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from support.torch_heads import HEAD_CFG, direct_outputs, direct_targets  # noqa: E402

from symplane import Plane  # noqa: E402
from symplane.errors import ArgumentTypeError, InvalidArgumentError, NonFiniteInputError, ShapeError  # noqa: E402
from symplane.torch import DirectCriterion, DirectMatcher, DirectPlaneHead  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_torch_thread")
BAD_COUNTS = [None, "x", 2.5, True, 0, -1, 1e300]


def head() -> Any:
    torch.manual_seed(0)
    return DirectPlaneHead(**HEAD_CFG).eval()


@pytest.mark.parametrize("bad", BAD_COUNTS)
@pytest.mark.parametrize(
    "name", ["dim_in", "num_queries", "embed_dim", "num_heads", "ffn_dim", "mlp_hidden"]
)
def test_bad_head_sizes_are_refused(name: str, bad: Any) -> None:
    with pytest.raises(InvalidArgumentError, match=f"`{name}`"):
        DirectPlaneHead(**{**HEAD_CFG, name: bad})


@pytest.mark.parametrize(
    ("name", "bad"),
    [
        ("decoder_layers", -1),
        ("decoder_layers", 2.5),
        ("dropout", 2.5),
        ("dropout", None),
        ("memory_layer_idx", None),
        ("memory_dim", 0),
        ("memory_dim", "x"),
        ("patch_size", 0),
    ],
)
def test_bad_head_options_are_refused(name: str, bad: Any) -> None:
    with pytest.raises(InvalidArgumentError, match=f"`{name}`"):
        DirectPlaneHead(**{**HEAD_CFG, name: bad})


@pytest.mark.parametrize(
    "call",
    [
        lambda t: DirectMatcher()(direct_outputs(), t),
        lambda t: DirectCriterion()(direct_outputs(), t),
    ],
)
def test_direct_targets_are_checked(call: Any) -> None:
    for bad in (None, "abc", {"items": direct_targets()}):
        with pytest.raises(ArgumentTypeError, match="`targets`"):
            call(bad)
    numpy_plane = Plane(np.array([[1.0, 0.0, 0.0]]), np.array([0.5]))
    complex_plane = Plane.from_unit(
        torch.tensor([[1.0 + 0j, 0, 0]]), torch.tensor([0.5 + 0j]), validate=False
    )
    for bad in (None, numpy_plane, complex_plane, direct_targets()[0].normal):
        with pytest.raises(ArgumentTypeError, match=r"targets\[0\]"):
            call([bad])
    with pytest.raises(ShapeError, match=r"targets\[0\]"):
        call([direct_targets()[0][0]])
    with pytest.raises(ShapeError, match="`targets` must hold B = 1"):
        call([])


def test_an_overflowing_head_names_its_input() -> None:
    h = head()
    memory = torch.randn(1, 6, 8)
    out = h.forward_memory(memory)
    assert all(bool(torch.isfinite(v).all()) for v in out.values())
    with pytest.raises(NonFiniteInputError, match=r"`memory`.* too large"):
        h.forward_memory(memory * 1e30)
    memory[0, 0, 0] = math.nan
    with pytest.raises(NonFiniteInputError, match="`memory` must be finite"):
        h.forward_memory(memory)


# ------------------------------------------------------------------------------ head inputs
def test_head_inputs_are_checked() -> None:
    h = head()
    tokens = [torch.randn(1, 1, 5 + 4, 8) for _ in range(2)]
    images = torch.zeros(1, 1, 3, 28, 28)
    assert h(tokens, images, 5)["normal"].shape == (1, 3, 3)
    for bad in (None, "abc", {"a": tokens[0]}, tokens[0]):
        with pytest.raises(ArgumentTypeError, match="`aggregated_tokens_list`"):
            h(bad, images, 5)
    with pytest.raises(ShapeError, match="`aggregated_tokens_list`"):
        h([], images, 5)
    with pytest.raises(ArgumentTypeError, match=r"`aggregated_tokens_list\[-1\]`"):
        h([tokens[0], tokens[1].tolist()], images, 5)
    for bad_images in (images[..., :-1], images.tolist()):
        with pytest.raises((ShapeError, InvalidArgumentError), match="`images`"):
            h(tokens, bad_images, 5)
    for bad_size in ((28, 27), (28,), "x", (28, 2.5)):
        with pytest.raises((ShapeError, InvalidArgumentError), match="`image_size`"):
            h(tokens, image_size=bad_size)
    for bad_start in (None, "x", -1, 2.5):
        with pytest.raises(InvalidArgumentError, match="`patch_start_idx`"):
            h(tokens, images, bad_start)
    for bad_memory in (None, torch.zeros(1, 6, 8).numpy(), torch.zeros(1, 6, 8, dtype=torch.int64)):
        with pytest.raises(ArgumentTypeError, match="`memory`"):
            h.forward_memory(bad_memory)
    with pytest.raises(ArgumentTypeError, match="`memory_pos`"):
        h.forward_memory(torch.zeros(1, 6, 8), [[0.0] * 8] * 6)


PLANES = Plane(
    torch.tensor([[1.0, 0.0, 0.1], [0.0, 1.0, 0.3], [0.6, 0.0, 0.8]]),
    torch.tensor([0.1, -0.2, -2.5]),
)


# ----------------------------------------------------------------------------- Direct baseline
def exact_direct_outputs(normals: Any, points: Any, logits: Any | None = None) -> dict[str, Any]:
    n = torch.as_tensor(normals, dtype=torch.float32)[None]
    n = n / n.norm(dim=-1, keepdim=True)
    p = torch.as_tensor(points, dtype=torch.float32)[None]
    lg = torch.zeros(n.shape[:2]) if logits is None else torch.as_tensor(logits)[None]
    return {"normal": n, "point": p, "offset": -(n * p).sum(-1), "logits": lg}


def test_direct_loss_zero_on_exact_and_sign_invariant() -> None:
    gt = Plane(PLANES.normal[:2], PLANES.offset[:2])
    x = torch.randn(2, 3)
    on_plane = x - ((gt.normal * x).sum(-1) + gt.offset)[:, None] * gt.normal
    out = exact_direct_outputs(-gt.normal, on_plane)  # flipped normals describe the same planes
    res = DirectCriterion()(out, [gt])
    assert float(res["loss_normal"]) < 1e-6
    assert float(res["loss_point"]) < 1e-5
    assert int(res["num_matched"]) == 2


def test_direct_loss_is_invariant_to_gt_order_and_handles_empty() -> None:
    g = torch.Generator().manual_seed(0)
    out = exact_direct_outputs(torch.randn(4, 3, generator=g), torch.randn(4, 3, generator=g))
    crit = DirectCriterion()
    a = crit(out, [PLANES])
    b = crit(out, [PLANES[torch.tensor([2, 0, 1])]])
    torch.testing.assert_close(a["loss"], b["loss"])
    empty = crit(out, [Plane(torch.zeros(0, 3), torch.zeros(0))])
    assert float(empty["loss_normal"]) == 0.0
    assert int(empty["num_matched"]) == 0
    with pytest.raises(ShapeError, match="B = 1"):
        crit(out, [PLANES, PLANES])


def test_direct_matcher_uses_orientation_and_point() -> None:
    # two queries with the same normal: the point decides which one matches which offset
    out = exact_direct_outputs([[1.0, 0, 0], [1.0, 0, 0]], [[2.0, 0, 0], [-1.0, 0, 0]])
    gt = Plane(torch.tensor([[1.0, 0, 0], [1.0, 0, 0]]), torch.tensor([1.0, -2.0]))
    ((rows, cols),) = DirectMatcher()(out, [gt])
    assert dict(zip(rows.tolist(), cols.tolist(), strict=True)) == {0: 1, 1: 0}


def test_direct_head_trains() -> None:
    torch.manual_seed(0)
    head = DirectPlaneHead(
        dim_in=16, num_queries=3, embed_dim=16, decoder_layers=1, num_heads=2, ffn_dim=32,
        mlp_hidden=16,
    )  # fmt: skip
    toks = [torch.randn(1, 1, 5 + 4, 16) for _ in range(24)]
    crit = DirectCriterion()
    opt = torch.optim.Adam(head.parameters(), lr=3e-3)
    first = None
    for _ in range(100):
        res = crit(head(toks, image_size=(28, 28)), [PLANES[:2]])
        first = first if first is not None else float(res["loss"].detach())
        opt.zero_grad()
        res["loss"].backward()
        opt.step()
    assert float(res["loss"].detach()) < first / 5
