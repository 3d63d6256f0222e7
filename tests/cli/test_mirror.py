"""Tests of ``symplane mirror`` and ``symplane --version``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import symplane
from symplane.annotate.export import read_annotation_json
from symplane.cli import main

trimesh = pytest.importorskip("trimesh")


def _box(tmp_path: Path) -> Path:
    path = tmp_path / "box.stl"
    trimesh.creation.box(extents=(1.0, 1.6, 2.3)).export(path)
    return path


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"symplane {symplane.__version__}"


def test_mesh_to_json(tmp_path: Path) -> None:
    out = tmp_path / "sub" / "planes.json"
    assert (
        main(["mirror", str(_box(tmp_path)), "--out", str(out), "--quiet", "--points", "5000"]) == 0
    )
    doc = read_annotation_json(out)
    assert doc["format"] == "symplane-annotation"
    assert len(doc["planes"]) == 3
    normals = np.abs(np.array([p["normal"] for p in doc["planes"]]))
    assert np.allclose(np.sort(normals.argmax(1)), [0, 1, 2])
    assert all(0.9 <= p["support"] <= 1.0 for p in doc["planes"])
    again = tmp_path / "again.json"
    main(["mirror", str(_box(tmp_path)), "--out", str(again), "--quiet", "--points", "5000"])
    assert json.loads(again.read_text())["planes"] == doc["planes"]  # same seed, same planes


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
    planes = read_annotation_json(out)["planes"]
    assert len(planes) == 2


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
    assert main(["mirror", str(flat), "--out", str(out), "--quiet"]) == 1
    assert out.read_text() == "previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["flat.npy", "p.json"]
