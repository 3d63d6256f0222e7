"""Bad inputs of the matchers, criteria, plane extractors and the Direct head (issue 12).

Each class of fault gets a typed error from :mod:`symplane.errors` that names the argument:
scalar options, output mappings and their entries, targets, shapes, non-positive confidences
and overflowing values. Valid inputs keep their results (the other test files pin those).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from symplane import Plane  # noqa: E402
from symplane.errors import (  # noqa: E402
    ArgumentTypeError,
    InvalidArgumentError,
    MissingKeyError,
    NonFiniteInputError,
    ShapeError,
)
from symplane.torch import (  # noqa: E402
    DirectCriterion,
    DirectMatcher,
    DirectPlaneHead,
    SymmetryCriterion,
    SymmetryMatcher,
    extract_detections,
    extract_direct_planes,
    extract_planes,
)

pytestmark = pytest.mark.usefixtures("one_torch_thread")

BAD_REALS = [None, "x", 1 + 1j, True, math.nan, math.inf, -1.0]
BAD_COUNTS = [None, "x", 2.5, True, 0, -1, 1e300]


def sym_outputs() -> dict[str, Any]:
    gen = torch.Generator().manual_seed(0)
    return {
        "sdf": torch.randn(1, 2, 4, 4, generator=gen),
        "conf": torch.full((1, 2, 4, 4), 1.5),
        "logits": torch.zeros(1, 2),
    }


def sym_targets() -> list[dict[str, Any]]:
    return [{"sdf": torch.ones(1, 4, 4), "valid": torch.ones(4, 4, dtype=torch.bool)}]


def direct_outputs() -> dict[str, Any]:
    return {
        "normal": torch.eye(3)[None, :2].clone(),
        "point": torch.zeros(1, 2, 3),
        "offset": torch.zeros(1, 2),
        "logits": torch.zeros(1, 2),
    }


def direct_targets() -> list[Any]:
    return [Plane(torch.tensor([[-1.0, 0.0, 0.0]]), torch.tensor([0.5]))]


HEAD_CFG = {
    "dim_in": 8,
    "num_queries": 3,
    "embed_dim": 8,
    "decoder_layers": 1,
    "num_heads": 2,
    "ffn_dim": 16,
    "mlp_hidden": 8,
}


def head() -> Any:
    torch.manual_seed(0)
    return DirectPlaneHead(**HEAD_CFG).eval()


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
    ("kw", "name"),
    [
        ({"min_pixels": -1}, "min_pixels"),
        ({"min_pixels": None}, "min_pixels"),
        ({"logit_threshold": "x"}, "logit_threshold"),
        ({"conf_threshold": 1 + 1j}, "conf_threshold"),
        ({"weighting": None}, "weighting"),
    ],
)
@pytest.mark.parametrize("func", [extract_planes, extract_detections])
def test_bad_extraction_options_are_refused(func: Any, kw: dict[str, Any], name: str) -> None:
    with pytest.raises(InvalidArgumentError, match=f"`{name}`"):
        func(sym_outputs(), torch.zeros(1, 4, 4, 3), **kw)


def test_infinite_thresholds_are_meaningful() -> None:
    assert extract_planes(sym_outputs(), torch.randn(1, 4, 4, 3), logit_threshold=math.inf)[
        0
    ].shape == (0,)
    assert extract_direct_planes(direct_outputs(), logit_threshold=-math.inf)[0].shape == (2,)
    with pytest.raises(InvalidArgumentError, match="`logit_threshold`"):
        extract_direct_planes(direct_outputs(), logit_threshold=math.nan)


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


# ------------------------------------------------------------------------------- overflows
@pytest.mark.parametrize("func", [extract_planes, extract_detections])
@pytest.mark.parametrize("what", ["sdf", "point_map"])
def test_an_overflowing_plane_fit_names_the_function(func: Any, what: str) -> None:
    gen = torch.Generator().manual_seed(4)
    pm = torch.randn(1, 6, 6, 3, dtype=torch.float64, generator=gen)
    out = {
        "sdf": torch.randn(1, 1, 6, 6, dtype=torch.float64, generator=gen),
        "conf": torch.full((1, 1, 6, 6), 3.0),
        "logits": torch.ones(1, 1),
    }
    if what == "sdf":
        out["sdf"] = out["sdf"] * 1e300
    else:
        pm = pm * 1e300
    with pytest.raises(NonFiniteInputError, match=f"^{func.__name__}: .*too large"):
        func(out, pm)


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
