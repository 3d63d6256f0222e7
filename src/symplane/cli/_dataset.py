"""``symplane export-dataset``: an annotated scene as a training-dataset folder."""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..annotate import (
    AnnotationInputError,
    Frame,
    SceneImages,
    is_synthetic_folder,
    load_synthetic,
    training_samples,
)
from ..annotate.colmap import read_colmap
from ..annotate.depth_io import read_depth_folder
from ..annotate.export import read_annotation_json
from ..dataset import SPLITS, DatasetEntry, write_dataset
from ..errors import InvalidArgumentError
from ..plane import Plane
from ._common import EXIT_OK, check_dependencies, check_folder, number, say

_EXPORT = (
    "write an annotated scene as a training dataset (images, .npz geometry, index.json)",
    "Write one training sample per image of an annotated scene into DATASET: the image, its "
    "camera-frame points from the dense depth, the valid mask, the planes in its camera with "
    "their visibility, and K (the format is documented in symplane.dataset). PHOTOS is the "
    "folder of photos the annotation was made from, or a saved synthetic scene folder (whose "
    "ground-truth planes are used unless --annotation is given).",
)


def add_export(sub: Any) -> None:
    exp = sub.add_parser("export-dataset", help=_EXPORT[0], description=_EXPORT[1])
    exp.add_argument("photos", metavar="PHOTOS", help="folder of photos, or a synthetic scene")
    exp.add_argument(
        "--annotation",
        metavar="FILE",
        help="the scene's planes.json (required for photos; default for a synthetic scene: "
        "its ground-truth planes)",
    )
    exp.add_argument(
        "--reconstruction",
        metavar="DIR",
        help="the COLMAP model the annotation was made with (default: the cameras of planes.json)",
    )
    exp.add_argument(
        "--depth",
        metavar="DIR",
        help="folder of depth maps <image name>.npy (float32 z-depth, 0 = invalid; default: the "
        "depth/ folder next to planes.json, as symplane annotate writes it)",
    )
    exp.add_argument("--out", required=True, metavar="DATASET", help="the dataset folder")
    exp.add_argument(
        "--scene", metavar="NAME", help="the scene's name in the dataset (default: PHOTOS' name)"
    )
    exp.add_argument(
        "--split",
        choices=SPLITS,
        default="train",
        help="the scene's split (default: train); the split is by scene, as in the paper",
    )
    number(
        exp, "--max-size", None, text="resample samples whose longer side is larger", shown="none"
    )
    exp.add_argument("--overwrite", action="store_true", help="replace an existing DATASET")
    exp.add_argument("--quiet", action="store_true", help="no summary")


@dataclass(frozen=True)
class ExportJob:
    """What the checks found: the scene, its planes, its name."""

    scene: SceneImages
    planes: Plane[Any]
    name: str


def _scene_name(args: argparse.Namespace, photos: Path) -> str:
    name = args.scene if args.scene is not None else photos.resolve().name
    if not name or "/" in name or "\\" in name or name.startswith(".") or name in ("..",):
        raise InvalidArgumentError(
            f"argument --scene: the scene name must be a plain file name; got {name!r}"
        )
    return str(name)


def _annotation_planes(doc: dict[str, Any]) -> Plane[Any]:
    rows = [[*p["normal"], p["offset"]] for p in doc["planes"]]
    eq = np.asarray(rows, dtype=np.float64).reshape(-1, 4)
    return (
        Plane(eq[:, :3], eq[:, 3])
        if len(eq)
        else Plane.from_unit(np.zeros((0, 3)), np.zeros(0), validate=False)
    )


def _frames_of(doc: dict[str, Any], photos: Path, annotation: Path) -> list[Frame]:
    """The cameras of ``planes.json``'s ``images`` section, reading their photos from PHOTOS."""
    images = doc.get("images") or []
    if not images:
        raise AnnotationInputError(
            f"{str(annotation)!r} has no `images` section (cameras); give --reconstruction"
        )
    frames = []
    for rec in images:
        path = photos / rec["name"]
        if not path.is_file():
            raise AnnotationInputError(
                f"{str(annotation)!r} lists the image {rec['name']!r}, which is not in "
                f"{str(photos)!r}"
            )
        frames.append(
            Frame(
                name=rec["name"],
                K=np.asarray(rec["K"], np.float64),
                cam_from_world=np.asarray(rec["cam_from_world"], np.float64),
                width=int(rec["width"]),
                height=int(rec["height"]),
                path=path,
            )
        )
    return frames


def _with_depth(scene: SceneImages, folder: Path) -> SceneImages:
    """The scene with its depth map from ``folder`` on every frame (:func:`read_depth_folder`).

    The maps are taken as they are (``align=False``: ``symplane annotate`` writes them in the
    SfM frame's units), at the image's size or a uniform downscale of it, read with every
    check of a depth folder (no link out of it, the size from the header first).
    """
    if not folder.is_dir():
        raise AnnotationInputError(
            f"the depth folder {str(folder)!r} does not exist; annotate with dense depth, or "
            "give --depth DIR"
        )
    maps = read_depth_folder(folder, scene, align=False)
    frames = [
        replace(f, depth=np.asarray(m, dtype=np.float64), valid=m > 0)
        for f, m in zip(scene.frames, maps.maps, strict=True)
    ]
    return replace(scene, frames=frames)


def prepare_export(args: argparse.Namespace) -> ExportJob:
    """Every check before anything slow: the inputs, the annotation, the output folder."""
    photos = Path(args.photos)
    if not photos.is_dir():
        raise AnnotationInputError(f"{str(photos)!r} is not a directory")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InvalidArgumentError(f"argument --out: {str(out)!r} is a file, not a folder")
    if out.is_dir() and any(out.iterdir()) and not args.overwrite:
        raise InvalidArgumentError(
            f"argument --out: {str(out)!r} is not empty; pass --overwrite to replace it"
        )
    check_folder(out.parent if not out.exists() else out, "--out")
    name = _scene_name(args, photos)
    annotation = None if args.annotation is None else Path(args.annotation)
    doc = None if annotation is None else read_annotation_json(annotation)
    if is_synthetic_folder(photos):
        scene = load_synthetic(photos)
        if args.depth is not None:
            scene = _with_depth(scene, Path(args.depth))
        if doc is not None:
            planes = _annotation_planes(doc)
        elif scene.reference_planes is not None:
            planes = scene.reference_planes
        else:
            raise AnnotationInputError(f"{str(photos)!r} holds no planes; give --annotation")
        return ExportJob(scene, planes, name)
    if doc is None or annotation is None:
        raise InvalidArgumentError("argument --annotation: required for a folder of photos")
    check_dependencies({"cv2": "reading the photos"}, "export-dataset")
    if args.reconstruction is not None:
        check_dependencies({"pycolmap": "reading the COLMAP model"}, "export-dataset")
        scene = read_colmap(Path(args.reconstruction), photos)
    else:
        scene = SceneImages(_frames_of(doc, photos, annotation), np.zeros((0, 3)), source="colmap")
    depth = Path(args.depth) if args.depth is not None else annotation.parent / "depth"
    return ExportJob(_with_depth(scene, depth), _annotation_planes(doc), name)


def export(args: argparse.Namespace, job: ExportJob) -> int:
    """Write the samples, then the index, then move the folder into place."""
    t0 = time.time()
    samples = training_samples(job.planes, job.scene, max_size=args.max_size)
    entries = (
        DatasetEntry(job.name, f.name, s, {"source": job.scene.source})
        for f, s in zip(job.scene.frames, samples, strict=True)
    )
    meta = {
        "source": str(Path(args.photos)),
        "annotation": None if args.annotation is None else str(Path(args.annotation)),
        "scene_source": job.scene.source,
    }
    index = write_dataset(
        Path(args.out), entries, splits=args.split, metadata=meta, overwrite=args.overwrite
    )
    n_vis = sum(r.n_visible for r in index.samples)
    say(
        args.quiet,
        f"wrote {len(index)} samples of scene {job.name!r} ({args.split}) with "
        f"{job.planes.shape[0]} planes, {n_vis} visible plane labels, to {args.out} "
        f"({time.time() - t0:.1f} s)",
    )
    return EXIT_OK
