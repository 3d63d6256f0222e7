"""``symplane export-dataset``: synthetic scenes and annotated photos, checks, atomic output."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from symplane.annotate import (
    Frame,
    PlaneAnnotation,
    SceneAnnotation,
    SceneImages,
    load_synthetic,
    training_samples,
)
from symplane.annotate.export import write_annotation_json
from symplane.cli import main
from symplane.dataset import read_dataset

pytest.importorskip("trimesh")

from symplane.synthetic import make_scene, render_views, save_scene, write_png


@pytest.fixture(scope="module")
def scene_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    world = make_scene("facade", seed=4)
    return save_scene(
        tmp_path_factory.mktemp("s") / "facade-4", world, render_views(world, 3, size=42, seed=1)
    )


def _same(a, b) -> None:
    for name in ("image", "points", "valid", "visible", "K"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    np.testing.assert_array_equal(a.planes.normal, b.planes.normal)
    np.testing.assert_array_equal(a.planes.offset, b.planes.offset)


def test_a_synthetic_scene(scene_dir: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "data"
    assert main(["export-dataset", str(scene_dir), "--out", str(out), "--split", "test"]) == 0
    assert "wrote 3 samples of scene 'facade-4' (test)" in capsys.readouterr().err
    index = read_dataset(out)
    scene = load_synthetic(scene_dir)
    expected = list(training_samples(scene.reference_planes, scene))
    assert [r.name for r in index.samples] == scene.names
    assert index.splits["test"] == ["facade-4"]
    for rec, s in zip(index.samples, expected, strict=True):
        _same(index.load(rec.index), s)
    # the same command again gives the same bytes
    again = tmp_path / "again"
    assert (
        main(["export-dataset", str(scene_dir), "--out", str(again), "--split", "test", "--quiet"])
        == 0
    )
    for f in out.rglob("*"):
        if f.is_file():
            assert f.read_bytes() == (again / f.relative_to(out)).read_bytes()


def test_annotated_photos_with_depth_maps(scene_dir: Path, tmp_path: Path) -> None:
    """A folder of photos, its planes.json (cameras included) and depth/ beside it."""
    scene = load_synthetic(scene_dir)
    photos = tmp_path / "photos"
    photos.mkdir()
    (tmp_path / "ann" / "depth").mkdir(parents=True)
    frames = []
    for f in scene.frames:
        name = f"{f.name}.png"
        write_png(photos / name, f.load_image())
        np.save(tmp_path / "ann" / "depth" / f"{name}.npy", f.depth.astype(np.float32))
        frames.append(Frame(name, f.K, f.cam_from_world, f.width, f.height, path=photos / name))
    planes = scene.reference_planes
    none = np.zeros(0, np.int64)
    ann = SceneAnnotation(
        [PlaneAnnotation(planes[i], 5.0, 2, none) for i in range(len(planes))],
        [],
        none,
        scene.scale(),
        [f.name for f in frames],
    )
    planes_json = write_annotation_json(
        tmp_path / "ann" / "planes.json", ann, SceneImages(frames, scene.points)
    )
    out = tmp_path / "data"
    code = main(
        [
            "export-dataset",
            str(photos),
            "--annotation",
            str(planes_json),
            "--out",
            str(out),
            "--scene",
            "berlin-like",
            "--quiet",
        ]
    )
    assert code == 0
    index = read_dataset(out)
    assert index.scenes() == ["berlin-like"]
    assert len(index) == 3
    for rec, f in zip(index.samples, scene.frames, strict=True):
        s = index.load(rec.index)
        np.testing.assert_allclose(s.points[..., 2][s.valid], f.depth[s.valid], rtol=1e-6)
        assert s.planes.shape == (len(planes),)


def test_depth_maps_at_a_downscale_and_links_out(
    scene_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The depth folder is read as a depth folder: a half-size map exports, a link out does not.

    ``symplane annotate`` writes its stereo maps at the working size (longest side 1024), a
    uniform downscale of larger photos; the samples are then at the maps' size.
    """
    depth = tmp_path / "depth"
    depth.mkdir()
    scene = load_synthetic(scene_dir)
    for f in scene.frames:
        np.save(depth / f"{f.name}.npy", f.depth[::2, ::2].astype(np.float32))  # 42 -> 21 px
    out = tmp_path / "data"
    argv = ["export-dataset", str(scene_dir), "--depth", str(depth), "--quiet"]
    assert main([*argv, "--out", str(out)]) == 0
    index = read_dataset(out)
    for rec, f in zip(index.samples, scene.frames, strict=True):
        s = index.load(rec.index)
        assert s.points.shape == (21, 21, 3)
        np.testing.assert_allclose(s.points[..., 2][s.valid], f.depth[::2, ::2][s.valid], rtol=1e-6)
    elsewhere = tmp_path / "elsewhere.npy"
    (depth / f"{scene.frames[0].name}.npy").rename(elsewhere)
    (depth / f"{scene.frames[0].name}.npy").symlink_to(elsewhere)
    assert main([*argv, "--out", str(tmp_path / "o")]) == 2
    assert "leads outside" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_bad_input_is_refused_before_any_work(scene_dir: Path, tmp_path: Path, capsys) -> None:
    photos = tmp_path / "photos"
    photos.mkdir()
    write_png(photos / "a.png", np.zeros((4, 4, 3), np.uint8))
    cases = [
        ["export-dataset", str(photos), "--out", str(tmp_path / "o")],  # no annotation
        ["export-dataset", str(tmp_path / "nowhere"), "--out", str(tmp_path / "o")],
        ["export-dataset", str(scene_dir), "--out", str(scene_dir)],  # not empty
        ["export-dataset", str(scene_dir), "--out", str(tmp_path / "o"), "--split", "dev"],
        ["export-dataset", str(scene_dir), "--out", str(tmp_path / "o"), "--scene", "a/b"],
        [
            "export-dataset",
            str(scene_dir),
            "--out",
            str(tmp_path / "o"),
            "--depth",
            str(tmp_path),
        ],  # no depth maps there
    ]
    for argv in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith("symplane: error: "), err
        assert err.count("\n") == 1, err
    assert not (tmp_path / "o").exists()


def test_a_failed_export_leaves_no_index(scene_dir: Path, tmp_path: Path, monkeypatch) -> None:
    import symplane.dataset._format as fmt

    calls = []

    def failing_png(path, image):
        calls.append(path)
        if len(calls) == 2:
            raise OSError("no space left on device")
        write_png(path, image)

    monkeypatch.setattr(fmt, "write_png", failing_png)
    out = tmp_path / "data"
    assert main(["export-dataset", str(scene_dir), "--out", str(out), "--quiet"]) == 1
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []
