"""Tests of ``symplane mirror`` (its JSON, its picture, its refusals) and ``symplane --version``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import symplane
from symplane.cli import main
from symplane.cli._mirror import FORMAT, VERSION, read_mirror_json
from symplane.errors import FileFormatError

trimesh = pytest.importorskip("trimesh")


def _box(tmp_path: Path) -> Path:
    path = tmp_path / "box.stl"
    trimesh.creation.box(extents=(1.0, 1.6, 2.3)).export(path)
    return path


def _read(path: Path) -> dict:
    """The document, read back by the strict loader (schema, finite numbers, no repeats)."""
    doc = read_mirror_json(path)
    assert doc == json.loads(path.read_text())
    assert doc["format"] == FORMAT == "symplane-mirror"
    assert doc["version"] == VERSION == 1
    return doc


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"symplane {symplane.__version__}"


def test_mesh_to_json(tmp_path: Path) -> None:
    out = tmp_path / "sub" / "planes.json"
    argv = ["mirror", str(_box(tmp_path)), "--out", str(out), "--quiet", "--points", "5000"]
    assert main(argv) == 0
    doc = _read(out)
    assert doc["input"] == "box.stl"
    assert doc["kind"] == "mesh"
    assert set(doc["units"]) == {"length", "score", "sde", "order"}
    assert len(doc["planes"]) == 3
    normals = np.abs(np.array([p["normal"] for p in doc["planes"]]))
    assert np.allclose(np.sort(normals.argmax(1)), [0, 1, 2])
    for p in doc["planes"]:
        assert 0.9 <= p["score"] <= 1.0
        assert p["coverage"] > 0.99
        assert p["sde"] < 1e-12
        assert p["inlier_fraction"] == 1.0
    # the box's three 2-fold axes, along its edges
    assert sorted(a["order"] for a in doc["rotation_axes"]) == [2, 2, 2]
    dirs = np.abs(np.array([a["direction"] for a in doc["rotation_axes"]]))
    assert np.allclose(np.sort(dirs.argmax(1)), [0, 1, 2])
    assert not doc["revolution"]
    assert not any(a["continuous"] for a in doc["rotation_axes"])
    assert doc["scale"] == pytest.approx(np.sqrt(1 + 1.6**2 + 2.3**2), rel=0.05)
    assert doc["sde_scale"] == pytest.approx(np.sqrt(1 + 1.6**2 + 2.3**2), rel=1e-6)  # float32 STL
    assert doc["settings"] == {
        "max_planes": 16,
        "min_score": 0.58,
        "points": 5000,
        "seed": 0,
        "max_order": 12,
    }
    again = tmp_path / "again.json"
    assert main([*argv[:3], str(again), *argv[4:]]) == 0
    first, second = _read(out), _read(again)
    assert first.pop("timings").keys() == second.pop("timings").keys() == {"total"}
    assert first == second  # same seed, same file but for the timings


def test_cylinder_is_a_surface_of_revolution(tmp_path: Path) -> None:
    path = tmp_path / "cyl.ply"
    trimesh.creation.cylinder(radius=0.5, height=2.0, sections=64).export(path)
    out = tmp_path / "p.json"
    assert main(["mirror", str(path), "--out", str(out), "--quiet"]) == 0
    doc = _read(out)
    assert doc["revolution"]
    axis = doc["rotation_axes"][0]
    assert axis["continuous"]
    assert axis["order"] == 0
    assert abs(axis["direction"][2]) > 0.9998  # within 1° of z
    assert 2 <= len(doc["planes"]) <= 4  # two through the axis, and the middle plane


@pytest.mark.parametrize("suffix", [".npy", ".xyz", ".csv"])
def test_point_files(tmp_path: Path, suffix: str) -> None:
    from symplane.mirror import sample_surface

    pts, nrm = sample_surface(trimesh.creation.box(extents=(1.0, 1.6, 2.3)), 4000, rng=0)
    data = np.c_[pts + np.array([3.0, 0.0, 0.0]), nrm]
    path = tmp_path / f"cloud{suffix}"
    if suffix == ".npy":
        np.save(path, data)
    else:
        np.savetxt(path, data[:, :3], delimiter="," if suffix == ".csv" else " ")
    out = tmp_path / "p.json"
    assert main(["mirror", str(path), "--out", str(out), "--max-planes", "2", "--quiet"]) == 0
    doc = _read(out)
    assert doc["kind"] == "points"
    assert len(doc["planes"]) == 2
    assert all(p["sde"] < 1e-4 for p in doc["planes"])


def test_viz_writes_a_picture(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    out, viz = tmp_path / "p.json", tmp_path / "pics" / "box.png"
    argv = ["mirror", str(_box(tmp_path)), "--out", str(out), "--viz", str(viz), "--quiet"]
    assert main([*argv, "--points", "3000"]) == 0
    assert viz.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert viz.stat().st_size > 10_000
    assert sorted(p.name for p in viz.parent.iterdir()) == ["box.png"]


def test_files_that_are_no_shape_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "p.json"
    photo = tmp_path / "photo.jpg"
    photo.write_bytes(b"\xff\xd8\xff\xe0\x00\x10JFIF\x00" + bytes(200))
    fake = tmp_path / "photo.stl"  # a photo under a mesh suffix
    fake.write_bytes(photo.read_bytes())
    words = tmp_path / "notes.txt"
    words.write_text("not numbers\n")
    cases = [
        (photo, "is not a mesh or point cloud"),
        (fake, "is not a mesh or point cloud"),
        (words, "cannot read"),
    ]
    for path, why in cases:
        assert main(["mirror", str(path), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.startswith("symplane: error: argument MESH_OR_CLOUD:"), err
        assert str(path) in err, err
        assert why in err, err
        assert err.count("\n") == 1
        assert "Traceback" not in err
    assert not out.exists()


def test_errors_name_the_flag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    box = str(_box(tmp_path))
    out = tmp_path / "p.json"
    cases = [
        (["mirror", str(tmp_path / "none.stl"), "--out", str(out)], "MESH_OR_CLOUD"),
        (["mirror", box, "--out", str(out), "--min-score", "1.5"], "--min-score"),
        (["mirror", box, "--out", str(out), "--max-planes", "0"], "--max-planes"),
        (["mirror", box, "--out", str(out), "--points", "5"], "--points"),
        (["mirror", box, "--out", str(out), "--seed", "-1"], "--seed"),
        (["mirror", box, "--out", str(tmp_path)], "--out"),
        (["mirror", box, "--out", str(out), "--viz", str(tmp_path)], "--viz"),
    ]
    for argv, flag in cases:
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith("symplane: error:"), err
        assert flag in err, err
    bad = tmp_path / "bad.npy"
    np.save(bad, np.zeros((5, 4)))
    assert main(["mirror", str(bad), "--out", str(out)]) == 2
    assert "MESH_OR_CLOUD" in capsys.readouterr().err
    assert not out.exists()


def test_failure_leaves_previous_output(tmp_path: Path) -> None:
    out = tmp_path / "p.json"
    out.write_text("previous")
    flat = tmp_path / "flat.npy"
    np.save(flat, np.ones((50, 3)))  # coincident points: the search fails
    viz = tmp_path / "v.png"
    assert main(["mirror", str(flat), "--out", str(out), "--quiet", "--viz", str(viz)]) == 1
    assert out.read_text() == "previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["flat.npy", "p.json"]


def test_read_mirror_json_refuses_bad_files(tmp_path: Path) -> None:
    out = tmp_path / "p.json"
    argv = ["mirror", str(_box(tmp_path)), "--out", str(out), "--quiet", "--points", "3000"]
    assert main(argv) == 0
    valid = read_mirror_json(out)
    assert valid["planes"]
    assert valid["rotation_axes"]
    text = out.read_text()
    assert "\n " in text
    assert "NaN" not in text

    def edited(**change: object) -> dict:
        doc = json.loads(text)
        for key, value in change.items():
            where, _, field = key.partition("__")
            target = doc[where][0] if field else doc
            target[field or where] = value
        return doc

    cases = [
        (edited(format="symplane-annotation"), "has format 'symplane-annotation'"),
        (edited(version=VERSION + 1), f"has version {VERSION + 1}"),
        (edited(kind="photo"), "field `kind` must be one of 'mesh', 'points'"),
        (edited(scale=0.0), "field `scale` must be a finite number > 0"),
        (edited(planes__normal=[0.0, 0.0, 0.0]), "field `planes[0].normal` must be non-zero"),
        (edited(planes__score=1.5), "field `planes[0].score` must be a finite number"),
        (edited(planes__sde=None), "must both be null or not"),
        (edited(rotation_axes__order=-1), "field `rotation_axes[0].order` must be an integer"),
        (edited(rotation_axes__continuous=True), "exactly when `order` is 0"),
        (edited(sde_scale=None), "field `sde_scale` must be a number"),
    ]
    for doc, why in cases:
        out.write_text(json.dumps(doc))
        with pytest.raises(FileFormatError, match="read_mirror_json") as err:
            read_mirror_json(out)
        assert why in str(err.value), str(err.value)
        assert str(out) in str(err.value)
    out.write_text(text.replace('"scale": ', '"scale": NaN, "scale": ', 1))
    with pytest.raises(FileFormatError, match="repeats the key 'scale'"):
        read_mirror_json(out)
    with pytest.raises(FileNotFoundError, match="read_mirror_json"):
        read_mirror_json(tmp_path / "none.json")
