"""``symplane.annotate.candidates``: the candidate settings and the pairs it is given."""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np
import pytest

from symplane.annotate import (
    CandidateSettings,
    Frame,
    ImagePair,
    Matches,
    SceneImages,
    annotate_scene,
    candidate_planes,
)
from symplane.errors import ArgumentTypeError, InvalidArgumentError


def names(err: pytest.ExceptionInfo[BaseException], arg: str) -> bool:
    return re.search(rf"`{re.escape(arg)}", str(err.value)) is not None


def _scene() -> SceneImages:
    img = (np.random.default_rng(0).random((24, 32, 3)) * 255).astype(np.uint8)
    f = Frame("a", np.eye(3), np.eye(4), 32, 24, image=img, depth=np.full((24, 32), 3.0))
    return SceneImages([f], np.zeros((0, 3)))


@pytest.mark.parametrize(
    "option", ["threshold", "min_inliers", "min_inlier_ratio", "max_trials", "sparse_radius"]
)
@pytest.mark.parametrize("bad", [None, "x", math.nan, -1, 1 + 1j])
def test_candidate_settings_options(option: str, bad: Any) -> None:
    with pytest.raises(InvalidArgumentError) as err:
        CandidateSettings(**{option: bad})
    assert names(err, option)


@pytest.mark.parametrize("bad", [None, {"a": 1}, "abc", [None]])
def test_pairs_checked(bad: Any) -> None:
    calls = [lambda: candidate_planes(_scene(), bad)]
    if bad is not None:  # None: annotate_scene selects the pairs itself
        calls.append(lambda: annotate_scene(_scene(), pairs=bad, executor="serial"))
    for call in calls:
        with pytest.raises(ArgumentTypeError, match="`pairs"):
            call()


def test_pairs_as_plain_tuples() -> None:
    class NoMatches:
        def match(self, a: Any, b: Any) -> Matches:
            return Matches.empty()

    out = candidate_planes(_scene(), [(0, 0), ImagePair(0, 0)], matcher=NoMatches())
    assert [c.pair for c in out] == [ImagePair(0, 0)] * 2
    with pytest.raises(InvalidArgumentError, match="out of range"):
        candidate_planes(_scene(), [(0, 1)], matcher=NoMatches())
