"""The dataset folder: exact round trip, same bytes, atomic writes, every bad file named."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from symplane import Plane
from symplane.augment import DetectionSample
from symplane.dataset import (
    FORMAT,
    DatasetEntry,
    read_dataset,
    split_scenes,
    view_entries,
    write_dataset,
)
from symplane.errors import FileFormatError, InvalidArgumentError


def _sample(seed: int, n_planes: int = 2, size: tuple[int, int] = (6, 8)) -> DetectionSample:
    rng = np.random.default_rng(seed)
    h, w = size
    normal = rng.normal(size=(n_planes, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    return DetectionSample(
        rng.integers(0, 256, (h, w, 3), dtype=np.uint8),
        rng.normal(size=(h, w, 3)),
        rng.random((h, w)) > 0.3,
        Plane.from_unit(normal, rng.normal(size=n_planes), validate=False),
        rng.random(n_planes) > 0.5,
        np.array([[7.0, 0.0, 3.5], [0.0, 7.5, 2.5], [0.0, 0.0, 1.0]]),
    )


def _entries() -> list[DatasetEntry]:
    return [
        DatasetEntry("a", "v0", _sample(0), {"kind": "hall"}),
        DatasetEntry("a", "v1", _sample(1, 0)),
        DatasetEntry("b", "v0", _sample(2, 3, (5, 7))),
    ]


def _same(a: DetectionSample, b: DetectionSample) -> None:
    for name in ("image", "points", "valid", "visible", "K"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype, name
        np.testing.assert_array_equal(x, y, err_msg=name)
    np.testing.assert_array_equal(a.planes.normal, b.planes.normal)
    np.testing.assert_array_equal(a.planes.offset, b.planes.offset)


def test_round_trip_is_exact(tmp_path: Path) -> None:
    entries = _entries()
    index = write_dataset(tmp_path / "d", entries, splits={"a": "train", "b": "test"})
    assert [(r.scene, r.name, r.split) for r in index.samples] == [
        ("a", "v0", "train"),
        ("a", "v1", "train"),
        ("b", "v0", "test"),
    ]
    assert index.samples[0].tags == {"kind": "hall"}
    again = read_dataset(tmp_path / "d")
    for e, rec in zip(entries, again.samples, strict=True):
        _same(e.sample, again.load(rec.index))
    assert again.select("test") == [2]
    assert again.scenes("train") == ["a"]


def test_float32_points_stay_float32(tmp_path: Path) -> None:
    s = _sample(3)
    s32 = DetectionSample(s.image, s.points.astype(np.float32), s.valid, s.planes, s.visible, s.K)
    index = write_dataset(tmp_path / "d", [DatasetEntry("a", "v", s32)])
    _same(s32, index.load(0))


def test_same_entries_same_bytes(tmp_path: Path) -> None:
    for name in ("one", "two"):
        write_dataset(tmp_path / name, _entries(), splits="train")
    files = sorted(p.relative_to(tmp_path / "one") for p in (tmp_path / "one").rglob("*"))
    assert files == sorted(p.relative_to(tmp_path / "two") for p in (tmp_path / "two").rglob("*"))
    for f in files:
        if (tmp_path / "one" / f).is_file():
            assert (tmp_path / "one" / f).read_bytes() == (tmp_path / "two" / f).read_bytes(), f


def test_readable_without_symplane(tmp_path: Path) -> None:
    write_dataset(tmp_path / "d", _entries(), splits="train")
    doc = json.loads((tmp_path / "d" / "index.json").read_text())
    assert doc["format"] == FORMAT
    assert doc["version"] == 1
    rec = doc["samples"][0]
    geo = np.load(tmp_path / "d" / rec["geometry"])
    assert geo["planes"].shape == (rec["n_planes"], 4)
    assert geo["points"].shape == (rec["height"], rec["width"], 3)
    np.testing.assert_array_equal(geo["points"], _entries()[0].sample.points)


def test_a_failed_write_leaves_nothing(tmp_path: Path) -> None:
    def entries():
        yield from _entries()[:2]
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError, match="disk on fire"):
        write_dataset(tmp_path / "d", entries())
    assert list(tmp_path.iterdir()) == []


def test_a_failed_overwrite_keeps_the_old_dataset(tmp_path: Path) -> None:
    write_dataset(tmp_path / "d", _entries(), splits="train")
    before = (tmp_path / "d" / "index.json").read_bytes()
    bad = [*_entries()[:1], DatasetEntry("a", "v0", _sample(9))]  # a repeated sample
    with pytest.raises(InvalidArgumentError, match="repeats the sample 'a'/'v0'"):
        write_dataset(tmp_path / "d", bad, overwrite=True)
    assert (tmp_path / "d" / "index.json").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d"]
    with pytest.raises(FileExistsError, match="not empty"):
        write_dataset(tmp_path / "d", _entries())


def _edit_index(root: Path, edit) -> None:
    path = root / "index.json"
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))


@pytest.fixture
def dataset(tmp_path: Path) -> Path:
    write_dataset(tmp_path / "d", _entries(), splits={"a": "train", "b": "test"})
    return tmp_path / "d"


def test_wrong_version_names_the_file(dataset: Path) -> None:
    _edit_index(dataset, lambda d: d.update(version=2))
    with pytest.raises(FileFormatError, match=r"index\.json.*version 2"):
        read_dataset(dataset)


def test_other_format_names_the_file(dataset: Path) -> None:
    _edit_index(dataset, lambda d: d.update(format="symplane-annotation"))
    with pytest.raises(FileFormatError, match=r"index\.json.*has format"):
        read_dataset(dataset)


def test_missing_sample_names_the_file(dataset: Path) -> None:
    (dataset / "geometry" / "000001.npz").unlink()
    with pytest.raises(FileFormatError, match=r"sample 1 .*'a'/'v1'.*000001\.npz.* is missing"):
        read_dataset(dataset)


def test_sample_removed_after_reading_the_index(dataset: Path) -> None:
    index = read_dataset(dataset)
    (dataset / "images" / "000002.png").unlink()
    with pytest.raises(FileFormatError, match=r"000002\.png.* is missing"):
        index.load(2)


def test_plane_count_mismatch_names_the_npz(dataset: Path) -> None:
    _edit_index(dataset, lambda d: d["samples"][0].update(n_planes=3))
    with pytest.raises(FileFormatError, match=r"000000\.npz.* holds 2 planes.*says .* 3 planes"):
        read_dataset(dataset).load(0)


def test_geometry_of_another_size_names_the_npz(dataset: Path) -> None:
    _edit_index(dataset, lambda d: d["samples"][2].update(height=6, width=8))
    (dataset / "images" / "000002.png").write_bytes((dataset / "images/000000.png").read_bytes())
    with pytest.raises(FileFormatError, match=r"000002\.npz.*'points' has shape \(5, 7, 3\)"):
        read_dataset(dataset).load(2)


def test_image_of_another_size_names_the_png(dataset: Path) -> None:
    (dataset / "images" / "000002.png").write_bytes((dataset / "images/000000.png").read_bytes())
    with pytest.raises(FileFormatError, match=r"000002\.png"):
        read_dataset(dataset).load(2)


def test_damaged_npz_names_it(dataset: Path) -> None:
    (dataset / "geometry" / "000000.npz").write_bytes(b"PK\x03\x04 not really")
    with pytest.raises(FileFormatError, match=r"000000\.npz.* not a valid \.npz"):
        read_dataset(dataset).load(0)


def test_non_unit_normals_are_refused(dataset: Path) -> None:
    path = dataset / "geometry" / "000000.npz"
    arrays = dict(np.load(path))
    arrays["planes"][0, :3] *= 2.0
    with zipfile.ZipFile(path, "w") as zf:
        for k, v in arrays.items():
            with zf.open(f"{k}.npy", "w") as fh:
                np.lib.format.write_array(fh, v)
    with pytest.raises(FileFormatError, match=r"000000\.npz.*unit length"):
        read_dataset(dataset).load(0)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d["splits"].update(test=["a", "b"]), "puts the scene 'a' in"),
        (lambda d: d["splits"].update(test=[]), "'b' is in no split"),
        (lambda d: d["scenes"][0].update(n_samples=5), "n_samples` is 5"),
        (lambda d: d["samples"][0].update(n_visible=9), "more than its 2 planes"),
        (lambda d: d["samples"][0].update(geometry="../x.npz"), "relative path"),
        (lambda d: d["samples"].append(dict(d["samples"][0])), "repeats the sample"),
    ],
)
def test_inconsistent_index_is_refused(dataset: Path, edit, message: str) -> None:
    _edit_index(dataset, edit)
    with pytest.raises(FileFormatError, match=message):
        read_dataset(dataset)


def test_split_scenes_follows_the_paper() -> None:
    names = [f"s{i}" for i in range(93)]
    out = split_scenes(names, seed=3)
    assert sorted(out) == sorted(names)
    assert list(out.values()).count("test") == 19
    assert split_scenes(reversed(names), seed=3) == out  # only the set of names matters
    assert list(split_scenes(names, val_fraction=0.1).values()).count("val") == 9
    with pytest.raises(InvalidArgumentError, match="test_fraction"):
        split_scenes(names, test_fraction=0.7, val_fraction=0.5)


def test_view_entries_round_trip(tmp_path: Path) -> None:
    pytest.importorskip("trimesh")
    from symplane.synthetic import make_scene, render_views

    views = render_views(make_scene("octagon", seed=1), 2, size=28, seed=0)
    entries = view_entries(views, "octagon-1", tags={"kind": "octagon"})
    index = write_dataset(tmp_path / "d", entries, splits="test")
    for v, rec in zip(views, index.samples, strict=True):
        s = index.load(rec.index)
        np.testing.assert_array_equal(s.points, v.points_cam())
        np.testing.assert_array_equal(s.visible, v.visible)
        np.testing.assert_array_equal(s.planes.normal, v.planes_cam.normal)
        assert rec.tags == {"kind": "octagon"}
        assert rec.split == "test"
