"""Bad input to the annotation pipeline gets a typed error naming the argument (issue 12).

One test per class of fix of the fuzz suite (tests/fuzz), so that the checks are pinned outside
it: scalar options, paths, images, pixel arrays, wrong object types, and options refused before
any slow step.
"""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from symplane import Plane
from symplane.annotate import (
    BatchRecord,
    CandidateSettings,
    Features,
    Frame,
    ImagePair,
    Matches,
    SceneImages,
    SiftMatcher,
    annotate_many,
    annotate_scene,
    candidate_planes,
    descriptor_similarity,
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
from symplane.annotate.scene import SparseGeometry
from symplane.errors import (
    ArgumentTypeError,
    InvalidArgumentError,
    NonFiniteInputError,
    ShapeError,
    SymplaneError,
)

BAD_NUMBERS = [None, "x", math.nan, math.inf, True, 1 + 1j]


def names(err: pytest.ExceptionInfo[BaseException], arg: str) -> bool:
    return re.search(rf"`{re.escape(arg)}", str(err.value)) is not None


def _frame() -> Frame:
    k = np.array([[20.0, 0, 15.5], [0, 20.0, 11.5], [0, 0, 1]])
    gen = np.random.default_rng(0)
    sparse = SparseGeometry(gen.random((5, 2)) * 20, gen.random((5, 3)) + 3, np.arange(5))
    return Frame("a", k, np.eye(4), 32, 24, depth=np.full((24, 32), 3.0), sparse=sparse)


def _scene() -> SceneImages:
    img = (np.random.default_rng(0).random((24, 32, 3)) * 255).astype(np.uint8)
    f = Frame("a", np.eye(3), np.eye(4), 32, 24, image=img, depth=np.full((24, 32), 3.0))
    return SceneImages([f], np.zeros((0, 3)))


# --------------------------------------------------------------------------- scalar options
@pytest.mark.parametrize(
    "option",
    ["n_features", "ratio", "max_size", "ransac_px", "min_matches", "contrast_threshold"],
)
@pytest.mark.parametrize("bad", BAD_NUMBERS)
def test_sift_matcher_options(option: str, bad: Any) -> None:
    with pytest.raises(InvalidArgumentError) as err:
        SiftMatcher(**{option: bad})
    assert names(err, option)


@pytest.mark.parametrize(
    "option", ["threshold", "min_inliers", "min_inlier_ratio", "max_trials", "sparse_radius"]
)
@pytest.mark.parametrize("bad", [None, "x", math.nan, -1, 1 + 1j])
def test_candidate_settings_options(option: str, bad: Any) -> None:
    with pytest.raises(InvalidArgumentError) as err:
        CandidateSettings(**{option: bad})
    assert names(err, option)


@pytest.mark.parametrize(
    ("kwargs", "arg"),
    [
        ({"n_images": None}, "n_images"),
        ({"n_images": 2.5}, "n_images"),
        ({"n_images": True}, "n_images"),
        ({"n_neighbors": 1e300}, "n_neighbors"),
        ({"n_neighbors": "x"}, "n_neighbors"),
        ({"within_view": "yes"}, "within_view"),
        ({"similarity": [[0.0, 1.0], [1.0]]}, "similarity"),
        ({"similarity": np.ones((3, 3), complex)}, "similarity"),
        ({"similarity": {"a": 1}}, "similarity"),
        ({"similarity": "abc"}, "similarity"),
    ],
)
def test_select_pairs_options(kwargs: dict[str, Any], arg: str) -> None:
    args = {"n_images": 3, "similarity": np.zeros((3, 3)), **kwargs}
    with pytest.raises(InvalidArgumentError if arg != "similarity" else SymplaneError) as err:
        select_pairs(**args)
    assert names(err, arg)


def _descriptor_args() -> dict[str, Any]:
    gen = np.random.default_rng(0)
    feats = [
        Features(np.zeros((30, 2)), gen.random((30, 8)).astype(np.float32), (9, 9))
        for _ in range(2)
    ]
    scene = SceneImages(
        [Frame(str(i), np.eye(3), np.eye(4), 9, 9) for i in range(2)], np.zeros((0, 3))
    )
    return {"scene": scene, "features": feats, "flipped_features": feats[::-1]}


@pytest.mark.parametrize(
    ("kwargs", "arg"),
    [
        ({"features": None}, "features"),
        ({"features": []}, "features"),
        ({"features": "abc"}, "features"),
        ({"flipped_features": [None, None]}, "flipped_features"),
        ({"vocabulary_size": None}, "vocabulary_size"),
        ({"max_descriptors": -1}, "max_descriptors"),
        ({"max_descriptors": 2.5}, "max_descriptors"),
        ({"seed": -1}, "seed"),
        ({"seed": math.inf}, "seed"),
    ],
)
def test_descriptor_similarity_options(kwargs: dict[str, Any], arg: str) -> None:
    with pytest.raises(SymplaneError) as err:
        descriptor_similarity(**{**_descriptor_args(), **kwargs})
    assert names(err, arg)


def test_lift_options() -> None:
    f = _frame()
    for bad in (None, "x", math.nan, -1.0):
        with pytest.raises(InvalidArgumentError, match="`max_relative_step`"):
            lift_depth(f, np.zeros((1, 2)), max_relative_step=bad)
        with pytest.raises(InvalidArgumentError, match="`radius`"):
            lift_sparse(f, np.zeros((1, 2)), radius=bad)
        with pytest.raises(InvalidArgumentError, match="`sparse_radius`"):
            lift(f, np.zeros((1, 2)), sparse_radius=bad)
    # inf stays a valid "no bound"
    assert lift_sparse(f, np.zeros((1, 2)), radius=math.inf).ok.all()


# --------------------------------------------------------------------------- arrays, images
@pytest.mark.parametrize("func", [lift, lift_depth, lift_sparse])
@pytest.mark.parametrize(
    "uv",
    [[[1.0, 2.0], [3.0]], np.ones((2, 2), complex), {"value": 1}, "abc", np.zeros((2, 3))],
)
def test_lift_pixels_checked(func: Any, uv: Any) -> None:
    with pytest.raises(SymplaneError, match="`uv`"):
        func(_frame(), uv)


def test_lift_depth_far_pixels_are_not_lifted() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = lift_depth(_frame(), np.array([[1e300, 3.0], [-1e300, 5.0], [10.0, 10.0]]))
    assert r.ok.tolist() == [False, False, True]
    assert np.isfinite(r.points).all()


def test_matches_ragged_arrays() -> None:
    for arg in ("uv_a", "uv_b", "scores"):
        good: dict[str, Any] = {"uv_a": np.zeros((2, 2)), "uv_b": np.zeros((2, 2))}
        good["scores"] = np.zeros(2)
        good[arg] = [[0.0, 1.0], [2.0]] if arg != "scores" else [[0.0], [1.0, 2.0]]
        with pytest.raises(ShapeError, match=f"`{arg}`"):
            Matches(**good)


@pytest.mark.parametrize(
    ("image", "error"),
    [
        (np.full((24, 32, 3), np.nan), NonFiniteInputError),
        (np.full((24, 32, 3), 1e300), InvalidArgumentError),
        (np.full((24, 32, 3), -1), InvalidArgumentError),
        (np.zeros((24, 32, 3), complex), ArgumentTypeError),
        (np.zeros((0, 32, 3), np.uint8), ShapeError),
        (np.zeros((24, 32, 4), np.uint8), ShapeError),
        ([[1, 2], [3]], ShapeError),
        (None, ArgumentTypeError),
        ("abc", ArgumentTypeError),
    ],
)
def test_matcher_images_checked(image: Any, error: type[Exception]) -> None:
    pytest.importorskip("cv2")
    good = np.zeros((24, 32, 3), np.uint8)
    m = SiftMatcher(max_size=64)
    with pytest.raises(error, match="`image`"):
        m.extract(image)
    with pytest.raises(error, match="`image_a`"):
        m.match(image, good)
    with pytest.raises(error, match="`image_b`"):
        m.match(good, image)


def test_matcher_images_valid_dtypes_still_work() -> None:
    pytest.importorskip("cv2")
    img = (np.random.default_rng(0).random((48, 64, 3)) * 255).astype(np.uint8)
    m = SiftMatcher(max_size=64)
    ref = m.extract(img)
    for other in (img.astype(np.int64), img.astype(np.float32), img.astype(np.float16)):
        np.testing.assert_array_equal(m.extract(other).uv, ref.uv)


# --------------------------------------------------------------------------- object types
@pytest.mark.parametrize("bad", [None, {"a": 1}, "abc", 1, []])
def test_wrong_objects_named(bad: Any) -> None:
    uv = np.zeros((1, 2))
    for call, arg in [
        (lambda: lift(bad, uv), "frame"),
        (lambda: lift_depth(bad, uv), "frame"),
        (lambda: lift_sparse(bad, uv), "frame"),
        (lambda: frame_labels(Plane([1.0, 0, 0], 0.0), bad), "frame"),
        (lambda: frame_labels(bad, _frame()), "planes"),
        (lambda: image_labels(bad, _scene()), "annotation"),
        (lambda: SiftMatcher().match_features(bad, bad), "a"),
        (lambda: extract_features(_scene(), bad), "matcher"),
        (lambda: candidate_planes(_scene(), [], matcher=bad), "matcher"),
        (lambda: candidate_planes(_scene(), [], settings=bad), "settings"),
        (lambda: annotate_scene(_scene(), matcher=bad, pairs=[]), "matcher"),
        (lambda: annotate_scene(_scene(), settings=bad, pairs=[]), "settings"),
    ]:
        if bad is None and arg in ("matcher", "settings"):
            continue  # None is their documented default
        with pytest.raises(ArgumentTypeError) as err:
            call()
        assert names(err, arg), (arg, str(err.value))


@pytest.mark.parametrize("bad", [None, {"a": 1}, "abc", [None]])
def test_pairs_checked(bad: Any) -> None:
    calls = [lambda: candidate_planes(_scene(), bad)]
    if bad is not None:  # None: annotate_scene selects the pairs itself
        calls.append(lambda: annotate_scene(_scene(), pairs=bad, executor="serial"))
    for call in calls:
        with pytest.raises(ArgumentTypeError, match="`pairs"):
            call()


def test_pairs_as_plain_tuples() -> None:
    class NoMatches:
        def match(self, a: Any, b: Any) -> Matches:
            return Matches.empty()

    out = candidate_planes(_scene(), [(0, 0), ImagePair(0, 0)], matcher=NoMatches())
    assert [c.pair for c in out] == [ImagePair(0, 0)] * 2
    with pytest.raises(InvalidArgumentError, match="out of range"):
        candidate_planes(_scene(), [(0, 1)], matcher=NoMatches())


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
        frame_labels(bad, _frame())
    with pytest.raises(SymplaneError, match="`annotation`"):
        image_labels(bad, _scene())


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


def test_scene_from_views_arguments() -> None:
    class View:
        rgb = np.zeros((4, 4, 3), np.uint8)
        depth = np.full((4, 4), 2.0)
        valid = np.ones((4, 4), bool)
        K = np.eye(3)
        cam_from_world = np.eye(4)

    for kwargs, arg in [
        ({"views": "abc"}, "views"),
        ({"views": [None]}, "views"),
        ({"point_stride": None}, "point_stride"),
        ({"point_stride": math.nan}, "point_stride"),
        ({"metadata": ["a"]}, "metadata"),
        ({"reference_planes": np.eye(3)}, "reference_planes"),
    ]:
        with pytest.raises(InvalidArgumentError) as err:
            scene_from_views(**{"views": [View()], **kwargs})
        assert names(err, arg)
    assert len(scene_from_views([View()], point_stride=2)) == 1


def test_batch_record_from_dict() -> None:
    for bad in (None, [], "abc"):
        with pytest.raises(ArgumentTypeError, match="`d`"):
            BatchRecord.from_dict(bad)  # type: ignore[arg-type]
    with pytest.raises(KeyError, match="`d`"):
        BatchRecord.from_dict({})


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


def test_load_scene_images_options(tmp_path: Path) -> None:
    for kwargs, arg in [
        ({"log": "x"}, "log"),
        ({"max_image_size": 2.5}, "max_image_size"),
        ({"min_registered": None}, "min_registered"),
        ({"deterministic": "yes"}, "deterministic"),
        ({"reconstruction": 3}, "reconstruction"),
    ]:
        with pytest.raises(InvalidArgumentError) as err:
            load_scene_images(tmp_path, **kwargs)
        assert names(err, arg)


def test_annotate_many_options(tmp_path: Path) -> None:
    for kwargs, arg in [
        ({"workers": 0}, "workers"),
        ({"workers": "x"}, "workers"),
        ({"viz": math.nan}, "viz"),
        ({"resume": None}, "resume"),
        ({"dask_address": 3, "engine": "dask"}, "dask_address"),
    ]:
        with pytest.raises(InvalidArgumentError) as err:
            annotate_many(tmp_path, tmp_path / "out", **{"progress": False, **kwargs})
        assert names(err, arg)
    assert not (tmp_path / "out").exists()  # nothing written


# --------------------------------------------------------------------------- COLMAP
def test_read_colmap_arguments(tmp_path: Path) -> None:
    pytest.importorskip("pycolmap")
    from symplane.annotate.colmap import read_colmap

    for kwargs, arg in [
        ({"reconstruction": None}, "reconstruction"),
        ({"reconstruction": 2.5}, "reconstruction"),
        ({"image_dir": None}, "image_dir"),
        ({"min_registered": 2.5}, "min_registered"),
        ({"min_registered": math.inf}, "min_registered"),
        ({"n_images": "x"}, "n_images"),
    ]:
        args = {"reconstruction": tmp_path, "image_dir": tmp_path, **kwargs}
        with pytest.raises(InvalidArgumentError) as err:
            read_colmap(**args)
        assert names(err, arg)


@pytest.mark.parametrize(
    ("kwargs", "arg"),
    [
        ({"image_dir": None}, "image_dir"),
        ({"image_dir": ""}, "image_dir"),
        ({"work_dir": 0}, "work_dir"),
        ({"max_image_size": True}, "max_image_size"),
        ({"max_image_size": 1e300}, "max_image_size"),
        ({"max_image_size": 10**30}, "max_image_size"),
        ({"max_num_features": 0}, "max_num_features"),
        ({"max_num_features": 2.5}, "max_num_features"),
        ({"num_threads": "x"}, "num_threads"),
        ({"min_registered": math.inf}, "min_registered"),
        ({"single_camera": None}, "single_camera"),
        ({"seed": -1}, "seed"),
    ],
)
def test_run_sfm_options_before_colmap(
    kwargs: dict[str, Any], arg: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    pycolmap = pytest.importorskip("pycolmap")
    from symplane.annotate.colmap import run_sfm
    from symplane.synthetic import write_png

    def boom(*args: Any, **kw: Any) -> Any:
        raise AssertionError("COLMAP ran before the options were checked")

    monkeypatch.setattr(pycolmap, "extract_features", boom)
    write_png(tmp_path / "a.png", np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(InvalidArgumentError) as err:
        run_sfm(**{"image_dir": tmp_path, **kwargs})
    assert names(err, arg)
