"""extract_planes: exact recovery from exact signed-distance maps, thresholds, degeneracy."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

torch = pytest.importorskip("torch")

from symplane import Plane, sdf_map  # noqa: E402
from symplane.errors import InvalidArgumentError, NonFiniteInputError, ShapeError  # noqa: E402
from symplane.metrics import evaluate  # noqa: E402
from symplane.torch import extract_detections, extract_direct_planes, extract_planes  # noqa: E402


def scene(b: int, m: int, h: int = 12, w: int = 10, seed: int = 0) -> tuple[Any, Any, Any]:
    g = torch.Generator().manual_seed(seed)
    pm = torch.randn(b, h, w, 3, generator=g, dtype=torch.float64)
    pm[..., 2] += 4.0
    normal = torch.randn(b, m, 3, generator=g, dtype=torch.float64)
    planes = Plane(normal, torch.randn(b, m, generator=g, dtype=torch.float64))
    sdf = sdf_map(pm[:, None], planes)  # [B, M, H, W]
    return pm, planes, sdf


def outputs(sdf: Any, logits: Any, conf: Any | None = None) -> dict[str, Any]:
    return {
        "sdf": sdf,
        "conf": torch.full_like(sdf, 3.0) if conf is None else conf,
        "logits": torch.as_tensor(logits, dtype=sdf.dtype),
    }


def test_exact_maps_give_exact_planes() -> None:
    pm, planes, sdf = scene(3, 4)
    found = extract_planes(outputs(sdf, torch.ones(3, 4)), pm)
    assert [p.shape for p in found] == [(4,)] * 3
    for b in range(3):
        # the SDF fixes the sign: the planes match as oriented planes, not only up to sign
        torch.testing.assert_close(found[b].normal, planes.normal[b])
        torch.testing.assert_close(found[b].offset, planes.offset[b])


def test_logit_threshold_and_empty_images() -> None:
    pm, planes, sdf = scene(3, 3)
    logits = torch.tensor([[2.0, -1.0, 0.5], [-3.0, -3.0, -3.0], [0.1, 0.2, 0.3]])
    dets = extract_detections(outputs(sdf, logits), pm, logit_threshold=0.4)
    assert dets[0].query_index.tolist() == [0, 2]
    assert bool(dets[0].planes.isclose(planes[0][torch.tensor([0, 2])]).all())
    torch.testing.assert_close(dets[0].scores, torch.sigmoid(logits[0, [0, 2]]).double())
    assert dets[1].planes.shape == (0,)
    assert dets[1].scores.shape == (0,)
    assert dets[2].planes.shape == (0,)


def test_confidence_and_validity_select_pixels() -> None:
    pm, planes, sdf = scene(1, 2, 16, 16)
    g = torch.Generator().manual_seed(5)
    corrupt = torch.rand(1, 2, 16, 16, generator=g) < 0.3
    noisy = torch.where(
        corrupt, sdf + 5 * torch.randn(sdf.shape, generator=g, dtype=sdf.dtype), sdf
    )
    conf = torch.where(corrupt, 1.0, 3.0).double()
    # without the confidence threshold the corrupted pixels spoil the fit
    loose = extract_planes(outputs(noisy, torch.ones(1, 2), conf), pm, conf_threshold=1.0)[0]
    assert not bool(loose.isclose(planes[0]).all())
    tight = extract_planes(outputs(noisy, torch.ones(1, 2), conf), pm, conf_threshold=2.0)[0]
    assert bool(tight.isclose(planes[0]).all())
    # invalid pixels (here NaN points and wrong SDF) are ignored through `valid`
    bad = pm.clone()
    bad[0, :4] = float("nan")
    wrong = sdf.clone()
    wrong[..., 4:8, :] += 3.0
    valid = torch.ones(1, 16, 16, dtype=torch.bool)
    valid[0, 4:8] = False
    got = extract_planes(outputs(wrong, torch.ones(1, 2)), bad, valid=valid)[0]
    assert bool(got.isclose(planes[0]).all())


def test_degenerate_queries_are_dropped() -> None:
    pm, planes, sdf = scene(1, 3, 8, 8)
    conf = torch.full_like(sdf, 2.0)
    conf[0, 1] = 1.0
    conf[0, 1, 3, :] = 2.0  # query 1: only one image row is confident ...
    line = pm.clone()
    line[0, 3] = torch.linspace(0, 1, 8, dtype=pm.dtype)[:, None] * torch.tensor(
        [1.0, 2.0, 3.0], dtype=pm.dtype
    )  # ... and that row's points are collinear
    sdf = sdf_map(line[:, None], planes)
    conf[0, 2] = 1.0  # query 2: no confident pixel at all
    dets = extract_detections(
        outputs(sdf, torch.ones(1, 3), conf), line, conf_threshold=1.5, min_pixels=3
    )
    assert dets[0].query_index.tolist() == [0]
    assert dets[0].num_pixels.tolist() == [64]
    assert bool(dets[0].planes.isclose(planes[0][:1]).all())


def test_extraction_is_differentiable() -> None:
    pm, _, sdf = scene(1, 2)
    s = (sdf + 0.01 * torch.randn_like(sdf)).requires_grad_()
    found = extract_planes(outputs(s, torch.ones(1, 2)), pm)[0]
    (found.normal.sum() + found.offset.sum()).backward()
    assert s.grad is not None
    assert bool(torch.isfinite(s.grad).all())
    assert bool(s.grad.abs().sum() > 0)


def test_float32_outputs() -> None:
    pm, planes, sdf = scene(1, 2)
    found = extract_planes(outputs(sdf.float(), torch.ones(1, 2)), pm.float())[0]
    assert found.normal.dtype == torch.float32
    assert bool(
        found.isclose(planes[0].to(dtype=torch.float32), angle_tol_deg=0.05, offset_tol=1e-4).all()
    )


def test_bad_inputs_raise_typed_errors() -> None:
    pm, _, sdf = scene(2, 2)
    out = outputs(sdf, torch.ones(2, 2))
    with pytest.raises(ShapeError, match="point_map"):
        extract_planes(out, pm[:1])
    with pytest.raises(ShapeError, match="logits"):
        extract_planes({**out, "logits": torch.ones(2, 3)}, pm)
    with pytest.raises(ShapeError, match="conf"):
        extract_planes({**out, "conf": torch.ones(2, 2, 3, 3)}, pm)
    with pytest.raises(ShapeError, match="valid"):
        extract_planes(out, pm, valid=torch.ones(2, 3, 3, dtype=torch.bool))
    with pytest.raises(KeyError, match="logits"):
        extract_planes({"sdf": sdf, "conf": sdf}, pm)


def test_extract_direct_planes() -> None:
    n = torch.tensor([[[0.0, 0.0, 2.0], [1.0, 0.0, 0.0]]])
    n = n / n.norm(dim=-1, keepdim=True)
    out = {"normal": n, "offset": torch.tensor([[1.0, 2.0]]), "logits": torch.tensor([[1.0, -1.0]])}
    (planes,) = extract_direct_planes(out)
    assert planes.shape == (1,)
    assert bool(planes.isclose(Plane(torch.tensor([0.0, 0.0, 1.0]), torch.tensor(1.0))).all())
    assert extract_direct_planes(out, logit_threshold=5.0)[0].shape == (0,)
    assert extract_direct_planes(out, logit_threshold=-3.0)[0].shape == (2,)


def test_no_queries_give_empty_planes() -> None:
    pm = torch.randn(2, 5, 4, 3, dtype=torch.float64)
    sdf = torch.zeros(2, 0, 5, 4, dtype=torch.float64)
    found = extract_planes(outputs(sdf, torch.zeros(2, 0)), pm)
    assert [p.shape for p in found] == [(0,), (0,)]


def _tilted(normal: Any, deg: float) -> Any:
    """``normal`` turned by ``deg`` degrees about an axis orthogonal to it."""
    axis = torch.linalg.cross(normal, torch.tensor([0.3, -0.5, 0.8], dtype=normal.dtype))
    axis = axis / axis.norm()
    t = math.radians(deg)
    return normal * math.cos(t) + torch.linalg.cross(axis, normal) * math.sin(t)


def test_duplicate_suppression_keeps_the_best_of_each_group() -> None:
    g = torch.Generator().manual_seed(3)
    pm = torch.randn(1, 12, 10, 3, generator=g, dtype=torch.float64)
    a = torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64)
    b = torch.tensor([0.0, 0.6, 0.8], dtype=torch.float64)
    # a, a turned 3° (flipped sign, same plane), b; and a at another offset
    normals = torch.stack([a, -_tilted(a, 3.0), b, a])
    offsets = torch.tensor([0.2, -0.21, 0.0, 0.9], dtype=torch.float64)
    planes = Plane(normals, offsets)
    sdf = sdf_map(pm[:, None], planes[None])
    out = outputs(sdf, torch.tensor([[1.0, 2.0, 1.0, 0.5]]))
    assert extract_planes(out, pm)[0].shape == (4,)
    det = extract_detections(out, pm, duplicate_tol=(5.0, 0.02))[0]
    assert det.query_index.tolist() == [1, 2, 3]  # the higher-scoring of the pair, query order
    assert bool(det.planes.isclose(planes[torch.tensor([1, 2, 3])]).all())
    # within 2°, or offsets within 0.005: nothing is a duplicate
    assert extract_planes(out, pm, duplicate_tol=(2.0, 0.02))[0].shape == (4,)
    assert extract_planes(out, pm, duplicate_tol=(5.0, 0.005))[0].shape == (4,)
    # normals only: the two offsets of a merge too
    kept = extract_detections(out, pm, duplicate_tol=(5.0, math.inf))[0].query_index
    assert kept.tolist() == [1, 2]
    # the Direct extraction offers the same suppression, ranked by logit
    direct = {"normal": normals[None], "offset": offsets[None], "logits": out["logits"]}
    (found,) = extract_direct_planes(direct, duplicate_tol=(5.0, 0.02))
    assert bool(found.isclose(planes[torch.tensor([1, 2, 3])]).all())
    for bad in ((5.0,), (0.0, 0.1), (90.0, 0.1), (5.0, 0.0), (5.0, math.nan), "ab"):
        with pytest.raises(InvalidArgumentError, match="duplicate_tol"):
            extract_planes(out, pm, duplicate_tol=bad)  # type: ignore[arg-type]
        with pytest.raises(InvalidArgumentError, match="duplicate_tol"):
            extract_direct_planes(direct, duplicate_tol=bad)  # type: ignore[arg-type]


def _components(eq: np.ndarray, angle_deg: float, offset: float) -> int:
    """Connected components of the "within tolerance" graph, by brute force."""
    n = len(eq)
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    for i in range(n):
        for j in range(i + 1, n):
            dot = float(eq[i, :3] @ eq[j, :3])
            sign = -1.0 if dot < 0 else 1.0
            ang = math.degrees(math.acos(min(1.0, abs(dot))))
            if ang <= angle_deg and abs(eq[i, 3] - sign * eq[j, 3]) <= offset:
                parent[find(i)] = find(j)
    return len({find(i) for i in range(n)})


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 8))
def test_duplicate_suppression_property(seed: int, m: int) -> None:
    rng = np.random.default_rng(seed)
    base = rng.normal(size=(2, 3))
    normals = base[rng.integers(0, 2, m)] + rng.normal(scale=0.05, size=(m, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    signs = rng.choice([-1.0, 1.0], m)
    eq = np.column_stack([normals, rng.normal(scale=0.02, size=m)]) * signs[:, None]
    direct = {
        "normal": torch.from_numpy(eq[None, :, :3]),
        "offset": torch.from_numpy(eq[None, :, 3]),
        "logits": torch.from_numpy(rng.normal(size=(1, m))) + 10.0,
    }
    tol = (4.0, 0.02)
    (kept,) = extract_direct_planes(direct, duplicate_tol=tol)
    assert kept.shape == (_components(eq, *tol),)
    # no two survivors are duplicates, as the metrics count them
    rec = evaluate(kept, np.array([[1.0, 0, 0, 0]]), duplicate_tol=tol)
    assert rec.n_duplicates == 0
    # the best-scoring plane always survives
    best = int(direct["logits"][0].argmax())
    assert bool(kept.isclose(Plane(direct["normal"][0, best], direct["offset"][0, best])).any())


def sym_outputs() -> dict[str, Any]:
    gen = torch.Generator().manual_seed(0)
    return {
        "sdf": torch.randn(1, 2, 4, 4, generator=gen),
        "conf": torch.full((1, 2, 4, 4), 1.5),
        "logits": torch.zeros(1, 2),
    }


def direct_outputs() -> dict[str, Any]:
    return {
        "normal": torch.eye(3)[None, :2].clone(),
        "point": torch.zeros(1, 2, 3),
        "offset": torch.zeros(1, 2),
        "logits": torch.zeros(1, 2),
    }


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
