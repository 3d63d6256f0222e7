"""``symplane.torch.checkpoint``: a detector saved and loaded back tensor for tensor, the state
dict comparison, the intrinsics fitted to a point map, and the files refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from symplane.errors import ArgumentTypeError, FileFormatError, InvalidArgumentError  # noqa: E402
from symplane.torch import (  # noqa: E402
    Detector,
    FrozenBackboneDetector,
    StateDictDiff,
    SymmetryHead,
    TinyVGGT,
    compare_state_dict,
    load_detector,
    save_detector,
)
from symplane.torch.checkpoint import fit_intrinsics  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_torch_thread")

CFG = {"embed_dim": 16, "depth": 2, "num_heads": 2, "features": 8}
SIZE = (28, 42)


def _head(backbone: TinyVGGT) -> SymmetryHead:
    return SymmetryHead(
        **backbone.head_config(),
        num_queries=2,
        embed_dim=8,
        decoder_layers=1,
        num_heads=2,
        ffn_dim=16,
        film_mlp_hidden=8,
        cls_hidden=8,
    )


@pytest.fixture
def parts() -> tuple[TinyVGGT, SymmetryHead]:
    torch.manual_seed(0)
    backbone = TinyVGGT(**CFG)
    head = _head(backbone)
    with torch.no_grad():  # weights unlike a fresh build's, so that a round trip is checked
        for p in head.parameters():
            p.add_(0.01 * torch.randn_like(p))
    return backbone, head


def _same_state(a: dict[str, object], b: dict[str, object]) -> None:
    assert list(a) == list(b)
    for key in a:
        assert torch.equal(a[key], b[key]), key  # type: ignore[arg-type]


def test_a_saved_detector_loads_back_tensor_for_tensor(
    parts: tuple[TinyVGGT, SymmetryHead], tmp_path: Path
) -> None:
    backbone, head = parts
    path = save_detector(
        tmp_path / "d.pt",
        backbone,
        head,
        backbone_config=CFG,
        image_size=SIZE,
        logit_threshold=-1.25,
        conf_threshold=3.5,
        metadata={"epochs": 2, "note": "x"},
    )
    assert path == tmp_path / "d.pt"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.pt"]
    det = load_detector(path)
    assert isinstance(det, Detector)
    assert not det.training
    assert det.image_size == SIZE
    assert (det.logit_threshold, det.conf_threshold) == (-1.25, 3.5)
    assert det.down_ratio == head.config.down_ratio
    _same_state(det.model.head.state_dict(), head.state_dict())
    _same_state(det.model.backbone.state_dict(), backbone.aggregator.state_dict())
    _same_state(det.model.point_head.state_dict(), backbone.point_head.state_dict())
    doc = torch.load(path, weights_only=True)
    assert doc["format"] == "symplane-detector"
    assert doc["version"] == 1
    assert doc["metadata"] == {"epochs": 2, "note": "x"}
    # the loaded model computes what the saved modules compute
    original = FrozenBackboneDetector(backbone.aggregator, head, point_head=backbone.point_head)
    x = torch.rand(1, 1, 3, *SIZE, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        want, got = original.eval()(x), det.model(x)
    assert set(want) == set(got)
    for key in want:
        assert torch.equal(want[key], got[key]), key


def test_detect_gives_one_result_per_image_and_the_same_twice(
    parts: tuple[TinyVGGT, SymmetryHead], tmp_path: Path
) -> None:
    backbone, head = parts
    path = save_detector(tmp_path / "d.pt", backbone, head, backbone_config=CFG, image_size=SIZE)
    det = load_detector(path)
    rng = np.random.default_rng(0)
    photos = [rng.integers(0, 255, (60, 80, 3), dtype=np.uint8) for _ in range(2)]
    first, second = det.detect(photos), det.detect(photos)
    assert len(first) == 2
    for a, b in zip(first, second, strict=True):
        assert a.image.shape == (*SIZE, 3)
        assert a.image.dtype == np.uint8
        assert a.points.shape == (*SIZE, 3)
        assert a.points_conf.shape == SIZE
        assert a.K.shape == (3, 3)
        assert a.planes.shape == a.scores.shape == a.logits.shape
        np.testing.assert_array_equal(a.planes.normal, b.planes.normal)
        np.testing.assert_array_equal(a.scores, b.scores)
        np.testing.assert_allclose(a.scores, 1.0 / (1.0 + np.exp(-a.logits)), rtol=1e-6)
    np.testing.assert_array_equal(det.prepare(photos[0]), first[0].image)
    with pytest.raises(ArgumentTypeError, match="`images`"):
        det.detect(photos[0])  # an array, not a sequence of images


def test_save_refuses_a_config_of_another_architecture_and_writes_nothing(
    parts: tuple[TinyVGGT, SymmetryHead], tmp_path: Path
) -> None:
    backbone, head = parts
    with pytest.raises(InvalidArgumentError, match=r"`backbone_config`.*mis-shaped"):
        save_detector(
            tmp_path / "d.pt",
            backbone,
            head,
            backbone_config={**CFG, "embed_dim": 32},
            image_size=SIZE,
        )
    with pytest.raises(InvalidArgumentError, match="`image_size`"):
        save_detector(tmp_path / "d.pt", backbone, head, backbone_config=CFG, image_size=(28, 40))
    with pytest.raises(ArgumentTypeError, match="`head`"):
        save_detector(tmp_path / "d.pt", backbone, backbone, backbone_config=CFG, image_size=SIZE)  # type: ignore[arg-type]
    assert not list(tmp_path.iterdir())


def test_load_names_a_file_of_another_format_or_version(
    parts: tuple[TinyVGGT, SymmetryHead], tmp_path: Path
) -> None:
    backbone, head = parts
    path = save_detector(tmp_path / "d.pt", backbone, head, backbone_config=CFG, image_size=SIZE)
    doc = torch.load(path, weights_only=True)
    for key, value, words in [
        ("format", "other", r"other\.pt.*format 'other'"),
        ("version", 2, r"other\.pt.*version 2"),
    ]:
        torch.save({**doc, key: value}, tmp_path / "other.pt")
        with pytest.raises(FileFormatError, match=words):
            load_detector(tmp_path / "other.pt")
    (tmp_path / "other.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(FileFormatError, match=r"other\.pt.*not a torch checkpoint"):
        load_detector(tmp_path / "other.pt")
    with pytest.raises(FileNotFoundError, match=r"missing\.pt"):
        load_detector(tmp_path / "missing.pt")


def test_compare_state_dict_lists_each_difference() -> None:
    a = torch.nn.Sequential(torch.nn.Linear(2, 3), torch.nn.Linear(3, 1))
    assert compare_state_dict(a, a.state_dict()) == StateDictDiff((), (), ())
    assert not compare_state_dict(a, a.state_dict())
    assert compare_state_dict(a, a.state_dict()).describe() == "none"
    state = dict(a.state_dict())
    state.pop("0.bias")
    state["1.weight"] = torch.zeros(1, 4)
    state["2.weight"] = torch.zeros(1)
    diff = compare_state_dict(a, state)
    assert diff.missing == ("0.bias",)
    assert diff.unexpected == ("2.weight",)
    assert diff.mismatched == (("1.weight", (1, 4), (1, 3)),)
    assert diff.describe() == (
        "missing 0.bias; unexpected 2.weight; mis-shaped 1.weight (1, 4) instead of (1, 3)"
    )
    with pytest.raises(ArgumentTypeError, match="`state_dict`"):
        compare_state_dict(a, {"0.weight": [[0.0, 0.0]] * 3})
    with pytest.raises(ArgumentTypeError, match="`module`"):
        compare_state_dict(state, state)  # type: ignore[arg-type]


def test_describe_lists_the_first_eight_names_of_a_kind() -> None:
    names = tuple(f"t{i}" for i in range(11))
    assert StateDictDiff(names, (), ()).describe() == (
        "missing t0, t1, t2, t3, t4, t5, t6, t7 and 3 more"
    )


def test_fit_intrinsics_recovers_the_camera_of_a_point_map() -> None:
    k = np.array([[40.0, 0.0, 20.5], [0.0, 38.0, 14.0], [0.0, 0.0, 1.0]])
    h, w = 30, 42
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    depth = 2.0 + np.random.default_rng(0).random((h, w))
    rays = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(k).T
    points = rays * depth[..., None]
    weight = np.ones((h, w), bool)
    np.testing.assert_allclose(fit_intrinsics(points, weight), k, rtol=1e-10, atol=1e-9)
    # points behind the camera or not finite do not count
    spoiled = points.copy()
    spoiled[:5, :, 2] = -1.0
    spoiled[5, 0] = np.nan
    np.testing.assert_allclose(fit_intrinsics(spoiled, weight), k, rtol=1e-10, atol=1e-9)
    few = np.zeros((h, w), bool)
    few[0, :2] = True
    np.testing.assert_array_equal(fit_intrinsics(points, few), np.eye(3))
