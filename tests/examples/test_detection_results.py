"""The training study's report and the docs generator, on a study of exact "heads".

No training: a stand-in head returns each image's exact target maps (or its exact planes, for
Direct), and the study's own scoring (``score_head``), report tables and
``docs/make_detection_results.py`` run on the result. The tables must hold what the issue asks
for, render as valid reST and fit the documentation's text column.
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from typing import Any

import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("trimesh")

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "train_detector.py"
GENERATOR = ROOT / "docs" / "make_detection_results.py"

pytestmark = pytest.mark.skipif(
    not (EXAMPLE.is_file() and GENERATOR.is_file()),
    reason="examples/ or docs/ is absent (tests run outside the source tree)",
)


def _load(path: Path, name: str) -> Any:
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up by name
    spec.loader.exec_module(module)
    return module


class ExactHead:
    """Returns the exact outputs of the image whose token marker it is given."""

    def __init__(self, entries: list[dict[str, Any]], direct: bool) -> None:
        self.entries, self.direct = entries, direct

    def __call__(self, marker: int, image_size: tuple[int, int]) -> dict[str, Any]:
        c = self.entries[marker]
        if self.direct:
            p = c["direct_planes"]
            n = int(p.normal.shape[0])
            return {"normal": p.normal[None], "offset": p.offset[None], "logits": torch.ones(1, n)}
        sdf = c["sdf"]["camera"].double()[None]
        return {
            "sdf": sdf,
            "conf": torch.full_like(sdf, 3.0),
            "logits": torch.ones(sdf.shape[:2], dtype=torch.float64),
        }


@pytest.fixture(scope="module")
def study() -> Any:
    return _load(EXAMPLE, "train_detector_report_test")


@pytest.fixture(scope="module")
def doc(study: Any) -> dict[str, Any]:
    cfg = study.Config(56, 1, 1, 1, 2, 1, 1, 1, 1, 16, 1, 8, 2, 0)
    data = study.render(["facade", "tower"], range(1000, 1001), cfg, 500)
    entries = []
    for i, s in enumerate(data):
        entries.append(study.targets(i, s["points"].double() * 0.8, s, cfg.down_ratio))
    caches = {"val": entries, "test": entries}
    results = []
    for variant in ("symmetryhead", "direct"):
        for seed in (0, 1):
            head = ExactHead(entries, variant == "direct")
            r = {"seed": seed, "variant": variant, **study.score_head(variant, head, caches, cfg)}
            r["curve"] = {"step": [100, 200, 300], "geo": [3.0, 2.0, 1.0], "dense": [0.3, 0.2, 0.1]}
            r["seconds_per_step"] = 0.5
            results.append(r)
    backbone = {"seed": 0, "alignment": {}, "exact_fits": study.exact_fits(entries)}
    backbone["alignment"] = dict.fromkeys(("scale", "rotation_deg", "point_error"), 1.0)
    backbone["alignment"].update(variance_ratio=0.5, scale_std=0.0)
    return {
        "config": json.loads(json.dumps(cfg.__dict__)),
        "seeds": [0, 1],
        "elapsed_s": 60.0,
        "loadavg": "1.00 1.00 1.00",
        "n_test_images": len(entries),
        "n_test_scenes": 4,
        "sign_statistics": {"pairs_opposite": 0.5, "near_camera": 0.0},
        "backbones": [backbone],
        "results": results,
    }


def test_every_result_has_the_issue_keys(doc: dict[str, Any]) -> None:
    for r in doc["results"]:
        t = r["test"]
        assert set(t["precision"]) == set(t["recall"]) == {"5", "15"}
        for key in ("planes_per_image", "gt_per_image", "visible_gt_per_image"):
            assert key in t
        # exact heads: every visible plane found, nothing else
        assert t["precision"] == {"5": 1.0, "15": 1.0}
        assert t["recall"] == {"5": 1.0, "15": 1.0}
        assert t["planes_per_image"] == t["visible_gt_per_image"] <= t["gt_per_image"]
        assert t["geo"] < 1e-6
        assert {"test+dedup", "test_by_view", "val"} <= set(r)
        assert {"facade-like", "tower-like"} <= set(r["test_by_view"])
        # results.json holds it, less the per-image records run_study keeps in memory (the
        # --leave-one-out pooling reads them; they are not written)
        json.dumps({k: v for k, v in r.items() if k not in ("test_records", "val_records")})


def test_report_and_docs_tables(study: Any, doc: dict[str, Any]) -> None:
    text = study.report(doc)
    for title in ("Precision and recall", "Planes per image", "by view type", "Learning curves",
                  "Exact target maps"):  # fmt: skip
        assert title in text
    gen = _load(GENERATOR, "make_detection_results_test")
    rst = gen.render(doc)
    docutils = pytest.importorskip("docutils.core")
    tree = docutils.publish_doctree(
        rst, settings_overrides={"report_level": 5, "halt_level": 5, "warning_stream": False}
    )
    messages = [m for m in tree.findall() if m.tagname == "system_message"]
    assert not messages, [m.astext() for m in messages]
    assert rst.count(".. list-table::") == len(study.tables(doc))
    for t in study.tables(doc):
        assert gen.table_width(t.header, t.rows) <= gen.COLUMN_PX, t.title


def test_generator_refuses_a_table_too_wide(study: Any, doc: dict[str, Any]) -> None:
    gen = _load(GENERATOR, "make_detection_results_wide")
    row = ["x", *["0.1553 ± 0.0030"] * 5]
    assert gen.table_width(["Method", *"abcde"], [row]) > gen.COLUMN_PX
    wide = study.Table("too wide", ["Method", *"abcde"], [row])
    real = study.tables
    try:
        study.tables = lambda d: [wide]
        gen._study = lambda: study
        with pytest.raises(SystemExit, match="too wide"):
            gen.render(doc)
    finally:
        study.tables = real
