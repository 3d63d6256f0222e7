"""Bad input to the drawing, export and synthetic-scene functions gets a typed error naming it.

One test per class of fix of issue 12 (the fuzz suite, ``tests/fuzz``, covers every
combination): path arguments, JSON documents, image and polygon arrays, scalar options,
per-plane option sequences, group/normal arrays and the rendering options.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from symplane import Plane
from symplane.errors import (
    ArgumentTypeError,
    DegenerateInputError,
    InvalidArgumentError,
    NonFiniteInputError,
    ShapeError,
    SymplaneError,
)
from symplane.synthetic import fold_points, read_png, symmetry_group, write_png
from symplane.viz import plane_basis, plane_quad

BAD_PATHS = [None, 0, -1, 2.5, True, 1 + 1j, b"x.png"]
QUAD = np.array([[-1.0, -1, 4], [1, -1, 4], [1, 1, 4], [-1, 1, 4]])
K = np.array([[30.0, 0, 15.5], [0, 30.0, 11.5], [0, 0, 1]])


def _raises(cls: type[Exception], name: str, func: Any, /, *args: Any, **kwargs: Any) -> None:
    with pytest.raises(cls) as info:
        func(*args, **kwargs)
    assert isinstance(info.value, SymplaneError)
    assert name in str(info.value), str(info.value)


# --------------------------------------------------------------------------------- paths
@pytest.mark.parametrize("bad", BAD_PATHS)
def test_path_arguments_must_be_paths(bad: Any, tmp_path: Path) -> None:
    from symplane.annotate.export import read_annotation_json, write_json_atomic

    img = np.zeros((2, 2), np.uint8)
    _raises(ArgumentTypeError, "`path`", write_png, bad, img)
    _raises(ArgumentTypeError, "`path`", read_png, bad)
    _raises(ArgumentTypeError, "`path`", write_json_atomic, bad, {"a": 1})
    _raises(ArgumentTypeError, "`path`", read_annotation_json, bad)
    assert not list(tmp_path.iterdir())


def test_scene_folders_must_be_paths() -> None:
    from symplane.synthetic import ViewDataset, load_scene

    _raises(ArgumentTypeError, "`path`", load_scene, 3)
    _raises(ArgumentTypeError, "`root`", ViewDataset, None)


@pytest.mark.parametrize("func", ["write_png", "write_json_atomic"])
def test_empty_file_path_is_refused(func: str) -> None:
    from symplane.annotate.export import write_json_atomic

    call = {
        "write_png": lambda: write_png("", np.zeros((2, 2), np.uint8)),
        "write_json_atomic": lambda: write_json_atomic("", {"a": 1}),
    }[func]
    _raises(InvalidArgumentError, "`path`", call)


def test_write_png_ragged_image(tmp_path: Path) -> None:
    _raises(ShapeError, "`image`", write_png, tmp_path / "a.png", [[1, 2], [3]])
    assert not list(tmp_path.iterdir())


# ---------------------------------------------------------------------------------- JSON
def test_write_json_atomic_bad_documents(tmp_path: Path) -> None:
    from symplane.annotate.export import write_json_atomic

    dest = tmp_path / "d.json"
    _raises(NonFiniteInputError, "`document`", write_json_atomic, dest, {"x": math.nan})
    _raises(ArgumentTypeError, "`document`", write_json_atomic, dest, {"x": object()})
    loop: list[Any] = []
    loop.append(loop)
    _raises(InvalidArgumentError, "`document`", write_json_atomic, dest, loop)
    assert not dest.exists()
    with pytest.raises(TypeError):  # still a TypeError, as documented before
        write_json_atomic(dest, {1j})
    assert write_json_atomic(dest, {"x": [1.5]}).read_text() == '{\n "x": [\n  1.5\n ]\n}\n'


# -------------------------------------------------------------------------- group arrays
@pytest.mark.parametrize(
    ("normals", "error"),
    [
        ([[1.0, 0.0]], ShapeError),
        ([[[1.0, 0.0, 0.0]]], ShapeError),
        ([[1.0, 0.0, 0.0], [0.0, 1.0]], ShapeError),
        ("abc", ArgumentTypeError),
        (None, ArgumentTypeError),
        (np.array([[1.0, 0.0, 0.0]], complex), ArgumentTypeError),
        ([[math.inf, 0.0, 0.0]], NonFiniteInputError),
        ([[1e300, 0.0, 0.0]], DegenerateInputError),
        ([[0.0, 0.0, 0.0]], DegenerateInputError),
    ],
)
def test_symmetry_group_bad_normals(normals: Any, error: type[Exception]) -> None:
    _raises(error, "`normals`", symmetry_group, normals)


def test_fold_points_bad_arrays() -> None:
    g = symmetry_group([[1.0, 0.0, 0.0]])
    pts = np.ones((4, 3))
    _raises(ShapeError, "`points`", fold_points, np.ones((4, 2)), g)
    _raises(ArgumentTypeError, "`points`", fold_points, pts.astype(complex), g)
    _raises(NonFiniteInputError, "`points`", fold_points, [[math.nan, 0, 0]], g)
    _raises(ShapeError, "`group`", fold_points, pts, g[:0])
    _raises(ShapeError, "`group`", fold_points, pts, g[..., :2])
    g_inf = g.copy()
    g_inf[1, 0, 0] = math.inf
    _raises(NonFiniteInputError, "`group`", fold_points, pts, g_inf)
    folded, index = fold_points(np.zeros((0, 3)), g)  # a set-level function: empty in, empty out
    assert folded.shape == (0, 3)
    assert index.shape == (0,)


# ----------------------------------------------------------------------------------- viz
def test_plane_quad_and_basis_bad_input() -> None:
    pl = Plane([[1.0, 0, 0], [0, 1.0, 0]], [0.0, 0.5])
    bad_normal = Plane.from_unit(np.array([math.inf, 0.0, 0.0]), np.array(0.0), validate=False)
    _raises(NonFiniteInputError, "`plane`", plane_basis, bad_normal)
    cplx = Plane.from_unit(pl.normal.astype(complex), pl.offset.astype(complex), validate=False)
    _raises(ArgumentTypeError, "`plane`", plane_basis, cplx)
    _raises(ArgumentTypeError, "`plane`", plane_quad, pl.normal, center=[0, 0, 0], size=1.0)
    for center, error in [([0.0, 0.0], ShapeError), (0.0, ShapeError), ("abc", ArgumentTypeError)]:
        _raises(error, "`center`", plane_quad, pl, center=center, size=1.0)
    _raises(ShapeError, "`center`", plane_quad, pl, center=np.zeros((3, 3)), size=1.0)
    _raises(NonFiniteInputError, "`center`", plane_quad, pl, center=[math.inf, 0, 0], size=1.0)
    for size in [None, "x", math.inf, -1.0, 1j, True]:
        _raises(SymplaneError, "`size`", plane_quad, pl, center=[0, 0, 0], size=size)
    _raises(ShapeError, "`size`", plane_quad, pl, center=[0, 0, 0], size=[1.0, 2.0, 3.0])


def test_plane_quad_torch_half_and_grad() -> None:
    torch = pytest.importorskip("torch")
    pl = Plane([[1.0, 0, 0], [0, 1.0, 0]], [0.0, 0.5])
    ref = plane_quad(pl, center=[0.0, 0.5, 1.0], size=2.0)
    half = Plane.from_unit(
        torch.as_tensor(np.array(pl.normal)).to(torch.bfloat16),
        torch.as_tensor(np.array(pl.offset)).to(torch.bfloat16),
        validate=False,
    )
    assert np.allclose(plane_quad(half, center=[0.0, 0.5, 1.0], size=2.0), ref)
    center = torch.tensor([0.0, 0.5, 1.0], dtype=torch.float64, requires_grad=True)
    assert np.array_equal(plane_quad(pl, center=center, size=2.0), ref)


@pytest.fixture
def axis() -> Any:
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    yield plt.figure().add_subplot(projection="3d")
    plt.close("all")


@pytest.mark.parametrize(
    ("option", "value", "name"),
    [
        ("colors", "x", "`colors`"),
        ("colors", 3, "`colors`"),
        ("colors", ("red",), "`planes`"),
        ("colors", (-1, "blue"), "`colors[0]`"),
        ("labels", "x", "`labels`"),
        ("labels", ("a",), "`planes`"),
        ("labels", (1.5, "b"), "`labels[0]`"),
        ("alpha", 2.5, "`alpha`"),
        ("alpha", "x", "`alpha`"),
        ("size", math.inf, "`size`"),
    ],
)
def test_plot_planes_3d_bad_options(axis: Any, option: str, value: Any, name: str) -> None:
    from symplane.viz import plot_planes_3d

    kwargs: dict[str, Any] = {"center": [0.0, 0.0, 0.0], "size": 2.0, option: value}
    pl = Plane([[1.0, 0, 0], [0, 1.0, 0]], [0.0, 0.5])
    _raises(SymplaneError, name, plot_planes_3d, axis, pl, **kwargs)
    assert not axis.collections  # nothing drawn before the refusal


def test_plot_planes_3d_bad_axis_and_planes(axis: Any) -> None:
    from symplane.viz import plot_planes_3d

    pl = Plane([[1.0, 0, 0], [0, 1.0, 0]], [0.0, 0.5])
    for ax in [None, {"a": 1}, "abc", [axis]]:
        _raises(ArgumentTypeError, "`ax`", plot_planes_3d, ax, pl, center=[0, 0, 0], size=1.0)
    for planes in [pl.normal, [pl], None]:
        _raises(
            ArgumentTypeError, "`planes`", plot_planes_3d, axis, planes, center=[0, 0, 0], size=1.0
        )
    assert (
        len(plot_planes_3d(axis, pl, center=[0, 0, 0], size=1.0, colors=[(1.0, 0, 0), "C1"])) == 2
    )


# ------------------------------------------------------------------------------- drawing
def _draw(**kwargs: Any) -> Any:
    from symplane.annotate.export import draw_planes

    args: dict[str, Any] = {
        "image": np.zeros((24, 32, 3), np.uint8),
        "polygons": [QUAD],
        "K": K,
        "cam_from_world": np.eye(4),
    }
    args.update(kwargs)
    return draw_planes(**args)


@pytest.mark.parametrize(
    ("kwargs", "error", "name"),
    [
        ({"image": np.zeros((24, 32, 2), np.uint8)}, ShapeError, "`image`"),
        ({"image": np.zeros((0, 32, 3), np.uint8)}, ShapeError, "`image`"),
        ({"image": np.zeros((1, 24, 32, 3), np.uint8)}, ShapeError, "`image`"),
        ({"image": None}, ArgumentTypeError, "`image`"),
        ({"image": np.zeros((24, 32, 3), complex)}, ArgumentTypeError, "`image`"),
        ({"image": np.full((24, 32, 3), math.nan)}, NonFiniteInputError, "`image`"),
        ({"image": np.full((24, 32, 3), 1e300)}, InvalidArgumentError, "`image`"),
        ({"polygons": None}, ArgumentTypeError, "`polygons`"),
        ({"polygons": "abc"}, ArgumentTypeError, "`polygons`"),
        ({"polygons": [None]}, ArgumentTypeError, "`polygons[0]`"),
        ({"polygons": [QUAD, QUAD[:, :2]]}, ShapeError, "`polygons[1]`"),
        ({"polygons": [[[0, 0, 1], [1, 1]]]}, ShapeError, "`polygons[0]`"),
        ({"polygons": [QUAD * math.nan]}, NonFiniteInputError, "`polygons[0]`"),
        ({"polygons": [QUAD.astype(complex)]}, ArgumentTypeError, "`polygons[0]`"),
        ({"labels": 3}, ArgumentTypeError, "`labels`"),
        ({"labels": (-1,)}, ArgumentTypeError, "`labels[0]`"),
        ({"alpha": None}, ArgumentTypeError, "`alpha`"),
        ({"alpha": True}, ArgumentTypeError, "`alpha`"),
        ({"alpha": 2.5}, InvalidArgumentError, "`alpha`"),
        ({"thickness": 2.5}, ArgumentTypeError, "`thickness`"),
        ({"thickness": -1}, InvalidArgumentError, "`thickness`"),
        ({"thickness": 10**6}, InvalidArgumentError, "`thickness`"),
    ],
)
def test_draw_planes_bad_input(kwargs: dict[str, Any], error: type[Exception], name: str) -> None:
    pytest.importorskip("cv2")
    _raises(error, name, _draw, **kwargs)


def test_draw_planes_valid_variants_still_draw() -> None:
    pytest.importorskip("cv2")
    ref = _draw(labels=["a"])
    assert ref.shape == (24, 32, 3)
    assert ref.any()
    assert np.array_equal(_draw(labels=("a",), polygons=(QUAD.tolist(),)), ref)
    assert np.array_equal(_draw(labels=["a"], thickness=0), ref)  # 0 stays the default width
    assert _draw(polygons=[]).shape == (24, 32, 3)


# ------------------------------------------------------------------------------ exports
@pytest.fixture
def small_scene() -> tuple[Any, Any]:
    from symplane.annotate import Frame, SceneAnnotation, SceneImages

    img = np.zeros((8, 8, 3), np.uint8)
    frame = Frame("a", np.eye(3), np.eye(4), 8, 8, image=img)
    scene = SceneImages([frame], np.random.default_rng(0).normal(size=(10, 3)))
    return scene, SceneAnnotation([], [], np.zeros(0, np.int64), 1.0, [])


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("band", None),
        ("band", "x"),
        ("band", -1.0),
        ("max_planes", None),
        ("max_planes", 2.5),
        ("max_planes", 1j),
        ("max_size", 0),
        ("max_size", "x"),
        ("out_dir", 3),
    ],
)
def test_save_plane_overlays_bad_options(
    small_scene: tuple[Any, Any], option: str, value: Any, tmp_path: Path
) -> None:
    pytest.importorskip("cv2")
    from symplane.annotate.export import save_plane_overlays

    scene, ann = small_scene
    kwargs: dict[str, Any] = {"out_dir": tmp_path, option: value}
    _raises(SymplaneError, f"`{option}`", save_plane_overlays, scene, ann, **kwargs)


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("band", None),
        ("max_points", 0),
        ("max_points", -1),
        ("max_points", True),
        ("max_planes", "x"),
        ("path", None),
        ("path", "missing/sub/x"),
        ("path", ""),
    ],
)
def test_export_scene_3d_bad_options(
    small_scene: tuple[Any, Any], option: str, value: Any, tmp_path: Path
) -> None:
    pytest.importorskip("trimesh")
    from symplane.annotate.export import export_scene_3d

    scene, ann = small_scene
    kwargs: dict[str, Any] = {"path": tmp_path / "s.ply", option: value}
    _raises(SymplaneError, f"`{option}`", export_scene_3d, scene, ann, **kwargs)
    assert not list(tmp_path.iterdir())


def test_write_annotation_json_bad_path(small_scene: tuple[Any, Any]) -> None:
    from symplane.annotate.export import write_annotation_json

    _, ann = small_scene
    _raises(ArgumentTypeError, "`path`", write_annotation_json, 1.5, ann)
    _raises(InvalidArgumentError, "`path`", write_annotation_json, "", ann)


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
    _raises(SymplaneError, f"`{option}`", render_view, hall, cam, **{option: value})
    _raises(SymplaneError, f"`{option}`", render_views, hall, 1, size=8, seed=0, **{option: value})


def test_render_view_camera_and_name(hall: Any) -> None:
    from symplane.synthetic import render_view, sample_cameras

    cam = sample_cameras(hall, 1, size=(8, 8), seed=0)[0]
    for bad in [None, {"a": 1}, [cam]]:
        _raises(ArgumentTypeError, "`camera`", render_view, hall, bad)
    _raises(ArgumentTypeError, "`name`", render_view, hall, cam, name=None)


def test_negative_seeds(hall: Any) -> None:
    from symplane.synthetic import make_scene, plane_polygons, render_views, sample_cameras

    _raises(InvalidArgumentError, "`seed`", make_scene, "hall", seed=-1)
    _raises(InvalidArgumentError, "`seed`", sample_cameras, hall, 1, size=8, seed=-1)
    _raises(InvalidArgumentError, "`seed`", render_views, hall, 1, size=8, seed=-1)
    view = render_views(hall, 1, size=8, seed=0)[0]
    for near in [None, "x", -1.0, math.nan]:
        _raises(SymplaneError, "`near`", plane_polygons, view, hall, near=near)


def test_save_scene_bad_views_and_options(hall: Any, tmp_path: Path) -> None:
    from symplane.synthetic import render_views, save_scene

    views = render_views(hall, 1, size=8, seed=0)
    for bad in ["abc", {"items": views}, None]:
        _raises(ArgumentTypeError, "`views`", save_scene, tmp_path / "s", hall, bad)
    _raises(ArgumentTypeError, "`views[0]`", save_scene, tmp_path / "s", hall, [None])
    _raises(ArgumentTypeError, "`path`", save_scene, 3, hall, views)
    _raises(
        ArgumentTypeError, "`visibility`", save_scene, tmp_path / "s", hall, views, visibility="x"
    )
    _raises(
        ArgumentTypeError, "`overwrite`", save_scene, tmp_path / "s", hall, views, overwrite="x"
    )
    assert not list(tmp_path.iterdir())
    assert (save_scene(tmp_path / "s", hall, tuple(views)) / "scene.json").is_file()
