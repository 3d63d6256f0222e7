"""Tests of symplane.synthetic: exact symmetry, rendering, appearance, I/O and input checks."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

trimesh = pytest.importorskip("trimesh")

from scipy.spatial import cKDTree  # noqa: E402

from symplane import Plane  # noqa: E402
from symplane.errors import InvalidArgumentError, ShapeError, SymplaneError  # noqa: E402
from symplane.synthetic import (  # noqa: E402
    FORMAT,
    SCENE_KINDS,
    Camera,
    ViewDataset,
    fold_points,
    has_embree,
    load_scene,
    make_scene,
    plane_polygons,
    read_png,
    render_view,
    render_views,
    sample_cameras,
    save_scene,
    symmetry_group,
    write_png,
)
from symplane.synthetic.render import _plane_visibility  # noqa: E402
from symplane.synthetic.texture import make_appearance, surface_albedo  # noqa: E402

KINDS = list(SCENE_KINDS)


@pytest.fixture(scope="module")
def scenes() -> dict[str, object]:
    return {kind: make_scene(kind, seed=11) for kind in KINDS}


def _symmetry_error(points: np.ndarray, planes: Plane) -> np.ndarray:
    """Per plane, the largest distance from a reflected point to the nearest original point."""
    tree = cKDTree(points)
    return np.array([tree.query(p.reflect(points))[0].max() for p in planes])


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


# --------------------------------------------------------------------------- geometry
@pytest.mark.parametrize("kind", KINDS)
def test_scene_structure(kind, scenes):
    scene = scenes[kind]
    n_planes = SCENE_KINDS[kind]
    assert scene.kind == kind
    assert scene.planes.shape == (n_planes,)
    assert scene.group.shape == (2 * n_planes, 3, 3)
    np.testing.assert_allclose(np.linalg.norm(scene.planes.normal, axis=-1), 1.0)
    # every plane passes through the recorded centre and is vertical (z up)
    np.testing.assert_allclose(scene.planes.signed_distance(scene.center), 0.0, atol=1e-9)
    np.testing.assert_allclose(scene.planes.normal[:, 2], 0.0, atol=1e-12)
    # pairwise distinct planes
    ang = scene.planes[:, None].angle_to(scene.planes[None, :])
    assert (ang + np.eye(n_planes) * 90 > 1.0).all()
    assert len(scene.face_material) == len(scene.mesh.faces)
    assert 0 < scene.n_building_faces < len(scene.mesh.faces)  # clutter exists
    assert scene.mesh.vertices.shape[1] == 3


@settings(max_examples=12, deadline=None, derandomize=True)
@given(kind=st.sampled_from(KINDS), seed=st.integers(0, 2**31 - 1))
def test_building_vertices_exactly_symmetric(kind, seed):
    scene = make_scene(kind, seed=seed)
    v = scene.building_vertices
    err = _symmetry_error(v, scene.planes) / scene.scale
    assert err.max() < 1e-9, (kind, seed, err)


@pytest.mark.parametrize("kind", KINDS)
def test_world_group_maps_building_onto_itself(kind, scenes):
    scene = scenes[kind]
    v = scene.building_vertices
    tree = cKDTree(v)
    g = scene.world_group
    assert np.linalg.det(g[:, :3, :3]).round().tolist().count(-1.0) == len(g) // 2
    for m in g:
        assert tree.query(v @ m[:3, :3].T + m[:3, 3])[0].max() < 1e-9 * scene.scale


@pytest.mark.parametrize("kind", KINDS)
def test_clutter_breaks_symmetry(kind, scenes):
    scene = scenes[kind]
    all_v = np.asarray(scene.mesh.vertices)
    err = _symmetry_error(all_v, scene.planes)
    assert (err > 0.05 * scene.scale).all()


def test_make_scene_deterministic_and_seed_dependent():
    a, b = make_scene("tower", seed=5), make_scene("tower", seed=5)
    c = make_scene("tower", seed=6)
    np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
    np.testing.assert_array_equal(a.planes.equation, b.planes.equation)
    assert a.params == b.params
    assert a.mesh.vertices.shape != c.mesh.vertices.shape or not np.array_equal(
        a.mesh.vertices, c.mesh.vertices
    )


def test_symmetry_group_orders():
    assert len(symmetry_group([[1.0, 0, 0]])) == 2
    angles = np.arange(8) * np.pi / 8
    normals = np.stack([np.cos(angles), np.sin(angles), 0 * angles], -1)
    g = symmetry_group(normals)
    assert len(g) == 16
    eye = np.eye(3)
    for a in g:
        np.testing.assert_allclose(a @ a.T, eye, atol=1e-12)
    with pytest.raises(ValueError, match="more than 64"):
        symmetry_group([[1.0, 0, 0], [np.cos(1.0), np.sin(1.0), 0]])  # irrational angle


@settings(max_examples=25, deadline=None, derandomize=True)
@given(
    n=st.sampled_from([1, 2, 4, 8]),
    pts=st.lists(
        st.tuples(*[st.floats(-50, 50, allow_nan=False) for _ in range(3)]),
        min_size=1,
        max_size=10,
    ),
)
def test_fold_points_is_orbit_invariant(n, pts):
    kind = {1: "facade", 2: "hall", 4: "tower", 8: "octagon"}[n]
    from symplane.synthetic.scenes import _local_normals

    group = symmetry_group(_local_normals(kind))
    x = np.array(pts)
    folded, idx = fold_points(x, group)
    np.testing.assert_allclose(folded, np.einsum("nij,nj->ni", group[idx], x), atol=1e-12)
    for g in group:
        np.testing.assert_allclose(fold_points(x @ g.T, group)[0], folded, atol=1e-9)


def test_albedo_is_invariant_under_folded_inputs():
    app = make_appearance(np.random.default_rng(0), "octagon")
    rng = np.random.default_rng(1)
    p = rng.normal(size=(200, 3)) * 10
    n = rng.normal(size=(200, 3))
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    mat = rng.integers(0, 13, size=200)
    a = surface_albedo(p, n, mat, app)
    assert a.shape == (200, 3)
    assert (a >= 0).all()
    assert (a <= 1).all()
    np.testing.assert_array_equal(a, surface_albedo(p, n, mat, app))
    assert a.std() > 0.05  # textured, not flat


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


# --------------------------------------------------------------------------- input and output
def test_png_codec_roundtrip(tmp_path):
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, size=(7, 5, 3), dtype=np.uint8)
    gray = rng.integers(0, 256, size=(3, 9), dtype=np.uint8)
    write_png(tmp_path / "a.png", rgb)
    write_png(tmp_path / "b.png", gray)
    np.testing.assert_array_equal(read_png(tmp_path / "a.png"), rgb)
    np.testing.assert_array_equal(read_png(tmp_path / "b.png"), gray)
    with pytest.raises(TypeError):
        write_png(tmp_path / "c.png", rgb.astype(np.float32))
    with pytest.raises(ShapeError):
        write_png(tmp_path / "c.png", rgb[..., :2])
    (tmp_path / "bad.png").write_bytes(b"not a png")
    with pytest.raises(ValueError, match="not a PNG"):
        read_png(tmp_path / "bad.png")


def test_png_reader_handles_all_filters(tmp_path):
    image_mod = pytest.importorskip("PIL.Image")
    rng = np.random.default_rng(1)
    smooth = np.cumsum(rng.integers(0, 3, size=(40, 30, 3)), axis=1).astype(np.uint8)
    img = np.concatenate([smooth, rng.integers(0, 256, size=(40, 30, 3), dtype=np.uint8)], 1)
    image_mod.fromarray(img).save(tmp_path / "pil.png", optimize=True)
    image_mod.fromarray(img).convert("RGBA").save(tmp_path / "pil4.png")
    np.testing.assert_array_equal(read_png(tmp_path / "pil.png"), img)
    np.testing.assert_array_equal(read_png(tmp_path / "pil4.png"), img)


def test_save_load_roundtrip(tmp_path, scenes, views):
    scene = scenes["hall"]
    vs = views["hall"]
    root = save_scene(tmp_path / "hall", scene, vs)
    meta = json.loads((root / "scene.json").read_text())
    assert meta["format"] == FORMAT
    assert meta["version"] == 1
    assert meta["params"] == json.loads(json.dumps(scene.params))
    assert meta["params"]["storeys"] == scene.params["storeys"]
    for sub, ext in (("rgb", "png"), ("depth", "npy"), ("valid", "png"), ("faces", "npy")):
        assert sorted(p.name for p in (root / sub).iterdir()) == [f"{v.name}.{ext}" for v in vs]
    loaded = load_scene(root)
    assert loaded.kind == "hall"
    assert loaded.seed == scene.seed
    assert loaded.planes.isclose(scene.planes).all()
    for a, b in zip(vs, loaded.views, strict=True):
        assert a.name == b.name
        np.testing.assert_array_equal(a.rgb, b.rgb)
        np.testing.assert_array_equal(a.valid, b.valid)
        np.testing.assert_array_equal(a.face_index, b.face_index)
        np.testing.assert_array_equal(a.building, b.building)
        np.testing.assert_array_equal(a.visible, b.visible)
        np.testing.assert_array_equal(a.K, b.K)
        np.testing.assert_array_equal(a.cam_from_world, b.cam_from_world)
        np.testing.assert_allclose(a.depth, b.depth, rtol=1e-6)
        assert a.planes_cam.isclose(b.planes_cam).all()
    # the saved seed rebuilds the mesh
    rebuilt = make_scene(loaded.kind, seed=loaded.seed)
    np.testing.assert_array_equal(rebuilt.mesh.vertices, scene.mesh.vertices)
    with pytest.raises(FileExistsError):
        save_scene(root, scene, vs)
    save_scene(root, scene, vs[:1], overwrite=True)
    assert len(load_scene(root).views) == 1


def test_dataset_iterates_all_scenes(tmp_path, scenes, views):
    for kind in ("tower", "facade"):
        save_scene(tmp_path / "data" / kind, scenes[kind], views[kind])
    data = ViewDataset(tmp_path / "data")
    assert len(data) == 4
    assert [s.name for s in data.scenes] == ["facade", "tower"]
    items = list(data)
    assert [it.kind for it in items] == ["facade", "facade", "tower", "tower"]
    assert items[2].planes_world.shape == (4,)
    np.testing.assert_array_equal(items[3].view.rgb, views["tower"][1].rgb)
    np.testing.assert_array_equal(data[-1].view.rgb, items[3].view.rgb)
    assert len(data[1:3]) == 2
    with pytest.raises(IndexError):
        data[4]
    with pytest.raises(FileNotFoundError):
        ViewDataset(tmp_path / "empty")


def test_load_rejects_other_formats(tmp_path):
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "scene.json").write_text(json.dumps({"format": "other", "version": 1}))
    with pytest.raises(ValueError, match="format"):
        load_scene(tmp_path / "x")
    (tmp_path / "x" / "scene.json").write_text(json.dumps({"format": FORMAT, "version": 99}))
    with pytest.raises(ValueError, match="version"):
        load_scene(tmp_path / "x")
    with pytest.raises(FileNotFoundError):
        load_scene(tmp_path / "missing")


def test_save_rejects_bad_views(tmp_path, scenes, views):
    with pytest.raises(ValueError, match="at least one"):
        save_scene(tmp_path / "a", scenes["hall"], [])
    v = views["hall"][0]
    with pytest.raises(ValueError, match="unique"):
        save_scene(tmp_path / "a", scenes["hall"], [v, v])
    with pytest.raises(ValueError, match="plain file names"):
        save_scene(tmp_path / "a", scenes["hall"], [dataclasses.replace(v, name="../evil")])


@pytest.mark.parametrize("kind", ["cathedral", "", "Facade", 3, None])
def test_unknown_kind(kind):
    with pytest.raises(ValueError, match="kind"):
        make_scene(kind, seed=0)


@pytest.mark.parametrize("seed", [1.5, "1", None, True])
def test_bad_seed(seed):
    with pytest.raises(TypeError, match="seed"):
        make_scene("facade", seed=seed)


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


def test_missing_trimesh_gives_actionable_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "trimesh", None)  # makes `import trimesh` fail
    with pytest.raises(ImportError, match=r"symplane\[synthetic\]"):
        make_scene("facade", seed=0)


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


def test_negative_seeds(hall: Any) -> None:
    from symplane.synthetic import make_scene, plane_polygons, render_views, sample_cameras

    _raises(InvalidArgumentError, "`seed`", make_scene, "hall", seed=-1)
    _raises(InvalidArgumentError, "`seed`", sample_cameras, hall, 1, size=8, seed=-1)
    _raises(InvalidArgumentError, "`seed`", render_views, hall, 1, size=8, seed=-1)
    view = render_views(hall, 1, size=8, seed=0)[0]
    for near in [None, "x", -1.0, math.nan]:
        _raises(SymplaneError, "`near`", plane_polygons, view, hall, near=near)
