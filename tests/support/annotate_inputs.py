"""Tiny annotation inputs for argument-check tests: a frame and a one-frame scene."""

from __future__ import annotations

import numpy as np

from symplane.annotate import Frame, SceneImages, SparseGeometry


def small_frame() -> Frame:
    """A 32 x 24 frame with a flat depth map at 3 and five random sparse points."""
    k = np.array([[20.0, 0, 15.5], [0, 20.0, 11.5], [0, 0, 1]])
    gen = np.random.default_rng(0)
    sparse = SparseGeometry(gen.random((5, 2)) * 20, gen.random((5, 3)) + 3, np.arange(5))
    return Frame("a", k, np.eye(4), 32, 24, depth=np.full((24, 32), 3.0), sparse=sparse)


def small_scene() -> SceneImages:
    """One 32 x 24 frame with a random image and a flat depth map, no SfM points."""
    img = (np.random.default_rng(0).random((24, 32, 3)) * 255).astype(np.uint8)
    f = Frame("a", np.eye(3), np.eye(4), 32, 24, image=img, depth=np.full((24, 32), 3.0))
    return SceneImages([f], np.zeros((0, 3)))
