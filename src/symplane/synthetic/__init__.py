"""Synthetic symmetric scenes: procedural buildings with exact planes, rendered on the CPU.

``symplane.synthetic`` makes architectural scenes whose reflective-symmetry planes are known
exactly (:func:`make_scene`), renders them with a ray caster into RGB, depth and masks with
OpenCV-convention cameras (:func:`render_views`), and saves them as folders of PNG/NPY/JSON
(:func:`save_scene`, :func:`load_scene`, :class:`ViewDataset`).

Building meshes need trimesh (``pip install 'symplane[synthetic]'``); it is imported only when a
scene is made or rendered. embreex, when importable, speeds up ray casting.

Examples
--------
>>> pytest = __import__("pytest"); _ = pytest.importorskip("trimesh")
>>> from symplane.synthetic import make_scene, render_views
>>> scene = make_scene("octagon", seed=0)
>>> views = render_views(scene, 2, size=32, seed=0)
>>> scene.planes.shape, views[0].rgb.shape, views[0].visible.shape
((8,), (32, 32, 3), (8,))
"""

from __future__ import annotations

from .io import (
    FORMAT,
    FORMAT_VERSION,
    SavedScene,
    ViewDataset,
    ViewSample,
    load_scene,
    read_png,
    save_scene,
    write_png,
)
from .render import (
    Camera,
    View,
    has_embree,
    plane_polygons,
    render_view,
    render_views,
    sample_cameras,
)
from .scenes import SCENE_KINDS, Scene, SceneKind, make_scene, symmetry_group
from .texture import MATERIALS, Appearance, fold_points

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "MATERIALS",
    "SCENE_KINDS",
    "Appearance",
    "Camera",
    "SavedScene",
    "Scene",
    "SceneKind",
    "View",
    "ViewDataset",
    "ViewSample",
    "fold_points",
    "has_embree",
    "load_scene",
    "make_scene",
    "plane_polygons",
    "read_png",
    "render_view",
    "render_views",
    "sample_cameras",
    "save_scene",
    "symmetry_group",
    "write_png",
]
