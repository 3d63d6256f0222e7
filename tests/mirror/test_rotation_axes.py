"""find_rotation_axes, and surfaces of revolution in find_mirror_planes.

Solids under random similarities, clean (meshes) and noisy (points with 0.3 % of the diagonal
of noise, normals estimated): the main axis within 1° and its order (0 = continuous).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from symplane import RotationSymmetry, find_mirror_planes, find_rotation_axes
from symplane.errors import ArgumentTypeError, InvalidArgumentError
from symplane.mirror import sample_surface

trimesh = pytest.importorskip("trimesh")


def _prism(n: int, height: float) -> object:
    k = np.arange(n) * 2 * np.pi / n
    ring = np.c_[np.cos(k), np.sin(k)]
    return trimesh.convex.convex_hull(
        np.r_[np.c_[ring, np.zeros(n)], np.c_[ring, np.full(n, height)]]
    )


# name -> (mesh, main axis in the mesh's frame, its order)
SOLIDS = {
    "cylinder": (lambda: trimesh.creation.cylinder(radius=0.5, height=2.0, sections=64), 0),
    "cone": (lambda: trimesh.creation.cone(radius=0.6, height=1.5, sections=64), 0),
    "torus": (
        lambda: trimesh.creation.torus(
            major_radius=1.0, minor_radius=0.3, major_sections=64, minor_sections=32
        ),
        0,
    ),
    "triangular prism": (lambda: _prism(3, 0.8), 3),
    "square prism": (lambda: _prism(4, 2.5), 4),
    "pentagonal prism": (lambda: _prism(5, 0.8), 5),
    "hexagonal prism": (lambda: _prism(6, 1.7), 6),
    "heptagonal prism": (lambda: _prism(7, 0.8), 7),
    "octagonal prism": (lambda: _prism(8, 1.7), 8),
    "dodecagonal prism": (lambda: _prism(12, 1.7), 12),
}


def _moved(mesh: object, seed: int) -> tuple[object, np.ndarray, np.ndarray]:
    """The mesh under a random similarity; the rotation and translation."""
    rng = np.random.default_rng(seed)
    rot = Rotation.random(random_state=seed).as_matrix()
    t = rng.normal(size=3) * 4
    out = mesh.copy()
    out.apply_transform(np.r_[np.c_[rng.uniform(0.3, 4.0) * rot, t], [[0, 0, 0, 1]]])
    return out, rot, t


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.atan2(np.linalg.norm(np.cross(a, b)), abs(float(a @ b))))


@pytest.mark.parametrize("name", sorted(SOLIDS))
def test_main_axis_and_order_under_similarity(name: str) -> None:
    build, order = SOLIDS[name]
    mesh, rot, t = _moved(build(), seed=sorted(SOLIDS).index(name))
    res = find_rotation_axes(mesh, rng=0)
    assert isinstance(res, RotationSymmetry)
    assert len(res) >= 1
    assert int(res.orders[0]) == order  # continuous axes first, then the highest order
    assert _angle_deg(res.directions[0], rot[:, 2]) <= 1.0
    # the axis is the solid's z axis, moved: it passes through the translation
    off = np.cross(res.points[0] - t, res.directions[0])
    assert np.linalg.norm(off) <= 0.005 * res.scale


@pytest.mark.parametrize("name", ["cylinder", "torus", "square prism", "hexagonal prism"])
def test_noisy_points(name: str) -> None:
    build, order = SOLIDS[name]
    mesh, rot, _ = _moved(build(), seed=7)
    pts, _ = sample_surface(mesh, 20_000, rng=3)
    diag = float(np.linalg.norm(np.ptp(pts, axis=0)))
    noisy = pts + 0.003 * diag * np.random.default_rng(4).normal(size=pts.shape)
    res = find_rotation_axes(noisy, rng=0)
    assert int(res.orders[0]) == order
    assert _angle_deg(res.directions[0], rot[:, 2]) <= 1.0


def test_box_has_three_two_fold_axes() -> None:
    mesh, rot, _ = _moved(trimesh.creation.box(extents=(1.0, 1.6, 2.3)), seed=11)
    res = find_rotation_axes(mesh, rng=0)
    assert sorted(res.orders.tolist()) == [2, 2, 2]
    for k in range(3):
        assert min(_angle_deg(d, rot[:, k]) for d in res.directions) <= 1.0
    assert np.all(res.score >= 0.8)


def test_asymmetric_shape_has_no_axis() -> None:
    box = trimesh.creation.box(extents=(1.0, 0.7, 0.5))
    knob = trimesh.creation.box(extents=(0.3, 0.3, 0.9))
    knob.apply_translation([0.35, 0.2, 0.6])
    res = find_rotation_axes(trimesh.util.concatenate([box, knob]), rng=0)
    assert len(res) == 0
    assert res.directions.shape == (0, 3)
    assert res.orders.shape == (0,)


def test_chiral_propeller_has_a_three_fold_axis_and_no_mirror_plane() -> None:
    # three blades twisted the same way: rotations, but no reflection, map it onto itself
    hub = trimesh.creation.cylinder(radius=0.25, height=0.3, sections=48)
    blades = []
    for k in range(3):
        blade = trimesh.creation.box(extents=(1.0, 0.25, 0.04))
        blade.apply_transform(trimesh.transformations.rotation_matrix(0.5, [1, 0, 0]))
        blade.apply_translation([0.7, 0.0, 0.0])
        blade.apply_transform(trimesh.transformations.rotation_matrix(2 * np.pi * k / 3, [0, 0, 1]))
        blades.append(blade)
    mesh, rot, _ = _moved(trimesh.util.concatenate([hub, *blades]), seed=5)
    axes = find_rotation_axes(mesh, rng=0)
    assert int(axes.orders[0]) == 3
    assert _angle_deg(axes.directions[0], rot[:, 2]) <= 1.0
    assert len(find_mirror_planes(mesh, rng=0).planes) == 0


def test_find_mirror_planes_reports_a_surface_of_revolution() -> None:
    mesh, rot, _ = _moved(trimesh.creation.cylinder(radius=0.5, height=2.0, sections=64), seed=3)
    res = find_mirror_planes(mesh, rng=0)
    assert res.revolution
    k = int(np.argmin(res.axes.orders))
    assert res.axes.orders[k] == 0
    assert _angle_deg(res.axes.directions[k], rot[:, 2]) <= 1.0
    through = np.abs(res.planes.normal @ res.axes.directions[k]) <= 0.02
    assert through.sum() == 2  # two planes through the axis, at right angles
    pair = res.planes.normal[through]
    assert abs(float(pair[0] @ pair[1])) <= math.sin(math.radians(10.0))
    assert (~through).sum() == 1  # and the middle plane
    assert _angle_deg(res.planes.normal[~through][0], rot[:, 2]) <= 1.0


def test_prism_is_not_a_surface_of_revolution() -> None:
    res = find_mirror_planes(_prism(8, 1.7), rng=0)
    assert not res.revolution
    assert len(res.planes) == 9
    assert 8 in res.axes.orders.tolist()


def test_deterministic() -> None:
    mesh = _prism(6, 1.7)
    a, b = find_rotation_axes(mesh, rng=2), find_rotation_axes(mesh, rng=2)
    assert a.directions.tobytes() == b.directions.tobytes()
    assert a.orders.tobytes() == b.orders.tobytes()


@pytest.mark.parametrize(
    ("kwargs", "error", "name"),
    [
        ({"max_order": 1}, InvalidArgumentError, "max_order"),
        ({"max_order": 2.0}, ArgumentTypeError, "max_order"),
        ({"min_score": 1.5}, InvalidArgumentError, "min_score"),
        ({"tolerance": 0.0}, InvalidArgumentError, "tolerance"),
        ({"samples": 0}, InvalidArgumentError, "samples"),
        ({"rng": "x"}, ArgumentTypeError, "rng"),
    ],
)
def test_options_checked_before_the_points(
    kwargs: dict[str, object], error: type, name: str
) -> None:
    with pytest.raises(error, match=f"find_rotation_axes: `{name}`"):
        find_rotation_axes(np.zeros((0, 3)), **kwargs)
