"""``symplane.annotate.matchers``: the SIFT matcher's options and images, the ``Matches`` arrays."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from support.errors import names

from symplane.annotate import FeatureMatcher, Matcher, Matches, SiftMatcher
from symplane.errors import ArgumentTypeError, InvalidArgumentError, NonFiniteInputError, ShapeError

BAD_NUMBERS = [None, "x", math.nan, math.inf, True, 1 + 1j]


# --------------------------------------------------------------------------- scalar options
@pytest.mark.parametrize(
    "option",
    ["n_features", "ratio", "max_size", "ransac_px", "min_matches", "contrast_threshold"],
)
@pytest.mark.parametrize("bad", BAD_NUMBERS)
def test_sift_matcher_options(option: str, bad: Any) -> None:
    with pytest.raises(InvalidArgumentError) as err:
        SiftMatcher(**{option: bad})
    assert names(err, option)


def test_matches_ragged_arrays() -> None:
    for arg in ("uv_a", "uv_b", "scores"):
        good: dict[str, Any] = {"uv_a": np.zeros((2, 2)), "uv_b": np.zeros((2, 2))}
        good["scores"] = np.zeros(2)
        good[arg] = [[0.0, 1.0], [2.0]] if arg != "scores" else [[0.0], [1.0, 2.0]]
        with pytest.raises(ShapeError, match=f"`{arg}`"):
            Matches(**good)


@pytest.mark.parametrize(
    ("image", "error"),
    [
        (np.full((24, 32, 3), np.nan), NonFiniteInputError),
        (np.full((24, 32, 3), 1e300), InvalidArgumentError),
        (np.full((24, 32, 3), -1), InvalidArgumentError),
        (np.zeros((24, 32, 3), complex), ArgumentTypeError),
        (np.zeros((0, 32, 3), np.uint8), ShapeError),
        (np.zeros((24, 32, 4), np.uint8), ShapeError),
        ([[1, 2], [3]], ShapeError),
        (None, ArgumentTypeError),
        ("abc", ArgumentTypeError),
    ],
)
def test_matcher_images_checked(image: Any, error: type[Exception]) -> None:
    pytest.importorskip("cv2")
    good = np.zeros((24, 32, 3), np.uint8)
    m = SiftMatcher(max_size=64)
    with pytest.raises(error, match="`image`"):
        m.extract(image)
    with pytest.raises(error, match="`image_a`"):
        m.match(image, good)
    with pytest.raises(error, match="`image_b`"):
        m.match(good, image)


def test_matcher_images_valid_dtypes_still_work() -> None:
    pytest.importorskip("cv2")
    img = (np.random.default_rng(0).random((48, 64, 3)) * 255).astype(np.uint8)
    m = SiftMatcher(max_size=64)
    ref = m.extract(img)
    for other in (img.astype(np.int64), img.astype(np.float32), img.astype(np.float16)):
        np.testing.assert_array_equal(m.extract(other).uv, ref.uv)


def test_matcher_protocols() -> None:
    assert isinstance(SiftMatcher(), FeatureMatcher)

    class Dense:
        def match(self, image_a: np.ndarray, image_b: np.ndarray) -> Matches:
            return Matches.empty()

    assert isinstance(Dense(), Matcher)
    assert not isinstance(Dense(), FeatureMatcher)
    with pytest.raises(ValueError, match="ratio"):
        SiftMatcher(ratio=1.5)
