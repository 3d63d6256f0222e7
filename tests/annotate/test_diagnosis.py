"""A run that finds nothing says why; ``annotate-batch`` shows the stage of its running scenes."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from symplane import Plane
from symplane.annotate import (
    Frame,
    ImagePair,
    PairCandidate,
    SceneImages,
    SiftMatcher,
    annotate_many,
    annotate_scene,
    read_index,
)
from symplane.annotate import batch as batch_mod
from symplane.annotate._diagnosis import diagnose
from symplane.annotate.export import read_annotation_json, write_annotation_json
from symplane.camera import intrinsics_matrix
from symplane.cli import main

cv2 = pytest.importorskip("cv2")

RADII = {"angle_eps_deg": 2.0, "offset_eps": 0.02, "scale": 10.0, "min_support": 24.0}


def _cand(status: str, **counts: int) -> PairCandidate:
    return PairCandidate(ImagePair(0, 1), ("a", "b"), None, status, **counts)


def _diag(cands: list[PairCandidate], **kw: Any) -> Any:
    base = {"min_inliers": 12, "min_inlier_ratio": 0.15, "min_pairs": 2, **RADII}
    base.update({"dense": False, "coverage": None, "matcher": SiftMatcher(), **kw})
    return diagnose(cands, **base)


def test_too_few_lifted_matches_with_sparse_points_suggests_stereo() -> None:
    cands = [_cand("too few lifted matches (3 < 12)", n_matches=140, n_lifted=3)] * 14
    cands += [_cand("too few matches (5 < 12)", n_matches=5, n_candidates=40)] * 2
    d = _diag(cands)
    assert d.stage == "lifting"
    assert d.message == (
        "14 of 16 pairs had fewer than 12 lifted matches (median 3 of 140 matches lifted); "
        "try `--depth stereo`"
    )
    assert (d.option, d.keyword) == ("--depth stereo", "depth='stereo'")
    assert d.counts == {"lifting": 14, "matching": 2}
    dense = _diag(cands, dense=True, coverage=0.23)
    assert "the depth maps cover a median 23%" in dense.reason
    assert dense.option == "--depth DIR"


def test_each_stage_has_its_reason_and_hint() -> None:
    m = _diag([_cand("too few matches (5 < 12)", n_matches=5, n_candidates=30)] * 3)
    assert m.stage == "matching"
    assert "3 of 3 pairs had fewer than 12 matches" in m.reason
    assert m.option == "--features 8000"  # twice SiftMatcher's 4000
    f = _diag([_cand("inlier ratio 0.05 < 0.15", n_lifted=200, n_inliers=10)] * 4)
    assert f.stage == "fitting"
    assert "inlier ratio 0.05 < 0.15" in f.reason
    assert f.option == "--neighbors 20"
    none = _diag([])
    assert none.stage == "pairs"
    assert none.option == "--neighbors 1"


def test_pairs_that_disagree_name_the_largest_agreeing_group() -> None:
    planes = [Plane([1.0, 0, 0], 0.0), Plane([0.0, 1, 0], 0.0), Plane([0.0, 0, 1], 0.0)]
    cands = [
        PairCandidate(ImagePair(i, i), ("a", "a"), p, "accepted", n_inliers=40)
        for i, p in enumerate(planes)
    ]
    d = _diag(cands)
    assert d.stage == "clustering"
    assert "3 of 3 pairs proposed a plane, but at most 1 of them agree" in d.reason
    assert d.option == "--min-pairs 1"
    twins = [*cands[:1], cands[0]]
    low = _diag(twins, min_support=1000.0)
    assert "80 RANSAC inliers are fewer than the 1000" in low.reason
    assert low.keyword == "min_support=80"


def _random_scene() -> SceneImages:
    rng = np.random.default_rng(3)
    frames = []
    for i in range(3):
        img = cv2.GaussianBlur((rng.random((120, 160, 3)) * 255).astype(np.uint8), (3, 3), 0)
        pose = np.eye(4)
        pose[:3, 3] = rng.normal(size=3)
        k = intrinsics_matrix(150, 150, 79.5, 59.5)
        depth = rng.uniform(5, 10, size=(120, 160))
        frames.append(Frame(f"r{i}", k, pose, 160, 120, image=img, depth=depth))
    return SceneImages(frames, np.zeros((0, 3)))


def test_a_run_without_planes_records_why(tmp_path: Path) -> None:
    ann = annotate_scene(_random_scene(), executor="serial", n_neighbors=2)
    assert ann.annotations == []
    assert ann.diagnosis is not None
    assert ann.diagnosis.stage in ("matching", "lifting", "fitting", "clustering")
    doc = read_annotation_json(write_annotation_json(tmp_path / "p.json", ann))
    assert doc["diagnosis"]["message"] == ann.diagnosis.message
    assert doc["depth"]["source"] == "given"
    assert annotate_scene(_random_scene(), executor="serial", n_neighbors=0).diagnosis is not None


@pytest.fixture(scope="module")
def scenes(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pytest.importorskip("trimesh")
    from symplane.synthetic import make_scene, render_views, save_scene

    root = tmp_path_factory.mktemp("scenes")
    for kind in ("facade", "tower"):
        sc = make_scene(kind, seed=0)
        save_scene(root / kind, sc, render_views(sc, 4, size=(150, 200), seed=0))
    return root


def test_cli_says_why_and_writes_the_depth_maps(
    scenes: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "planes.json"
    code = main(["annotate", str(scenes / "facade"), "--out", str(out), "--quiet",
                 "--serial", "--min-pairs", "999"])  # fmt: skip
    assert code == 0
    err = capsys.readouterr().err
    assert "symplane: no plane found: " in err
    assert "--min-pairs" in err
    doc = json.loads(out.read_text())
    assert doc["planes"] == []
    assert doc["diagnosis"]["message"] in err
    assert doc["depth"]["folder"] == "depth"
    names = [m["name"] for m in doc["depth"]["maps"]]
    for name in names:  # the synthetic scene's own (rendered) maps, one file per image
        assert np.load(tmp_path / "depth" / f"{name}.npy").dtype == np.float32
    assert [im["visibility_source"] for im in doc["images"]] == ["depth"] * len(names)


def test_batch_records_why_and_reports_the_stages(
    scenes: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    seen: list[tuple[str, int, int]] = []
    written: list[str] = []
    original = batch_mod._Reporter.__call__

    def record(self: Any, stage: str, done: int, total: int) -> None:
        seen.append((stage, done, total))
        original(self, stage, done, total)
        if self.path is not None and self.path.is_file():
            written.append(self.path.read_text())

    monkeypatch.setattr(batch_mod._Reporter, "__call__", record)
    out = tmp_path / "out"

    def in_this_process(*_: Any) -> Any:  # a pool would hide the reporter from the test
        return lambda jobs: ((k, batch_mod._annotate_one(j)) for k, j in enumerate(jobs))

    monkeypatch.setattr(batch_mod, "_engine", in_this_process)
    records = annotate_many(scenes, out, workers=1, progress=False, min_pairs=999)
    assert [(r.name, r.status, r.n_planes) for r in records] == [
        ("facade", "ok", 0),
        ("tower", "ok", 0),
    ]
    assert all(r.reason and "--min-pairs" in r.reason for r in records)
    assert [r.reason for r in read_index(out)] == [r.reason for r in records]
    stages = {s for s, _, _ in seen}
    assert {"loading", "features", "pairs", "clustering", "writing"} <= stages  # no stereo
    assert any(json.loads(w)["stage"] == "pairs" for w in written)
    assert not (out / batch_mod._PROGRESS).exists()  # removed with the batch
    assert (out / "facade" / "depth").is_dir()


def test_watcher_shows_the_running_scenes(tmp_path: Path) -> None:
    jobs = [
        batch_mod._SceneJob(
            batch_mod.SceneFolder(name, tmp_path / name, "synthetic"),
            tmp_path / name, False, 0, 1024, 2, {}, tmp_path / f"{k}.json",
        )
        for k, name in enumerate(("a", "b", "c"))
    ]  # fmt: skip
    batch_mod._Reporter(jobs[0].progress_file)("pairs", 3, 9)
    batch_mod._Reporter(jobs[1].progress_file)("depth", 0, 1)
    batch_mod._Reporter(jobs[2].progress_file)("features", 2, 8)

    class Bar:
        def set_postfix_str(self, text: str, refresh: bool = True) -> None:
            self.text = text

    watcher = batch_mod._Watcher(Bar(), jobs, finished={2})
    watcher.stop()
    assert watcher.line() == "a: pairs 3/9; b: depth"


def test_cli_batch_prints_the_scenes_without_planes(
    scenes: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["annotate-batch", str(scenes), "--out", str(tmp_path / "o"), "--quiet",
                 "--workers", "1", "--min-pairs", "999"])  # fmt: skip
    assert code == 0
    err = capsys.readouterr().err
    assert "symplane: no plane found: facade: " in err
    assert "symplane: no plane found: tower: " in err
    assert main(["annotate-batch", str(scenes), "--out", str(tmp_path / "p"),
                 "--depth", "/abs/maps"]) == 2  # fmt: skip
