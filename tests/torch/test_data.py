"""``PlaneDataset`` and ``collate_samples`` over a dataset folder."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from symplane import Plane  # noqa: E402
from symplane.augment import DetectionSample  # noqa: E402
from symplane.dataset import DatasetEntry, write_dataset  # noqa: E402
from symplane.errors import FileFormatError, InvalidArgumentError, ShapeError  # noqa: E402
from symplane.torch import PlaneDataset, collate_samples  # noqa: E402


def _sample(seed: int, n_planes: int, size=(30, 40)) -> DetectionSample:
    rng = np.random.default_rng(seed)
    h, w = size
    normal = rng.normal(size=(n_planes, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    pts = rng.normal(size=(h, w, 3))
    pts[..., 2] = 2.0 + rng.random((h, w))
    return DetectionSample(
        rng.integers(0, 256, (h, w, 3), dtype=np.uint8),
        pts,
        np.ones((h, w), bool),
        Plane(normal, rng.normal(size=n_planes)),
        np.ones(n_planes, bool),
        np.array([[40.0, 0, 19.5], [0, 40.0, 14.5], [0, 0, 1]]),
    )


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    entries = [DatasetEntry("a", f"v{i}", _sample(i, i % 3 + 1)) for i in range(4)]
    entries.append(DatasetEntry("b", "v0", _sample(9, 2)))
    write_dataset(tmp_path / "d", entries, splits={"a": "train", "b": "test"})
    return tmp_path / "d"


def test_items_and_splits(folder: Path) -> None:
    train = PlaneDataset(folder, split="train")
    assert len(train) == 4
    assert len(PlaneDataset(folder)) == 5
    assert [train.record(i).name for i in range(4)] == ["v0", "v1", "v2", "v3"]
    test = PlaneDataset(folder, split="test")
    assert len(test) == 1
    assert test.record(0).scene == "b"
    s = train[1]
    np.testing.assert_array_equal(s.points, _sample(1, 2).points)
    with pytest.raises(InvalidArgumentError, match="`split`"):
        PlaneDataset(folder, split="validation")
    with pytest.raises(InvalidArgumentError, match="multiple"):
        PlaneDataset(folder, size=30)


def test_collate_pads_the_planes(folder: Path) -> None:
    data = PlaneDataset(folder, split="train", size=28)
    loader = torch.utils.data.DataLoader(data, batch_size=4, collate_fn=collate_samples)
    (batch,) = list(loader)
    assert tuple(batch.images.shape) == (4, 3, 28, 28)
    assert batch.images.dtype == torch.float32
    assert float(batch.images.max()) <= 1.0
    assert batch.plane_mask.sum(1).tolist() == [1, 2, 3, 1]
    assert tuple(batch.planes.shape) == (4, 3, 4)
    assert (batch.planes[~batch.plane_mask] == 0).all()
    for i, p in enumerate(batch.plane_list()):
        ref = data[i].planes
        np.testing.assert_allclose(p.normal.numpy(), ref.normal)


def test_collate_refuses_mixed_sizes(folder: Path) -> None:
    data = PlaneDataset(folder)
    small = _sample(0, 1, size=(10, 10))
    with pytest.raises(ShapeError, match=r"samples\[1\] is \(10, 10\) pixels"):
        collate_samples([data[0], small])
    with pytest.raises(InvalidArgumentError, match="empty"):
        collate_samples([])


def test_augmentation_is_a_function_of_seed_epoch_and_index(folder: Path) -> None:
    a = PlaneDataset(folder, size=28, augment=True, seed=5)
    b = PlaneDataset(folder, size=28, augment=True, seed=5)
    np.testing.assert_array_equal(a[2].image, b[2].image)
    b.set_epoch(1)
    assert not np.array_equal(a[2].image, b[2].image)
    b.set_epoch(0)
    np.testing.assert_array_equal(a[2].points, b[2].points)


def test_a_broken_sample_names_its_file(folder: Path) -> None:
    (folder / "geometry" / "000003.npz").write_bytes(b"")
    data = PlaneDataset(folder)
    with pytest.raises(FileFormatError, match=r"000003\.npz"):
        data[3]


def test_distributed_sampler_shards_it(folder: Path) -> None:
    data = PlaneDataset(folder, split="train")
    shards = [
        list(torch.utils.data.DistributedSampler(data, num_replicas=2, rank=r, shuffle=False))
        for r in (0, 1)
    ]
    assert sorted(shards[0] + shards[1]) == [0, 1, 2, 3]
