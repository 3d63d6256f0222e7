"""``symplane.synthetic.render``: the rendered views, their cameras, depth and planes."""

from __future__ import annotations

import math
import sys
from typing import Any

import numpy as np
import pytest
from support.errors import raises_naming

from symplane import Plane
from symplane.errors import ArgumentTypeError, ShapeError, SymplaneError
from symplane.synthetic import (
    SCENE_KINDS,
    Camera,
    has_embree,
    make_scene,
    plane_polygons,
    render_view,
    render_views,
    sample_cameras,
)
from symplane.synthetic.render import _plane_visibility

trimesh = pytest.importorskip("trimesh")  # the scenes are meshes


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
    raises_naming(SymplaneError, f"`{option}`", render_view, hall, cam, **{option: value})
    raises_naming(
        SymplaneError, f"`{option}`", render_views, hall, 1, size=8, seed=0, **{option: value}
    )


def test_render_view_camera_and_name(hall: Any) -> None:
    from symplane.synthetic import render_view, sample_cameras

    cam = sample_cameras(hall, 1, size=(8, 8), seed=0)[0]
    for bad in [None, {"a": 1}, [cam]]:
        raises_naming(ArgumentTypeError, "`camera`", render_view, hall, bad)
    raises_naming(ArgumentTypeError, "`name`", render_view, hall, cam, name=None)


KINDS = list(SCENE_KINDS)


@pytest.fixture(scope="module")
def scenes() -> dict[str, object]:
    return {kind: make_scene(kind, seed=11) for kind in KINDS}


def _distance_to_mesh(points: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Brute-force distance from each point to the nearest triangle (no rtree needed)."""
    out = np.full(len(points), np.inf)
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    n = np.cross(b - a, c - a)
    nn = np.linalg.norm(n, axis=-1)
    good = nn > 1e-12
    a, b, c, n = a[good], b[good], c[good], n[good] / nn[good, None]

    def seg(p, s0, s1):
        d = s1 - s0
        t = np.clip(np.einsum("pfi,fi->pf", p[:, None] - s0, d) / (d * d).sum(-1), 0, 1)
        return np.linalg.norm(p[:, None] - (s0 + t[..., None] * d), axis=-1)

    for lo in range(0, len(points), 50):
        p = points[lo : lo + 50]
        sd = np.einsum("pfi,fi->pf", p[:, None] - a, n)
        q = p[:, None] - sd[..., None] * n  # projection onto each triangle's plane
        inside = np.ones(sd.shape, bool)
        for s0, s1 in ((a, b), (b, c), (c, a)):
            inside &= np.einsum("pfi,fi->pf", np.cross(s1 - s0, q - s0), n) >= -1e-12
        edge = np.minimum(np.minimum(seg(p, a, b), seg(p, b, c)), seg(p, c, a))
        out[lo : lo + 50] = np.where(inside, np.abs(sd), edge).min(axis=1)
    return out


# --------------------------------------------------------------------------- rendering
@pytest.fixture(scope="module")
def views(scenes) -> dict[str, list]:
    return {kind: render_views(scenes[kind], 2, size=(72, 96), seed=3) for kind in KINDS}


@pytest.mark.parametrize("kind", KINDS)
def test_view_contract(kind, scenes, views):
    scene = scenes[kind]
    for v in views[kind]:
        assert v.rgb.shape == (72, 96, 3)
        assert v.rgb.dtype == np.uint8
        assert v.depth.shape == v.valid.shape == v.face_index.shape == (72, 96)
        assert v.depth.dtype == np.float64
        assert v.valid.dtype == bool
        assert v.K.shape == (3, 3)
        assert v.cam_from_world.shape == (4, 4)
        assert v.visible.shape == (SCENE_KINDS[kind],)
        assert v.visible.dtype == bool
        assert (v.depth[v.valid] > 0).all()
        assert (v.depth[~v.valid] == 0).all()
        assert v.building.any()
        assert ((v.face_index >= 0) == v.valid).all()
        r = v.cam_from_world[:3, :3]
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1.0)
        np.testing.assert_array_equal(v.cam_from_world[3], [0, 0, 0, 1])
        expected = scene.planes.transform(r, v.cam_from_world[:3, 3])
        assert v.planes_cam.isclose(expected).all()


@pytest.mark.parametrize("kind", KINDS)
def test_depth_unprojects_onto_mesh_surface(kind, scenes, views):
    scene = scenes[kind]
    for v in views[kind]:
        pts = v.points_world()[v.valid]
        sel = np.random.default_rng(0).choice(len(pts), size=min(300, len(pts)), replace=False)
        dist = _distance_to_mesh(pts[sel], np.asarray(scene.mesh.triangles))
        assert np.median(dist) < 1e-3 * scene.scale
        assert np.quantile(dist, 0.95) < 1e-2 * scene.scale


def test_rendering_is_deterministic(scenes):
    scene = scenes["octagon"]
    a = render_views(scene, 2, size=40, seed=7)
    b = render_views(make_scene("octagon", seed=11), 2, size=40, seed=7)
    c = render_views(scene, 2, size=40, seed=8)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.rgb, y.rgb)
        np.testing.assert_array_equal(x.depth, y.depth)
        np.testing.assert_array_equal(x.cam_from_world, y.cam_from_world)
        np.testing.assert_array_equal(x.visible, y.visible)
    assert not np.array_equal(a[0].cam_from_world, c[0].cam_from_world)


@pytest.mark.skipif(not has_embree(), reason="embreex not installed")
@pytest.mark.parametrize("kind", KINDS)
def test_backends_agree(kind, scenes):
    scene = scenes[kind]
    cam = sample_cameras(scene, 1, size=(20, 28), seed=1, backend="numpy")[0]
    a = render_view(scene, cam, backend="embree")
    b = render_view(scene, cam, backend="numpy")
    same = a.face_index == b.face_index
    assert same.mean() > 0.97
    np.testing.assert_allclose(a.depth[same], b.depth[same], rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(a.rgb[same], b.rgb[same])


@pytest.mark.parametrize("kind", KINDS)
def test_appearance_is_mirror_symmetric(kind, scenes):
    """Reflect each building pixel's 3D point; where the mirror point is seen, colours agree."""
    scene = scenes[kind]
    v = render_views(scene, 1, size=120, seed=2)[0]
    pts = v.points_world()[v.building]
    cols = v.rgb[v.building].astype(float)
    pose = v.cam_from_world
    diffs = []
    for plane in scene.planes:
        pc = plane.reflect(pts) @ pose[:3, :3].T + pose[:3, 3]
        uv = pc @ v.K.T
        ij = np.round(uv[:, :2] / uv[:, 2:]).astype(int)
        ok = (ij[:, 0] >= 0) & (ij[:, 0] < v.width) & (ij[:, 1] >= 0) & (ij[:, 1] < v.height)
        ok &= pc[:, 2] > 0
        idx = np.flatnonzero(ok)
        jj = ij[idx]
        seen = np.abs(v.depth[jj[:, 1], jj[:, 0]] - pc[idx, 2]) < 2e-3 * scene.scale
        seen &= v.building[jj[:, 1], jj[:, 0]]
        other = v.rgb[jj[seen, 1], jj[seen, 0]].astype(float)
        diffs.append(np.abs(cols[idx[seen]] - other).mean(axis=1))
    d = np.concatenate(diffs)
    assert len(d) > 200
    assert np.median(d) < 4.0  # grey levels out of 255: same colour up to pixel sampling


def test_sun_lighting_differs(scenes):
    scene = scenes["tower"]
    cam = sample_cameras(scene, 1, size=32, seed=0)[0]
    sym = render_view(scene, cam, lighting="symmetric")
    sun = render_view(scene, cam, lighting="sun")
    np.testing.assert_array_equal(sym.depth, sun.depth)
    assert not np.array_equal(sym.rgb, sun.rgb)


def test_plane_polygons_contain_centre(scenes):
    path_mod = pytest.importorskip("matplotlib.path")
    scene = scenes["octagon"]
    v = render_views(scene, 1, size=64, seed=0)[0]
    polys = plane_polygons(v, scene)
    assert len(polys) == 8
    c = v.cam_from_world[:3, :3] @ scene.center + v.cam_from_world[:3, 3]
    uv = (v.K @ c)[:2] / c[2]
    for poly in polys:
        assert 4 <= len(poly) <= 8  # a vertical plane through the box axis cuts a quadrilateral+
        assert path_mod.Path(poly).contains_point(uv)


# --------------------------------------------------------------------------- visibility
def test_visibility_rule():
    k = np.array([[50.0, 0, 49.5], [0, 50.0, 49.5], [0, 0, 1]])
    depth = np.full((100, 100), 5.0)
    valid = np.ones((100, 100), bool)
    planes = Plane([[1.0, 0, 0], [1.0, 0, 0], [0, 0, 1.0]], [0.0, -3.8, 0.0])
    # x = 0 splits the crop; x = 3.8 leaves 2.5 % on one side; z = 0 has everything on one side
    np.testing.assert_array_equal(_plane_visibility(depth, valid, k, planes), [True, False, False])
    np.testing.assert_array_equal(
        _plane_visibility(depth, valid, k, planes, min_side_fraction=0.02), [True, True, False]
    )
    # without the crop, x = 3.8 has 12 % of the columns beyond it
    np.testing.assert_array_equal(
        _plane_visibility(depth, valid, k, planes, crop=1.0), [True, True, False]
    )
    # default minimum: ceil(1000 * H * W / 1e6) = 10 pixels at 100 x 100
    few = np.zeros((100, 100), bool)
    few[50, 45:54] = True  # 9 pixels
    assert not _plane_visibility(depth, few, k, planes[:1]).any()
    few[50, 54] = True  # 10 pixels
    assert _plane_visibility(depth, few, k, planes[:1]).all()
    assert not _plane_visibility(depth, few, k, planes[:1], min_pixels=11).any()
    with pytest.raises(ShapeError):
        _plane_visibility(depth, valid[:5], k, planes)
    with pytest.raises(ValueError, match="crop"):
        _plane_visibility(depth, valid, k, planes, crop=0.0)


def test_views_report_visible_planes(views):
    # the camera looks at the building: the first plane of every kind is seen in some view
    for kind in KINDS:
        assert any(v.visible[0] for v in views[kind])


@pytest.mark.parametrize("n_views", [0, -3])
def test_bad_n_views_value(n_views, scenes):
    with pytest.raises(ValueError, match="n_views"):
        render_views(scenes["facade"], n_views, size=16, seed=0)


@pytest.mark.parametrize("n_views", [1.0, "2", None])
def test_bad_n_views_type(n_views, scenes):
    with pytest.raises(TypeError, match="n_views"):
        render_views(scenes["facade"], n_views, size=16, seed=0)


@pytest.mark.parametrize("size", [0, -5, 4, (16,), (16, 16, 3), (16.0, 16), "16", None, 10**5])
def test_bad_size(size, scenes):
    with pytest.raises(ShapeError, match="size"):
        render_views(scenes["facade"], 1, size=size, seed=0)


def test_bad_render_options(scenes):
    cam = Camera(np.diag([10.0, 10.0, 1.0]), np.eye(4), 8, 8)
    with pytest.raises(ValueError, match="lighting"):
        render_view(scenes["facade"], cam, lighting="moon")
    with pytest.raises(ValueError, match="backend"):
        render_view(scenes["facade"], cam, backend="gpu")
    with pytest.raises(TypeError, match="seed"):
        render_views(scenes["facade"], 1, size=16, seed=0.5)


def test_rectangular_size(scenes):
    v = render_views(scenes["facade"], 1, size=(30, 50), seed=0)[0]
    assert v.rgb.shape == (30, 50, 3)
    assert v.K[0, 2] == pytest.approx(24.5)
    assert v.K[1, 2] == pytest.approx(14.5)


def test_auto_backend_falls_back_to_numpy(monkeypatch, scenes):
    import symplane.synthetic.render as render_mod

    scene = scenes["tower"]
    cam = sample_cameras(scene, 1, size=24, seed=0, backend="numpy")[0]
    expected = render_view(scene, cam, backend="numpy")
    monkeypatch.setattr(render_mod, "has_embree", lambda: False)
    got = render_view(scene, cam, backend="auto")
    np.testing.assert_array_equal(got.face_index, expected.face_index)
    np.testing.assert_array_equal(got.rgb, expected.rgb)


def test_embree_backend_requires_embreex(monkeypatch):
    scene = make_scene("facade", seed=1)  # fresh scene: no cached intersector
    cam = Camera(np.diag([10.0, 10.0, 1.0]), np.eye(4), 8, 8)
    monkeypatch.setitem(sys.modules, "embreex", None)
    with pytest.raises(ImportError, match="embreex"):
        render_view(scene, cam, backend="embree")


def test_antialias_keeps_geometry_and_smooths_colour(scenes):
    scene = scenes["octagon"]
    cam = sample_cameras(scene, 1, size=(30, 40), seed=2)[0]
    one = render_view(scene, cam)
    three = render_view(scene, cam, antialias=3)
    same = one.face_index == three.face_index
    assert same.mean() > 0.99  # the central sub-ray is the pixel-centre ray (to rounding)
    np.testing.assert_allclose(one.depth[same], three.depth[same], rtol=1e-9)
    np.testing.assert_array_equal(one.visible, three.visible)
    diff = np.abs(one.rgb.astype(int) - three.rgb.astype(int))
    assert 0 < diff.mean() < 20  # same picture, box-filtered
    np.testing.assert_array_equal(three.rgb, render_view(scene, cam, antialias=3).rgb)
    for bad in (0, 2, 11, 1.0, True):
        with pytest.raises(ValueError, match="antialias"):
            render_view(scene, cam, antialias=bad)


def test_plane_polygon_vertices_lie_on_their_planes(scenes, views):
    scene = scenes["octagon"]
    for view in views["octagon"]:
        polys = plane_polygons(view, scene)
        assert len(polys) == scene.planes.shape[0]
        cam = view.camera
        for i, poly in enumerate(polys):
            if len(poly) == 0:
                continue
            # Cast each vertex's pixel ray onto the plane (camera frame) and back to the world.
            rays = np.concatenate([poly, np.ones((len(poly), 1))], axis=1) @ np.linalg.inv(cam.K).T
            n, d = np.asarray(view.planes_cam.normal[i]), float(view.planes_cam.offset[i])
            pc = rays * (-d / (rays @ n))[:, None]
            assert (pc[:, 2] > 0).all()
            world = pc @ cam.world_from_cam[:3, :3].T + cam.world_from_cam[:3, 3]
            dist = np.abs(scene.planes[i].signed_distance(world))
            assert dist.max() < 1e-6 * scene.scale
            np.testing.assert_allclose(cam.project(world).uv, poly, atol=1e-6)
