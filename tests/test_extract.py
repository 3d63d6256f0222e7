"""extract_planes: exact recovery from exact signed-distance maps, thresholds, degeneracy."""

from __future__ import annotations

from typing import Any

import pytest

torch = pytest.importorskip("torch")

from symplane import Plane, sdf_map  # noqa: E402
from symplane.errors import ShapeError  # noqa: E402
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
