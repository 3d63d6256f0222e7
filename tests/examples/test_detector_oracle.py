"""The oracle of examples/train_detector.py, with nothing trained: exact targets, exact planes.

The study's two pipelines, as the example runs them (its own target, extraction and scoring
code, on rendered views):

- the default: targets ``g = n·x̂ + d`` on the *predicted* point map, for the GT planes moved
  into the predicted frame by the similarity of Eq. 2; planes fitted on the predicted points;
  scored against the moved GT planes;
- the oracle: targets ``g = n·x + d`` on the *ground-truth* points; planes fitted on the GT
  points; scored in the GT frame.

Fed its exact targets as the head's output, each pipeline must give back the GT planes to
1e-6 and a perfect score. The predicted point map here is a similarity of the GT points plus a
smooth distortion (what a backbone's errors look like), so that the crossed combinations, which
the trained "w/ GT targets" ablation resembles, are far from exact.
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("trimesh")

from symplane import Plane  # noqa: E402
from symplane.torch import extract_planes  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "train_detector.py"


@pytest.fixture(scope="module")
def td() -> Any:
    if not EXAMPLE.is_file():
        pytest.skip("examples/ is not in this tree (wheel test)")
    spec = importlib.util.spec_from_file_location("train_detector_example", EXAMPLE)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def _predicted(gt: Any, valid: Any) -> Any:
    """A stand-in for a backbone's point map: a similarity of the GT points, smoothly bent."""
    angle = math.radians(12.0)
    rot = torch.tensor(
        [[math.cos(angle), 0.0, math.sin(angle)], [0.0, 1.0, 0.0],
         [-math.sin(angle), 0.0, math.cos(angle)]],
        dtype=torch.float64,
    )  # fmt: skip
    pred = 0.7 * gt @ rot.T + torch.tensor([0.05, -0.02, 0.1], dtype=torch.float64)
    bend = 0.08 * torch.sin(2.0 * gt[..., :1]) * torch.cos(1.5 * gt[..., 1:2])
    return torch.where(valid[..., None], pred + bend, 0.0)


@pytest.fixture(scope="module")
def entries(td: Any) -> list[dict[str, Any]]:
    cfg = td.Config(56, 1, 1, 1, 2, 1, 1, 1, 1, 16, 1, 8, 2, 0)
    data = td.render(["facade", "hall", "tower", "octagon"], range(1000, 1001), cfg, 500)
    out = []
    for s in data:
        pred = _predicted(s["points"].double(), s["valid"])
        out.append(td.targets([], pred, s, cfg.down_ratio))
    assert sum(int(c["visible"].sum()) for c in out) >= 6  # enough planes to test
    return out


def _exact_outputs(entry: dict[str, Any], key: str) -> dict[str, Any]:
    sdf = entry["sdf"][key].double()[None]
    return {
        "sdf": sdf,
        "conf": torch.full_like(sdf, 3.0),
        "logits": torch.ones(sdf.shape[:2], dtype=torch.float64),
    }


@pytest.mark.parametrize(("key", "oracle"), [("camera", False), ("gt", True)])
def test_exact_targets_give_back_the_gt_planes(td: Any, entries: list, key: str, oracle: bool):
    preds = []
    for c in entries:
        vis = c["visible"]
        truth_eq = (c["gt_eval_planes"] if oracle else c["eval_planes"]).equation[vis]
        pts = c["gt_points_lo" if oracle else "points_lo"].double()
        found = extract_planes(_exact_outputs(c, key), pts[None], valid=c["valid"][None])[0]
        eq = found.as_numpy().equation
        assert eq.shape == truth_eq.shape
        # oriented planes (the SDF fixes the sign), to 1e-6 in the normal and the offset
        np.testing.assert_allclose(eq, truth_eq, rtol=0, atol=1e-6)
        # the example's own extraction and scoring path agrees
        preds.append(td.planes_of("symmetryhead", _exact_outputs(c, key), c, 0.0, 1.0, oracle))
        np.testing.assert_allclose(preds[-1], truth_eq, rtol=0, atol=1e-6)
    s = td.score(preds, entries, oracle)
    assert s["geo"] < 1e-6
    assert s["f1"] == s["f5"] == s["f15"] == 1.0
    assert s["dense"] < 1e-6
    assert s["precision"] == {"5": 1.0, "15": 1.0}
    assert s["recall"] == {"5": 1.0, "15": 1.0}
    assert s["planes_per_image"] == s["visible_gt_per_image"]
    assert s["duplicates_per_image"] == 0.0


def test_scoring_in_the_predicted_frame_is_scoring_in_the_gt_frame(td: Any, entries: list):
    # inexact planes (the GT planes turned by 3°, shifted by 0.02) score the same Geo, F and
    # E_dense in the GT frame as they do once moved into the predicted frame by the image's
    # similarity: the protocol's frames agree (angles and ρ-normalised distances are invariant)
    rng = np.random.default_rng(0)
    in_gt, in_pred = [], []
    for c in entries:
        gt = c["gt_eval_planes"]
        axis = rng.normal(size=(len(gt.normal), 3))
        turned = gt.normal + math.radians(3.0) * np.cross(axis / np.linalg.norm(axis), gt.normal)
        plane = Plane(turned, gt.offset + 0.02)
        scale, rot, trans = c["similarity"]
        in_gt.append(plane.equation)
        in_pred.append(plane.transform(rot, trans, scale).equation)
    a, b = td.score(in_gt, entries, True), td.score(in_pred, entries, False)
    for key in ("geo", "exactness", "completeness", "f1", "f5", "f15", "dense"):
        assert a[key] == pytest.approx(b[key], rel=1e-9, abs=1e-9), key
    assert a["geo"] > 1.0


def test_crossed_targets_and_points_are_far_from_exact(td: Any, entries: list):
    # what the "w/ GT targets" oracle does with a head that predicts distances consistent with
    # the backbone's geometry: maps that are exact on one point map, fitted on the other one
    fits = td.exact_fits(entries)
    exact = [k for k in fits if k.endswith(("predicted points, fitted on predicted points",
                                            "GT points, fitted on GT points"))]  # fmt: skip
    assert len(exact) == 2
    for name, s in fits.items():
        if name in exact:
            assert s["geo"] < 1e-6
            assert s["dense"] < 1e-6
        else:
            assert s["geo"] > 1.0
