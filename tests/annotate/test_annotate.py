from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from support.annotate_inputs import small_frame, small_scene
from support.errors import names

from symplane import Plane, fit_plane, reflect
from symplane.annotate import (
    AnnotationInputError,
    CandidateSettings,
    Frame,
    ImagePair,
    SceneImages,
    SiftMatcher,
    annotate_many,
    annotate_scene,
    candidate_planes,
    extract_features,
    find_scenes,
    frame_labels,
    image_labels,
    is_synthetic_folder,
    lift,
    lift_depth,
    lift_sparse,
    list_images,
    load_scene_images,
    load_synthetic,
    read_image,
    read_index,
    scene_from_views,
    select_pairs,
)
from symplane.camera import (
    flip_image,
    intrinsics_matrix,
    invert_pose,
    project_points,
)
from symplane.errors import ArgumentTypeError, InvalidArgumentError, SymplaneError

cv2 = pytest.importorskip("cv2")


# --------------------------------------------------------------------------- helpers
def _angle_deg(a: Plane[Any], b: Plane[Any]) -> float:
    return math.degrees(
        math.acos(min(1.0, abs(float(np.asarray(a.normal) @ np.asarray(b.normal)))))
    )


def _offset_gap(a: Plane[Any], b: Plane[Any]) -> float:
    sgn = 1.0 if float(np.asarray(a.normal) @ np.asarray(b.normal)) >= 0 else -1.0
    return abs(sgn * float(a.offset) - float(b.offset))


def recovery_report(
    kind: str, n_views: int = 12, size: tuple[int, int] = (240, 320)
) -> dict[str, Any]:
    """Run the pipeline on one synthetic kind and compare with the ground truth."""
    synth = pytest.importorskip("symplane.synthetic")
    pytest.importorskip("trimesh")
    scene = synth.make_scene(kind, seed=0)
    views = synth.render_views(scene, n_views, size=size, seed=0)
    s = scene_from_views(views, reference_planes=scene.planes)
    ann = annotate_scene(s, executor="serial")
    # A GT plane is supported by the views when at least two of them see it (ArchSym rule).
    vis = np.stack([v.visible for v in views]).sum(axis=0)
    gt = scene.planes
    tol_off = 0.01 * scene.scale
    matched: dict[int, int] = {}
    errors = []
    for g in range(gt.shape[0]):
        best = None
        for k, a in enumerate(ann.annotations):
            ang, off = _angle_deg(a.plane, gt[g]), _offset_gap(a.plane, gt[g])
            if ang <= 1.0 and off <= tol_off and (best is None or a.support > best[1]):
                best = (k, a.support, ang, off)
        if best is not None:
            matched[g] = best[0]
            errors.append((g, best[2], best[3] / scene.scale, best[1]))
    true_idx = set(matched.values())
    spurious = [a.support for k, a in enumerate(ann.annotations) if k not in true_idx]
    weakest = min((ann.annotations[k].support for k in true_idx), default=0.0)
    return {
        "kind": kind,
        "supported": [g for g in range(gt.shape[0]) if vis[g] >= 2],
        "matched": matched,
        "errors": errors,
        "spurious": spurious,
        "weakest": weakest,
        "annotation": ann,
        "scene": scene,
        "views": views,
    }


# --------------------------------------------------------------------------- synthetic recovery
@pytest.mark.parametrize("kind", ["facade", "hall", "tower", "octagon"])
def test_recovers_every_supported_plane_from_12_views(kind: str) -> None:
    r = recovery_report(kind)
    assert r["supported"], "every kind has at least one plane seen twice"
    for g in r["supported"]:
        assert g in r["matched"], f"{kind}: GT plane {g} not recovered within 1° and 1 % scale"
    for _, ang, rel_off, _ in r["errors"]:
        assert ang <= 1.0
        assert rel_off <= 0.01
    # No spurious plane stronger than a third of the weakest true one.
    assert all(w <= r["weakest"] / 3 for w in r["spurious"]), (r["spurious"], r["weakest"])
    ann = r["annotation"]
    # Provenance: every member pair is accepted and points back to frames of the scene.
    for a in ann.annotations:
        for i in a.members:
            c = ann.candidates[int(i)]
            assert c.accepted
            assert c.names[0] in ann.names
            assert c.names[1] in ann.names
            assert c.n_inliers == len(c.residuals) == len(c.uv_query)
    assert np.all(np.diff(ann.support) <= 0)


def test_non_symmetric_control_has_no_plane() -> None:
    # Random-texture images of a random surface: flip matches do not agree on any plane.
    rng = np.random.default_rng(3)
    frames = []
    for i in range(4):
        img = cv2.GaussianBlur((rng.random((160, 200, 3)) * 255).astype(np.uint8), (3, 3), 0)
        depth = rng.uniform(5, 10, size=(160, 200))
        pose = np.eye(4)
        pose[:3, 3] = rng.normal(size=3)
        frames.append(
            Frame(
                f"r{i}",
                intrinsics_matrix(150, 150, 99.5, 79.5),
                pose,
                200,
                160,
                image=img,
                depth=depth,
            )
        )
    s = SceneImages(frames, np.zeros((0, 3)))
    ann = annotate_scene(s, executor="serial", n_neighbors=3)
    assert len(ann.annotations) == 0


# --------------------------------------------------------------------------- components
def test_flip_matches_map_back_to_mirror_points() -> None:
    # A frontal image of a mirror-symmetric textured plane: features at u match flip(u).
    rng = np.random.default_rng(0)
    half = cv2.GaussianBlur((rng.random((120, 80)) * 255).astype(np.uint8), (3, 3), 0)
    img = np.concatenate([half, half[:, ::-1]], axis=1)
    img3 = np.stack([img] * 3, -1)
    m = SiftMatcher().match(img3, flip_image(img3))
    assert len(m) > 30
    # Flipped pixel b -> W-1-b in the original; the mirror of u about the axis (W-1)/2 is W-1-u,
    # so the match relation is b ≈ a for a symmetric image (identity up to localisation).
    assert np.median(np.abs(m.uv_a - m.uv_b)) < 1.0


@pytest.fixture(scope="module")
def facade_scene() -> Any:
    synth = pytest.importorskip("symplane.synthetic")
    pytest.importorskip("trimesh")
    scene = synth.make_scene("facade", seed=1)
    return scene, scene_from_views(synth.render_views(scene, 4, size=(240, 320), seed=1))


def test_candidate_planes_rejects_thin_evidence(facade_scene: Any) -> None:
    _scene, s = facade_scene
    strict = CandidateSettings(min_inliers=100000)
    cands = candidate_planes(s, select_pairs(len(s), n_neighbors=1), settings=strict)
    assert cands
    assert not any(c.accepted for c in cands)
    assert all(c.status != "accepted" for c in cands)
    ok = candidate_planes(s, [ImagePair(0, 1)])[0]
    assert ok.accepted
    assert ok.n_inliers >= 12
    assert ok.rms < 0.02 * s.scale()
    # Residuals are |X_i - R(X_j)| of the kept correspondences.
    np.testing.assert_allclose(
        ok.residuals,
        np.linalg.norm(ok.points_query - np.asarray(reflect(ok.points_flipped, ok.plane)), axis=1),
    )


def test_executors_agree(facade_scene: Any) -> None:
    _, s = facade_scene
    serial = annotate_scene(s, executor="serial", n_neighbors=2)
    with ThreadPoolExecutor(2) as pool:
        threaded = annotate_scene(s, executor=pool, n_neighbors=2)
    pooled = annotate_scene(s, executor="process", n_workers=2, n_neighbors=2)
    for other in (threaded, pooled):
        assert len(other.annotations) == len(serial.annotations) >= 1
        assert bool(other.planes.isclose(serial.planes, angle_tol_deg=1e-6, offset_tol=1e-9).all())
        assert [c.status for c in other.candidates] == [c.status for c in serial.candidates]
    with pytest.raises(ValueError, match="executor"):
        annotate_scene(s, executor="cluster", n_neighbors=1)  # type: ignore[arg-type]


def test_dihedral_completion_adds_missing_planes() -> None:
    # Only 3 of the 4 tower planes are given as explicit pairs; completion adds the fourth.
    r = recovery_report("tower", n_views=8)
    ann = r["annotation"]
    observed = ann.planes
    assert observed.shape[0] == 4
    synth = pytest.importorskip("symplane.synthetic")
    scene = r["scene"]
    s = scene_from_views(r["views"])
    keep = list(
        ann.annotations[0].members.tolist()
        + ann.annotations[1].members.tolist()
        + ann.annotations[2].members.tolist()
    )
    pairs = [ann.candidates[i].pair for i in keep]
    full = annotate_scene(s, executor="serial", pairs=pairs, dihedral=True)
    done = [a for a in full.annotations if a.completed]
    assert len(done) >= 1
    assert all(a.support == 0.0 for a in done)
    for a in done:
        assert min(_angle_deg(a.plane, scene.planes[g]) for g in range(4)) < 1.0
    assert synth is not None


# --------------------------------------------------------------------------- exports
def test_json_schema_and_viz(facade_scene: Any, tmp_path: Path) -> None:
    from symplane.annotate.export import (
        export_scene_3d,
        read_annotation_json,
        save_plane_overlays,
        write_annotation_json,
    )

    _, s = facade_scene
    ann = annotate_scene(s, executor="serial", n_neighbors=2)
    doc = read_annotation_json(write_annotation_json(tmp_path / "p.json", ann, s))
    assert doc["format"] == "symplane-annotation"
    assert doc["version"] == 1
    sup = [p["support"] for p in doc["planes"]]
    assert sup == sorted(sup, reverse=True)
    assert len(sup) == len(ann.annotations)
    for p, a in zip(doc["planes"], ann.annotations, strict=True):
        assert np.allclose(p["normal"], np.asarray(a.plane.normal))
        assert p["offset"] == pytest.approx(float(a.plane.offset))
    assert len(doc["pairs"]) == len(ann.candidates)
    assert len(doc["images"]) == len(s)
    pngs = save_plane_overlays(s, ann, tmp_path / "viz")
    assert len(pngs) == len(s)
    img = cv2.imread(str(pngs[0]))
    assert img is not None
    assert img.shape[:2] == (240, 320)
    assert not np.array_equal(img[:, :, ::-1], s.frames[0].image)  # something was drawn
    trimesh = pytest.importorskip("trimesh")
    for suffix in (".glb", ".ply"):
        path = export_scene_3d(s, ann, tmp_path / f"scene{suffix}")
        loaded = trimesh.load(path)
        assert path.stat().st_size > 1000
        assert loaded is not None
    with pytest.raises(ValueError, match="suffix"):
        export_scene_3d(s, ann, tmp_path / "scene.obj")


def test_missing_files_are_named_by_their_reader(tmp_path: Path) -> None:
    from symplane.annotate import read_image
    from symplane.annotate.export import read_annotation_json
    from symplane.synthetic import read_png

    missing = tmp_path / "nope.png"
    with pytest.raises(FileNotFoundError, match=r"read_png: .*nope\.png"):
        read_png(missing)
    with pytest.raises(FileNotFoundError, match=r"read_annotation_json: .*nope\.png"):
        read_annotation_json(missing)
    with pytest.raises(AnnotationInputError, match=r"read_image: .*does not exist"):
        read_image(missing)


def test_candidate_planes_given_resolved_settings_matches_its_defaults(facade_scene: Any) -> None:
    # annotate_scene hands its resolved matcher, thresholds, scale and features down;
    # candidate_planes called alone resolves the same defaults itself.
    from symplane.annotate import extract_features

    _, s = facade_scene
    pairs = [ImagePair(0, 1), ImagePair(1, 1)]
    alone = candidate_planes(s, pairs)
    m = SiftMatcher()
    fa, fb, _ = extract_features(s, m)
    given = candidate_planes(
        s, pairs, matcher=m, features=(fa, fb), settings=CandidateSettings(), scale=s.scale()
    )
    assert [c.status for c in given] == [c.status for c in alone]
    for a, b in zip(alone, given, strict=True):
        assert a.n_inliers == b.n_inliers
        np.testing.assert_array_equal(a.residuals, b.residuals)


# --------------------------------------------------------------------------- real photos
@pytest.fixture(scope="module")
def berlin(data_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Any:
    pytest.importorskip("pycolmap")
    folder = data_dir / "berlin"
    if not folder.is_dir():
        pytest.skip(f"{folder} is absent")
    from symplane.annotate.colmap import run_sfm

    s = run_sfm(folder, tmp_path_factory.mktemp("sfm"), max_image_size=1024)
    # The default: dense depth from plane-sweep stereo, as the paper lifts the matches.
    ann = annotate_scene(s, matcher=SiftMatcher(max_size=1024, n_features=8000), executor="serial")
    return s, ann


@pytest.fixture(scope="module")
def berlin_sparse(berlin: Any) -> Any:
    """The same photos lifted with the SfM points only (``depth="sparse"``)."""
    s, _ = berlin
    matcher = SiftMatcher(max_size=1024, n_features=8000)
    return annotate_scene(s, matcher=matcher, executor="serial", depth="sparse")


#: The portal's vertical axis (centre of the door and of the mosaic above it), measured by hand on
#: the three photos as a fraction of the image width at mid-height.
BERLIN_PORTAL_AXIS = {"01.jpg": 0.49, "02.jpg": 0.52, "03.jpg": 0.49}


@pytest.mark.realdata
def test_berlin_sfm_registers_every_image(berlin: Any) -> None:
    s, _ = berlin
    assert s.metadata["n_registered"] == s.metadata["n_images"] == 3
    assert s.metadata["n_points"] > 500


@pytest.mark.realdata
def test_berlin_one_dominant_plane_consistent_across_pairs(berlin: Any) -> None:
    _s, ann = berlin
    assert len(ann.annotations) >= 1
    top = ann.annotations[0]
    rest = ann.support[1:]
    assert top.n_pairs >= 6  # of the 9 pairs (3 within-view, 6 cross-view)
    assert all(w <= top.support / 3 for w in rest)
    assert top.angle_spread_deg < 2.0
    assert top.offset_spread < 0.05
    # Within-view and cross-view pairs both contribute.
    kinds = {ann.candidates[int(i)].pair.within_view for i in top.members}
    assert kinds == {True, False}


@pytest.mark.realdata
def test_berlin_plane_is_the_portal_mirror(berlin: Any) -> None:
    from scipy.spatial import cKDTree

    s, ann = berlin
    plane = ann.planes[0]
    n = np.asarray(plane.normal)
    pts = s.points
    # 1. Vertical, and perpendicular to the facade (the dominant plane of the points).
    up = np.mean([-invert_pose(f.cam_from_world)[:3, 1] for f in s.frames], axis=0)
    up /= np.linalg.norm(up)
    facade = fit_plane(pts)
    fn = np.asarray(facade.normal)
    assert abs(n @ up) < math.sin(math.radians(5))
    assert abs(n @ fn) < math.sin(math.radians(5))
    # 2. Its intersection with the facade projects onto the portal's vertical axis in each image.
    direction = np.cross(n, fn)
    direction /= np.linalg.norm(direction)
    x0 = np.linalg.solve(
        np.stack([n, fn, direction]), [-float(plane.offset), -float(facade.offset), 0]
    )
    line = x0 + np.outer(np.linspace(-3, 3, 601) * s.scale(), direction)
    for f in s.frames:
        pr = project_points(line, f.K, f.cam_from_world)
        uv = pr.uv[pr.in_front]
        mid = uv[np.argmin(np.abs(uv[:, 1] - f.height / 2))]
        assert abs(mid[0] / f.width - BERLIN_PORTAL_AXIS[f.name]) < 0.05, f.name
        du = uv[-1] - uv[0]
        assert math.degrees(math.atan2(abs(du[0]), abs(du[1]))) < 10.0  # near-vertical in image
    # 3. Reflecting the points across it lands them near other points, unlike random planes.
    tree = cKDTree(pts)
    spacing = float(np.median(tree.query(pts, k=2)[0][:, 1]))

    def mirror_error(p: Plane[Any]) -> float:
        return float(np.median(tree.query(np.asarray(reflect(pts, p)))[0])) / spacing

    found = mirror_error(plane)
    rng = np.random.default_rng(0)
    centre = pts.mean(axis=0)
    control = [
        mirror_error(Plane.from_point_normal(centre, rng.normal(size=3))) for _ in range(100)
    ]
    assert found < 0.75 * min(control), (found, min(control))


def _mirror_error(pts: np.ndarray, plane: Plane[Any]) -> float:
    """Median distance from each reflected point to the nearest point, in point spacings."""
    from scipy.spatial import cKDTree

    tree = cKDTree(pts)
    spacing = float(np.median(tree.query(pts, k=2)[0][:, 1]))
    return float(np.median(tree.query(np.asarray(reflect(pts, plane)))[0])) / spacing


@pytest.mark.realdata
def test_berlin_dense_depth_meets_the_goals(berlin: Any) -> None:
    s, ann = berlin
    assert ann.depth is not None
    assert ann.depth.source == "stereo"
    assert ann.depth.median_coverage >= 0.5  # of the full pixel grid
    errors = []
    for f, m in zip(s.frames, ann.depth.maps, strict=True):
        h, w = m.shape
        uv = (f.sparse.uv + 0.5) * np.array([w / f.width, h / f.height]) - 0.5
        z = f.sparse.xyz @ f.cam_from_world[2, :3] + f.cam_from_world[2, 3]
        r = np.rint(uv).astype(int)
        zm = m[np.clip(r[:, 1], 0, h - 1), np.clip(r[:, 0], 0, w - 1)]
        errors.append(np.abs(zm[zm > 0] - z[zm > 0]) / z[zm > 0])
    assert np.median(np.concatenate(errors)) < 0.01


@pytest.mark.realdata
def test_berlin_dense_plane_is_at_the_sparse_angle_or_better(
    berlin: Any, berlin_sparse: Any
) -> None:
    s, dense = berlin
    sparse = berlin_sparse
    assert sparse.depth is None
    assert dense.annotations
    assert sparse.annotations
    nd = np.asarray(dense.planes[0].normal)
    ns = np.asarray(sparse.planes[0].normal)
    assert math.degrees(math.acos(min(1.0, abs(float(nd @ ns))))) < 1.0
    # As good a mirror of the reconstruction (5 % slack for the SfM points' own noise).
    assert _mirror_error(s.points, dense.planes[0]) <= 1.05 * _mirror_error(
        s.points, sparse.planes[0]
    )
    # Dense depth lifts more matches in every pair, at least twice as many in the median.
    lifted_d = np.array([c.n_lifted for c in dense.candidates])
    lifted_s = np.array([c.n_lifted for c in sparse.candidates])
    assert [c.pair for c in dense.candidates] == [c.pair for c in sparse.candidates]
    assert (lifted_d >= lifted_s).all()
    assert np.median(lifted_d / np.maximum(lifted_s, 1)) >= 2.0


# --------------------------------------------------------------------------- object types
@pytest.mark.parametrize("bad", [None, {"a": 1}, "abc", 1, []])
def test_wrong_objects_named(bad: Any) -> None:
    uv = np.zeros((1, 2))
    for call, arg in [
        (lambda: lift(bad, uv), "frame"),
        (lambda: lift_depth(bad, uv), "frame"),
        (lambda: lift_sparse(bad, uv), "frame"),
        (lambda: frame_labels(Plane([1.0, 0, 0], 0.0), bad), "frame"),
        (lambda: frame_labels(bad, small_frame()), "planes"),
        (lambda: image_labels(bad, small_scene()), "annotation"),
        (lambda: SiftMatcher().match_features(bad, bad), "a"),
        (lambda: extract_features(small_scene(), bad), "matcher"),
        (lambda: candidate_planes(small_scene(), [], matcher=bad), "matcher"),
        (lambda: candidate_planes(small_scene(), [], settings=bad), "settings"),
        (lambda: annotate_scene(small_scene(), matcher=bad, pairs=[]), "matcher"),
        (lambda: annotate_scene(small_scene(), settings=bad, pairs=[]), "settings"),
    ]:
        if bad is None and arg in ("matcher", "settings"):
            continue  # None is their documented default
        with pytest.raises(ArgumentTypeError) as err:
            call()
        assert names(err, arg), (arg, str(err.value))


# --------------------------------------------------------------------------- paths
@pytest.mark.parametrize("bad", [None, -1, 2.5, True, 1 + 1j, ""])
def test_path_arguments(bad: Any) -> None:
    for call, arg in [
        (lambda: read_image(bad), "path"),
        (lambda: list_images(bad), "folder"),
        (lambda: is_synthetic_folder(bad), "folder"),
        (lambda: find_scenes(bad), "root"),
        (lambda: read_index(bad), "path"),
        (lambda: load_synthetic(bad), "path"),
        (lambda: load_scene_images(bad), "folder"),
        (lambda: annotate_many(bad, "out", progress=False), "scenes"),
        (lambda: annotate_many(".", bad, progress=False), "out_dir"),
    ]:
        with pytest.raises(InvalidArgumentError) as err:
            call()
        assert names(err, arg), (arg, str(err.value))


def test_folder_errors_name_the_argument(tmp_path: Path) -> None:
    with pytest.raises(SymplaneError, match="`folder`"):
        list_images(tmp_path)
    with pytest.raises(SymplaneError, match="`folder`"):
        load_scene_images(tmp_path / "missing")
