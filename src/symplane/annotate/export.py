"""Exports of a :class:`~symplane.annotate.pipeline.SceneAnnotation`: JSON, overlays, 3D scene.

JSON schema (``format = "symplane-annotation"``, ``version = 1``)
------------------------------------------------------------------
::

    {
      "format": "symplane-annotation",
      "version": 1,
      "frame": "world",                  # the reconstruction's / scene's world frame
      "plane_equation": "n . x + d = 0",
      "scale": 31.2,                     # scene scale all tolerances were relative to
      "planes": [                        # sorted by decreasing support
        {"normal": [nx, ny, nz],         # unit normal, canonical sign
         "offset": d,
         "support": w,                   # total RANSAC inliers of the member pairs
         "n_pairs": k,
         "completed": false,             # true: added by dihedral completion (support 0)
         "angle_spread_deg": a, "offset_spread": o,
         "pairs": [["img_3", "img_5"], ...]},   # [query, flipped] of each member pair
        ...
      ],
      "images": [{"name", "width", "height", "K", "cam_from_world"}, ...],   # OpenCV
      "pairs": [{"query", "flipped", "status", "n_candidates", "n_matches", "n_lifted",
                 "n_inliers", "rms", "plane": [nx, ny, nz, d] | null, "cluster": i | -1}, ...],
      "settings": {...},
      "timings": {"features": s, "matching": s, ...}
    }

Readers must check ``format`` and ``version``; a later version only adds fields. The file is
written atomically (a temporary file in the same folder, flushed, then :func:`os.replace`), so
an interrupted run leaves either the previous file or none, never half of one.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .._optional import require
from ..camera import plane_extent, project_plane
from ..errors import InvalidArgumentError, SymplaneError
from ..plane import Plane
from .pipeline import SceneAnnotation
from .scene import SceneImages

__all__ = [
    "ANNOTATION_FORMAT",
    "ANNOTATION_VERSION",
    "PLANE_COLORS",
    "annotation_to_dict",
    "draw_planes",
    "export_scene_3d",
    "read_annotation_json",
    "save_plane_overlays",
    "write_annotation_json",
    "write_json_atomic",
]

#: The ``format`` field of the JSON output.
ANNOTATION_FORMAT = "symplane-annotation"
#: The schema version written.
ANNOTATION_VERSION = 1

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


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def annotation_to_dict(
    annotation: SceneAnnotation, scene: SceneImages | None = None
) -> dict[str, Any]:
    """The JSON document of an annotation (schema in the module docstring).

    Parameters
    ----------
    annotation : SceneAnnotation
        The result of :func:`~symplane.annotate.annotate_scene`.
    scene : SceneImages, optional
        Adds the ``images`` (cameras) section.

    Returns
    -------
    dict
        JSON-serialisable.

    Raises
    ------
    SymplaneError
        Never for a well-formed annotation.

    Shapes
    ------
    - ``len(result["planes"]) == len(annotation.annotations)``

    Examples
    --------
    >>> from symplane.annotate import SceneAnnotation
    >>> d = annotation_to_dict(SceneAnnotation([], [], np.zeros(0, np.int64), 2.0, []))
    >>> d["format"], d["version"], d["planes"]
    ('symplane-annotation', 1, [])
    """
    planes = []
    for a in annotation.annotations:
        members = [annotation.candidates[int(i)] for i in a.members]
        planes.append(
            {
                "normal": [float(v) for v in np.asarray(a.plane.normal)],
                "offset": float(a.plane.offset),
                "support": float(a.support),
                "n_pairs": int(a.n_pairs),
                "completed": bool(a.completed),
                "angle_spread_deg": float(a.angle_spread_deg),
                "offset_spread": float(a.offset_spread),
                "pairs": [list(c.names) for c in members],
            }
        )
    pairs = []
    for c, lab in zip(annotation.candidates, annotation.labels, strict=True):
        pairs.append(
            {
                "query": c.names[0],
                "flipped": c.names[1],
                "status": c.status,
                "n_candidates": int(c.n_candidates),
                "n_matches": int(c.n_matches),
                "n_lifted": int(c.n_lifted),
                "n_inliers": int(c.n_inliers),
                "rms": _num(c.rms),
                "plane": None
                if c.plane is None
                else [float(v) for v in np.asarray(c.plane.equation)],
                "cluster": int(lab),
            }
        )
    doc: dict[str, Any] = {
        "format": ANNOTATION_FORMAT,
        "version": ANNOTATION_VERSION,
        "frame": "world",
        "plane_equation": "n . x + d = 0",
        "scale": float(annotation.scale),
        "planes": planes,
        "images": [],
        "pairs": pairs,
        "settings": dict(annotation.settings),
        "timings": {k: float(v) for k, v in annotation.timings.items()},
    }
    if scene is not None:
        doc["images"] = [
            {
                "name": f.name,
                "width": int(f.width),
                "height": int(f.height),
                "K": np.asarray(f.K).tolist(),
                "cam_from_world": np.asarray(f.cam_from_world).tolist(),
            }
            for f in scene.frames
        ]
    return doc


def write_json_atomic(path: str | Path, document: Any) -> Path:
    """Write JSON atomically: a temporary file beside ``path``, fsynced, then ``os.replace``.

    Parameters
    ----------
    path : str or Path
        Destination (its folder is created).
    document : object
        JSON-serialisable data.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    TypeError
        If ``document`` is not serialisable (``path`` is then left untouched).

    Shapes
    ------
    - not applicable (a file)

    Examples
    --------
    >>> import tempfile, json
    >>> p = write_json_atomic(tempfile.mkdtemp() + "/a.json", {"x": 1})
    >>> json.loads(p.read_text())
    {'x': 1}
    """
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(document, fh, indent=1, allow_nan=False)
            fh.write("\n")
            fh.flush()
            os.fsync(fh.fileno())
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)  # mkstemp creates 0600; give the usual permissions
        os.replace(tmp, dest)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return dest


def write_annotation_json(
    path: str | Path, annotation: SceneAnnotation, scene: SceneImages | None = None
) -> Path:
    """Write :func:`annotation_to_dict` atomically to ``path``.

    Parameters
    ----------
    path : str or Path
        Output file.
    annotation : SceneAnnotation
        The annotation.
    scene : SceneImages, optional
        Adds the cameras.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    OSError
        If the folder is not writable.

    Shapes
    ------
    - not applicable (a file)

    Examples
    --------
    >>> import tempfile
    >>> from symplane.annotate import SceneAnnotation
    >>> ann = SceneAnnotation([], [], np.zeros(0, np.int64), 1.0, [])
    >>> read_annotation_json(write_annotation_json(tempfile.mkdtemp() + "/p.json", ann))["planes"]
    []
    """
    return write_json_atomic(path, annotation_to_dict(annotation, scene))


def read_annotation_json(path: str | Path) -> dict[str, Any]:
    """Read and validate a JSON file written by :func:`write_annotation_json`.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    dict
        The document.

    Raises
    ------
    SymplaneError
        If the format is not ``"symplane-annotation"`` or the version is newer than this
        library's, or a plane entry lacks ``normal``/``offset``/``support``.

    Shapes
    ------
    - not applicable (a file)

    Examples
    --------
    >>> import tempfile, json
    >>> p = tempfile.mkdtemp() + "/x.json"
    >>> _ = open(p, "w").write(json.dumps({"format": "other"}))
    >>> read_annotation_json(p)
    Traceback (most recent call last):
    ...
    symplane.errors.SymplaneError: read_annotation_json: ... has format 'other', ...
    """
    func = "read_annotation_json"
    doc: dict[str, Any] = json.loads(Path(path).read_text(encoding="utf-8"))
    if doc.get("format") != ANNOTATION_FORMAT:
        raise SymplaneError(
            f"{func}: {str(path)!r} has format {doc.get('format')!r}, expected "
            f"{ANNOTATION_FORMAT!r}"
        )
    if int(doc.get("version", -1)) > ANNOTATION_VERSION:
        raise SymplaneError(
            f"{func}: {str(path)!r} has version {doc.get('version')}; this symplane reads "
            f"versions <= {ANNOTATION_VERSION}"
        )
    for i, p in enumerate(doc.get("planes", [])):
        if not {"normal", "offset", "support"} <= set(p):
            raise SymplaneError(f"{func}: plane {i} lacks normal, offset or support")
    return doc


def _polygons(
    planes: Plane[Any], points: npt.NDArray[np.float64], band: float
) -> list[npt.NDArray[np.float64]]:
    return [plane_extent(planes[k], points, band=band) for k in range(planes.shape[0])]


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
        Without OpenCV.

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
    cv2 = require("cv2", "draw_planes")
    out = np.ascontiguousarray(image, dtype=np.uint8).copy()
    h, w = out.shape[:2]
    th = thickness or max(1, round(max(h, w) / 300))
    overlay = out.copy()
    projected = []
    for k, poly in enumerate(polygons):
        uv = project_plane(np.asarray(poly, dtype=np.float64), K, cam_from_world)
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
        Without OpenCV.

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
    cv2 = require("cv2", "save_plane_overlays")
    from ..camera import scale_intrinsics

    root = Path(out_dir)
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
        drawn = draw_planes(img, polys, kk, f.cam_from_world, labels=labels)
        path = root / f"{Path(f.name).stem}.png"
        ok = cv2.imwrite(str(path), np.ascontiguousarray(drawn[:, :, ::-1]))
        if not ok:
            raise OSError(f"save_plane_overlays: cannot write {str(path)!r}")
        written.append(path)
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
        ``path``.

    Raises
    ------
    ValueError
        If the suffix is neither ``.glb`` nor ``.ply``.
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
    trimesh = require("trimesh", "export_scene_3d")
    dest = Path(path)
    suffix = dest.suffix.lower()
    if suffix not in (".glb", ".ply"):
        raise InvalidArgumentError(
            f"export_scene_3d: suffix must be .glb or .ply; got {dest.suffix!r}"
        )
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
    tmp = dest.with_name(f".{dest.name}.tmp")
    tmp.write_bytes(data if isinstance(data, bytes) else bytes(data))
    os.replace(tmp, dest)
    return dest
