"""The ``symplane`` command line.

``symplane annotate IMAGES_DIR [--reconstruction DIR] [--depth stereo|sparse|DIR] --out
planes.json [--viz DIR]``

``symplane annotate-batch ROOT --out OUTDIR [--depth stereo|sparse|DIR] [--viz] [--resume]
[--engine processes|dask]``

``symplane mirror MESH_OR_CLOUD --out planes.json [--max-planes N] [--min-score S] [--seed N]
[--points N]``

``symplane --version``

``IMAGES_DIR`` is either a folder of photos (structure from motion runs with pycolmap on the CPU
unless ``--reconstruction`` points at an existing COLMAP model) or a saved synthetic scene
folder (it has a ``scene.json``; its depth maps and cameras are used, no SfM). The planes go to
``--out`` as versioned JSON (schema in :mod:`symplane.annotate.export`); ``--viz`` adds one PNG
per image with the planes drawn over it and ``scene.glb``/``scene.ply``.

``--depth`` chooses the dense depth the matches are lifted with (the paper's dense depth by
default): ``stereo`` (plane-sweep stereo from the SfM cameras,
:func:`symplane.annotate.stereo_depth`; a synthetic scene keeps its rendered depth),
``sparse`` (the SfM points alone) or a folder of depth maps made elsewhere (COLMAP's
``depth_maps/*.bin``, ``.npy``, 16-bit PNG in millimetres; aligned to the SfM points,
:mod:`symplane.annotate.depth_io`). For ``annotate-batch`` a folder is relative to each scene
folder. The maps used are written next to ``--out``, as ``depth/<image name>.npy``, and their
coverage is in the summary. A run that finds no plane says why on stderr (``symplane: no plane
found: ...``, the main rejection reason with its figures and the option that would help) and
in the JSON (``diagnosis``).

Every option is checked before anything slow starts: the numbers (``--max-size`` at least 16,
``--features``, ``--min-pairs`` and ``--workers`` at least 1, ``--neighbors`` and ``--seed`` at
least 0, ``--min-registered`` at least 2), that files can be created where ``--out``,
``--viz`` and ``--work-dir`` point (nothing is left behind by the check), and that the optional
dependencies the run needs are installed (all missing ones are named in one message).

For the same inputs and ``--seed`` the output is the same, byte for byte except its
``timings``, whatever ``--workers`` or ``--serial`` (structure from motion runs seeded and
single-threaded).

``annotate-batch`` annotates every scene folder under ``ROOT`` (a saved synthetic scene, or a
folder of photos with an optional COLMAP model in ``sparse/0`` or ``sparse/``) into
``OUTDIR/<scene>/planes.json`` (and ``OUTDIR/<scene>/viz/`` with ``--viz``) and writes
``OUTDIR/index.json`` (:mod:`symplane.annotate.batch`). One failing scene does not stop the
batch; the exit status is then 1 and the failed scenes are named on stderr. ``--resume`` keeps
the scenes whose outputs are complete. ``--engine dask`` runs the scenes on a Dask cluster
(``--dask-address``, or a local one started for the run).

Outputs are committed only when the whole run succeeds: they are written into hidden staging
folders next to their destinations, then moved into place, the ``--viz`` files first and
``planes.json`` last. A failed or interrupted run leaves the previous outputs and no temporary
files.

``mirror`` finds the mirror planes of a mesh (any format trimesh reads, sampled with
``--points`` points by area) or of a point array (``.npy``, or text ``.txt``/``.xyz``/``.csv``
with 3 columns, or 6 with normals) with :func:`symplane.mirror.find_mirror_planes` and writes
them in the JSON format of ``annotate`` (``support`` is each plane's score, ``scale`` the
bounding-box diagonal).

Exit status: 0 on success; 2 for bad input (a bad option or folder, an empty folder, an
unreadable image, a missing dependency), with one ``symplane: error: ...`` line on stderr; 1 when
the reconstruction registers too few images or another step fails, or when a scene of a batch
failed (one ``symplane: failed: <scene>: <reason>`` line each); 130 (128 + SIGINT) after
Ctrl-C and 143 (128 + SIGTERM) after SIGTERM, which is handled like Ctrl-C: the process pool is
stopped, temporary folders are removed and ``symplane: interrupted`` is printed. Never a
traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any, NoReturn

if TYPE_CHECKING:
    from .annotate import BatchRecord, SceneAnnotation, SceneFolder, SiftMatcher

__all__ = ["build_parser", "main"]

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
#: A run ended by a signal exits with 128 + the signal number, as a shell reports it.
EXIT_INTERRUPTED = 128 + signal.SIGINT
EXIT_TERMINATED = 128 + signal.SIGTERM

# The least value of each numeric option, and why: SiftMatcher needs a 16-pixel working image;
# a reconstruction has at least two registered images (COLMAP's initial pair); a negative seed
# is rejected by numpy; 0 neighbours leaves the within-view pairs.
_AT_LEAST = {
    "max_size": 16,
    "features": 1,
    "neighbors": 0,
    "min_pairs": 1,
    "min_registered": 2,
    "workers": 1,
    "seed": 0,
    "max_planes": 1,
    "points": 100,
}
# The extra of ``pip install 'symplane[...]'`` that provides each optional module (pyproject.toml).
_EXTRA_OF = {
    "cv2": "opencv",
    "pycolmap": "colmap",
    "trimesh": "synthetic",
    "tqdm": "annotate",
    "distributed": "dask",
}


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line, like the program's other errors."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"symplane: error: {message} (see '{self.prog} --help')\n")


def _int_at_least(low: int) -> Callable[[str], int]:
    """An argparse ``type``: an integer ``>= low``, else a usage error naming the option."""

    def parse(text: str) -> int:
        try:
            value: int | None = int(text)
        except ValueError:
            value = None
        if value is None or value < low:
            # argparse's protocol (caught by the parser, never seen by callers): it becomes
            # the usage error "argument --flag: <message>".
            raise argparse.ArgumentTypeError(f"must be an integer >= {low}; got {text!r}")
        return value

    return parse


def _number(
    parser: argparse.ArgumentParser, flag: str, default: int | None, text: str, shown: object = None
) -> None:
    """An integer option with its least value (``_AT_LEAST``) checked and shown in ``--help``."""
    low = _AT_LEAST[flag[2:].replace("-", "_")]
    parser.add_argument(
        flag,
        type=_int_at_least(low),
        default=default,
        metavar="N",
        help=f"{text} (>= {low}, default {default if shown is None else shown})",
    )


def _add_settings(parser: argparse.ArgumentParser, workers: str) -> None:
    """The options ``annotate`` and ``annotate-batch`` share (SIFT, pairs, planes, run)."""
    _number(parser, "--max-size", 1024, "longest side for SIFT")
    _number(parser, "--features", 8000, "SIFT features per image")
    _number(parser, "--neighbors", 10, "cross-view pairs per image")
    _number(parser, "--min-pairs", 2, "pairs needed per plane")
    _number(parser, "--min-registered", 2, "fewest registered images accepted")
    parser.add_argument(
        "--depth",
        default="stereo",
        metavar="stereo|sparse|DIR",
        help="dense depth to lift matches with: plane-sweep stereo (default), the SfM points "
        "only, or a folder of depth maps (COLMAP .bin, .npy, 16-bit PNG in mm)",
    )
    parser.add_argument("--dihedral", action="store_true", help="complete k-fold plane groups")
    _number(parser, "--workers", None, workers, "min(4, CPUs)")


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


def _add_annotate(sub: Any) -> None:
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
    _add_settings(ann, "process-pool size")
    ann.add_argument("--serial", action="store_true", help="run in this process (no pool)")
    _number(ann, "--seed", 0, "random seed (SfM, matching, RANSAC)")
    ann.add_argument("--quiet", action="store_true", help="no progress bars or summary")


def _add_batch(sub: Any) -> None:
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
    _add_settings(bat, "scenes at a time")
    _number(bat, "--seed", 0, "random seed (SfM, matching, RANSAC)")
    bat.add_argument("--quiet", action="store_true", help="no progress bar or summary")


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


def _add_mirror(sub: Any) -> None:
    mir = sub.add_parser("mirror", help=_MIRROR[0], description=_MIRROR[1])
    mir.add_argument("input", metavar="MESH_OR_CLOUD", help="mesh or point file")
    mir.add_argument("--out", required=True, metavar="FILE", help="output JSON file")
    _number(mir, "--max-planes", 8, "most planes written")
    mir.add_argument(
        "--min-score",
        type=_score,
        default=0.58,
        metavar="S",
        help="least score (fraction of points mirrored onto the surface; default 0.58)",
    )
    _number(mir, "--seed", 0, "random seed (sampling, subsampling)")
    _number(mir, "--points", 20000, "points sampled on a mesh")
    mir.add_argument("--quiet", action="store_true", help="no summary")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``symplane``.

    Numeric options are parsed by ``type`` callables that reject values below their minimum
    (shown in ``--help``); a usage error is one line on stderr and ``SystemExit(2)``.

    Returns
    -------
    argparse.ArgumentParser
        With the ``annotate`` and ``annotate-batch`` sub-commands.

    Raises
    ------
    SystemExit
        Only when parsing (``--help``, or bad arguments: status 2).

    Shapes
    ------
    - not applicable

    Examples
    --------
    >>> args = build_parser().parse_args(["annotate", "photos", "--out", "p.json"])
    >>> args.command, args.images_dir, args.out, args.reconstruction
    ('annotate', 'photos', 'p.json', None)
    >>> args.max_size, args.features, args.workers
    (1024, 8000, None)
    >>> args = build_parser().parse_args(["annotate-batch", "scenes", "--out", "out"])
    >>> args.root, args.engine, args.resume, args.viz
    ('scenes', 'processes', False, False)
    >>> args = build_parser().parse_args(["mirror", "mesh.stl", "--out", "p.json"])
    >>> args.max_planes, args.min_score, args.points
    (8, 0.58, 20000)
    """
    from . import __version__

    parser = _Parser(prog="symplane", description="3D reflective-symmetry tools (symplane).")
    parser.add_argument("--version", action="version", version=f"symplane {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_annotate(sub)
    _add_batch(sub)
    _add_mirror(sub)
    return parser


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr)


def _say(quiet: bool, msg: str) -> None:
    if not quiet:
        _stderr(msg)


# --------------------------------------------------------------------------- checks
def _check_folder(folder: Path, flag: str) -> None:
    """Raise unless files can be created in ``folder``, or in the folder it would be made in.

    The check creates a nameless temporary file (an unlinked one where the system cannot) and
    so leaves nothing behind.
    """
    from .annotate._staging import existing_ancestor
    from .errors import InvalidArgumentError

    base = existing_ancestor(folder)
    if not base.is_dir():
        raise InvalidArgumentError(f"argument {flag}: {str(base)!r} is not a folder")
    try:
        with tempfile.TemporaryFile(dir=base):
            pass
    except OSError as err:
        why = err.strerror or type(err).__name__
        raise InvalidArgumentError(
            f"argument {flag}: cannot create files in {str(base)!r} ({why})"
        ) from None


def _check_out_file(out: Path) -> None:
    """``--out`` names a file (not a folder) in a folder this process can write to."""
    from .errors import InvalidArgumentError

    if out.is_dir():
        raise InvalidArgumentError(f"argument --out: {str(out)!r} is a folder, not a file")
    _check_folder(out.parent, "--out")


def _check_paths(args: argparse.Namespace, photos: bool) -> None:
    """``IMAGES_DIR`` is a folder; ``--out``, ``--viz`` and ``--work-dir`` are writable."""
    from .errors import AnnotationInputError

    images_dir = Path(args.images_dir)
    if not images_dir.is_dir():
        raise AnnotationInputError(f"{str(images_dir)!r} is not a directory")
    _check_out_file(Path(args.out))
    if args.viz is not None:
        _check_folder(Path(args.viz), "--viz")
    if args.work_dir is not None and photos and args.reconstruction is None:
        _check_folder(Path(args.work_dir), "--work-dir")


def _check_dependencies(needs: dict[str, str], command: str) -> None:
    """Import the optional modules this run needs; name every missing one in one message."""
    missing = []
    for module in needs:
        try:
            importlib.import_module(module)
        except ImportError:
            missing.append(module)
    if missing:
        extras = {_EXTRA_OF[m] for m in missing}
        if "annotate" in extras:  # it includes these two
            extras -= {"opencv", "synthetic"}
        listed = ", ".join(f"{m} ({needs[m]})" for m in missing)
        what, verb, it = (
            ("an optional dependency", "is", "it")
            if len(missing) == 1
            else ("optional dependencies", "are", "them")
        )
        raise ImportError(
            f"symplane {command} needs {what} that {verb} not installed: {listed}; install "
            f"{it} with: pip install 'symplane[{','.join(sorted(extras))}]'"
        )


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
    from .annotate import SiftMatcher

    return SiftMatcher(max_size=args.max_size, n_features=args.features, seed=args.seed)


def _check_depth(args: argparse.Namespace, photos: bool) -> None:
    """``--depth``: a named choice, or a folder holding a map of every photo (before the SfM)."""
    from .annotate import list_images
    from .annotate.depth_io import DEPTH_CHOICES, check_depth_option, find_depth_file

    if args.depth in DEPTH_CHOICES:
        return
    folder = check_depth_option(args.depth, "argument --depth")
    if photos:
        for image in list_images(args.images_dir):
            find_depth_file(folder, image.name)


def _prepare(args: argparse.Namespace) -> SiftMatcher:
    """Every check that can fail before the slow steps; returns the matcher to use."""
    from .annotate import is_synthetic_folder

    photos = not is_synthetic_folder(args.images_dir)
    _check_paths(args, photos)
    _check_depth(args, photos)
    _check_dependencies(_needs(photos, args.viz is not None, args.quiet), "annotate")
    return _matcher(args)


def _prepare_batch(args: argparse.Namespace) -> list[SceneFolder]:
    """The checks of ``annotate-batch``: ROOT holds scenes, OUTDIR is writable, dependencies."""
    from .annotate import AnnotationInputError, find_scenes
    from .errors import InvalidArgumentError

    if args.dask_address is not None and args.engine != "dask":
        raise InvalidArgumentError("argument --dask-address: needs --engine dask")
    if args.depth not in ("stereo", "sparse") and Path(args.depth).is_absolute():
        raise InvalidArgumentError(
            "argument --depth: for annotate-batch a folder of depth maps is relative to each "
            f"scene folder; got the absolute path {args.depth!r}"
        )
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InvalidArgumentError(f"argument --out: {str(out)!r} is a file, not a folder")
    _check_folder(out, "--out")
    out_real = out.resolve()
    scenes = [s for s in find_scenes(args.root) if not s.path.resolve().is_relative_to(out_real)]
    if not scenes:
        raise AnnotationInputError(
            f"{args.root!r} holds no scene folder (a scene.json, or images directly)"
        )
    needs = _needs(any(s.kind == "photos" for s in scenes), args.viz, args.quiet)
    if args.engine == "dask":
        needs["distributed"] = "--engine dask"
    _check_dependencies(needs, "annotate-batch")
    return scenes


# --------------------------------------------------------------------------- the run
def _annotate(args: argparse.Namespace, matcher: SiftMatcher) -> int:
    from .annotate import annotate_scene, load_scene_images
    from .annotate._staging import write_outputs

    t0 = time.perf_counter()
    scene = load_scene_images(
        args.images_dir,
        reconstruction=args.reconstruction,
        work_dir=args.work_dir,
        max_image_size=max(args.max_size, 1024),  # SfM needs enough resolution to register
        min_registered=args.min_registered,
        log=None if args.quiet else _stderr,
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
    out = write_outputs(Path(args.out), viz, scene, ann)
    _summary(args.quiet, ann, out, time.perf_counter() - t0)
    return EXIT_OK


def _annotate_batch(args: argparse.Namespace, scenes: Sequence[SceneFolder]) -> int:
    from .annotate import annotate_many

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
    return _batch_summary(args.quiet, records, Path(args.out), time.perf_counter() - t0)


def _summary(quiet: bool, ann: SceneAnnotation, out: Path, seconds: float) -> None:
    n_acc = sum(c.accepted for c in ann.candidates)
    _say(
        quiet,
        f"{len(ann.annotations)} plane(s) from {n_acc}/{len(ann.candidates)} accepted pairs "
        f"in {seconds:.1f} s -> {out}",
    )
    if ann.depth is not None:
        cov = ann.depth.coverage
        _say(
            quiet,
            f"  depth: {ann.depth.source}, coverage median {ann.depth.median_coverage:.0%} "
            f"(min {cov.min():.0%}, max {cov.max():.0%}) over {len(cov)} map(s) "
            f"-> {out.parent / 'depth'}",
        )
        if ann.depth.source == "folder" and ann.depth.settings.get("aligned"):
            scales = [r.scale for r in ann.depth.records]
            errs = [r.align_error for r in ann.depth.records if r.align_error is not None]
            resid = f", median residual {100 * max(errs):.2f} % at most" if errs else ""
            _say(
                quiet,
                f"  aligned to the SfM points: scale {min(scales):.6g} to {max(scales):.6g}"
                f"{resid} (per map in planes.json)",
            )
    if ann.diagnosis is not None:  # a warning: printed even with --quiet
        _stderr(f"symplane: no plane found: {ann.diagnosis.message}")
    for i, a in enumerate(ann.annotations):
        n = [round(float(v), 4) for v in a.plane.normal]
        _say(
            quiet,
            f"  plane {i}: normal {n} offset {float(a.plane.offset):.4f} support {a.support:.0f} "
            f"({a.n_pairs} pairs)",
        )


def _batch_summary(quiet: bool, records: Sequence[BatchRecord], out: Path, seconds: float) -> int:
    """The counts (unless quiet) and every failed scene (always); the exit status."""
    ok = [r for r in records if r.status == "ok"]
    failed = [r for r in records if r.status == "failed"]
    resumed = sum(r.resumed for r in ok)
    _say(
        quiet,
        f"{len(records)} scene(s) in {seconds:.1f} s: {len(ok)} ok ({resumed} kept from an "
        f"earlier run), {len(failed)} failed -> {out / 'index.json'}",
    )
    for r in failed:
        _stderr(f"symplane: failed: {r.name}: {r.reason}")
    for r in ok:
        if r.n_planes == 0 and r.reason:
            _stderr(f"symplane: no plane found: {r.name}: {r.reason}")
    return EXIT_FAILED if failed else EXIT_OK


# --------------------------------------------------------------------------- mirror
def _prepare_mirror(args: argparse.Namespace) -> Path:
    """``MESH_OR_CLOUD`` is a file and ``--out`` is writable; trimesh for a mesh."""
    from .errors import AnnotationInputError

    source = Path(args.input)
    if not source.is_file():
        raise AnnotationInputError(f"argument MESH_OR_CLOUD: {str(source)!r} is not a file")
    _check_out_file(Path(args.out))
    if source.suffix.lower() not in (".npy", ".txt", ".xyz", ".csv"):  # a mesh
        _check_dependencies({"trimesh": "reading meshes"}, "mirror")
    return source


def _mirror(args: argparse.Namespace, source: Path) -> int:
    from ._mirror_cli import run_mirror

    t0 = time.perf_counter()
    out, lines = run_mirror(
        source,
        Path(args.out),
        max_planes=args.max_planes,
        min_score=args.min_score,
        points=args.points,
        seed=args.seed,
    )
    _say(args.quiet, f"{len(lines)} mirror plane(s) in {time.perf_counter() - t0:.1f} s -> {out}")
    for line in lines:
        _say(args.quiet, line)
    return EXIT_OK


# --------------------------------------------------------------------------- entry point
@contextmanager
def _sigterm_as_interrupt(received: list[int]) -> Iterator[None]:
    """While active, SIGTERM raises KeyboardInterrupt, as SIGINT does.

    The signal is noted in ``received[0]``; the previous handler is restored afterwards.
    """

    def handler(signum: int, frame: FrameType | None) -> None:
        received[0] = signum
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread: SIGTERM keeps its meaning
        yield
        return
    try:
        yield
    finally:
        # None: the handler was not set from Python (e.g. glog's); the default is what is left.
        signal.signal(signal.SIGTERM, previous if previous is not None else signal.SIG_DFL)


def _error(err: BaseException, with_type: bool = False) -> None:
    kind = f"{type(err).__name__}: " if with_type else ""
    _stderr(f"symplane: error: {kind}{err}")


def _run(args: argparse.Namespace, received: list[int]) -> int:
    """Check, then run; every error becomes one line on stderr and an exit status."""
    from .errors import AnnotationInputError, InvalidArgumentError, SymplaneError

    try:
        work: Callable[[], int]
        try:
            if args.command == "annotate":
                matcher = _prepare(args)
                work = lambda: _annotate(args, matcher)  # noqa: E731
            elif args.command == "mirror":
                source = _prepare_mirror(args)
                work = lambda: _mirror(args, source)  # noqa: E731
            else:
                scenes = _prepare_batch(args)
                work = lambda: _annotate_batch(args, scenes)  # noqa: E731
        except (AnnotationInputError, InvalidArgumentError, ImportError) as err:
            _error(err)  # nothing slow has started: always bad input
            return EXIT_BAD_INPUT
        # Installed after the checks imported pycolmap: its glog installs a SIGTERM handler
        # that prints a stack trace and kills the process, replacing one installed earlier.
        with _sigterm_as_interrupt(received):
            return work()
    except AnnotationInputError as err:
        _error(err)
        return EXIT_FAILED if "registered" in str(err) else EXIT_BAD_INPUT
    except ImportError as err:
        _error(err)
        return EXIT_BAD_INPUT
    except (SymplaneError, OSError, ValueError) as err:
        _error(err, with_type=True)
        return EXIT_FAILED


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 on success; 2 for bad input (a bad option, an unwritable ``--out``/``--viz``, an empty
        folder, an unreadable image, a missing dependency), checked before any slow step; 1
        when the reconstruction registers too few images or another step fails, or when a
        scene of ``annotate-batch`` failed (the others are annotated all the same); 130 after
        Ctrl-C (``KeyboardInterrupt``) and 143 after SIGTERM. Each failure prints one line on
        stderr (``symplane: error: ...`` or ``symplane: interrupted``).

    Raises
    ------
    SystemExit
        From argparse on ``--help`` (status 0); a bad command line returns 2 instead.

    Shapes
    ------
    - not applicable

    Examples
    --------
    >>> import tempfile
    >>> main(["annotate", tempfile.mkdtemp(), "--out", "x.json", "--quiet"])
    2
    >>> main(["annotate", tempfile.mkdtemp(), "--out", "x.json", "--workers", "0"])
    2
    """
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:
        if exc.code in (0, None):  # --help
            raise
        return EXIT_BAD_INPUT  # argparse printed the one-line message
    received = [int(signal.SIGINT)]  # what a KeyboardInterrupt means unless SIGTERM raised it
    try:
        if args.command in ("annotate", "annotate-batch", "mirror"):
            return _run(args, received)
    except KeyboardInterrupt:
        _stderr("symplane: interrupted")
        if received[0] == signal.SIGTERM:
            # Terminated on request, with the outputs and temporary folders already cleaned up
            # by the unwinding: exit now. Interpreter shutdown could otherwise wait on the queue
            # threads of killed pool workers.
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(EXIT_TERMINATED)
        return EXIT_INTERRUPTED
    return EXIT_BAD_INPUT


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
