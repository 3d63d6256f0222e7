"""``symplane detect``: a trained detector on photos, planes per camera and an overlay each."""

from __future__ import annotations

import argparse
import importlib
import json
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._internal.io import write_png
from ..annotate import list_images, read_image
from ..annotate._staging import commit_folder, staging_folder
from ..annotate.export import PLANE_COLORS, write_json_atomic
from ..errors import AnnotationInputError, InvalidArgumentError
from ._common import EXIT_OK, check_dependencies, check_folder, check_out_file, say

#: The ``format`` of the file ``symplane detect`` writes.
DETECTIONS_FORMAT = "symplane-detections"
DETECTIONS_VERSION = 1

_DETECT = (
    "detect the symmetry planes of photos with a trained detector",
    "Run a trained detector (a checkpoint of symplane.torch.save_detector, e.g. the "
    "detector.pt of examples/train_detector.py or examples/photos_to_detector.py) on photos: "
    "each photo is resized and centre-cropped to the detector's input size, its backbone "
    "predicts the point map, the head the signed-distance maps, and Eq. 9 fits the planes. "
    "Writes the planes in each image's camera frame with their confidence, and an overlay "
    "picture per image.",
)


def add_detect(sub: Any) -> None:
    det = sub.add_parser("detect", help=_DETECT[0], description=_DETECT[1])
    det.add_argument("images", nargs="+", metavar="IMAGE", help="photos, or folders of photos")
    det.add_argument("--checkpoint", required=True, metavar="FILE", help="the trained detector")
    det.add_argument("--out", required=True, metavar="FILE", help="output JSON file")
    det.add_argument(
        "--viz",
        metavar="DIR",
        help="folder of the overlay pictures (default: <out name>_overlays/ beside --out)",
    )
    det.add_argument(
        "--vggt-weights",
        metavar="FILE",
        help="VGGT's weights, for a checkpoint with a VGGT backbone (needs the vggt package)",
    )
    det.add_argument(
        "--logit-threshold", type=float, help="Eq. 9 logit threshold (default: the checkpoint's)"
    )
    det.add_argument(
        "--conf-threshold",
        type=float,
        help="Eq. 9 confidence threshold (default: the checkpoint's)",
    )
    det.add_argument("--quiet", action="store_true", help="no summary")


@dataclass(frozen=True)
class DetectJob:
    """What the checks found: the photos, the loaded detector, the output paths."""

    images: list[Path]
    detector: Any
    out: Path
    viz: Path


def prepare_detect(args: argparse.Namespace) -> DetectJob:
    """Every check before the first photo is run: photos, checkpoint, outputs, thresholds."""
    check_dependencies({"torch": "the detector", "cv2": "reading the photos"}, "detect")
    images: list[Path] = []
    for item in args.images:
        p = Path(item)
        if p.is_dir():
            images += list_images(p)
        elif p.is_file():
            images.append(p)
        else:
            raise AnnotationInputError(f"{str(p)!r} is neither a photo nor a folder of photos")
    names = [p.name for p in images]
    if len(set(names)) != len(names):
        twice = sorted({n for n in names if names.count(n) > 1})[0]
        raise InvalidArgumentError(f"two photos are named {twice!r}; the output names them")
    out = Path(args.out)
    check_out_file(out)
    viz = Path(args.viz) if args.viz is not None else out.parent / f"{out.stem}_overlays"
    check_folder(viz, "--viz")
    for flag, value in (
        ("--logit-threshold", args.logit_threshold),
        ("--conf-threshold", args.conf_threshold),
    ):
        if value is not None and not np.isfinite(value):
            raise InvalidArgumentError(f"argument {flag}: must be finite; got {value}")
    # symplane.torch needs torch, an optional dependency, checked above: imported only now, so
    # that the other commands run without torch
    sp_torch = importlib.import_module("symplane.torch")
    detector = sp_torch.load_detector(Path(args.checkpoint), vggt_weights=args.vggt_weights)
    if args.logit_threshold is not None:
        detector.logit_threshold = float(args.logit_threshold)
    if args.conf_threshold is not None:
        detector.conf_threshold = float(args.conf_threshold)
    for p in images:
        read_image(p)  # every photo readable before the first is run
    return DetectJob(images, detector, out, viz)


def overlay(image: Any, points: Any, valid: Any, planes: Any, scores: Any) -> Any:
    """The input image with each plane's seam on the predicted surface, in its colour.

    A pixel is on plane ``k``'s seam when its predicted point lies within 1.5 % of the median
    point distance of the plane (``|n . x + d|``); the seam is painted in
    ``PLANE_COLORS[k]``, more opaque for a more confident plane, and the rest of the picture is
    dimmed so that the seams stand out. Pictures are enlarged by an integer factor (nearest
    neighbour) to at least 256 pixels on the longer side.
    """
    out = np.asarray(image, np.float64) * 0.6
    scale = float(np.median(np.linalg.norm(points[valid], axis=1))) if valid.any() else 1.0
    normal = np.asarray(planes.normal, np.float64).reshape(-1, 3)
    offset = np.asarray(planes.offset, np.float64).reshape(-1)
    for k in range(len(offset)):
        seam = valid & (np.abs(points @ normal[k] + offset[k]) < 0.015 * scale)
        alpha = 0.5 + 0.5 * float(scores[k])
        colour = np.asarray(PLANE_COLORS[k % len(PLANE_COLORS)], np.float64)
        out[seam] = (1 - alpha) * out[seam] + alpha * colour
    picture = np.clip(np.rint(out), 0, 255).astype(np.uint8)
    factor = max(1, -(-256 // max(picture.shape[:2])))
    return np.repeat(np.repeat(picture, factor, axis=0), factor, axis=1)


def detect(args: argparse.Namespace, job: DetectJob) -> int:
    """Run the detector on every photo, then write the overlays and the JSON (the JSON last)."""
    t0 = time.time()
    staging = staging_folder(job.viz, job.viz.name)
    try:
        records = []
        n_planes = 0
        for path in job.images:
            photo = read_image(path)
            (found,) = job.detector.detect([photo])
            valid = found.points_conf > 1.0
            picture = overlay(
                found.image, found.points, valid, planes=found.planes, scores=found.scores
            )
            write_png(staging / f"{path.name}.png", picture)
            normal = np.asarray(found.planes.normal, np.float64).reshape(-1, 3)
            offset = np.asarray(found.planes.offset, np.float64).reshape(-1)
            n_planes += len(offset)
            records.append(
                {
                    "name": path.name,
                    "width": int(photo.shape[1]),
                    "height": int(photo.shape[0]),
                    "K_estimated": np.asarray(found.K).tolist(),
                    "overlay": os.path.relpath(job.viz / f"{path.name}.png", job.out.parent),
                    "planes": [
                        {
                            "normal": normal[k].tolist(),
                            "offset": float(offset[k]),
                            "confidence": float(found.scores[k]),
                            "logit": float(found.logits[k]),
                        }
                        for k in range(len(offset))
                    ],
                }
            )
        d = job.detector
        doc = {
            "format": DETECTIONS_FORMAT,
            "version": DETECTIONS_VERSION,
            "checkpoint": str(Path(args.checkpoint)),
            "frame": "each image's camera (OpenCV: x right, y down, z forward), in the units "
            "of the backbone's point map",
            "plane_equation": "n . x + d = 0",
            "input": "each photo resized to cover the input size, then centre-cropped to it",
            "image_size": list(d.image_size),
            "thresholds": {"logit": d.logit_threshold, "conf": d.conf_threshold},
            "images": records,
        }
        json.dumps(doc, allow_nan=False)  # a non-finite value is an error before any write
        commit_folder(staging, job.viz)
        write_json_atomic(job.out, doc)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    say(
        args.quiet,
        f"{n_planes} planes in {len(job.images)} photos ({time.time() - t0:.1f} s); wrote "
        f"{job.out} and {len(job.images)} overlays in {job.viz}",
    )
    return EXIT_OK
