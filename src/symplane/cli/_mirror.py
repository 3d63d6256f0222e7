r"""``symplane mirror``: options, checks; read a mesh or points, find planes and axes, write JSON.

The output is its own format, ``symplane-mirror`` version 1 (all lengths in the input's units)::

    {
      "format": "symplane-mirror", "version": 1,
      "input": "chair.ply",                 # the file's name
      "kind": "mesh",                       # or "points"
      "units": {
        "length": "input units",            # normals are unit vectors; offsets, points,
                                            # scale and tolerance are in the input's units
        "score": "fraction of the observable points mirrored onto the surface",
        "sde": "mean squared distance / sde_scale**2 (PRS-Net's symmetry-distance error)",
        "order": "k of a k-fold rotation; 0 = continuous (a surface of revolution)"
      },
      "scale": 2.31,                        # bounding-box diagonal (principal axes): the unit
                                            # of the relative tolerances
      "tolerance": 0.0231,                  # distance tolerance of the score
      "sde_scale": 2.37,                    # axis-aligned bounding-box diagonal of the SDE
      "revolution": false,                  # a surface of revolution (an axis of order 0)
      "planes": [                           # best first; plane: normal . x + offset = 0
        {"normal": [1.0, 0.0, 0.0], "offset": -0.5, "score": 0.98, "coverage": 1.0,
         "sde": 1.2e-09, "inlier_fraction": 1.0}
      ],
      "rotation_axes": [                    # find_rotation_axes: continuous axes first
        {"direction": [0.0, 0.0, 1.0], "point": [0.5, 0.0, 0.0], "order": 2,
         "continuous": false, "score": 0.97}
      ],
      "settings": {"max_planes": 16, "min_score": 0.58, "points": 20000, "seed": 0,
                   "max_order": 12},
      "timings": {"total": 0.31}            # seconds; the only field that varies between runs
    }

``score`` and ``coverage`` are those of :func:`symplane.find_mirror_planes`; ``sde`` and
``inlier_fraction`` are :func:`symplane.mirror_error`'s (1,000 samples, exact distances to a
mesh); ``rotation_axes`` are :func:`symplane.find_rotation_axes`'s. The same input and seed give
the same file, byte for byte, except ``timings``. The file is written as symplane's other
JSON documents are (:func:`symplane.annotate.export.write_json_atomic`: atomically, no ``NaN`` or
``Infinity``), and :func:`read_mirror_json` reads it back with the strict loader of
:mod:`symplane._internal.jsondoc` against :data:`MIRROR_SCHEMA`.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from .._internal.io import atomic_open, check_path
from .._internal.jsondoc import Arr, At, Bool, Int, Map, Nullable, Num, Obj, Str, load_json
from ..annotate.export import write_json_atomic
from ..errors import AnnotationInputError, InvalidArgumentError
from ..mirror import find_mirror_planes, find_rotation_axes, mirror_error, sample_surface
from ..viz import plot_planes_3d
from ._common import EXIT_OK, check_dependencies, check_folder, check_out_file, number, say

__all__ = [
    "FORMAT",
    "MIRROR_SCHEMA",
    "POINT_SUFFIXES",
    "VERSION",
    "add_mirror",
    "check_source",
    "mirror",
    "mirror_document",
    "prepare_mirror",
    "read_cloud",
    "read_mirror_json",
    "run_mirror",
]

#: Suffixes read as point arrays; the others must be mesh formats trimesh reads.
POINT_SUFFIXES = (".npy", ".txt", ".xyz", ".csv")
FORMAT = "symplane-mirror"
VERSION = 1
_UNITS = {
    "length": "input units",
    "score": "fraction of the observable points mirrored onto the surface",
    "sde": "mean squared distance / sde_scale**2 (PRS-Net's symmetry-distance error)",
    "order": "k of a k-fold rotation; 0 = continuous (a surface of revolution)",
}
# Points drawn in the --viz picture.
_VIZ_POINTS = 4000


def _not_a_shape(source: Path, why: str) -> AnnotationInputError:
    return AnnotationInputError(
        f"argument MESH_OR_CLOUD: {str(source)!r} is not a mesh or point cloud ({why})"
    )


def check_source(source: Path) -> bool:
    """Refuse a file whose suffix is neither a point array nor a mesh format trimesh reads.

    Returns whether the file is a mesh (trimesh is then needed, and importable).
    """
    suffix = source.suffix.lower()
    if suffix in POINT_SUFFIXES:
        return False
    import trimesh  # the caller has checked that it is installed

    formats = {f".{f.lower()}" for f in trimesh.available_formats()}
    if suffix not in formats:
        known = ", ".join(POINT_SUFFIXES) + " or a mesh format trimesh reads (.stl, .ply, .obj...)"
        raise _not_a_shape(source, f"{suffix or 'no suffix'}: expected {known}")
    return True


def read_cloud(source: Path) -> tuple[Any, Any]:
    """Points and normals (or None) of a point file, or a trimesh mesh (and None)."""
    suffix = source.suffix.lower()
    if suffix not in POINT_SUFFIXES:
        return _read_mesh(source), None
    try:
        if suffix == ".npy":
            data = np.load(source, allow_pickle=False)
        else:
            data = np.loadtxt(source, delimiter="," if suffix == ".csv" else None, ndmin=2)
    except (OSError, ValueError) as err:
        raise AnnotationInputError(
            f"argument MESH_OR_CLOUD: cannot read {str(source)!r} ({err})"
        ) from None
    if data.ndim != 2 or data.shape[1] not in (3, 6) or not np.issubdtype(data.dtype, np.number):
        raise AnnotationInputError(
            f"argument MESH_OR_CLOUD: {str(source)!r} must hold an (N, 3) or (N, 6) array of "
            f"numbers (x y z [nx ny nz]); got shape {data.shape}"
        )
    data = data.astype(np.float64)
    return data[:, :3], (data[:, 3:] if data.shape[1] == 6 else None)


def _read_mesh(source: Path) -> Any:
    """A trimesh mesh (scenes concatenated), or the points of a point cloud file."""
    import trimesh

    try:
        loaded: Any = trimesh.load(source)
    except Exception as err:
        raise _not_a_shape(source, f"{type(err).__name__}: {err}") from None
    if isinstance(loaded, trimesh.Scene):
        if not loaded.geometry:
            raise _not_a_shape(source, "an empty scene")
        loaded = loaded.to_mesh() if hasattr(loaded, "to_mesh") else loaded.dump(concatenate=True)
    if isinstance(loaded, trimesh.PointCloud):
        return np.asarray(loaded.vertices, dtype=np.float64)
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise _not_a_shape(source, f"trimesh read a {type(loaded).__name__} with no triangles")
    return loaded


def _floats(values: Any) -> list[float]:
    return [float(v) for v in np.asarray(values, dtype=np.float64).reshape(-1)]


def mirror_document(
    source: Path,
    cloud: Any,
    normals: Any,
    *,
    max_planes: int,
    min_score: float,
    points: int,
    seed: int,
    max_order: int = 12,
) -> tuple[dict[str, Any], Any]:
    """The ``symplane-mirror`` document of a shape (module docstring) and the planes found."""
    res = find_mirror_planes(
        cloud, normals, max_planes=max_planes, min_score=min_score, samples=points, rng=seed
    )
    axes = find_rotation_axes(cloud, normals, max_order=max_order, samples=points, rng=seed)
    is_mesh = not isinstance(cloud, np.ndarray)
    err = (
        mirror_error(cloud, res.planes, normals=None if is_mesh else normals, rng=seed)
        if len(res.planes)
        else None
    )
    planes = [
        {
            "normal": _floats(res.planes.normal[i]),
            "offset": float(res.planes.offset[i]),
            "score": float(res.score[i]),
            "coverage": float(res.coverage[i]),
            "sde": float(err.sde[i]) if err is not None else None,
            "inlier_fraction": float(err.inlier_fraction[i]) if err is not None else None,
        }
        for i in range(len(res.planes))
    ]
    rotation = [
        {
            "direction": _floats(axes.directions[i]),
            "point": _floats(axes.points[i]),
            "order": int(axes.orders[i]),
            "continuous": bool(axes.orders[i] == 0),
            "score": float(axes.score[i]),
        }
        for i in range(len(axes))
    ]
    doc = {
        "format": FORMAT,
        "version": VERSION,
        "input": source.name,
        "kind": "mesh" if is_mesh else "points",
        "units": dict(_UNITS),
        "scale": float(res.scale),
        "tolerance": float(res.tolerance),
        "sde_scale": float(err.scale) if err is not None else None,
        "revolution": bool(res.revolution or (axes.orders == 0).any()),
        "planes": planes,
        "rotation_axes": rotation,
        "settings": {
            "max_planes": max_planes,
            "min_score": min_score,
            "points": points,
            "seed": seed,
            "max_order": max_order,
        },
    }
    return doc, res


def _picture(path: Path, cloud: Any, normals: Any, res: Any, seed: int) -> None:
    """A PNG of the points (blue where the best plane mirrors them onto the surface) and planes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if isinstance(cloud, np.ndarray):
        surface = cloud
    else:
        surface, _ = sample_surface(cloud, 5 * _VIZ_POINTS, rng=seed)
    pts = surface[np.random.default_rng(seed).permutation(len(surface))[:_VIZ_POINTS]]
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    if len(res.planes):
        dist, _ = cKDTree(surface).query(res.planes[0].reflect(pts))
        on = dist <= 2.0 * res.tolerance
        ax.scatter(*pts[on].T, s=1, c="C0", alpha=0.5, label="mirrored by the best plane")
        ax.scatter(*pts[~on].T, s=2, c="C3", alpha=0.7, label="not mirrored")
        shown = res.planes[: min(len(res.planes), 4)]
        plot_planes_3d(ax, shown, center=pts.mean(axis=0), size=0.8 * res.scale, alpha=0.25)
        title = f"{len(res.planes)} plane(s); best score {float(res.score[0]):.3f}"
    else:
        ax.scatter(*pts.T, s=1, c="C7", alpha=0.5, label="points")
        title = "no mirror plane"
    ax.set_box_aspect(np.maximum(np.ptp(pts, axis=0), 1e-9 * res.scale))
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title)
    with atomic_open(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=100)
    plt.close(fig)


def run_mirror(
    source: Path,
    out: Path,
    *,
    max_planes: int,
    min_score: float,
    points: int,
    seed: int,
    viz: Path | None = None,
) -> tuple[Path, list[str]]:
    """Find the planes and axes of ``source`` and write them to ``out`` (after success).

    The ``--viz`` picture is written first, the JSON last, each atomically. Returns the file
    and one summary line per plane and axis.
    """
    t0 = time.perf_counter()
    cloud, normals = read_cloud(source)
    doc, res = mirror_document(
        source, cloud, normals, max_planes=max_planes, min_score=min_score, points=points, seed=seed
    )
    json.dumps(doc, allow_nan=False)  # a non-finite value is an error before any write
    if viz is not None:
        viz.parent.mkdir(parents=True, exist_ok=True)
        _picture(viz, cloud, normals, res=res, seed=seed)
    doc["timings"] = {"total": time.perf_counter() - t0}
    path = write_json_atomic(out, doc)
    lines = [
        f"  plane {i}: normal {[round(v, 4) for v in p['normal']]} offset {p['offset']:.4f} "
        f"score {p['score']:.3f} SDE {p['sde']:.1e}"
        for i, p in enumerate(doc["planes"])
    ]
    lines += [
        f"  axis {i}: direction {[round(v, 4) for v in a['direction']]} "
        f"order {'continuous' if a['continuous'] else a['order']}"
        for i, a in enumerate(doc["rotation_axes"])
    ]
    return path, lines


# --------------------------------------------------------------------------- command line
_MIRROR = (
    "find the mirror planes of a mesh or point cloud",
    "Find the mirror planes and rotation axes of a mesh (any format trimesh reads) or a point "
    "cloud (.npy, or .txt/.xyz/.csv with x y z [nx ny nz] columns) and write them as JSON "
    "(format symplane-mirror: planes best first with scores and SDE, rotation axes, units).",
)


def _score(text: str) -> float:
    """An argparse ``type``: a number in [0, 1]."""
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be a number in [0, 1]; got {text!r}")
    return value


def add_mirror(sub: Any) -> None:
    mir = sub.add_parser("mirror", help=_MIRROR[0], description=_MIRROR[1])
    mir.add_argument("input", metavar="MESH_OR_CLOUD", help="mesh or point file")
    mir.add_argument("--out", required=True, metavar="FILE", help="output JSON file")
    mir.add_argument("--viz", metavar="PNG", help="also write a picture of the shape and planes")
    number(mir, "--max-planes", 16, text="most planes written")
    mir.add_argument(
        "--min-score",
        type=_score,
        default=0.58,
        metavar="S",
        help="least score (fraction of points mirrored onto the surface; default 0.58)",
    )
    number(mir, "--seed", 0, text="random seed (sampling, subsampling)")
    number(mir, "--points", 20000, text="points sampled on a mesh")
    mir.add_argument("--quiet", action="store_true", help="no summary")


def prepare_mirror(args: argparse.Namespace) -> Path:
    """``MESH_OR_CLOUD`` is a point or mesh file; ``--out`` and ``--viz`` are writable."""
    source = Path(args.input)
    if not source.is_file():
        raise AnnotationInputError(f"argument MESH_OR_CLOUD: {str(source)!r} is not a file")
    check_out_file(Path(args.out))
    needs = {}
    if source.suffix.lower() not in POINT_SUFFIXES:  # a mesh
        needs["trimesh"] = "reading meshes"
    if args.viz is not None:
        viz = Path(args.viz)
        if viz.is_dir():
            raise InvalidArgumentError(f"argument --viz: {str(viz)!r} is a folder, not a file")
        check_folder(viz.parent, "--viz")
        needs["matplotlib"] = "--viz: the picture"
    check_dependencies(needs, "mirror")
    check_source(source)
    return source


def mirror(args: argparse.Namespace, source: Path) -> int:
    t0 = time.perf_counter()
    out, lines = run_mirror(
        source,
        Path(args.out),
        max_planes=args.max_planes,
        min_score=args.min_score,
        points=args.points,
        seed=args.seed,
        viz=Path(args.viz) if args.viz is not None else None,
    )
    n_planes = sum(line.startswith("  plane") for line in lines)
    say(args.quiet, f"{n_planes} mirror plane(s) in {time.perf_counter() - t0:.1f} s -> {out}")
    for line in lines:
        say(args.quiet, line)
    return EXIT_OK


# --------------------------------------------------------------------------- reading it back
def _nonzero_field(rec: dict[str, Any], at: At, key: str) -> None:
    if not any(v != 0 for v in rec[key]):
        at.fail(f"field `{at.key(key).field}` must be non-zero; got {rec[key]}")


def _plane_rules(rec: dict[str, Any], at: At) -> None:
    _nonzero_field(rec, at, "normal")
    if (rec["sde"] is None) != (rec["inlier_fraction"] is None):
        at.fail(f"fields `{at.key('sde').field}` and `inlier_fraction` must both be null or not")


def _axis_rules(rec: dict[str, Any], at: At) -> None:
    _nonzero_field(rec, at, "direction")
    if rec["continuous"] != (rec["order"] == 0):
        at.fail(
            f"field `{at.key('continuous').field}` must be true exactly when `order` is 0; got "
            f"{rec['continuous']} with order {rec['order']}"
        )


def _document_rules(doc: dict[str, Any], at: At) -> None:
    """Cross-field checks: the SDE scale is there exactly when a plane has an SDE."""
    measured = any(p["sde"] is not None for p in doc["planes"])
    if measured != (doc["sde_scale"] is not None):
        at.fail("field `sde_scale` must be a number when a plane has an SDE, else null")


_FINITE = Num()
_FRACTION = Num(low=0.0, high=1.0)
_MIRROR_PLANE = Obj(
    {
        "normal": Arr(_FINITE, 3),
        "offset": _FINITE,
        "score": _FRACTION,
        "coverage": _FRACTION,
        "sde": Nullable(Num(low=0.0)),
        "inlier_fraction": Nullable(_FRACTION),
    },
    check=_plane_rules,
)
_AXIS = Obj(
    {
        "direction": Arr(_FINITE, 3),
        "point": Arr(_FINITE, 3),
        "order": Int(low=0),
        "continuous": Bool(),
        "score": _FRACTION,
    },
    check=_axis_rules,
)
#: The schema of a ``symplane-mirror`` file (the module docstring), as :func:`read_mirror_json`
#: checks it.
MIRROR_SCHEMA = Obj(
    {
        "input": Str(),
        "kind": Str(("mesh", "points")),
        "scale": Num(low=0.0, strict_low=True),
        "tolerance": Num(low=0.0, strict_low=True),
        "sde_scale": Nullable(Num(low=0.0, strict_low=True)),
        "revolution": Bool(),
        "planes": Arr(_MIRROR_PLANE),
        "rotation_axes": Arr(_AXIS),
    },
    {
        "units": Map(Str()),
        "settings": Obj({}),
        "timings": Map(Num(low=0.0)),
    },
    header=(FORMAT, VERSION),
    check=_document_rules,
)


def read_mirror_json(path: str | Path) -> dict[str, Any]:
    """Read and validate a ``symplane-mirror`` file written by ``symplane mirror``.

    Parameters
    ----------
    path : str or Path
        A file of any version up to :data:`VERSION`.

    Returns
    -------
    dict
        The document.

    Raises
    ------
    FileNotFoundError
        If ``path`` is not an existing file.
    FileFormatError
        If the file is not strict UTF-8 JSON (:mod:`symplane._internal.jsondoc`), the format is
        not ``"symplane-mirror"``, the version is newer than this library's, or a field has the
        wrong type or value (a plane without a finite non-zero ``normal`` of 3 numbers, a
        finite ``offset``, a ``score`` and ``coverage`` in [0, 1]; an axis whose
        ``continuous`` disagrees with its ``order``). The message names the file and the
        field.

    Shapes
    ------
    - not applicable (the document is a dict)

    Examples
    --------
    >>> import tempfile
    >>> p = Path(tempfile.mkdtemp()) / "m.json"
    >>> _ = p.write_text(json.dumps({"format": "symplane-mirror", "version": 1, "planes": []}))
    >>> read_mirror_json(p)
    Traceback (most recent call last):
    ...
    symplane.errors.FileFormatError: read_mirror_json: ...: field `input` is missing
    """
    func = "read_mirror_json"
    doc: dict[str, Any] = load_json(check_path(path, func), func, MIRROR_SCHEMA)
    return doc
