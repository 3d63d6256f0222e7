"""Camera sampling for synthetic scenes: viewpoints a photographer on the ground would choose.

:func:`sample_cameras` is documented as ``symplane.synthetic.sample_cameras`` (re-exported by
``symplane.synthetic.render``); it returns :class:`symplane.camera.Camera` objects.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np

from .._internal.checks import check_instance, check_size
from .._internal.types import FloatArray
from ..camera import Camera
from ..errors import ArgumentTypeError, InvalidArgumentError, ShapeError
from ._raycast import Backend, cast, resolve_backend
from .scenes import Scene

__all__ = [
    "Variety",
    "check_count",
    "check_seed",
    "look_at",
    "probe",
    "sample_cameras",
]

#: Viewpoint ranges of :func:`sample_cameras`.
Variety = Literal["standard", "wide"]


def look_at(center: FloatArray, target: FloatArray, roll: float) -> FloatArray:
    """OpenCV ``cam_from_world`` at ``center`` looking at ``target``, world z up, rolled."""
    forward = target - center
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    c, s = np.cos(roll), np.sin(roll)
    r_right, r_down = c * right + s * down, -s * right + c * down
    rot = np.stack([r_right, r_down, forward])
    pose = np.eye(4)
    pose[:3, :3] = rot
    pose[:3, 3] = -rot @ center
    return pose


def sample_cameras(
    scene: Scene,
    n_views: int,
    *,
    size: int | tuple[int, int],
    seed: int,
    backend: Backend = "auto",
    variety: Variety = "standard",
) -> list[Camera]:
    """Sample cameras looking at the building, as a photographer on the ground would.

    Positions lie around the building (tower, octagon), in front of it (facade: within ±30°
    of the front normal), or in front of either long side (hall, ±36°), at 1.8–3.0 bounding-sphere
    radii and 1.5 m to 0.8 building heights above ground. Each camera looks at the building's
    centre with a jitter of 5 % of the scene scale and a roll of about 2°; the field of view is
    varied around the one that frames the building (half-angle 0.85–1.25 times the framing one,
    clipped to 18–50°). A camera whose 8×8 probe rays hit the building less than 20 % of the
    time (occluded by clutter) is resampled (at most 10 tries; the best is kept).

    ``variety="wide"`` varies what photo collections vary, for detection benchmarks: distance
    1.2–4.5 radii, camera height 1.5 m to 1.3 building heights (so the pitch ranges from
    looking up to looking down), a look-at point anywhere within 0.45 radii of the centre
    horizontally and 0.35 building heights vertically, a field of view 0.45–1.3 times the
    framing one (zoomed-in, partial views), roll about 4°, and wider arcs (facade ±55°, hall
    ±50° about each long side). The building's placement and yaw come from the scene itself.

    Parameters
    ----------
    scene : Scene
        The scene.
    n_views : int
        Number of cameras, at least 1.
    size : int or (int, int)
        Image size: a side length, or ``(height, width)``.
    seed : int
        Seed of the camera sampler.
    backend : {"auto", "embree", "numpy"}
        Ray caster for the occlusion probe.
    variety : {"standard", "wide"}
        The range of viewpoints (see above).

    Returns
    -------
    list of Camera
        ``n_views`` cameras; ``K`` has ``fx = fy`` and the principal point at the image centre
        ``((W - 1) / 2, (H - 1) / 2)``.

    Shapes
    ------
    - each ``K``: ``(3, 3)``; each ``cam_from_world``: ``(4, 4)``

    Raises
    ------
    ValueError
        If ``n_views < 1``.
    TypeError
        If ``n_views`` or ``seed`` is not an int.
    ShapeError
        If ``size`` is not a positive int or pair of ints (8 to 8192).

    Examples
    --------
    >>> pytest = __import__("pytest"); _ = pytest.importorskip("trimesh")
    >>> from symplane.synthetic import make_scene, sample_cameras
    >>> cams = sample_cameras(make_scene("tower", seed=0), 2, size=64, seed=0)
    >>> len(cams), float(cams[0].K[0, 2])
    (2, 31.5)
    """
    check_instance(scene, Scene, "sample_cameras", name="scene")
    func = "sample_cameras"
    check_count(n_views, func)
    check_seed(seed, func)
    h, w = check_size(size, func, low=8, high=8192, error=ShapeError)
    if variety not in ("standard", "wide"):
        raise InvalidArgumentError(
            f"{func}: `variety` must be 'standard' or 'wide'; got {variety!r}"
        )
    wide = variety == "wide"
    rng = np.random.default_rng([int(seed), 7] if not wide else [int(seed), 7, 1])
    rot = scene.world_from_local[:3, :3]
    shift = scene.world_from_local[:3, 3]
    top = float(scene.local_bounds[1, 2])
    # (facade arc, hall arc, distance range in radii, top height factor, fov factors, roll°)
    arcs = (np.radians(55), np.radians(50)) if wide else (np.pi / 6, np.pi / 5)
    dist_range = (1.2, 4.5) if wide else (1.8, 3.0)
    top_factor = 1.3 if wide else 0.8
    fov_range = (0.45, 1.3) if wide else (0.85, 1.25)
    roll_deg = 4.0 if wide else 2.0
    cams: list[Camera] = []
    for _ in range(n_views):
        best: tuple[float, Camera] = (-1.0, Camera(np.eye(3), np.eye(4), h, w))
        for _attempt in range(10):
            if scene.kind == "facade":
                az = -np.pi / 2 + rng.uniform(-arcs[0], arcs[0])
            elif scene.kind == "hall":
                az = rng.choice([-np.pi / 2, np.pi / 2]) + rng.uniform(-arcs[1], arcs[1])
            else:
                az = rng.uniform(0.0, 2.0 * np.pi)
            dist = rng.uniform(*dist_range) * scene.radius
            height = rng.uniform(1.5, max(2.0, top_factor * top))
            centre_l = np.array([dist * np.cos(az), dist * np.sin(az), height])
            centre = rot @ centre_l + shift
            if wide:  # look anywhere on the building: off-centre and partial views
                r, phi = 0.45 * scene.radius * np.sqrt(rng.uniform()), rng.uniform(0, 2 * np.pi)
                off_l = np.array([r * np.cos(phi), r * np.sin(phi), rng.uniform(-0.35, 0.35) * top])
                target = scene.center + rot @ off_l
            else:
                target = scene.center + rng.normal(0.0, 0.05 * scene.scale, size=3)
            pose = look_at(centre, target, float(rng.normal(0.0, np.radians(roll_deg))))
            framing = np.arcsin(min(1.0, scene.radius / float(np.linalg.norm(target - centre))))
            lo_fov = np.radians(10 if wide else 18)
            half = np.clip(framing * rng.uniform(*fov_range), lo_fov, np.radians(50))
            f = 0.5 * min(h, w) / np.tan(half)
            k = np.array([[f, 0.0, (w - 1) / 2], [0.0, f, (h - 1) / 2], [0.0, 0.0, 1.0]])
            cam = Camera(k, pose, h, w)
            score = probe(scene, cam, backend)
            if score > best[0]:
                best = (score, cam)
            if score >= 0.2:
                break
        cams.append(best[1])
    return cams


def probe(scene: Scene, cam: Camera, backend: Backend) -> float:
    """Fraction of an 8 x 8 sub-sampled image of ``cam`` that sees the building."""
    sub = np.array([8.0 / cam.width, 8.0 / cam.height])
    # Camera.resized(8, 8) by other arithmetic: its K differs in the last bit, which could flip a
    # probe ray on a triangle edge and so the camera picked for a seed; these bits are kept.
    k = np.diag([*sub, 1.0]) @ cam.K
    k[:2, 2] += 0.5 * sub - 0.5  # pixel centres: u' = (u + 0.5) s - 0.5
    face, _, _ = cast(
        scene, k, cam.cam_from_world, h=8, w=8, backend=resolve_backend(backend, "probe")
    )
    return float(((face >= 0) & (face < scene.n_building_faces)).mean())


def check_count(n_views: Any, func: str) -> None:
    """Raise ArgumentTypeError for a non-int ``n_views`` and InvalidArgumentError below 1."""
    if isinstance(n_views, bool) or not isinstance(n_views, (int, np.integer)):
        raise ArgumentTypeError(f"{func}: `n_views` must be an int; got {type(n_views).__name__}")
    if n_views < 1:
        raise InvalidArgumentError(f"{func}: `n_views` must be >= 1; got {n_views}")


def check_seed(seed: Any, func: str) -> None:
    """Raise ArgumentTypeError for a seed that is not an int, InvalidArgumentError below 0."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ArgumentTypeError(f"{func}: `seed` must be an int; got {type(seed).__name__}")
    if seed < 0:  # numpy's SeedSequence takes only non-negative entropy
        raise InvalidArgumentError(f"{func}: `seed` must be a non-negative int; got {seed}")
