"""SymmetryMatcher / SymmetryCriterion and the Direct baseline's matcher and loss."""

from __future__ import annotations

import math
from typing import Any

import pytest

torch = pytest.importorskip("torch")

from symplane import Plane, sdf_map  # noqa: E402
from symplane.errors import ShapeError  # noqa: E402
from symplane.torch import (  # noqa: E402
    DirectCriterion,
    DirectMatcher,
    DirectPlaneHead,
    SymmetryCriterion,
    SymmetryHead,
    SymmetryMatcher,
)

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def point_map(h: int = 28, w: int = 28) -> Any:
    v, u = torch.meshgrid(torch.arange(h), torch.arange(w), indexing="ij")
    x, y = (u - w / 2) / 20, (v - h / 2) / 20
    z = 3 + 0.5 * x + 0.2 * torch.sin(3 * y)
    return torch.stack([x * z, y * z, z], -1)


PLANES = Plane(
    torch.tensor([[1.0, 0.0, 0.1], [0.0, 1.0, 0.3], [0.6, 0.0, 0.8]]),
    torch.tensor([0.1, -0.2, -2.5]),
)


def random_outputs(b: int, m: int, h: int, w: int, seed: int = 0) -> dict[str, Any]:
    g = torch.Generator().manual_seed(seed)
    return {
        "sdf": torch.randn(b, m, h, w, generator=g, requires_grad=True),
        "conf": (1 + torch.rand(b, m, h, w, generator=g) * 3).requires_grad_(),
        "logits": torch.randn(b, m, generator=g, requires_grad=True),
    }


def test_matcher_recovers_a_permutation() -> None:
    g = sdf_map(point_map(), PLANES).float()  # [3, H, W]
    perm = torch.tensor([2, 0, 1])
    outputs = {
        "sdf": torch.cat([g[perm], torch.zeros(2, 28, 28)])[None],
        "conf": torch.ones(1, 5, 28, 28),
        "logits": torch.zeros(1, 5),
    }
    valid = torch.ones(28, 28, dtype=torch.bool)
    ((rows, cols),) = SymmetryMatcher(num_points=None)(outputs, [{"sdf": g, "valid": valid}])
    assert rows.tolist() == [0, 1, 2]
    assert cols.tolist() == perm.tolist()
    ((rows, cols),) = SymmetryMatcher(num_points=50, seed=0)(outputs, [{"sdf": g, "valid": valid}])
    assert cols.tolist() == perm.tolist()


def test_loss_matches_the_formula() -> None:
    out = random_outputs(1, 3, 6, 5)
    g = torch.randn(2, 6, 5)
    valid = torch.rand(6, 5) > 0.3
    crit = SymmetryCriterion(SymmetryMatcher(num_points=None), alpha=0.2, neg_weight=0.5)
    res = {k: v.detach() for k, v in crit(out, [{"sdf": g, "valid": valid}]).items()}
    rows, cols = crit.matcher(out, [{"sdf": g, "valid": valid}])[0]
    s, c = out["sdf"][0][:, valid], out["conf"][0][:, valid]
    cost = torch.stack(
        [
            torch.stack(
                [(c[i] * (s[i] - g[j][valid]).abs() - 0.2 * c[i].log()).mean() for j in range(2)]
            )
            for i in range(3)
        ]
    )
    # the assignment is optimal: no other injective map of targets is cheaper
    cost = cost.detach()
    best = min(float(cost[a, 0] + cost[b, 1]) for a in range(3) for b in range(3) if a != b)
    chosen = float(sum(cost[r, q] for r, q in zip(rows.tolist(), cols.tolist(), strict=True)))
    assert math.isclose(chosen, best, rel_tol=1e-6)
    assert math.isclose(float(res["loss_sdf"]), chosen / 2, rel_tol=1e-5)
    y = torch.zeros(3)
    y[rows] = 1
    wgt = torch.where(y > 0, 1.0, 0.5)
    bce = torch.nn.functional.binary_cross_entropy_with_logits(
        out["logits"][0].detach(), y, weight=wgt
    )
    assert math.isclose(float(res["loss_cls"]), float(bce), rel_tol=1e-6)
    assert math.isclose(float(res["loss"]), float(res["loss_sdf"] + res["loss_cls"]), rel_tol=1e-6)
    assert int(res["num_matched"]) == 2


def test_loss_is_invariant_to_the_order_of_gt_planes() -> None:
    out = random_outputs(2, 4, 8, 8, seed=1)
    g = torch.Generator().manual_seed(2)
    gts = [torch.randn(3, 8, 8, generator=g), torch.randn(2, 8, 8, generator=g)]
    valid = [torch.rand(8, 8, generator=g) > 0.2 for _ in range(2)]
    crit = SymmetryCriterion(SymmetryMatcher(num_points=None))
    base = crit(out, [{"sdf": t, "valid": v} for t, v in zip(gts, valid, strict=True)])
    perms = [torch.tensor([2, 0, 1]), torch.tensor([1, 0])]
    shuffled = crit(
        out, [{"sdf": t[p], "valid": v} for t, p, v in zip(gts, perms, valid, strict=True)]
    )
    for key in ("loss", "loss_sdf", "loss_cls", "l1_sdf"):
        torch.testing.assert_close(base[key], shuffled[key])


def test_images_without_gt_planes() -> None:
    out = random_outputs(2, 3, 5, 5)
    valid = torch.ones(5, 5, dtype=torch.bool)
    crit = SymmetryCriterion(SymmetryMatcher(num_points=None))
    empty = {"sdf": torch.zeros(0, 5, 5), "valid": valid}
    res = crit(out, [empty, empty])
    assert float(res["loss_sdf"].detach()) == 0.0
    assert int(res["num_matched"]) == 0
    bce = torch.nn.functional.binary_cross_entropy_with_logits(out["logits"], torch.zeros(2, 3))
    torch.testing.assert_close(res["loss_cls"], bce)
    res["loss"].backward()
    assert out["logits"].grad is not None
    assert out["sdf"].grad is not None
    # mixed batch: only the image with planes contributes to loss_sdf
    out = random_outputs(2, 3, 5, 5)
    one = {"sdf": torch.randn(1, 5, 5), "valid": valid}
    mixed = crit(out, [empty, one])
    alone = crit({k: v[1:] for k, v in out.items()}, [one])
    torch.testing.assert_close(mixed["loss_sdf"], alone["loss_sdf"])
    # no valid pixel: nothing to match
    none_valid = {"sdf": torch.randn(2, 5, 5), "valid": torch.zeros(5, 5, dtype=torch.bool)}
    assert int(crit(out, [none_valid, one])["num_matched"]) == 1


def test_more_targets_than_queries_warns_and_matches_m() -> None:
    out = random_outputs(1, 2, 4, 4)
    tgt = {"sdf": torch.randn(3, 4, 4), "valid": torch.ones(4, 4, dtype=torch.bool)}
    with pytest.warns(UserWarning, match="only 2 are matched"):
        ((rows, cols),) = SymmetryMatcher(num_points=None)(out, [tgt])
    assert len(rows) == len(cols) == 2


def test_sampled_pixels_are_seeded() -> None:
    out = random_outputs(1, 4, 16, 16)
    tgt = [{"sdf": torch.randn(2, 16, 16), "valid": torch.ones(16, 16, dtype=torch.bool)}]
    a = SymmetryCriterion(SymmetryMatcher(num_points=20, seed=3), loss_points=30, seed=4)(out, tgt)
    b = SymmetryCriterion(SymmetryMatcher(num_points=20, seed=3), loss_points=30, seed=4)(out, tgt)
    torch.testing.assert_close(a["loss"], b["loss"])


def test_bad_targets_raise_typed_errors() -> None:
    out = random_outputs(1, 2, 4, 4)
    crit = SymmetryCriterion()
    valid = torch.ones(4, 4, dtype=torch.bool)
    with pytest.raises(ShapeError, match=r"targets\[0\]\['sdf'\]"):
        crit(out, [{"sdf": torch.zeros(2, 4, 5), "valid": valid}])
    with pytest.raises(ShapeError, match=r"targets\[0\]\['valid'\]"):
        crit(out, [{"sdf": torch.zeros(2, 4, 4), "valid": valid[:3]}])
    with pytest.raises(ShapeError, match="B = 1"):
        crit(out, [])
    with pytest.raises(ShapeError, match="logits"):
        crit({**out, "logits": torch.zeros(1, 3)}, [{"sdf": torch.zeros(1, 4, 4), "valid": valid}])
    with pytest.raises(ValueError, match="num_points"):
        SymmetryMatcher(num_points=0)


def test_a_head_overfits_one_tiny_example() -> None:
    """300 CPU steps on one 28×28 example: loss, L1 and BCE each fall at least 10×."""
    torch.manual_seed(0)
    g = sdf_map(point_map(), PLANES[:2]).float()
    valid = torch.ones(28, 28, dtype=torch.bool)
    valid[:3] = False
    head = SymmetryHead(
        dim_in=32,
        num_queries=4,
        embed_dim=16,
        decoder_layers=1,
        num_heads=2,
        ffn_dim=32,
        features=8,
        out_channels=(4, 4, 8, 8),
        film_mlp_hidden=16,
        cls_hidden=8,
        intermediate_layer_idx=(0, 1, 2, 3),
    )
    toks = [torch.randn(1, 1, 5 + 4, 32) for _ in range(4)]
    crit = SymmetryCriterion(SymmetryMatcher(num_points=None))
    opt = torch.optim.Adam(head.parameters(), lr=3e-3)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, 300)
    history = []
    for _ in range(300):
        losses = crit(head(toks, image_size=(28, 28)), [{"sdf": g, "valid": valid}])
        history.append({k: float(v.detach()) for k, v in losses.items()})
        opt.zero_grad()
        losses["loss"].backward()
        opt.step()
        sched.step()
    first, last = history[0], history[-1]
    assert last["loss"] < first["loss"] / 10, (first, last)
    assert last["l1_sdf"] < first["l1_sdf"] / 10, (first, last)
    assert last["loss_cls"] < first["loss_cls"] / 10, (first, last)


# ----------------------------------------------------------------------------- Direct baseline
def direct_outputs(normals: Any, points: Any, logits: Any | None = None) -> dict[str, Any]:
    n = torch.as_tensor(normals, dtype=torch.float32)[None]
    n = n / n.norm(dim=-1, keepdim=True)
    p = torch.as_tensor(points, dtype=torch.float32)[None]
    lg = torch.zeros(n.shape[:2]) if logits is None else torch.as_tensor(logits)[None]
    return {"normal": n, "point": p, "offset": -(n * p).sum(-1), "logits": lg}


def test_direct_loss_zero_on_exact_and_sign_invariant() -> None:
    gt = Plane(PLANES.normal[:2], PLANES.offset[:2])
    x = torch.randn(2, 3)
    on_plane = x - ((gt.normal * x).sum(-1) + gt.offset)[:, None] * gt.normal
    out = direct_outputs(-gt.normal, on_plane)  # flipped normals describe the same planes
    res = DirectCriterion()(out, [gt])
    assert float(res["loss_normal"]) < 1e-6
    assert float(res["loss_point"]) < 1e-5
    assert int(res["num_matched"]) == 2


def test_direct_loss_is_invariant_to_gt_order_and_handles_empty() -> None:
    g = torch.Generator().manual_seed(0)
    out = direct_outputs(torch.randn(4, 3, generator=g), torch.randn(4, 3, generator=g))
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
    out = direct_outputs([[1.0, 0, 0], [1.0, 0, 0]], [[2.0, 0, 0], [-1.0, 0, 0]])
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
