"""Tests of symplane.synthetic: exact symmetry, rendering, appearance, I/O and input checks."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from support.errors import raises_naming

trimesh = pytest.importorskip("trimesh")


from symplane.errors import InvalidArgumentError, SymplaneError  # noqa: E402
from symplane.synthetic import (  # noqa: E402
    SCENE_KINDS,
    Camera,
    make_scene,
    plane_polygons,
    render_view,
    render_views,
    sample_cameras,
)

KINDS = list(SCENE_KINDS)


@pytest.fixture(scope="module")
def scenes() -> dict[str, object]:
    return {kind: make_scene(kind, seed=11) for kind in KINDS}


# --------------------------------------------------------------------------- rendering
@pytest.fixture(scope="module")
def views(scenes) -> dict[str, list]:
    return {kind: render_views(scenes[kind], 2, size=(72, 96), seed=3) for kind in KINDS}


def test_opencv_camera_convention(scenes):
    scene = scenes["tower"]
    cam = sample_cameras(scene, 1, size=64, seed=0)[0]
    pose = cam.cam_from_world
    c = pose[:3, :3] @ scene.center + pose[:3, 3]
    assert c[2] > 0  # z forward: the building is in front
    up = pose[:3, :3] @ (scene.center + np.array([0, 0, 5.0])) + pose[:3, 3]
    uv_c, uv_up = cam.K @ c, cam.K @ up
    assert uv_up[1] / uv_up[2] < uv_c[1] / uv_c[2]  # y down: higher points have smaller v
    np.testing.assert_allclose(cam.world_from_cam @ pose, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(pose[:3, :3] @ cam.center + pose[:3, 3], 0.0, atol=1e-9)


# --------------------------------------------------------------------------- flipped matching
def _flip_matches(view):
    cv2 = pytest.importorskip("cv2")
    gray = cv2.cvtColor(view.rgb, cv2.COLOR_RGB2GRAY)
    flipped = np.ascontiguousarray(gray[:, ::-1])
    sift = cv2.SIFT_create(4000)
    k1, d1 = sift.detectAndCompute(gray, None)
    k2, d2 = sift.detectAndCompute(flipped, None)
    if d1 is None or d2 is None or len(k1) < 8 or len(k2) < 8:
        return np.zeros((0, 2)), np.zeros((0, 2))
    pairs = cv2.BFMatcher().knnMatch(d1, d2, k=2)
    good = [a for a, b in pairs if a.distance < 0.8 * b.distance]
    if len(good) < 8:
        return np.zeros((0, 2)), np.zeros((0, 2))
    p1 = np.array([k1[m.queryIdx].pt for m in good])
    p2 = np.array([k2[m.trainIdx].pt for m in good])
    _, mask = cv2.findFundamentalMat(p1, p2, cv2.FM_RANSAC, 1.5, 0.999)
    inl = mask.ravel().astype(bool)
    q2 = p2[inl].copy()
    q2[:, 0] = view.width - 1 - q2[:, 0]  # back into the unflipped image (OpenCV pixel centres)
    return p1[inl], q2


def _mirror_consistent(scene, view, p1, q2):
    """Count F-inliers on the building whose two 3D ends are mirror images about a scene plane."""
    pw = view.points_world()
    i1, i2 = np.round(p1).astype(int), np.round(q2).astype(int)
    on = view.building[i1[:, 1], i1[:, 0]] & view.building[i2[:, 1], i2[:, 0]]
    x1, x2 = pw[i1[on, 1], i1[on, 0]], pw[i2[on, 1], i2[on, 0]]
    err = np.linalg.norm(scene.planes.reflect(x1) - x2[None], axis=-1).min(axis=0)
    return int(on.sum()), int((err < 0.03 * scene.scale).sum())


def test_flipped_view_gives_mirror_consistent_sift_matches():
    pytest.importorskip("cv2")
    inliers = consistent = control = 0
    for kind in KINDS:
        scene = make_scene(kind, seed=3)
        # control: the same geometry with an unfolded (non-symmetric) texture
        plain = dataclasses.replace(scene, group=np.eye(3)[None])
        for view in render_views(scene, 2, size=192, seed=4):
            on, ok = _mirror_consistent(scene, view, *_flip_matches(view))
            inliers, consistent = inliers + on, consistent + ok
            ctrl = render_view(plain, view.camera)
            control += _mirror_consistent(scene, ctrl, *_flip_matches(ctrl))[1]
    assert inliers >= 80
    assert consistent >= 0.4 * inliers
    assert consistent >= 1.8 * control


def test_optional_dependencies_are_lazy():
    code = (
        "import sys, symplane, symplane.synthetic; "
        "assert 'trimesh' not in sys.modules, 'trimesh imported'; "
        "assert 'cv2' not in sys.modules; assert 'embreex' not in sys.modules"
    )
    src = str(Path(__file__).resolve().parents[2] / "src")
    env = {"PYTHONPATH": src, "PATH": ""}
    res = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=False
    )
    assert res.returncode == 0, res.stderr


def test_wide_viewpoints_vary_distance_pitch_and_framing():
    from symplane.errors import InvalidArgumentError

    scene = make_scene("tower", seed=4)
    std = sample_cameras(scene, 12, size=32, seed=1)
    wide = sample_cameras(scene, 12, size=32, seed=1, variety="wide")
    again = sample_cameras(scene, 12, size=32, seed=1, variety="wide")
    assert all(
        np.array_equal(a.cam_from_world, b.cam_from_world) for a, b in zip(wide, again, strict=True)
    )

    def spread(cams):
        dist = [np.linalg.norm(c.center - scene.center) / scene.radius for c in cams]
        pitch = [np.degrees(np.arcsin(-c.cam_from_world[2, 2])) for c in cams]  # forward · z
        focal = [c.K[0, 0] for c in cams]
        return np.ptp(dist), np.ptp(pitch), max(focal) / min(focal)

    sd, sp, sf = spread(std)
    wd, wp, wf = spread(wide)
    assert wd > sd
    assert wf > sf
    assert wp > 0.5 * sp  # the pitch keeps (most of) its range
    with pytest.raises(InvalidArgumentError, match="`variety`"):
        sample_cameras(scene, 1, size=32, seed=1, variety="everything")


def test_one_camera_model(scenes, views):
    import symplane.camera
    import symplane.synthetic
    import symplane.synthetic.render as render_mod

    assert Camera is symplane.camera.Camera
    assert render_mod.Camera is Camera
    for name in render_mod.__all__:  # every public name still lives at the old path
        assert getattr(render_mod, name) is getattr(symplane.synthetic, name)
    # documented at symplane.synthetic.render, defined once in its private modules (the
    # regroup of issue 20 removed the __module__ rewrites this test used to pin)
    assert render_mod.sample_cameras is symplane.synthetic.sample_cameras
    assert render_mod.has_embree is symplane.synthetic.has_embree
    cams = sample_cameras(scenes["tower"], 2, size=(20, 28), seed=1)
    assert all(type(c) is Camera for c in cams)
    assert (cams[0].height, cams[0].width) == (20, 28)
    view = views["hall"][0]
    cam = view.camera
    assert isinstance(cam, Camera)
    assert (cam.height, cam.width) == (view.height, view.width)
    np.testing.assert_array_equal(cam.K, view.K)
    np.testing.assert_array_equal(cam.cam_from_world, view.cam_from_world)
    # The view's camera maths is the camera model's, bit for bit.
    np.testing.assert_array_equal(view.world_from_cam, cam.world_from_cam)
    np.testing.assert_array_equal(view.points_cam(), cam.unproject_cam(view.depth))
    pm = cam.unproject(view.depth, valid=view.valid)
    np.testing.assert_array_equal(view.points_world()[view.valid], pm.points[view.valid])
    np.testing.assert_array_equal(pm.valid, view.valid)
    again = render_view(scenes["hall"], cam, name=view.name)
    np.testing.assert_array_equal(again.rgb, view.rgb)
    np.testing.assert_array_equal(again.depth, view.depth)


# ----------------------------------------------------------------------------- synthetic
@pytest.fixture(scope="module")
def hall() -> Any:
    pytest.importorskip("trimesh")
    from symplane.synthetic import make_scene

    return make_scene("hall", seed=0)


def test_negative_seeds(hall: Any) -> None:
    from symplane.synthetic import make_scene, render_views, sample_cameras

    raises_naming(InvalidArgumentError, "`seed`", make_scene, "hall", seed=-1)
    raises_naming(InvalidArgumentError, "`seed`", sample_cameras, hall, 1, size=8, seed=-1)
    raises_naming(InvalidArgumentError, "`seed`", render_views, hall, 1, size=8, seed=-1)
    view = render_views(hall, 1, size=8, seed=0)[0]
    for near in [None, "x", -1.0, math.nan]:
        raises_naming(SymplaneError, "`near`", plane_polygons, view, hall, near=near)
