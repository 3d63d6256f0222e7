"""The work of ``symplane mirror``: read a mesh or point file, find the planes, write JSON."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from .errors import AnnotationInputError

__all__ = ["POINT_SUFFIXES", "read_cloud", "run_mirror"]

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
    from .annotate import PlaneAnnotation, SceneAnnotation
    from .annotate.export import write_annotation_json
    from .mirror import find_mirror_planes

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
