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
      "images": [                        # only with a scene; cameras are OpenCV
        {"name": "img_3", "width": w, "height": h, "K": [[...]] (3x3),
         "cam_from_world": [[...]] (4x4),
         "planes_cam": [[nx, ny, nz, d], ...],   # every plane in this camera, "planes" order,
                                                 # the world sign moved by the pose
         "visible": [true, false, ...],          # Alg. 1 visibility of each plane
         "visibility_source": "depth"},          # "depth" | "sparse" | "none"
        ...
      ],
      "pairs": [{"query", "flipped", "status", "n_candidates", "n_matches", "n_lifted",
                 "n_inliers", "rms", "plane": [nx, ny, nz, d] | null, "cluster": i | -1}, ...],
      "settings": {...},
      "timings": {"depth": s, "features": s, "matching": s, ...},
      "depth": null | {                  # the dense depth the matches were lifted with
         "source": "stereo" | "folder" | "given",
         "folder": "depth" | null,       # where the maps are, relative to this file
         "median_coverage": c,
         "settings": {...},              # of the stereo, or the folder read
         "maps": [{"name", "source": "stereo" | "file" | "given" | "none",
                   "size": [h, w], "coverage", "neighbors": [...],
                   "file", "scale", "n_aligned", "align_error", "note"}, ...]},
      "diagnosis": null | {              # why no plane was found (null when there are planes)
         "stage", "reason", "hint", "message", "option", "keyword", "counts": {...}}
    }

``depth`` and ``diagnosis`` are absent from files written before them. The maps in
``depth.folder`` are ``<image name>.npy``: float32 z-depth in the world frame's units, 0 where
there is none, each at its image's size or a uniform downscale of it.

The per-image labels (``planes_cam``, ``visible``, ``visibility_source``) are those of
:func:`symplane.annotate.labels.image_labels`: visibility from the frame's depth map, else from
the SfM points it observes with the pixel threshold scaled to the image's point density, else
none (all false). Files written before they existed lack the three keys; a reader finds all three
or none.

Readers must check ``format`` and ``version``; a later version only adds fields. The file is
written atomically (a temporary file in the same folder, flushed, then :func:`os.replace`), so
an interrupted run leaves either the previous file or none, never half of one.

The pictures (:func:`draw_planes`, :func:`save_plane_overlays`, :func:`export_scene_3d`) are
implemented in a private module and documented here.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._internal.checks import check_instance
from .._internal.io import atomic_open, check_path
from .._internal.jsondoc import Arr, At, Bool, Const, Int, Map, Nullable, Num, Obj, Str, load_json
from ..errors import ArgumentTypeError, InvalidArgumentError, NonFiniteInputError
from ..synthetic.io import check_camera_record
from ._pictures import PLANE_COLORS, draw_planes, export_scene_3d, save_plane_overlays
from .labels import ImageLabels, image_labels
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


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _image_records(
    annotation: SceneAnnotation, scene: SceneImages, labels: Sequence[ImageLabels] | None
) -> list[dict[str, Any]]:
    """The ``images`` section: each frame's camera, then its labels (planes in document order)."""
    func = "annotation_to_dict"
    n_planes = len(annotation.annotations)
    labs = list(image_labels(annotation, scene) if labels is None else labels)
    if len(labs) != len(scene.frames):
        raise InvalidArgumentError(
            f"{func}: `labels` must hold one entry per frame ({len(scene.frames)}); got {len(labs)}"
        )
    records = []
    for i, (f, lab) in enumerate(zip(scene.frames, labs, strict=True)):
        eq = np.asarray(lab.planes_cam.as_numpy().equation, dtype=np.float64).reshape(-1, 4)
        vis = np.asarray(lab.visible, dtype=bool).reshape(-1)
        if lab.name != f.name or len(eq) != n_planes or len(vis) != n_planes:
            raise InvalidArgumentError(
                f"{func}: `labels[{i}]` must be frame {f.name!r}'s with {n_planes} planes; "
                f"got {lab.name!r} with {len(eq)} planes and {len(vis)} flags"
            )
        records.append(
            {
                "name": f.name,
                "width": int(f.width),
                "height": int(f.height),
                "K": np.asarray(f.K).tolist(),
                "cam_from_world": np.asarray(f.cam_from_world).tolist(),
                "planes_cam": eq.tolist(),
                "visible": [bool(v) for v in vis],
                "visibility_source": str(lab.source),
            }
        )
    return records


def annotation_to_dict(
    annotation: SceneAnnotation,
    scene: SceneImages | None = None,
    *,
    labels: Sequence[ImageLabels] | None = None,
    depth_folder: str | None = None,
) -> dict[str, Any]:
    """The JSON document of an annotation (schema in the module docstring).

    Parameters
    ----------
    annotation : SceneAnnotation
        The result of :func:`~symplane.annotate.annotate_scene`.
    scene : SceneImages, optional
        Adds the ``images`` section: each frame's camera and its labels (the planes in its
        camera frame and their visibility).
    labels : sequence of ImageLabels, optional
        The labels to write, one per frame of ``scene`` (in frame order), e.g. from
        :func:`~symplane.annotate.labels.image_labels` with other thresholds; by default
        ``image_labels(annotation, scene)``. Ignored without ``scene``.
    depth_folder : str, optional
        Where the depth maps are written, relative to the JSON file (``symplane annotate``
        writes them to ``"depth"``), recorded as ``depth.folder``.

    Returns
    -------
    dict
        JSON-serialisable.

    Raises
    ------
    InvalidArgumentError
        If ``labels`` does not hold one entry per frame, each with the annotation's planes.
    DegenerateInputError
        If a frame's pose is not rigid.

    Shapes
    ------
    - ``len(result["planes"]) == len(annotation.annotations)``
    - with ``scene``: ``len(result["images"]) == len(scene.frames)``; each image's
      ``planes_cam`` ``(P, 4)`` and ``visible`` ``(P,)``, ``P = len(result["planes"])``

    Examples
    --------
    >>> from symplane.annotate import SceneAnnotation
    >>> d = annotation_to_dict(SceneAnnotation([], [], np.zeros(0, np.int64), 2.0, []))
    >>> d["format"], d["version"], d["planes"]
    ('symplane-annotation', 1, [])
    """
    check_instance(annotation, SceneAnnotation, "annotation_to_dict", name="annotation")
    if depth_folder is not None and not isinstance(depth_folder, str):
        raise ArgumentTypeError(
            "annotation_to_dict: `depth_folder` must be a str (a folder relative to the JSON) "
            f"or None; got {type(depth_folder).__name__}"
        )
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
        "depth": None,
        "diagnosis": None if annotation.diagnosis is None else annotation.diagnosis.to_dict(),
    }
    if annotation.depth is not None:
        doc["depth"] = {"folder": depth_folder, **annotation.depth.to_dict()}
    if scene is not None:
        doc["images"] = _image_records(annotation, scene, labels)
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
        The destination, as a :class:`~pathlib.Path`.

    Raises
    ------
    ArgumentTypeError
        If ``document`` is not serialisable (``path`` is then left untouched); also a
        :class:`TypeError`.
    NonFiniteInputError
        If ``document`` holds NaN or inf, which JSON cannot represent.

    Shapes
    ------
    - not applicable (one file holding any JSON value)

    Examples
    --------
    >>> import tempfile, json
    >>> p = write_json_atomic(tempfile.mkdtemp() + "/a.json", {"x": 1})
    >>> json.loads(p.read_text())
    {'x': 1}
    """
    func = "write_json_atomic"
    dest = check_path(path, func)
    dest.parent.mkdir(parents=True, exist_ok=True)
    try:
        with atomic_open(dest) as fh:  # on an error, the temporary file goes and dest stays
            json.dump(document, fh, indent=1, allow_nan=False)
            fh.write("\n")
    except TypeError as err:
        raise ArgumentTypeError(f"{func}: `document` is not JSON-serialisable ({err})") from None
    except ValueError as err:  # NaN or inf (allow_nan=False), or a circular reference
        error = NonFiniteInputError if "Out of range float" in str(err) else InvalidArgumentError
        raise error(f"{func}: `document` cannot be written as JSON ({err})") from None
    return dest


def write_annotation_json(
    path: str | Path,
    annotation: SceneAnnotation,
    scene: SceneImages | None = None,
    *,
    labels: Sequence[ImageLabels] | None = None,
    depth_folder: str | None = None,
) -> Path:
    """Write :func:`annotation_to_dict` atomically to ``path``.

    Parameters
    ----------
    path : str or Path
        Output file.
    annotation : SceneAnnotation
        The annotation.
    scene : SceneImages, optional
        Adds the cameras and the per-image labels.
    labels : sequence of ImageLabels, optional
        See :func:`annotation_to_dict`.
    depth_folder : str, optional
        See :func:`annotation_to_dict`.

    Returns
    -------
    Path
        The file written (``path``), ready for :func:`read_annotation_json`.

    Raises
    ------
    OSError
        If the folder is not writable.
    InvalidArgumentError
        If ``labels`` does not match ``scene`` and ``annotation`` (see
        :func:`annotation_to_dict`).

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
    func = "write_annotation_json"
    dest = check_path(path, func)
    check_instance(annotation, SceneAnnotation, func, name="annotation")
    doc = annotation_to_dict(annotation, scene, labels=labels, depth_folder=depth_folder)
    return write_json_atomic(dest, doc)


def read_annotation_json(path: str | Path) -> dict[str, Any]:
    """Read and validate a JSON file written by :func:`write_annotation_json`.

    Parameters
    ----------
    path : str or Path
        A ``planes.json`` of any version up to :data:`ANNOTATION_VERSION`.

    Returns
    -------
    dict
        The document.

    Raises
    ------
    FileNotFoundError
        If ``path`` is not an existing file.
    FileFormatError
        If the file is not UTF-8 JSON, the format is not ``"symplane-annotation"``, the
        version is newer than this library's, or a field has the wrong type or value (a plane
        without a finite, non-zero ``normal`` of 3 numbers, a finite ``offset`` and a
        ``support`` >= 0; an image without its name, size and finite ``K`` and pose; an
        image's labels without all three of ``planes_cam`` (one finite row ``[nx, ny, nz, d]``
        with a non-zero normal per plane), ``visible`` (one boolean per plane) and
        ``visibility_source`` (``"depth"``, ``"sparse"`` or ``"none"``, the last with no plane
        visible)), a ``depth`` section without a known source or whose maps lack a name, a
        known source, a ``[h, w]`` size of positive integers or a coverage in ``[0, 1]``
        (its ``folder`` a plain name), or a ``diagnosis`` without its stage, reason and hint
        (its ``counts`` integers >= 0). The message names the file and the field, e.g.
        ``planes[2].offset`` or ``images[0].visible``.

    Shapes
    ------
    - not applicable (the document is a dict)

    Examples
    --------
    >>> import tempfile, json
    >>> p = tempfile.mkdtemp() + "/x.json"
    >>> _ = open(p, "w").write(json.dumps({"format": "other"}))
    >>> read_annotation_json(p)
    Traceback (most recent call last):
    ...
    symplane.errors.FileFormatError: read_annotation_json: ... has format 'other'; ...
    """
    func = "read_annotation_json"
    doc: dict[str, Any] = load_json(check_path(path, func), func, ANNOTATION_SCHEMA)
    return doc


#: The per-image label fields, written together (files from before them have none).
_LABEL_KEYS = ("planes_cam", "visible", "visibility_source")
_SOURCES = ("depth", "sparse", "none")
_FINITE = Num()
_COUNT = Int(low=0)


def _nonzero_normal(rows: list[list[float]], at: At) -> None:
    """Each ``[nx, ny, nz, ...]`` row of ``rows`` has a non-zero normal."""
    for i, row in enumerate(rows):
        if not any(v != 0 for v in row[:3]):
            at.index(i).fail(f"field `{at.index(i).field}` has a zero normal")


def _check_plane_record(rec: dict[str, Any], at: At) -> None:
    if not any(v != 0 for v in rec["normal"]):
        at.fail(f"field `{at.key('normal').field}` must be non-zero; got {rec['normal']}")


def _check_labels(rec: dict[str, Any], at: At, n_planes: int) -> None:
    """An image's labels: all three fields or none, one entry per plane, consistent."""
    if not any(k in rec for k in _LABEL_KEYS):
        return
    for key in _LABEL_KEYS:
        if key not in rec:
            at.fail(f"field `{at.key(key).field}` is missing")
    _LABELS.check(rec, at)
    for key in ("planes_cam", "visible"):
        if len(rec[key]) != n_planes:
            at.fail(
                f"field `{at.key(key).field}` must hold one entry per plane ({n_planes}); "
                f"got {len(rec[key])}"
            )
    _nonzero_normal(rec["planes_cam"], at.key("planes_cam"))
    if rec["visibility_source"] == "none" and any(rec["visible"]):
        at.fail(f"field `{at.key('visible').field}` must be all false when the source is 'none'")


def _check_document(doc: dict[str, Any], at: At) -> None:
    """Cross-field checks: unique image names, labels against the planes."""
    images = doc.get("images", [])
    names = [rec["name"] for rec in images]
    if len(set(names)) != len(names):
        twice = sorted({n for n in names if names.count(n) > 1})[0]
        at.fail(f"field `images` names the image {twice!r} twice")
    for i, rec in enumerate(images):
        _check_labels(rec, at.key("images").index(i), len(doc["planes"]))


_PLANE = Obj(
    {"normal": Arr(_FINITE, 3), "offset": _FINITE, "support": Num(low=0.0)},
    {
        "n_pairs": _COUNT,
        "completed": Bool(),
        "angle_spread_deg": Num(low=0.0),
        "offset_spread": Num(low=0.0),
        "pairs": Arr(Arr(Str(name="relative"), 2)),
    },
    check=_check_plane_record,
)
_LABELS = Obj(
    {
        "planes_cam": Arr(Arr(_FINITE, 4)),
        "visible": Arr(Bool()),
        "visibility_source": Str(_SOURCES),
    }
)
_IMAGE = Obj(
    {
        "name": Str(name="relative"),
        "width": Int(low=1),
        "height": Int(low=1),
        "K": Arr(Arr(_FINITE, 3), 3),
        "cam_from_world": Arr(Arr(_FINITE, 4), 4),
    },
    check=check_camera_record,
)
_DEPTH_MAP = Obj(
    {
        "name": Str(name="relative"),
        "source": Str(("stereo", "file", "given", "none")),
        "size": Arr(Int(low=1), 2),
        "coverage": Num(low=0.0, high=1.0),
    },
    {
        "neighbors": Arr(Str(name="relative")),
        "file": Nullable(Str()),
        "scale": Num(low=0.0, strict_low=True),
        "n_aligned": _COUNT,
        "align_error": Nullable(Num(low=0.0)),
        "note": Nullable(Str()),
    },
)
_DEPTH = Obj(
    {"source": Str(("stereo", "folder", "given")), "maps": Arr(_DEPTH_MAP)},
    {
        "folder": Nullable(Str(name="plain")),
        "median_coverage": Num(low=0.0, high=1.0),
        "settings": Obj({}),
    },
)
_DIAGNOSIS = Obj(
    {"stage": Str(), "reason": Str(), "hint": Str()},
    {
        "message": Str(),
        "option": Nullable(Str()),
        "keyword": Nullable(Str()),
        "counts": Map(_COUNT),
    },
)
_PAIR = Obj(
    {"query": Str(name="relative"), "flipped": Str(name="relative"), "status": Str()},
    {
        "n_candidates": _COUNT,
        "n_matches": _COUNT,
        "n_lifted": _COUNT,
        "n_inliers": _COUNT,
        "rms": Nullable(Num(low=0.0)),
        "plane": Nullable(Arr(_FINITE, 4)),
        "cluster": Int(low=-1),
    },
)
#: The schema of ``planes.json`` (the module docstring), as :func:`read_annotation_json` checks.
ANNOTATION_SCHEMA = Obj(
    {
        "frame": Const("world"),
        "scale": Num(low=0.0, strict_low=True),
        "planes": Arr(_PLANE),
    },
    {
        "plane_equation": Const("n . x + d = 0"),
        "images": Arr(_IMAGE),
        "pairs": Arr(_PAIR),
        "settings": Obj({}),
        "timings": Map(Num(low=0.0)),
        "depth": Nullable(_DEPTH),
        "diagnosis": Nullable(_DIAGNOSIS),
    },
    header=(ANNOTATION_FORMAT, ANNOTATION_VERSION),
    check=_check_document,
)
