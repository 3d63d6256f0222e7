from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from symplane.cli import main

cv2 = pytest.importorskip("cv2")


@pytest.fixture(scope="module")
def synthetic_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    synth = pytest.importorskip("symplane.synthetic")
    pytest.importorskip("trimesh")
    scene = synth.make_scene("hall", seed=0)
    root = tmp_path_factory.mktemp("scene") / "hall"
    synth.save_scene(root, scene, synth.render_views(scene, 6, size=(240, 320), seed=0))
    return root


def test_annotate_synthetic_folder_writes_json_and_viz(
    synthetic_folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "planes.json"
    viz = tmp_path / "viz"
    code = main(
        ["annotate", str(synthetic_folder), "--out", str(out), "--viz", str(viz), "--serial"]
    )
    assert code == 0
    doc = json.loads(out.read_text())
    assert doc["format"] == "symplane-annotation"
    assert doc["version"] == 1
    assert len(doc["planes"]) >= 1
    for p in doc["planes"]:
        assert len(p["normal"]) == 3
        assert isinstance(p["offset"], float)
        assert p["support"] > 0
    gt = json.loads((synthetic_folder / "scene.json").read_text())["planes_world"]
    n0 = np.array(doc["planes"][0]["normal"])
    assert max(abs(float(n0 @ np.array(g[:3]))) for g in gt) > np.cos(np.radians(1.0))
    assert len(list(viz.glob("*.png"))) == 6
    if pytest.importorskip("trimesh"):
        assert (viz / "scene.glb").stat().st_size > 0
        assert (viz / "scene.ply").stat().st_size > 0
    err = capsys.readouterr().err
    assert "plane 0" in err


def test_console_script_runs(synthetic_folder: Path, tmp_path: Path) -> None:
    exe = Path(sys.executable).with_name("symplane")
    if not exe.exists():
        pytest.skip("the symplane console script is not installed in this environment")
    res = subprocess.run(
        [
            str(exe),
            "annotate",
            str(synthetic_folder),
            "--out",
            str(tmp_path / "p.json"),
            "--quiet",
            "--workers",
            "2",
            "--neighbors",
            "2",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert res.returncode == 0, res.stderr
    assert json.loads((tmp_path / "p.json").read_text())["planes"]


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    code = main(argv)
    return code, capsys.readouterr().err


def test_empty_folder_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "empty").mkdir()
    code, err = _run(
        ["annotate", str(tmp_path / "empty"), "--out", str(tmp_path / "p.json")], capsys
    )
    assert code == 2
    assert "holds no image files" in err
    assert "Traceback" not in err
    assert not (tmp_path / "p.json").exists()


def test_missing_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, err = _run(
        ["annotate", str(tmp_path / "nope"), "--out", str(tmp_path / "p.json")], capsys
    )
    assert code == 2
    assert "is not a directory" in err


def test_unreadable_image_is_a_clear_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("pycolmap")
    folder = tmp_path / "imgs"
    folder.mkdir()
    cv2.imwrite(str(folder / "a.png"), np.zeros((32, 32, 3), np.uint8))
    (folder / "b.jpg").write_bytes(b"this is not a jpeg")
    code, err = _run(["annotate", str(folder), "--out", str(tmp_path / "p.json")], capsys)
    assert code == 2
    assert "cannot decode" in err
    assert "b.jpg" in err
    assert "Traceback" not in err


def test_too_few_registered_images(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("pycolmap")
    folder = tmp_path / "imgs"
    folder.mkdir()
    rng = np.random.default_rng(0)
    for i in range(2):  # two unrelated noise images: nothing to reconstruct
        cv2.imwrite(str(folder / f"{i}.png"), (rng.random((96, 128, 3)) * 255).astype(np.uint8))
    code, err = _run(
        ["annotate", str(folder), "--out", str(tmp_path / "p.json"), "--quiet"], capsys
    )
    assert code == 1
    assert "registered" in err
    assert "Traceback" not in err


def test_bad_reconstruction_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("pycolmap")
    folder = tmp_path / "imgs"
    folder.mkdir()
    cv2.imwrite(str(folder / "a.png"), np.zeros((32, 32, 3), np.uint8))
    code, err = _run(
        [
            "annotate",
            str(folder),
            "--reconstruction",
            str(tmp_path),
            "--out",
            str(tmp_path / "p.json"),
        ],
        capsys,
    )
    assert code == 2
    assert "holds no COLMAP reconstruction" in err


def test_interrupted_write_leaves_previous_output(
    synthetic_folder: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: Any
) -> None:
    out = tmp_path / "planes.json"
    out.write_text('{"previous": true}')
    import symplane.annotate.export as export

    real_dump = json.dump

    def exploding_dump(obj: Any, fh: Any, **kw: Any) -> None:
        fh.write('{"planes": [')  # half a document reaches the temporary file ...
        raise KeyboardInterrupt  # ... then the run is interrupted

    monkeypatch.setattr(export.json, "dump", exploding_dump)
    code = main(
        [
            "annotate",
            str(synthetic_folder),
            "--out",
            str(out),
            "--serial",
            "--quiet",
            "--neighbors",
            "1",
        ]
    )
    assert code == 130
    assert json.loads(out.read_text()) == {"previous": True}
    assert [p.name for p in tmp_path.iterdir()] == ["planes.json"]
    monkeypatch.setattr(export.json, "dump", real_dump)


def test_load_scene_images_synthetic_folder(synthetic_folder: Path) -> None:
    from symplane.annotate import load_scene_images, load_synthetic

    said: list[str] = []
    s = load_scene_images(synthetic_folder, reconstruction="ignored", log=said.append)
    assert said == [f"reading synthetic scene {synthetic_folder}"]
    ref = load_synthetic(synthetic_folder)
    assert s.source == "synthetic"
    assert s.names == ref.names
    np.testing.assert_array_equal(s.points, ref.points)
    assert load_scene_images(str(synthetic_folder)).names == ref.names  # log is optional


def test_load_scene_images_photo_folder_errors(tmp_path: Path) -> None:
    from symplane.annotate import AnnotationInputError, load_scene_images

    with pytest.raises(AnnotationInputError, match="is not a directory"):
        load_scene_images(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(AnnotationInputError, match="holds no image files"):
        load_scene_images(tmp_path / "empty", log=print)
    pytest.importorskip("pycolmap")
    photos = tmp_path / "photos"
    photos.mkdir()
    cv2.imwrite(str(photos / "a.png"), np.zeros((32, 32, 3), np.uint8))
    said: list[str] = []
    with pytest.raises(AnnotationInputError, match="holds no COLMAP reconstruction"):
        load_scene_images(photos, reconstruction=tmp_path / "empty", log=said.append)
    assert said == [f"reading COLMAP model {tmp_path / 'empty'}"]


@pytest.mark.realdata
def test_cli_on_berlin(berlin_photos: Path, tmp_path: Path) -> None:
    folder = berlin_photos
    out = tmp_path / "planes.json"
    code = main(["annotate", str(folder), "--out", str(out), "--quiet", "--serial"])
    assert code == 0
    doc = json.loads(out.read_text())
    assert doc["planes"]
    assert doc["planes"][0]["n_pairs"] >= 6
    shutil.rmtree(folder)


def test_annotate_batch_help_lists_its_options(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["annotate-batch", "--help"])
    assert exc.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    for flag in (
        "--out OUTDIR",
        "--viz",
        "--resume",
        "--engine {processes,dask}",
        "--dask-address",
    ):
        assert flag in text
    assert "--workers N scenes at a time (>= 1," in text
