"""``symplane.annotate.pairs``: the options of ``select_pairs`` and of the pair rankings."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from support.errors import names

from symplane.annotate import (
    Features,
    Frame,
    ImagePair,
    SceneImages,
    SparseGeometry,
    covisibility_similarity,
    descriptor_similarity,
    select_pairs,
)
from symplane.errors import InvalidArgumentError, SymplaneError


@pytest.mark.parametrize(
    ("kwargs", "arg"),
    [
        ({"n_images": None}, "n_images"),
        ({"n_images": 2.5}, "n_images"),
        ({"n_images": True}, "n_images"),
        ({"n_neighbors": 1e300}, "n_neighbors"),
        ({"n_neighbors": "x"}, "n_neighbors"),
        ({"within_view": "yes"}, "within_view"),
        ({"similarity": [[0.0, 1.0], [1.0]]}, "similarity"),
        ({"similarity": np.ones((3, 3), complex)}, "similarity"),
        ({"similarity": {"a": 1}}, "similarity"),
        ({"similarity": "abc"}, "similarity"),
    ],
)
def test_select_pairs_options(kwargs: dict[str, Any], arg: str) -> None:
    args = {"n_images": 3, "similarity": np.zeros((3, 3)), **kwargs}
    with pytest.raises(InvalidArgumentError if arg != "similarity" else SymplaneError) as err:
        select_pairs(**args)
    assert names(err, arg)


def _descriptor_args() -> dict[str, Any]:
    gen = np.random.default_rng(0)
    feats = [
        Features(np.zeros((30, 2)), gen.random((30, 8)).astype(np.float32), (9, 9))
        for _ in range(2)
    ]
    scene = SceneImages(
        [Frame(str(i), np.eye(3), np.eye(4), 9, 9) for i in range(2)], np.zeros((0, 3))
    )
    return {"scene": scene, "features": feats, "flipped_features": feats[::-1]}


@pytest.mark.parametrize(
    ("kwargs", "arg"),
    [
        ({"features": None}, "features"),
        ({"features": []}, "features"),
        ({"features": "abc"}, "features"),
        ({"flipped_features": [None, None]}, "flipped_features"),
        ({"vocabulary_size": None}, "vocabulary_size"),
        ({"max_descriptors": -1}, "max_descriptors"),
        ({"max_descriptors": 2.5}, "max_descriptors"),
        ({"seed": -1}, "seed"),
        ({"seed": math.inf}, "seed"),
    ],
)
def test_descriptor_similarity_options(kwargs: dict[str, Any], arg: str) -> None:
    with pytest.raises(SymplaneError) as err:
        descriptor_similarity(**{**_descriptor_args(), **kwargs})
    assert names(err, arg)


def test_select_pairs_within_and_cross_view() -> None:
    sim = np.arange(16.0).reshape(4, 4)
    pairs = select_pairs(4, sim, n_neighbors=2)
    assert len(pairs) == 4 * 3
    assert all(ImagePair(i, i) in pairs for i in range(4))
    assert ImagePair(0, 3) in pairs
    assert ImagePair(0, 2) in pairs
    assert ImagePair(0, 1) not in pairs
    assert select_pairs(3, n_neighbors=0) == [ImagePair(0, 0), ImagePair(1, 1), ImagePair(2, 2)]
    with pytest.raises(ValueError, match="n_images"):
        select_pairs(0)


def test_covisibility_ranking_drives_pairs() -> None:
    def fr(name: str, ids: list[int]) -> Frame:
        g = SparseGeometry(np.zeros((len(ids), 2)), np.zeros((len(ids), 3)), np.array(ids))
        return Frame(name, np.eye(3), np.eye(4), 9, 9, sparse=g)

    s = SceneImages([fr("a", [1, 2, 3]), fr("b", [2, 3]), fr("c", [9])], np.zeros((0, 3)))
    pairs = select_pairs(3, covisibility_similarity(s), n_neighbors=1, within_view=False)
    assert pairs[0] == ImagePair(0, 1)
    assert ImagePair(1, 0) in pairs
