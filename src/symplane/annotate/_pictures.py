"""Pictures of an annotation: planes drawn over the images, and the scene as GLB or PLY.

The public names are re-exported by :mod:`symplane.annotate.export`, their documented home.
Every file is written atomically (see :mod:`symplane._internal.io`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .._internal.checks import (
    check_finite,
    check_image,
    check_instance,
    check_int,
    check_real,
    host_f64,
)
from .._internal.io import check_path, write_bytes_atomic
from .._internal.optional import require
from ..camera import plane_extent, scale_intrinsics
from ..camera._pinhole import check_k, check_pose
from ..camera._planes import project_polygon
from ..errors import ArgumentTypeError, InvalidArgumentError, ShapeError
from ..plane import Plane
from .pipeline import SceneAnnotation
from .scene import SceneImages

__all__ = ["PLANE_COLORS", "draw_planes", "export_scene_3d", "save_plane_overlays"]

#: RGB colours of planes 0, 1, ... (cycled).
PLANE_COLORS: tuple[tuple[int, int, int], ...] = (
    (230, 25, 75),
    (60, 180, 75),
    (0, 130, 200),
    (245, 130, 48),
    (145, 30, 180),
    (70, 240, 240),
    (240, 50, 230),
    (210, 245, 60),
)


def _polygons(
    planes: Plane[Any], points: npt.NDArray[np.float64], band: float
) -> list[npt.NDArray[np.float64]]:
    return [plane_extent(planes[k], points, band=band) for k in range(planes.shape[0])]


# OpenCV refuses line widths above its MAX_THICKNESS (32767) with an assertion.
_MAX_THICKNESS = 32767


def _check_polygons(polygons: Any, func: str) -> list[npt.NDArray[np.float64]]:
    """A sequence of finite ``(M, 3)`` polygons, each named ``polygons[k]`` in errors."""
    if isinstance(polygons, str | bytes) or not isinstance(polygons, Sequence | np.ndarray):
        raise ArgumentTypeError(
            f"{func}: `polygons` must be a sequence of (M, 3) arrays; got {type(polygons).__name__}"
        )
    out = []
    for k, poly in enumerate(polygons):
        a = host_f64(poly, func, f"polygons[{k}]")
        if a.ndim != 2 or a.shape[1] != 3:
            raise ShapeError(f"{func}: `polygons[{k}]` must have shape (M, 3); got {a.shape}")
        check_finite(a, func, f"polygons[{k}]")
        out.append(a)
    return out


def _check_draw_labels(labels: Any, func: str) -> list[str] | None:
    """None, or a sequence of str (a str itself is not a sequence of labels)."""
    if labels is None:
        return None
    if isinstance(labels, str | bytes) or not isinstance(labels, Sequence | np.ndarray):
        raise ArgumentTypeError(
            f"{func}: `labels` must be a sequence of str; got {type(labels).__name__} {labels!r}"
        )
    out = list(labels)
    for i, lab in enumerate(out):
        if not isinstance(lab, str):
            raise ArgumentTypeError(f"{func}: `labels[{i}]` must be a str; got {lab!r}")
    return out


def draw_planes(
    image: npt.NDArray[np.uint8],
    polygons: Sequence[npt.ArrayLike],
    K: npt.ArrayLike,
    cam_from_world: npt.ArrayLike,
    *,
    labels: Sequence[str] | None = None,
    alpha: float = 0.35,
    thickness: int | None = None,
) -> npt.NDArray[np.uint8]:
    """Draw world-frame plane polygons over an image (filled, translucent, outlined).

    Parameters
    ----------
    image : ndarray of uint8
        RGB image.
    polygons : sequence of array_like
        One ``(M, 3)`` polygon per plane (e.g. :func:`symplane.camera.plane_extent`); plane ``k``
        gets ``PLANE_COLORS[k % 8]``.
    K, cam_from_world : array_like
        The image's camera.
    labels : sequence of str, optional
        Text drawn at each polygon's centre.
    alpha : float
        Fill opacity.
    thickness : int, optional
        Outline width (default: 1/300 of the longer side, at least 1).

    Returns
    -------
    ndarray of uint8
        A new RGB image.

    Raises
    ------
    ImportError
        If OpenCV (``cv2``, the ``symplane[opencv]`` extra) is not installed.
    ShapeError
        If ``image`` is not a non-empty ``(H, W, 3)`` (or ``(H, W)``) array, or a polygon is
        not ``(M, 3)`` (the message names ``polygons[k]``).
    ArgumentTypeError
        If an argument has the wrong type (e.g. a complex image, ``labels`` that are not
        strings, a float ``thickness``).
    InvalidArgumentError
        If ``alpha`` is outside [0, 1], ``thickness`` outside [0, 32767] or a float image
        outside [0, 255].
    NonFiniteInputError
        If ``image`` or a polygon holds NaN or inf.

    Shapes
    ------
    - ``image``, return: ``(H, W, 3)``

    Examples
    --------
    >>> _ = __import__("pytest").importorskip("cv2")
    >>> from symplane.camera import intrinsics_matrix
    >>> quad = np.array([[-1.0, -1, 4], [1, -1, 4], [1, 1, 4], [-1, 1, 4]])
    >>> out = draw_planes(np.zeros((100, 100, 3), np.uint8), [quad],
    ...                   intrinsics_matrix(100, 100, 49.5, 49.5), np.eye(4))
    >>> bool(out[50, 50].any()), bool(out[2, 2].any())
    (True, False)
    """
    func = "draw_planes"
    cv2 = require("cv2", func)
    out = check_image(image, func).copy()  # drawn on: never the caller's array
    polys = _check_polygons(polygons, func)
    labels = _check_draw_labels(labels, func)
    check_real(alpha, func, "alpha", low=0.0, high=1.0)
    if thickness is not None:
        check_int(thickness, func, "thickness", low=0, high=_MAX_THICKNESS)  # 0: the default
    h, w = out.shape[:2]
    th = thickness or max(1, round(max(h, w) / 300))
    overlay = out.copy()
    projected = []
    k_mat = check_k(K, func)
    pose = check_pose(cam_from_world, func)
    for k, poly in enumerate(polys):
        uv = project_polygon(poly, k_mat, pose, near=1e-3, func=func, name=f"polygons[{k}]")
        projected.append(uv)
        if len(uv) < 3:
            continue
        big = np.clip(uv, -4 * max(h, w), 5 * max(h, w))
        cv2.fillPoly(overlay, [np.round(big).astype(np.int32)], PLANE_COLORS[k % 8])
    out = cv2.addWeighted(overlay, alpha, out, 1 - alpha, 0)
    for k, uv in enumerate(projected):
        if len(uv) < 2:
            continue
        big = np.round(np.clip(uv, -4 * max(h, w), 5 * max(h, w))).astype(np.int32)
        cv2.polylines(out, [big], True, PLANE_COLORS[k % 8], th, cv2.LINE_AA)
        if labels is not None and k < len(labels):
            c = np.clip(uv.mean(axis=0), [5, 15], [w - 40, h - 5]).astype(int)
            cv2.putText(
                out,
                labels[k],
                (int(c[0]), int(c[1])),
                cv2.FONT_HERSHEY_SIMPLEX,
                max(0.4, max(h, w) / 1000),
                PLANE_COLORS[k % 8],
                th,
                cv2.LINE_AA,
            )
    return np.asarray(out, dtype=np.uint8)


def save_plane_overlays(
    scene: SceneImages,
    annotation: SceneAnnotation,
    out_dir: str | Path,
    *,
    band: float = 0.01,
    max_planes: int = 8,
    max_size: int | None = 1600,
) -> list[Path]:
    """Write one PNG per image with the annotation's planes drawn over it.

    Each plane is drawn as the rectangle of :func:`symplane.camera.plane_extent` over the scene
    points within ``band * scale`` of it (the part of the plane the scene covers).

    Parameters
    ----------
    scene : SceneImages
        The scene (images, cameras, points).
    annotation : SceneAnnotation
        The planes.
    out_dir : str or Path
        Folder (created); files are ``<image stem>.png``.
    band : float
        Point band around each plane, relative to the scene scale.
    max_planes : int
        Draw at most this many planes (by support).
    max_size : int, optional
        Downscale the output so its longer side is at most this.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    ImportError
        Without OpenCV, which draws and encodes the pictures.
    InvalidArgumentError
        If ``band`` is negative, ``max_planes`` below 0 or ``max_size`` below 1 (an
        :class:`ArgumentTypeError` if one is not a number, ``out_dir`` not a path).
    OSError
        If a file cannot be written (the files already written stay).

    Shapes
    ------
    - one ``(H', W', 3)`` PNG per frame

    Examples
    --------
    >>> pytest = __import__("pytest"); _ = pytest.importorskip("cv2")
    >>> import tempfile
    >>> from symplane.annotate import Frame, SceneAnnotation, SceneImages
    >>> img = np.zeros((8, 8, 3), np.uint8)
    >>> s = SceneImages([Frame("a", np.eye(3), np.eye(4), 8, 8, image=img)], np.zeros((1, 3)))
    >>> ann = SceneAnnotation([], [], np.zeros(0, np.int64), 1.0, [])
    >>> [p.name for p in save_plane_overlays(s, ann, tempfile.mkdtemp())]
    ['a.png']
    """
    func = "save_plane_overlays"
    check_instance(scene, SceneImages, func, name="scene")
    check_instance(annotation, SceneAnnotation, func, name="annotation")
    root = check_path(out_dir, func, "out_dir", file=False, empty=True)
    check_real(band, func, "band", low=0.0)
    check_int(max_planes, func, "max_planes", low=0)
    if max_size is not None:
        check_int(max_size, func, "max_size", low=1)
    cv2 = require("cv2", func)
    root.mkdir(parents=True, exist_ok=True)
    planes = annotation.planes
    k = min(planes.shape[0], max_planes)
    polys = (
        _polygons(planes[:k], scene.points, band * annotation.scale) if len(scene.points) else []
    )
    labels = [f"{i}" for i in range(k)]
    written = []
    for f in scene.frames:
        img = f.load_image()
        kk = np.asarray(f.K)
        if max_size is not None and max(f.width, f.height) > max_size:
            s = max_size / max(f.width, f.height)
            img = cv2.resize(
                img, (round(f.width * s), round(f.height * s)), interpolation=cv2.INTER_AREA
            )
            kk = scale_intrinsics(kk, s)
        drawn = draw_planes(img, polys, kk, cam_from_world=f.cam_from_world, labels=labels)
        path = root / f"{Path(f.name).stem}.png"
        # Encoded in memory (the bytes cv2.imwrite would write), then replaced atomically.
        ok, png = cv2.imencode(".png", np.ascontiguousarray(drawn[:, :, ::-1]))
        if not ok:
            raise OSError(f"save_plane_overlays: cannot write {str(path)!r}")
        written.append(write_bytes_atomic(path, png.tobytes()))
    return written


def export_scene_3d(
    scene: SceneImages,
    annotation: SceneAnnotation,
    path: str | Path,
    *,
    band: float = 0.01,
    max_points: int = 200_000,
    max_planes: int = 8,
) -> Path:
    """Write the scene points and a quad per plane as GLB (``.glb``) or PLY (``.ply``).

    Quads are the extents of :func:`symplane.camera.plane_extent` (both windings, so they
    render from either side), coloured like the overlays. In GLB the points are a point cloud
    node; in PLY they are unreferenced, coloured vertices next to the quads' faces.

    Parameters
    ----------
    scene : SceneImages
        Scene points and colours.
    annotation : SceneAnnotation
        The planes.
    path : str or Path
        Output file; the suffix picks the format.
    band : float
        See :func:`save_plane_overlays`.
    max_points : int
        Subsample the points to at most this many.
    max_planes : int
        Export at most this many planes.

    Returns
    -------
    Path
        The file written; its suffix chose the format.

    Raises
    ------
    InvalidArgumentError
        If the suffix of ``path`` is neither ``.glb`` nor ``.ply``, ``band`` is negative,
        ``max_points`` below 1 or ``max_planes`` below 0 (an :class:`ArgumentTypeError` if one
        is not a number or ``path`` not a path).
    ImportError
        Without trimesh.

    Shapes
    ------
    - points ``(P, 3)``; ``4`` vertices and ``4`` triangles per plane

    Examples
    --------
    >>> pytest = __import__("pytest"); _ = pytest.importorskip("trimesh")
    >>> import tempfile
    >>> from symplane.annotate import SceneAnnotation, SceneImages
    >>> s = SceneImages([], np.random.default_rng(0).normal(size=(10, 3)))
    >>> export_scene_3d(s, SceneAnnotation([], [], np.zeros(0, np.int64), 1.0, []),
    ...                 tempfile.mkdtemp() + "/s.ply").suffix
    '.ply'
    """
    func = "export_scene_3d"
    check_instance(scene, SceneImages, func, name="scene")
    check_instance(annotation, SceneAnnotation, func, name="annotation")
    dest = check_path(path, func)
    suffix = dest.suffix.lower()
    if suffix not in (".glb", ".ply"):
        raise InvalidArgumentError(
            f"{func}: `path` must end in .glb or .ply; got {str(dest)!r} (suffix {dest.suffix!r})"
        )
    check_real(band, func, "band", low=0.0)
    check_int(max_points, func, "max_points", low=1)
    check_int(max_planes, func, "max_planes", low=0)
    trimesh = require("trimesh", func)
    pts = np.asarray(scene.points, dtype=np.float64)
    cols = np.asarray(scene.colors, dtype=np.uint8)
    if len(cols) != len(pts):
        cols = np.full((len(pts), 3), 160, np.uint8)
    if len(pts) > max_points:
        sel = np.random.default_rng(0).choice(len(pts), max_points, replace=False)
        pts, cols = pts[np.sort(sel)], cols[np.sort(sel)]
    planes = annotation.planes
    k = min(planes.shape[0], max_planes)
    quads = _polygons(planes[:k], pts, band * annotation.scale) if len(pts) else []
    qv = np.concatenate(quads) if quads else np.zeros((0, 3))
    qf = []
    qc = []
    for i in range(len(quads)):
        b = 4 * i
        qf += [[b, b + 1, b + 2], [b, b + 2, b + 3], [b, b + 2, b + 1], [b, b + 3, b + 2]]
        qc += [(*PLANE_COLORS[i % 8], 255)] * 4
    dest.parent.mkdir(parents=True, exist_ok=True)
    rgba = np.concatenate([cols, np.full((len(cols), 1), 255, np.uint8)], axis=1)
    if suffix == ".glb":
        sc = trimesh.Scene()
        if len(pts):
            sc.add_geometry(trimesh.PointCloud(pts, colors=rgba), node_name="points")
        if len(qf):
            mesh = trimesh.Trimesh(qv, np.array(qf), vertex_colors=np.array(qc), process=False)
            sc.add_geometry(mesh, node_name="planes")
        data = sc.export(file_type="glb")
    else:
        verts = np.concatenate([qv, pts]) if len(pts) else qv
        vcol = np.concatenate([np.array(qc, np.uint8).reshape(-1, 4), rgba])
        faces = np.array(qf, dtype=np.int64).reshape(-1, 3)
        mesh = trimesh.Trimesh(verts, faces, vertex_colors=vcol, process=False)
        data = mesh.export(file_type="ply")
    return write_bytes_atomic(dest, data if isinstance(data, bytes) else bytes(data))
