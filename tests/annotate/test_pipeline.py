"""``symplane.annotate.pipeline``: the options of ``annotate_scene``, checked before any work."""

from __future__ import annotations

import re
from typing import Any

import numpy as np
import pytest

from symplane.annotate import Frame, SceneImages, annotate_scene
from symplane.errors import InvalidArgumentError


def names(err: pytest.ExceptionInfo[BaseException], arg: str) -> bool:
    return re.search(rf"`{re.escape(arg)}", str(err.value)) is not None


def _scene() -> SceneImages:
    img = (np.random.default_rng(0).random((24, 32, 3)) * 255).astype(np.uint8)
    f = Frame("a", np.eye(3), np.eye(4), 32, 24, image=img, depth=np.full((24, 32), 3.0))
    return SceneImages([f], np.zeros((0, 3)))


@pytest.mark.parametrize(
    ("kwargs", "arg"),
    [
        ({"angle_eps_deg": None}, "angle_eps_deg"),
        ({"offset_eps": "x"}, "offset_eps"),
        ({"min_pairs": 1 + 1j}, "min_pairs"),
        ({"min_support": "x"}, "min_support"),
        ({"n_workers": "x"}, "n_workers"),
        ({"n_neighbors": 2.5}, "n_neighbors"),
        ({"within_view": None}, "within_view"),
        ({"dihedral": "no"}, "dihedral"),
        ({"similarity": 3}, "similarity"),
        ({"executor": "cluster"}, "executor"),
        ({"seed": -1}, "seed"),
    ],
)
def test_annotate_scene_options(kwargs: dict[str, Any], arg: str) -> None:
    with pytest.raises(InvalidArgumentError) as err:
        annotate_scene(_scene(), **{"executor": "serial", **kwargs})
    assert names(err, arg)
