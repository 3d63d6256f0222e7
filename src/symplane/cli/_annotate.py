"""``symplane annotate`` and ``symplane annotate-batch``: options, checks, the run, summaries."""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..annotate import (
    AnnotationInputError,
    BatchRecord,
    SceneAnnotation,
    SceneFolder,
    SiftMatcher,
    annotate_many,
    annotate_scene,
    find_scenes,
    is_synthetic_folder,
    list_images,
    load_scene_images,
)
from ..annotate._staging import DEPTH_FOLDER, write_outputs
from ..annotate.depth_io import DEPTH_CHOICES, check_depth_option, find_depth_file
from ..errors import InvalidArgumentError
from ._common import (
    EXIT_FAILED,
    EXIT_OK,
    check_dependencies,
    check_folder,
    check_out_file,
    number,
    say,
    stderr,
)


def add_settings(parser: argparse.ArgumentParser, workers: str) -> None:
    """The options ``annotate`` and ``annotate-batch`` share (SIFT, pairs, planes, run)."""
    number(parser, "--max-size", 1024, text="longest side for SIFT")
    number(parser, "--features", 8000, text="SIFT features per image")
    number(parser, "--neighbors", 10, text="cross-view pairs per image")
    number(parser, "--min-pairs", 2, text="pairs needed per plane")
    number(parser, "--min-registered", 2, text="fewest registered images accepted")
    parser.add_argument(
        "--depth",
        default="stereo",
        metavar="stereo|sparse|DIR",
        help="dense depth to lift matches with: plane-sweep stereo (default), the SfM points "
        "only, or a folder of depth maps (COLMAP .bin, .npy, 16-bit PNG in mm)",
    )
    parser.add_argument("--dihedral", action="store_true", help="complete k-fold plane groups")
    number(parser, "--workers", None, text=workers, shown="min(4, CPUs)")


# (one-line help, description) of the sub-commands.
_ANNOTATE = (
    "find the symmetry planes of a building from its photos",
    "Annotate the 3D symmetry planes of a scene: match every image against flipped images, "
    "lift the matches to 3D, fit one plane per pair, cluster.",
)
_BATCH = (
    "annotate every scene folder under a root folder",
    "Annotate every scene folder under ROOT (a saved synthetic scene, or photos with an "
    "optional COLMAP model in sparse/0 or sparse/) into OUTDIR/<scene>/planes.json, with one "
    "record per scene in OUTDIR/index.json.",
)


def add_annotate(sub: Any) -> None:
    ann = sub.add_parser("annotate", help=_ANNOTATE[0], description=_ANNOTATE[1])
    ann.add_argument("images_dir", help="folder of photos, or a saved synthetic scene folder")
    ann.add_argument(
        "--reconstruction",
        metavar="DIR",
        help="existing COLMAP sparse model (cameras/images/points3D); default: run SfM",
    )
    ann.add_argument("--out", required=True, metavar="FILE", help="output JSON file")
    ann.add_argument("--viz", metavar="DIR", help="write overlays (PNG) and scene.glb/.ply here")
    ann.add_argument(
        "--work-dir", metavar="DIR", help="keep the SfM database and model here (default: temp)"
    )
    add_settings(ann, "process-pool size")
    ann.add_argument("--serial", action="store_true", help="run in this process (no pool)")
    number(ann, "--seed", 0, text="random seed (SfM, matching, RANSAC)")
    ann.add_argument("--quiet", action="store_true", help="no progress bars or summary")


def add_batch(sub: Any) -> None:
    bat = sub.add_parser("annotate-batch", help=_BATCH[0], description=_BATCH[1])
    bat.add_argument("root", metavar="ROOT", help="folder of scene folders")
    bat.add_argument("--out", required=True, metavar="OUTDIR", help="output folder")
    bat.add_argument("--viz", action="store_true", help="also write OUTDIR/<scene>/viz/")
    bat.add_argument(
        "--resume", action="store_true", help="keep the scenes whose outputs are complete"
    )
    bat.add_argument(
        "--engine",
        choices=("processes", "dask"),
        default="processes",
        help="run the scenes in a process pool (default) or on a Dask cluster",
    )
    bat.add_argument(
        "--dask-address",
        metavar="ADDR",
        help="scheduler of an existing Dask cluster (default: a local one for the run)",
    )
    add_settings(bat, "scenes at a time")
    number(bat, "--seed", 0, text="random seed (SfM, matching, RANSAC)")
    bat.add_argument("--quiet", action="store_true", help="no progress bar or summary")


def _check_paths(args: argparse.Namespace, photos: bool) -> None:
    """``IMAGES_DIR`` is a folder; ``--out``, ``--viz`` and ``--work-dir`` are writable."""
    images_dir = Path(args.images_dir)
    if not images_dir.is_dir():
        raise AnnotationInputError(f"{str(images_dir)!r} is not a directory")
    check_out_file(Path(args.out))
    if args.viz is not None:
        check_folder(Path(args.viz), "--viz")
    if args.work_dir is not None and photos and args.reconstruction is None:
        check_folder(Path(args.work_dir), "--work-dir")


def _needs(photos: bool, viz: bool, quiet: bool) -> dict[str, str]:
    """The optional modules of a run, with what each one is for."""
    needs = {"cv2": "SIFT matching"}
    if photos:
        needs["pycolmap"] = "photos: cameras and points"
    if viz:
        needs["trimesh"] = "--viz: scene.glb/.ply"
    if not quiet:
        needs["tqdm"] = "progress bars; or pass --quiet"
    return needs


def _matcher(args: argparse.Namespace) -> SiftMatcher:
    return SiftMatcher(max_size=args.max_size, n_features=args.features, seed=args.seed)


def _check_depth(args: argparse.Namespace, photos: bool) -> None:
    """``--depth``: a named choice, or a folder holding a map of every photo (before the SfM)."""
    if args.depth in DEPTH_CHOICES:
        return
    folder = check_depth_option(args.depth, "argument --depth")
    if photos:
        for image in list_images(args.images_dir):
            find_depth_file(folder, image.name)


def prepare(args: argparse.Namespace) -> SiftMatcher:
    """Every check that can fail before the slow steps; returns the matcher to use."""
    photos = not is_synthetic_folder(args.images_dir)
    _check_paths(args, photos)
    _check_depth(args, photos)
    check_dependencies(_needs(photos, args.viz is not None, args.quiet), "annotate")
    return _matcher(args)


def prepare_batch(args: argparse.Namespace) -> list[SceneFolder]:
    """The checks of ``annotate-batch``: ROOT holds scenes, OUTDIR is writable, dependencies."""
    if args.dask_address is not None and args.engine != "dask":
        raise InvalidArgumentError("argument --dask-address: needs --engine dask")
    if args.depth not in DEPTH_CHOICES and Path(args.depth).is_absolute():
        raise InvalidArgumentError(
            "argument --depth: for annotate-batch a folder of depth maps is relative to each "
            f"scene folder; got the absolute path {args.depth!r}"
        )
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InvalidArgumentError(f"argument --out: {str(out)!r} is a file, not a folder")
    check_folder(out, "--out")
    out_real = out.resolve()
    scenes = [s for s in find_scenes(args.root) if not s.path.resolve().is_relative_to(out_real)]
    if not scenes:
        raise AnnotationInputError(
            f"{args.root!r} holds no scene folder (a scene.json, or images directly)"
        )
    needs = _needs(any(s.kind == "photos" for s in scenes), args.viz, args.quiet)
    if args.engine == "dask":
        needs["distributed"] = "--engine dask"
    check_dependencies(needs, "annotate-batch")
    return scenes


# --------------------------------------------------------------------------- the run
def annotate(args: argparse.Namespace, matcher: SiftMatcher) -> int:
    t0 = time.perf_counter()
    scene = load_scene_images(
        args.images_dir,
        reconstruction=args.reconstruction,
        work_dir=args.work_dir,
        max_image_size=max(args.max_size, 1024),  # SfM needs enough resolution to register
        min_registered=args.min_registered,
        log=None if args.quiet else stderr,
        seed=args.seed,
    )
    ann = annotate_scene(
        scene,
        matcher=matcher,
        n_neighbors=args.neighbors,
        min_pairs=args.min_pairs,
        dihedral=args.dihedral,
        executor="serial" if args.serial else "process",
        n_workers=args.workers,
        seed=args.seed,
        progress=not args.quiet,
        depth=args.depth,
    )
    viz = Path(args.viz) if args.viz is not None else None
    out = write_outputs(Path(args.out), viz, scene, annotation=ann)
    _summary(args.quiet, ann, out, seconds=time.perf_counter() - t0)
    return EXIT_OK


def annotate_batch(args: argparse.Namespace, scenes: Sequence[SceneFolder]) -> int:
    t0 = time.perf_counter()
    records = annotate_many(
        args.root,  # the scenes found by the checks, found again
        args.out,
        engine=args.engine,
        dask_address=args.dask_address,
        resume=args.resume,
        viz=args.viz,
        workers=args.workers,
        seed=args.seed,
        progress=not args.quiet,
        max_image_size=max(args.max_size, 1024),  # as ``annotate``
        min_registered=args.min_registered,
        matcher=_matcher(args),
        n_neighbors=args.neighbors,
        min_pairs=args.min_pairs,
        dihedral=args.dihedral,
        depth=args.depth,
    )
    return _batch_summary(args.quiet, records, Path(args.out), seconds=time.perf_counter() - t0)


def _summary(quiet: bool, ann: SceneAnnotation, out: Path, seconds: float) -> None:
    n_acc = sum(c.accepted for c in ann.candidates)
    say(
        quiet,
        f"{len(ann.annotations)} plane(s) from {n_acc}/{len(ann.candidates)} accepted pairs "
        f"in {seconds:.1f} s -> {out}",
    )
    if ann.depth is not None:
        cov = ann.depth.coverage
        say(
            quiet,
            f"  depth: {ann.depth.source}, coverage median {ann.depth.median_coverage:.0%} "
            f"(min {cov.min():.0%}, max {cov.max():.0%}) over {len(cov)} map(s) "
            f"-> {out.parent / DEPTH_FOLDER}",
        )
        if ann.depth.source == "folder" and ann.depth.settings.get("aligned"):
            scales = [r.scale for r in ann.depth.records]
            errs = [r.align_error for r in ann.depth.records if r.align_error is not None]
            resid = f", median residual {100 * max(errs):.2f} % at most" if errs else ""
            say(
                quiet,
                f"  aligned to the SfM points: scale {min(scales):.6g} to {max(scales):.6g}"
                f"{resid} (per map in planes.json)",
            )
    if ann.diagnosis is not None:  # a warning: printed even with --quiet
        stderr(f"symplane: no plane found: {ann.diagnosis.message}")
    for i, a in enumerate(ann.annotations):
        n = [round(float(v), 4) for v in a.plane.normal]
        say(
            quiet,
            f"  plane {i}: normal {n} offset {float(a.plane.offset):.4f} support {a.support:.0f} "
            f"({a.n_pairs} pairs)",
        )


def _batch_summary(quiet: bool, records: Sequence[BatchRecord], out: Path, seconds: float) -> int:
    """The counts (unless quiet) and every failed scene (always); the exit status."""
    ok = [r for r in records if r.status == "ok"]
    failed = [r for r in records if r.status == "failed"]
    resumed = sum(r.resumed for r in ok)
    say(
        quiet,
        f"{len(records)} scene(s) in {seconds:.1f} s: {len(ok)} ok ({resumed} kept from an "
        f"earlier run), {len(failed)} failed -> {out / 'index.json'}",
    )
    for r in failed:
        stderr(f"symplane: failed: {r.name}: {r.reason}")
    for r in ok:
        if r.n_planes == 0 and r.reason:
            stderr(f"symplane: no plane found: {r.name}: {r.reason}")
    return EXIT_FAILED if failed else EXIT_OK
