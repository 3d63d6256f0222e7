"""``symplane.synthetic.render``: the rendered views, their cameras, depth and planes."""

from __future__ import annotations

import math
from typing import Any

import pytest

from symplane.errors import ArgumentTypeError, SymplaneError


def _raises(cls: type[Exception], name: str, func: Any, /, *args: Any, **kwargs: Any) -> None:
    with pytest.raises(cls) as info:
        func(*args, **kwargs)
    assert isinstance(info.value, SymplaneError)
    assert name in str(info.value), str(info.value)


# ----------------------------------------------------------------------------- synthetic
@pytest.fixture(scope="module")
def hall() -> Any:
    pytest.importorskip("trimesh")
    from symplane.synthetic import make_scene

    return make_scene("hall", seed=0)


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("crop", None),
        ("crop", "x"),
        ("crop", 1j),
        ("crop", 0.0),
        ("min_pixels", "x"),
        ("min_pixels", math.nan),
        ("min_pixels", 2.5),
        ("min_pixels", -1),
        ("min_side_fraction", None),
        ("min_side_fraction", 2.5),
        ("min_side_fraction", math.inf),
        ("min_side_fraction", True),
    ],
)
def test_render_options_are_checked_first(hall: Any, option: str, value: Any) -> None:
    from symplane.synthetic import render_view, render_views, sample_cameras

    cam = sample_cameras(hall, 1, size=(8, 8), seed=0)[0]
    _raises(SymplaneError, f"`{option}`", render_view, hall, cam, **{option: value})
    _raises(SymplaneError, f"`{option}`", render_views, hall, 1, size=8, seed=0, **{option: value})


def test_render_view_camera_and_name(hall: Any) -> None:
    from symplane.synthetic import render_view, sample_cameras

    cam = sample_cameras(hall, 1, size=(8, 8), seed=0)[0]
    for bad in [None, {"a": 1}, [cam]]:
        _raises(ArgumentTypeError, "`camera`", render_view, hall, bad)
    _raises(ArgumentTypeError, "`name`", render_view, hall, cam, name=None)
