"""Deterministic annotation: the same inputs and seed give the same planes.json, byte for byte
except its timings, whatever the executor (serial, process pool of 1 or 2 workers, Dask) and
however often the process matched before."""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from symplane.cli import main

cv2 = pytest.importorskip("cv2")
pytest.importorskip("trimesh")

KINDS = ("facade", "hall", "tower")
# Tiny scenes that still have planes (facade 1, hall 1, tower 2 at this size).
N_VIEWS, SIZE = 4, (180, 240)


@pytest.fixture(scope="module")
def scene_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from symplane.synthetic import make_scene, render_views, save_scene

    root = tmp_path_factory.mktemp("scenes")
    for kind in KINDS:
        sc = make_scene(kind, seed=0)
        save_scene(root / kind, sc, render_views(sc, N_VIEWS, size=SIZE, seed=0))
    return root


def _without_timings(doc: dict[str, Any]) -> bytes:
    doc = dict(doc)
    doc.pop("timings", None)
    return json.dumps(doc, indent=1, allow_nan=False).encode()


def _file_bytes(path: Path) -> bytes:
    """The file as written, with its ``timings`` field removed (the only part that varies)."""
    return _without_timings(json.loads(path.read_bytes()))


def _flann_matcher() -> Any:
    from symplane.annotate import SiftMatcher

    # FLANN's randomised kd-trees were the source of run-to-run differences; these small
    # images have a few hundred keypoints, so force the approximate search on them.
    return SiftMatcher(flann_above=40)


@pytest.fixture(scope="module")
def dask_executor() -> Iterator[Any]:
    distributed = pytest.importorskip("distributed")
    # In-process workers (no process start-up); two threads so that pairs run concurrently.
    cluster = distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=":0"
    )
    client = distributed.Client(cluster)
    yield client.get_executor()
    client.close()
    cluster.close()


def test_flann_matches_do_not_depend_on_earlier_matches() -> None:
    rng = np.random.default_rng(0)
    imgs = [
        cv2.GaussianBlur((rng.random((160, 200, 3)) * 255).astype(np.uint8), (5, 5), 0)
        for _ in range(3)
    ]
    m = _flann_matcher()
    a, b, c = (m.extract(i) for i in imgs)
    assert min(len(a), len(b)) > m.flann_above
    first = m.match_features(a, a)
    for _ in range(3):  # other searches move OpenCV's generator on
        m.match_features(b, c)
        again = m.match_features(a, a)
        np.testing.assert_array_equal(again.uv_a, first.uv_a)
        np.testing.assert_array_equal(again.uv_b, first.uv_b)
        np.testing.assert_array_equal(again.scores, first.scores)


def test_descriptor_similarity_does_not_depend_on_blas_threads() -> None:
    threadpoolctl = pytest.importorskip("threadpoolctl")
    from symplane.annotate import Features, Frame, SceneImages, descriptor_similarity

    rng = np.random.default_rng(1)
    feats = [Features(np.zeros((900, 2)), rng.random((900, 128), np.float32), (9, 9)) for _ in "ab"]
    scene = SceneImages([Frame(k, np.eye(3), np.eye(4), 9, 9) for k in "ab"], np.zeros((0, 3)))
    out = []
    for threads in (1, 2):
        with threadpoolctl.threadpool_limits(threads):
            out.append(descriptor_similarity(scene, feats, feats[::-1]))
    np.testing.assert_array_equal(out[0], out[1])


@pytest.mark.parametrize("kind", KINDS)
def test_annotate_scene_is_the_same_under_every_executor(
    kind: str, scene_root: Path, dask_executor: Any, tmp_path: Path
) -> None:
    from symplane.annotate import annotate_scene, load_synthetic
    from symplane.annotate.export import write_annotation_json

    scene = load_synthetic(scene_root / kind)
    runs = {
        "serial": {"executor": "serial"},
        "process-1": {"executor": "process", "n_workers": 1},
        "process-2": {"executor": "process", "n_workers": 2},
        "dask": {"executor": dask_executor},
    }
    files = {}
    for name, how in runs.items():
        ann = annotate_scene(scene, matcher=_flann_matcher(), seed=3, **how)
        files[name] = _file_bytes(write_annotation_json(tmp_path / f"{name}.json", ann, scene))
    assert json.loads(files["serial"])["planes"], "the scene should have a plane"
    for name, data in files.items():
        assert data == files["serial"], f"{name} differs from serial"


def test_cli_is_the_same_with_and_without_a_pool(scene_root: Path, tmp_path: Path) -> None:
    base = ["annotate", str(scene_root / "tower"), "--quiet", "--seed", "5"]
    outs = []
    for flags in (["--serial"], ["--workers", "1"], ["--workers", "2"]):
        out = tmp_path / f"{len(outs)}.json"
        assert main([*base, "--out", str(out), *flags]) == 0
        outs.append(_file_bytes(out))
    assert outs[0] == outs[1] == outs[2]
    assert len(json.loads(outs[0])["planes"]) == 2


@pytest.mark.realdata
def test_berlin_photos_give_the_same_planes_json_twice(berlin_photos: Path, tmp_path: Path) -> None:
    """Structure from motion and annotation of the real photos, twice: pool, then serial."""
    folder = berlin_photos
    outs = []
    for flags in (["--workers", "2"], ["--serial"]):
        out = tmp_path / f"{len(outs)}.json"
        assert main(["annotate", str(folder), "--out", str(out), "--quiet", *flags]) == 0
        outs.append(_file_bytes(out))
    # The images section holds the SfM cameras: the reconstruction is the same too.
    assert outs[0] == outs[1]
    assert json.loads(outs[0])["planes"]
    shutil.rmtree(folder)
