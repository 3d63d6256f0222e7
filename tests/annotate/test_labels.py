"""Per-image labels (symplane.annotate.labels): planes in each camera and their Alg. 1 visibility.

Checked on rendered scenes against the renderer's ground truth (``View.planes_cam``,
``View.visible``), with dense depth, with sparse points only, and through the JSON export.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from support.annotate_inputs import small_frame, small_scene

from symplane import Plane
from symplane.annotate import (
    Frame,
    PlaneAnnotation,
    SceneAnnotation,
    SceneImages,
    SparseGeometry,
    load_synthetic,
    scene_from_views,
)
from symplane.annotate.export import annotation_to_dict, read_annotation_json, write_annotation_json
from symplane.annotate.labels import ImageLabels, frame_labels, image_labels
from symplane.camera import scale_intrinsics
from symplane.errors import InvalidArgumentError, SymplaneError
from symplane.visibility import visible_planes

trimesh = pytest.importorskip("trimesh")

from symplane.synthetic import make_scene, render_views, save_scene  # noqa: E402

KINDS = ("facade", "hall", "tower", "octagon")
SIZE = (48, 64)  # small views: the whole module renders in about a second


def _annotation(planes: Plane[Any], names: list[str]) -> SceneAnnotation:
    """An annotation whose planes are given (isolates the labels from plane detection)."""
    none = np.zeros(0, np.int64)
    anns = [PlaneAnnotation(planes[i], 10.0, 1, none) for i in range(planes.shape[0])]
    return SceneAnnotation(anns, [], none, 1.0, names)


@pytest.fixture(scope="module")
def rendered() -> list[tuple[Any, list[Any]]]:
    out = []
    for i, kind in enumerate(KINDS):
        scene = make_scene(kind, seed=i)
        out.append((scene, render_views(scene, 6, size=SIZE, seed=i, variety="wide")))
    return out


def _sparse_frame(frame: Frame, view: Any, rng: np.random.Generator, rate: float) -> Frame:
    """The frame without its depth, with SfM-like points: a random ``rate`` of the valid pixels.

    Keypoints get sub-pixel jitter (under half a pixel, so each stays in its pixel).
    """
    rows, cols = np.nonzero(view.valid & (rng.random(view.valid.shape) < rate))
    uv = np.stack([cols, rows], axis=1) + rng.uniform(-0.45, 0.45, (len(rows), 2))
    xyz = view.points_world()[rows, cols]
    sparse = SparseGeometry(uv, xyz, np.arange(len(rows), dtype=np.int64))
    return dataclasses.replace(frame, depth=None, valid=None, sparse=sparse)


# --------------------------------------------------------------------------- dense depth
def test_dense_labels_are_the_renderers_ground_truth(rendered: Any) -> None:
    n_false = n_total = 0
    for scene, views in rendered:
        s = scene_from_views(views)
        # Mixed signs: the labels keep the annotation's sign, visibility does not depend on it.
        signs = np.where(np.arange(scene.planes.shape[0]) % 2 == 0, 1.0, -1.0)
        planes = Plane.from_unit(
            np.asarray(scene.planes.normal) * signs[:, None],
            np.asarray(scene.planes.offset) * signs,
            validate=False,
        )
        labels = image_labels(_annotation(planes, s.names), s)
        assert [lab.name for lab in labels] == [v.name for v in views]
        for lab, view in zip(labels, views, strict=True):
            assert lab.source == "depth"
            assert lab.planes_cam.shape == view.planes_cam.shape
            # Sign convention: the annotation's world sign moved by the pose, so planes stored
            # with the scene's sign come out as View.planes_cam, and flipped ones flipped.
            want_n = np.asarray(view.planes_cam.normal) * signs[:, None]
            want_d = np.asarray(view.planes_cam.offset) * signs
            np.testing.assert_allclose(np.asarray(lab.planes_cam.normal), want_n, atol=1e-12)
            np.testing.assert_allclose(np.asarray(lab.planes_cam.offset), want_d, atol=1e-9)
            # Same depth, same thresholds, same rule: exact agreement.
            np.testing.assert_array_equal(lab.visible, view.visible)
            n_false += int((~view.visible).sum())
            n_total += view.visible.size
    assert 0 < n_false < n_total  # both verdicts occur, so the agreement means something


def test_dense_labels_on_a_downscaled_depth_map(rendered: Any) -> None:
    """A depth map at a uniform downscale of its image (as dense stereo writes them) is read
    with K scaled to it: the frame of a twice-as-large image gives the same labels."""
    n_visible = 0
    for scene, views in rendered:
        s = scene_from_views(views)
        for f, view in zip(s.frames, views, strict=True):
            big = dataclasses.replace(
                f, K=scale_intrinsics(f.K, (2.0, 2.0)), width=2 * f.width, height=2 * f.height
            )
            lab = frame_labels(scene.planes, big)
            np.testing.assert_array_equal(lab.visible, view.visible)
            n_visible += int(view.visible.sum())
    assert n_visible > 0


def test_dense_labels_with_explicit_thresholds(rendered: Any) -> None:
    scene, _ = rendered[3]
    crop, min_pixels, frac = 0.7, 600, 0.2
    views = render_views(
        scene, 6, size=SIZE, seed=9, crop=crop, min_pixels=min_pixels, min_side_fraction=frac
    )
    s = scene_from_views(views)
    labels = image_labels(scene.planes, s, crop=crop, min_pixels=min_pixels, min_fraction=frac)
    for lab, view, f in zip(labels, views, s.frames, strict=True):
        np.testing.assert_array_equal(lab.visible, view.visible)
        assert lab.min_points == min_pixels
        # The public Alg. 1 in the world frame agrees too.
        world = visible_planes(
            scene.planes,
            depth=f.depth,
            intrinsics=f.K,
            cam_from_world=f.cam_from_world,
            valid=f.valid,
            crop=crop,
            min_pixels=min_pixels,
            min_fraction=frac,
        )
        np.testing.assert_array_equal(lab.visible, world)


def test_saved_scene_labels(rendered: Any, tmp_path: Path) -> None:
    """Through save_scene / load_synthetic (depth stored as float32): the dataset path."""
    agree = total = 0
    for i, (scene, views) in enumerate(rendered):
        s = load_synthetic(save_scene(tmp_path / f"s{i}", scene, views))
        assert s.reference_planes is not None
        for lab, view in zip(image_labels(s.reference_planes, s), views, strict=True):
            agree += int((lab.visible == view.visible).sum())
            total += view.visible.size
    # float32 depth could move a pixel across a plane; on these scenes it moves none.
    assert agree == total


# --------------------------------------------------------------------------- sparse points
def test_sparse_labels_mostly_agree(rendered: Any) -> None:
    rng = np.random.default_rng(0)
    agree = total = 0
    for scene, views in rendered:
        s = scene_from_views(views)
        frames = [_sparse_frame(f, v, rng, 0.1) for f, v in zip(s.frames, views, strict=True)]
        labels = image_labels(scene.planes, dataclasses.replace(s, frames=frames))
        for lab, view, f in zip(labels, views, frames, strict=True):
            assert lab.source == "sparse"
            assert f.sparse is not None
            # The count threshold is min_pixels at the image's point density.
            n_img = len(f.sparse)
            px = max(1, min(1000, int(np.ceil(1000.0 * f.height * f.width / 1e6))))
            assert lab.min_points == int(np.ceil(px * n_img / (f.height * f.width)))
            np.testing.assert_allclose(
                np.asarray(lab.planes_cam.normal), np.asarray(view.planes_cam.normal)
            )
            agree += int((lab.visible == view.visible).sum())
            total += view.visible.size
    # Measured: 89 of 90 verdicts (98.9 %) agree; about 300 points per image here. At 2 % of
    # the pixels (~60 points) 82-89 of 90, at 0.5 % (~15 points) 73-75 of 90.
    assert agree / total >= 0.95


def _one_frame(uv: Any, xyz: Any, ids: Any = None) -> Frame:
    k = np.array([[50.0, 0, 49.5], [0, 50.0, 49.5], [0, 0, 1]])
    ids = np.arange(len(uv), dtype=np.int64) if ids is None else np.asarray(ids)
    sparse = SparseGeometry(np.asarray(uv, float), np.asarray(xyz, float), ids)
    return Frame("f", k, np.eye(4), 100, 100, sparse=sparse)


def test_sparse_rule_details() -> None:
    plane = Plane([1.0, 0.0, 0.0], 0.0)  # x = 0: splits the image down the middle
    # 20 points in the crop, half on each side, plus 2000 outside the crop (columns < 10).
    u_in = np.r_[np.full(10, 30.0), np.full(10, 70.0)]
    uv_in = np.stack([u_in, np.full(20, 50.0)], 1)
    xyz_in = np.stack([(u_in - 49.5) / 25, np.zeros(20), np.full(20, 2.0)], 1)
    uv_out = np.stack([np.full(2000, 3.0), np.linspace(0, 99, 2000)], 1)
    xyz_out = np.stack([np.full(2000, -1.0), np.zeros(2000), np.full(2000, 2.0)], 1)
    f = _one_frame(np.r_[uv_in, uv_out], np.r_[xyz_in, xyz_out])
    lab = frame_labels(plane, f)
    # 2020 points over 10**4 pixels, min_pixels ceil(1000 * 1e4 / 1e6) = 10: 3 points needed.
    assert (lab.source, lab.n_points, lab.min_points) == ("sparse", 20, 3)
    assert lab.visible.tolist() == [True]
    # The same crop with most of the image's points: the crop is now too sparse.
    assert not frame_labels(plane, f, min_pixels=1000).visible[0]  # needs 202 points
    # One point seen twice counts once; points behind the camera or off the image not at all.
    dup = _one_frame(
        np.r_[uv_in, uv_in[:1], [[50.0, 50.0], [150.0, 50.0]]],
        np.r_[xyz_in, xyz_in[:1], [[0.5, 0, -2.0], [0.5, 0, 2.0]]],
        np.r_[np.arange(20), 0, 20, 21],
    )
    assert frame_labels(plane, dup).n_points == 20
    # A side below min_fraction: 1 point of 20 on the positive side.
    one_side = _one_frame(uv_in, np.r_[xyz_in[:10], xyz_in[:9], xyz_in[10:11]])
    assert frame_labels(plane, one_side, min_fraction=0.06).visible.tolist() == [False]
    assert frame_labels(plane, one_side, min_fraction=0.05).visible.tolist() == [True]


def test_no_geometry_and_bad_thresholds() -> None:
    k = np.array([[50.0, 0, 49.5], [0, 50.0, 49.5], [0, 0, 1]])
    scene = SceneImages([Frame("a", k, np.eye(4), 100, 100)], np.zeros((0, 3)))
    (lab,) = image_labels(Plane(np.eye(3), [0.0, 1.0, 2.0]), scene)
    assert (lab.source, lab.n_points, lab.visible.tolist()) == ("none", 0, [False] * 3)
    assert lab.planes_cam.shape == (3,)
    for kwargs in ({"crop": 0.0}, {"min_pixels": -1}, {"min_fraction": 0.6}):
        with pytest.raises(InvalidArgumentError):
            image_labels(Plane(np.eye(3), [0.0, 1.0, 2.0]), scene, **kwargs)


# --------------------------------------------------------------------------- JSON
def test_json_round_trip(rendered: Any, tmp_path: Path) -> None:
    scene, views = rendered[2]
    s = scene_from_views(views)
    ann = _annotation(scene.planes.canonical(), s.names)
    doc = read_annotation_json(write_annotation_json(tmp_path / "p.json", ann, s))
    labels = image_labels(ann, s)
    assert len(doc["images"]) == len(s)
    for rec, lab, view in zip(doc["images"], labels, views, strict=True):
        assert list(rec) == [
            "name",
            "width",
            "height",
            "K",
            "cam_from_world",
            "planes_cam",
            "visible",
            "visibility_source",
        ]
        assert rec["visibility_source"] == "depth"
        assert rec["visible"] == view.visible.tolist()
        eq = np.array(rec["planes_cam"])
        assert eq.shape == (len(doc["planes"]), 4)
        np.testing.assert_array_equal(eq, np.asarray(lab.planes_cam.equation))
        # Up to sign, View.planes_cam (the annotation is canonical here, the scene is not).
        cos = np.abs(np.sum(eq[:, :3] * np.asarray(view.planes_cam.normal), axis=1))
        np.testing.assert_allclose(cos, 1.0, atol=1e-12)
    # Precomputed labels with other thresholds are written as given.
    strict = image_labels(ann, s, min_pixels=10**6)
    doc2 = annotation_to_dict(ann, s, labels=strict)
    assert not any(any(rec["visible"]) for rec in doc2["images"])
    json.dumps(doc2, allow_nan=False)
    with pytest.raises(InvalidArgumentError, match="one entry per frame"):
        annotation_to_dict(ann, s, labels=strict[:-1])
    other = [dataclasses.replace(strict[0], name="zz"), *strict[1:]]
    with pytest.raises(InvalidArgumentError, match=r"labels\[0\]"):
        annotation_to_dict(ann, s, labels=other)
    assert isinstance(strict[0], ImageLabels)


def test_json_without_scene_is_unchanged() -> None:
    ann = _annotation(Plane(np.eye(3)[:2], [0.5, -1.0]), [])
    assert annotation_to_dict(ann)["images"] == []


@pytest.mark.parametrize("plane_fault", ["nan", "zero", "complex"])
def test_label_planes_values(plane_fault: str) -> None:
    n = np.array([[1.0, 0.0, 0.0]])
    d = np.array([0.0])
    if plane_fault == "nan":
        n[0, 1] = np.nan
    elif plane_fault == "zero":
        n[:] = 0.0
    bad = Plane.from_unit(n.astype(complex) if plane_fault == "complex" else n, d, validate=False)
    with pytest.raises(SymplaneError, match="`planes`"):
        frame_labels(bad, small_frame())
    with pytest.raises(SymplaneError, match="`annotation`"):
        image_labels(bad, small_scene())
