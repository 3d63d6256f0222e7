"""``training_samples``: the samples of an annotated scene, and labels that fit the geometry."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from symplane import Plane
from symplane.annotate import Frame, SceneImages, scene_from_views, training_samples
from symplane.errors import AnnotationInputError, ArgumentTypeError

pytest.importorskip("trimesh")

from symplane.synthetic import make_scene, render_views


@pytest.fixture(scope="module")
def rendered():
    world = make_scene("octagon", seed=2)
    views = render_views(world, 4, size=56, seed=3)
    return world, views


def test_one_sample_per_frame_matches_the_renderer(rendered) -> None:
    world, views = rendered
    samples = list(training_samples(world.planes, scene_from_views(views)))
    assert len(samples) == len(views)
    for s, v in zip(samples, views, strict=True):
        np.testing.assert_array_equal(s.valid, v.valid & (v.depth > 0))
        np.testing.assert_allclose(s.points[s.valid], v.points_cam()[s.valid], rtol=1e-12)
        np.testing.assert_array_equal(s.visible, v.visible)  # Alg. 1 with the renderer's rule
        assert s.planes.isclose(v.planes_cam).all()
        np.testing.assert_array_equal(s.K, v.K)
        assert s.image.dtype == np.uint8
        assert s.image.shape == (56, 56, 3)


def _landing_fraction(s, plane: Plane, tau: float = 0.03) -> float:
    """Of the valid points whose reflection the camera would see, those landing on a point.

    A reflected point is *seen* when it is in front of the camera, projects (by ``K``) onto a
    valid pixel of the image and is not behind that pixel's surface by more than ``tau``
    (relative depth); it *lands* when a point of the sample lies within ``tau`` times the
    median point distance. Points whose reflection leaves the picture or hides behind
    something say nothing about the plane and are left out.
    """
    pts = s.points[s.valid]
    r = np.asarray(plane.reflect(pts))
    z = r[:, 2]
    front = z > 1e-9
    uvw = r[front] @ s.K.T
    u = np.floor(uvw[:, 0] / uvw[:, 2] + 0.5).astype(int)
    v = np.floor(uvw[:, 1] / uvw[:, 2] + 0.5).astype(int)
    h, w = s.valid.shape
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    seen = np.zeros(len(r), bool)
    idx = np.flatnonzero(front)[inside]
    seen[idx] = s.valid[v[inside], u[inside]]
    seen[idx] &= z[idx] <= s.points[v[inside], u[inside], 2] * (1 + tau)
    dist, _ = cKDTree(pts).query(r[seen])
    return float((dist < tau * np.median(np.linalg.norm(pts, axis=1))).mean())


def test_labels_agree_with_the_geometry() -> None:
    """Reflecting a sample's points across each visible plane lands them on its other points.

    Over every visible plane of 4 views of each of 4 buildings, the median share of seen
    reflections that land on a point is about 0.89 (the rest: pixel spacing at 56 px, clutter
    that is not symmetric); the same plane turned by 10 degrees gets about 0.61.
    """
    right, wrong = [], []
    for kind, seed in (("octagon", 2), ("facade", 0), ("hall", 1), ("tower", 0)):
        world = make_scene(kind, seed=seed)
        views = render_views(world, 4, size=56, seed=3)
        for s in training_samples(world.planes, scene_from_views(views)):
            for k in np.flatnonzero(s.visible):
                plane = s.planes[int(k)]
                n = np.asarray(plane.normal) + np.array([np.sin(np.radians(10.0)), 0.0, 0.0])
                on = -float(plane.offset) * np.asarray(plane.normal)
                turned = Plane.from_point_normal(on, n / np.linalg.norm(n))
                right.append(_landing_fraction(s, plane))
                wrong.append(_landing_fraction(s, turned))
    assert len(right) >= 20
    assert np.median(right) > 0.8
    assert np.median(wrong) < np.median(right) - 0.15


def test_frames_without_depth_are_refused_before_reading_images() -> None:
    k = np.array([[50.0, 0, 49.5], [0, 50.0, 49.5], [0, 0, 1]])
    frames = [
        Frame("a", k, np.eye(4), 100, 100, path=None, depth=np.ones((100, 100))),
        Frame("b", k, np.eye(4), 100, 100, path=None),
    ]
    with pytest.raises(AnnotationInputError, match=r"1 of 2 frames have no dense depth.*'b'"):
        training_samples(Plane([1.0, 0, 0], 0.0), SceneImages(frames, np.zeros((0, 3))))


def test_max_size_and_smaller_depth_maps(rendered) -> None:
    world, views = rendered
    scene = scene_from_views(views[:1])
    (small,) = training_samples(world.planes, scene, max_size=28)
    assert small.image.shape == (28, 28, 3)
    assert small.K[0, 0] == pytest.approx(views[0].K[0, 0] / 2)
    f = scene.frames[0]
    half = SceneImages(
        [
            Frame(
                f.name, f.K, f.cam_from_world, 56, 56, image=f.image, depth=f.depth[::2, ::2].copy()
            )
        ],
        scene.points,
    )
    (s,) = training_samples(world.planes, half)
    assert s.image.shape == (28, 28, 3)
    assert s.points.shape == (28, 28, 3)
    # the depth map's pixel (u', v') holds the image's (2 u' + 0.5, ...): K follows the resize
    uv = s.K @ s.points[s.valid].T
    cols = np.nonzero(s.valid)[1]
    np.testing.assert_allclose(uv[0] / uv[2], cols, atol=1e-6)


def test_bad_arguments() -> None:
    scene = SceneImages([], np.zeros((0, 3)))
    with pytest.raises(ArgumentTypeError, match="`annotation`"):
        training_samples("planes", scene)
    with pytest.raises(ArgumentTypeError, match="`scene`"):
        training_samples(Plane([1.0, 0, 0], 0.0), [])
