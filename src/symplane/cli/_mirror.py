"""``symplane mirror``: options and checks; read a mesh or points, find the planes, write JSON."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..annotate import PlaneAnnotation, SceneAnnotation
from ..annotate.export import write_annotation_json
from ..errors import AnnotationInputError
from ..mirror import find_mirror_planes
from ._common import EXIT_OK, check_dependencies, check_out_file, number, say

__all__ = ["POINT_SUFFIXES", "add_mirror", "mirror", "prepare_mirror", "read_cloud", "run_mirror"]

#: Suffixes read as point arrays; anything else is a mesh for trimesh.
POINT_SUFFIXES = (".npy", ".txt", ".xyz", ".csv")


def read_cloud(source: Path) -> tuple[Any, Any]:
    """Points and normals (or None) of a point file, or a trimesh mesh (and None)."""
    suffix = source.suffix.lower()
    try:
        if suffix == ".npy":
            data = np.load(source, allow_pickle=False)
        elif suffix in POINT_SUFFIXES:
            data = np.loadtxt(source, delimiter="," if suffix == ".csv" else None, ndmin=2)
        else:
            import trimesh

            return trimesh.load(source), None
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


def run_mirror(
    source: Path, out: Path, *, max_planes: int, min_score: float, points: int, seed: int
) -> tuple[Path, list[str]]:
    """Find the planes of ``source`` and write them to ``out`` (atomically, after success).

    The JSON is that of ``symplane annotate`` (:mod:`symplane.annotate.export`): each plane's
    ``support`` is its score, ``scale`` the bounding-box diagonal; there are no pairs or images.
    Returns the file and one summary line per plane.
    """
    t0 = time.perf_counter()
    cloud, normals = read_cloud(source)
    res = find_mirror_planes(
        cloud, normals, max_planes=max_planes, min_score=min_score, samples=points, rng=seed
    )
    annotations = [
        PlaneAnnotation(res.planes[i], float(res.score[i]), 0, np.zeros(0, np.int64))
        for i in range(len(res.planes))
    ]
    settings = {
        "command": "mirror",
        "input": source.name,
        "max_planes": max_planes,
        "min_score": min_score,
        "points": points,
        "seed": seed,
        "tolerance": res.tolerance,
    }
    timings = {"total": time.perf_counter() - t0}
    ann = SceneAnnotation(annotations, [], np.zeros(0, np.int64), res.scale, [], timings, settings)
    path = write_annotation_json(out, ann)
    lines = [
        f"  plane {i}: normal {[round(float(v), 4) for v in a.plane.normal]} offset "
        f"{float(a.plane.offset):.4f} score {a.support:.3f}"
        for i, a in enumerate(annotations)
    ]
    return path, lines


# --------------------------------------------------------------------------- command line
_MIRROR = (
    "find the mirror planes of a mesh or point cloud",
    "Find the mirror planes of a mesh (any format trimesh reads) or a point cloud (.npy, or "
    ".txt/.xyz/.csv with x y z [nx ny nz] columns) and write them as JSON, best first.",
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
    number(mir, "--max-planes", 8, "most planes written")
    mir.add_argument(
        "--min-score",
        type=_score,
        default=0.58,
        metavar="S",
        help="least score (fraction of points mirrored onto the surface; default 0.58)",
    )
    number(mir, "--seed", 0, "random seed (sampling, subsampling)")
    number(mir, "--points", 20000, "points sampled on a mesh")
    mir.add_argument("--quiet", action="store_true", help="no summary")


def prepare_mirror(args: argparse.Namespace) -> Path:
    """``MESH_OR_CLOUD`` is a file and ``--out`` is writable; trimesh for a mesh."""
    source = Path(args.input)
    if not source.is_file():
        raise AnnotationInputError(f"argument MESH_OR_CLOUD: {str(source)!r} is not a file")
    check_out_file(Path(args.out))
    if source.suffix.lower() not in (".npy", ".txt", ".xyz", ".csv"):  # a mesh
        check_dependencies({"trimesh": "reading meshes"}, "mirror")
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
    )
    say(args.quiet, f"{len(lines)} mirror plane(s) in {time.perf_counter() - t0:.1f} s -> {out}")
    for line in lines:
        say(args.quiet, line)
    return EXIT_OK
