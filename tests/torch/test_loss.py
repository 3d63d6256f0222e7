"""SymmetryMatcher / SymmetryCriterion and the Direct baseline's matcher and loss."""

from __future__ import annotations

import math
from typing import Any

import pytest

torch = pytest.importorskip("torch")

from support.torch_heads import HEAD_CFG, direct_outputs, direct_targets  # noqa: E402

from symplane import Plane, sdf_map  # noqa: E402
from symplane.errors import ArgumentTypeError, InvalidArgumentError, MissingKeyError, ShapeError  # noqa: E402
from symplane.torch import (  # noqa: E402
    DirectCriterion,
    DirectMatcher,
    DirectPlaneHead,
    SymmetryCriterion,
    SymmetryHead,
    SymmetryMatcher,
    extract_detections,
    extract_direct_planes,
    extract_planes,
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


BAD_REALS = [None, "x", 1 + 1j, True, math.nan, math.inf, -1.0]


def sym_outputs() -> dict[str, Any]:
    gen = torch.Generator().manual_seed(0)
    return {
        "sdf": torch.randn(1, 2, 4, 4, generator=gen),
        "conf": torch.full((1, 2, 4, 4), 1.5),
        "logits": torch.zeros(1, 2),
    }


def sym_targets() -> list[dict[str, Any]]:
    return [{"sdf": torch.ones(1, 4, 4), "valid": torch.ones(4, 4, dtype=torch.bool)}]


def named(err: pytest.ExceptionInfo[BaseException], name: str) -> bool:
    return name in str(err.value)


# ------------------------------------------------------------------------------- options
@pytest.mark.parametrize("bad", BAD_REALS)
@pytest.mark.parametrize(
    ("cls", "name"),
    [
        (SymmetryMatcher, "alpha"),
        (SymmetryMatcher, "cost_sdf"),
        (SymmetryMatcher, "cost_class"),
        (SymmetryCriterion, "alpha"),
        (SymmetryCriterion, "weight_sdf"),
        (SymmetryCriterion, "neg_weight"),
        (DirectMatcher, "cost_normal"),
        (DirectMatcher, "cost_class"),
        (DirectCriterion, "weight_point"),
        (DirectCriterion, "neg_weight"),
    ],
)
def test_bad_weights_are_refused(cls: Any, name: str, bad: Any) -> None:
    with pytest.raises(InvalidArgumentError) as err:
        cls(**{name: bad})
    assert named(err, f"`{name}`")


@pytest.mark.parametrize("bad", ["x", 2.5, True, 0, -1, 1 + 1j])
@pytest.mark.parametrize(
    ("cls", "name"), [(SymmetryMatcher, "num_points"), (SymmetryCriterion, "loss_points")]
)
def test_bad_pixel_counts_are_refused(cls: Any, name: str, bad: Any) -> None:
    with pytest.raises(InvalidArgumentError, match=f"`{name}`"):
        cls(**{name: bad})


@pytest.mark.parametrize("bad", ["x", 2.5, math.nan, math.inf, 1e300, 1 + 1j, True, 2**64])
@pytest.mark.parametrize("cls", [SymmetryMatcher, SymmetryCriterion])
def test_bad_seeds_are_refused(cls: Any, bad: Any) -> None:
    with pytest.raises(InvalidArgumentError, match="`seed`"):
        cls(seed=bad)


@pytest.mark.parametrize("bad", ["x", 2, None, 0.5])
def test_bad_flags_are_refused(bad: Any) -> None:
    with pytest.raises(ArgumentTypeError, match="`sign_invariant`"):
        SymmetryMatcher(sign_invariant=bad)
    with pytest.raises(ArgumentTypeError, match="`memory_include_special_tokens`"):
        DirectPlaneHead(**HEAD_CFG, memory_include_special_tokens=bad)


@pytest.mark.parametrize("bad", [None, {"a": 1}, "abc", 1, [SymmetryMatcher()]])
def test_a_criterion_needs_its_own_matcher(bad: Any) -> None:
    if bad is None:  # documented: the default matcher
        assert isinstance(SymmetryCriterion(bad).matcher, SymmetryMatcher)
        assert isinstance(DirectCriterion(bad).matcher, DirectMatcher)
        return
    with pytest.raises(ArgumentTypeError, match="`matcher`"):
        SymmetryCriterion(bad)
    with pytest.raises(ArgumentTypeError, match="`matcher`"):
        DirectCriterion(bad)


# ------------------------------------------------------------------------ outputs mappings
def _calls() -> list[tuple[str, Any, Any, tuple[str, ...]]]:
    """(function, call on outputs, valid outputs, the keys it reads)."""
    pm = torch.zeros(1, 4, 4, 3)
    sym = ("sdf", "conf", "logits")
    direct = ("normal", "point", "logits")
    return [
        ("SymmetryMatcher", lambda o: SymmetryMatcher(num_points=None)(o, sym_targets()), sym),
        ("SymmetryCriterion", lambda o: SymmetryCriterion()(o, sym_targets()), sym),
        ("extract_planes", lambda o: extract_planes(o, pm), sym),
        ("extract_detections", lambda o: extract_detections(o, pm), sym),
        ("DirectMatcher", lambda o: DirectMatcher()(o, direct_targets()), direct),
        ("DirectCriterion", lambda o: DirectCriterion()(o, direct_targets()), direct),
        ("extract_direct_planes", extract_direct_planes, ("normal", "offset", "logits")),
    ]


CALLS = [(f, c, sym_outputs if k[0] == "sdf" else direct_outputs, k) for f, c, k in _calls()]
IDS = [c[0] for c in CALLS]


@pytest.mark.parametrize(("func", "call", "make", "keys"), CALLS, ids=IDS)
def test_outputs_must_be_a_mapping_with_every_key(
    func: str, call: Any, make: Any, keys: tuple[str, ...]
) -> None:
    for bad in (None, "abc", list(make().values())):
        with pytest.raises(ArgumentTypeError, match=f"^{func}: `outputs` must be a mapping"):
            call(bad)
    good = make()
    for key in keys:
        with pytest.raises(MissingKeyError, match=f"`outputs` must contain '{key}'"):
            call({k: v for k, v in good.items() if k != key})


@pytest.mark.parametrize(("func", "call", "make", "keys"), CALLS, ids=IDS)
def test_output_entries_must_be_floating_tensors(
    func: str, call: Any, make: Any, keys: tuple[str, ...]
) -> None:
    good = make()
    key = keys[0]
    value = good[key]
    bad_values = [
        value.tolist(),
        None,
        {"value": value},
        "abc",
        value.numpy(),
        value.to(torch.complex128),
        value.to(torch.int64),
        value > 0,
    ]
    for bad in bad_values:
        with pytest.raises(ArgumentTypeError, match=rf"outputs\['{key}'\]"):
            call({**good, key: bad})


@pytest.mark.parametrize(("func", "call", "make", "keys"), CALLS, ids=IDS)
def test_output_shapes_are_checked(func: str, call: Any, make: Any, keys: tuple[str, ...]) -> None:
    good = make()
    for key in keys:
        value = good[key]
        for bad in (value[..., :-1], value[None], value[0]):
            with pytest.raises(ShapeError, match=rf"outputs\['{key}'\]"):
                call({**good, key: bad})


# ---------------------------------------------------------------------------------- targets
@pytest.mark.parametrize(
    "call",
    [
        lambda t: SymmetryMatcher(num_points=None)(sym_outputs(), t),
        lambda t: SymmetryCriterion()(sym_outputs(), t),
    ],
)
def test_symmetry_targets_are_checked(call: Any) -> None:
    for bad in (None, "abc", {"items": sym_targets()}):
        with pytest.raises(ArgumentTypeError, match="`targets`"):
            call(bad)
    with pytest.raises(ArgumentTypeError, match=r"targets\[0\]"):
        call([None])
    with pytest.raises(MissingKeyError, match=r"`targets\[0\]` must contain 'valid'"):
        call([{"sdf": torch.ones(1, 4, 4)}])
    good = sym_targets()[0]
    for key in ("sdf", "valid"):
        for bad in (good[key].tolist(), good[key].numpy(), good[key].to(torch.complex128)):
            with pytest.raises(ArgumentTypeError, match=rf"targets\[0\]\['{key}'\]"):
                call([{**good, key: bad}])
    # integer and float masks and targets are fine
    call([{"sdf": torch.ones(1, 4, 4, dtype=torch.int64), "valid": torch.ones(4, 4)}])


# ------------------------------------------------------------------------------ cost matrix
def _cost_args() -> dict[str, Any]:
    out = sym_outputs()
    return {
        "sdf": out["sdf"][0],
        "conf": out["conf"][0],
        "logits": out["logits"][0],
        "target_sdf": torch.ones(2, 4, 4),
        "valid": torch.ones(4, 4, dtype=torch.bool),
    }


@pytest.mark.parametrize("name", ["sdf", "conf", "logits", "target_sdf", "valid"])
def test_cost_matrix_checks_each_argument(name: str) -> None:
    matcher = SymmetryMatcher(num_points=None)
    args = _cost_args()
    value = args[name]
    for bad in (value.tolist(), None, value.numpy(), value.to(torch.complex128)):
        with pytest.raises(ArgumentTypeError, match=f"`{name}`"):
            matcher.cost_matrix(**{**args, name: bad})
    for bad in (value[..., :-1], value[None]):
        with pytest.raises(ShapeError, match=f"`{name}`"):
            matcher.cost_matrix(**{**args, name: bad})


def test_cost_matrix_of_valid_input() -> None:
    matcher = SymmetryMatcher(num_points=None)
    args = _cost_args()
    cost = matcher.cost_matrix(**args)
    s, c, g = args["sdf"].reshape(2, -1), args["conf"].reshape(2, -1), args["target_sdf"]
    want = (c * (s - g.reshape(2, -1)[0]).abs()).mean(1) - 0.2 * torch.log(c).mean(1)
    torch.testing.assert_close(cost[:, 0], want)
    empty = matcher.cost_matrix(**{**args, "target_sdf": torch.ones(0, 4, 4)})
    assert empty.shape == (2, 0)
    for bad in (0.0, -1.0, math.nan):
        conf = args["conf"].clone()
        conf[0, 1, 1] = bad
        with pytest.raises(InvalidArgumentError, match="`conf` must be positive"):
            matcher.cost_matrix(**{**args, "conf": conf})
