"""``symplane.annotate.pipeline``: the options of ``annotate_scene``, checked before any work."""

from __future__ import annotations

from typing import Any

import pytest
from support.annotate_inputs import small_scene
from support.errors import names

from symplane.annotate import annotate_scene
from symplane.errors import InvalidArgumentError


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
        annotate_scene(small_scene(), **{"executor": "serial", **kwargs})
    assert names(err, arg)
