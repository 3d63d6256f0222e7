"""Fixtures of the annotate tests: a rendered wall and its stereo depth maps."""

from __future__ import annotations

import numpy as np
import pytest
from support.depth_scenes import CENTRES, FRONT, SMALL, TARGET, _plane_scene

from symplane.annotate import DepthMaps, SceneImages, stereo_depth


@pytest.fixture(scope="module")
def wall() -> tuple[SceneImages, list[np.ndarray], DepthMaps]:
    scene, depths = _plane_scene(FRONT, CENTRES, TARGET)
    return scene, depths, stereo_depth(scene, settings=SMALL)
