"""``symplane detect``: a saved detector on photos; checkpoints of another architecture named."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("cv2")

from symplane.cli import main  # noqa: E402
from symplane.synthetic import write_png  # noqa: E402
from symplane.torch import SymmetryHead, TinyVGGT, load_detector, save_detector  # noqa: E402

CFG = {"embed_dim": 16, "depth": 2, "num_heads": 2, "features": 8}


def _head(backbone: TinyVGGT, **extra: object) -> SymmetryHead:
    return SymmetryHead(
        **backbone.head_config(),
        num_queries=2,
        embed_dim=8,
        decoder_layers=1,
        num_heads=2,
        ffn_dim=16,
        film_mlp_hidden=8,
        cls_hidden=8,
        **extra,
    )


@pytest.fixture
def checkpoint(tmp_path: Path) -> Path:
    torch.manual_seed(0)
    backbone = TinyVGGT(**CFG)
    head = _head(backbone)
    return save_detector(
        tmp_path / "detector.pt", backbone, head, backbone_config=CFG, image_size=(28, 42)
    )


@pytest.fixture
def photos(tmp_path: Path) -> Path:
    rng = np.random.default_rng(0)
    folder = tmp_path / "photos"
    folder.mkdir()
    for name in ("a.png", "b.png"):
        write_png(folder / name, rng.integers(0, 255, (60, 80, 3), dtype=np.uint8))
    return folder


def test_detect_writes_planes_and_overlays(
    checkpoint: Path, photos: Path, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "found.json"
    argv = [
        "detect",
        str(photos),
        "--checkpoint",
        str(checkpoint),
        "--out",
        str(out),
        "--logit-threshold",
        "-10",
        "--conf-threshold",
        "0.5",
    ]
    assert main(argv) == 0
    doc = json.loads(out.read_text())
    assert doc["format"] == "symplane-detections"
    assert doc["image_size"] == [28, 42]
    assert [r["name"] for r in doc["images"]] == ["a.png", "b.png"]
    detector = load_detector(checkpoint)
    detector.logit_threshold, detector.conf_threshold = -10.0, 0.5
    for rec in doc["images"]:
        assert (out.parent / rec["overlay"]).is_file()
        for p in rec["planes"]:
            assert 0.0 <= p["confidence"] <= 1.0
            assert np.linalg.norm(p["normal"]) == pytest.approx(1.0, abs=1e-5)
        assert rec["planes"], "every query passes the thresholds"
    # the same numbers as the Python API
    from symplane.annotate import read_image

    (found,) = detector.detect([read_image(photos / "a.png")])
    np.testing.assert_allclose(
        np.asarray(found.planes.offset),
        [p["offset"] for p in doc["images"][0]["planes"]],
        rtol=1e-6,
    )
    assert "planes in 2 photos" in capsys.readouterr().err


def test_another_architecture_names_the_parameters(
    checkpoint: Path, photos: Path, tmp_path: Path, capsys
) -> None:
    doc = torch.load(checkpoint, weights_only=True)
    state = doc["head"]["state_dict"]
    state.pop("cls.0.weight")
    state["cls.2.bias"] = torch.zeros(3)
    state["extra.weight"] = torch.zeros(1)
    bad = tmp_path / "bad.pt"
    torch.save(doc, bad)
    code = main(
        ["detect", str(photos), "--checkpoint", str(bad), "--out", str(tmp_path / "o.json")]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert "bad.pt" in err
    assert "missing cls.0.weight" in err
    assert "unexpected extra.weight" in err
    assert "mis-shaped cls.2.bias (3,) instead of (1,)" in err
    assert not (tmp_path / "o.json").exists()


def test_a_checkpoint_of_another_width(checkpoint: Path, tmp_path: Path) -> None:
    doc = torch.load(checkpoint, weights_only=True)
    doc["backbone"]["config"]["embed_dim"] = 32  # the weights are of width 16
    torch.save(doc, tmp_path / "wide.pt")
    from symplane.errors import FileFormatError

    with pytest.raises(
        FileFormatError,
        match=r"wide\.pt.*backbone weights are of another "
        r"architecture.*mis-shaped",
    ):
        load_detector(tmp_path / "wide.pt")


def test_not_a_detector(photos: Path, tmp_path: Path, capsys) -> None:
    torch.save({"config": {}, "symmetry_head": {}}, tmp_path / "old.pt")
    code = main(
        [
            "detect",
            str(photos),
            "--checkpoint",
            str(tmp_path / "old.pt"),
            "--out",
            str(tmp_path / "o.json"),
        ]
    )
    assert code == 2
    assert "has format None; expected 'symplane-detector'" in capsys.readouterr().err
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    assert (
        main(
            [
                "detect",
                str(photos),
                "--checkpoint",
                str(tmp_path / "junk.pt"),
                "--out",
                str(tmp_path / "o.json"),
            ]
        )
        == 2
    )
