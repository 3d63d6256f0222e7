"""``symplane.annotate.candidates``: the candidate settings and the pairs it is given."""

from __future__ import annotations

import math
from typing import Any

import pytest
from support.annotate_inputs import small_scene
from support.errors import names

from symplane.annotate import (
    CandidateSettings,
    ImagePair,
    Matches,
    annotate_scene,
    candidate_planes,
)
from symplane.errors import ArgumentTypeError, InvalidArgumentError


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
    calls = [lambda: candidate_planes(small_scene(), bad)]
    if bad is not None:  # None: annotate_scene selects the pairs itself
        calls.append(lambda: annotate_scene(small_scene(), pairs=bad, executor="serial"))
    for call in calls:
        with pytest.raises(ArgumentTypeError, match="`pairs"):
            call()


def test_pairs_as_plain_tuples() -> None:
    class NoMatches:
        def match(self, a: Any, b: Any) -> Matches:
            return Matches.empty()

    out = candidate_planes(small_scene(), [(0, 0), ImagePair(0, 0)], matcher=NoMatches())
    assert [c.pair for c in out] == [ImagePair(0, 0)] * 2
    with pytest.raises(InvalidArgumentError, match="out of range"):
        candidate_planes(small_scene(), [(0, 1)], matcher=NoMatches())
