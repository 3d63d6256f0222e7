"""The ``symplane`` command line.

``symplane annotate IMAGES_DIR [--reconstruction DIR] --out planes.json [--viz DIR]``

``IMAGES_DIR`` is either a folder of photos (structure from motion runs with pycolmap on the CPU
unless ``--reconstruction`` points at an existing COLMAP model) or a saved synthetic scene
folder (it has a ``scene.json``; its depth maps and cameras are used, no SfM). The planes go to
``--out`` as versioned JSON (schema in :mod:`symplane.annotate.export`), written atomically;
``--viz`` adds one PNG per image with the planes drawn over it and ``scene.glb``/``scene.ply``.
Bad input gives a one-line message on stderr and exit status 2 (1 for a failed
reconstruction), never a traceback.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .annotate import SceneAnnotation, SceneImages

__all__ = ["build_parser", "main"]

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``symplane``.

    Returns
    -------
    argparse.ArgumentParser
        With the ``annotate`` sub-command.

    Raises
    ------
    SystemExit
        Only when parsing (``--help`` or bad arguments).

    Shapes
    ------
    - not applicable

    Examples
    --------
    >>> args = build_parser().parse_args(["annotate", "photos", "--out", "p.json"])
    >>> args.command, args.images_dir, args.out, args.reconstruction
    ('annotate', 'photos', 'p.json', None)
    """
    parser = argparse.ArgumentParser(
        prog="symplane", description="3D reflective-symmetry tools (symplane)."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    ann = sub.add_parser(
        "annotate",
        help="find the symmetry planes of a building from its photos",
        description=(
            "Annotate the 3D symmetry planes of a scene: match every image against flipped "
            "images, lift the matches to 3D, fit one plane per pair, cluster."
        ),
    )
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
    ann.add_argument("--max-size", type=int, default=1024, help="longest side for SIFT (1024)")
    ann.add_argument("--features", type=int, default=8000, help="SIFT features per image (8000)")
    ann.add_argument("--neighbors", type=int, default=10, help="cross-view pairs per image (10)")
    ann.add_argument("--min-pairs", type=int, default=2, help="pairs needed per plane (2)")
    ann.add_argument(
        "--min-registered", type=int, default=2, help="fewest registered images accepted (2)"
    )
    ann.add_argument("--dihedral", action="store_true", help="complete k-fold plane groups")
    ann.add_argument("--workers", type=int, default=None, help="process-pool size")
    ann.add_argument("--serial", action="store_true", help="run in this process (no pool)")
    ann.add_argument("--seed", type=int, default=0, help="random seed (0)")
    ann.add_argument("--quiet", action="store_true", help="no progress bars or summary")
    return parser


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr)


def _say(quiet: bool, msg: str) -> None:
    if not quiet:
        _stderr(msg)


def _annotate(args: argparse.Namespace) -> int:
    from .annotate import AnnotationInputError, SiftMatcher, annotate_scene, load_scene_images

    images_dir = Path(args.images_dir)
    if not images_dir.is_dir():
        raise AnnotationInputError(f"{str(images_dir)!r} is not a directory")
    if args.workers is not None and args.workers < 1:
        raise AnnotationInputError(f"--workers must be >= 1; got {args.workers}")
    t0 = time.perf_counter()
    scene = load_scene_images(
        images_dir,
        reconstruction=args.reconstruction,
        work_dir=args.work_dir,
        max_image_size=max(args.max_size, 1024),  # SfM needs enough resolution to register
        min_registered=args.min_registered,
        log=None if args.quiet else _stderr,
    )
    ann = annotate_scene(
        scene,
        matcher=SiftMatcher(max_size=args.max_size, n_features=args.features),
        n_neighbors=args.neighbors,
        min_pairs=args.min_pairs,
        dihedral=args.dihedral,
        executor="serial" if args.serial else "process",
        n_workers=args.workers,
        seed=args.seed,
        progress=not args.quiet,
    )
    out = _write_outputs(args, scene, ann)
    _summary(args.quiet, ann, out, time.perf_counter() - t0)
    return EXIT_OK


def _write_outputs(args: argparse.Namespace, scene: SceneImages, ann: SceneAnnotation) -> Path:
    """``--out`` (JSON), then with ``--viz`` the overlays and the 3D scene."""
    from .annotate import export

    out = export.write_annotation_json(args.out, ann, scene)
    if args.viz is not None:
        viz = Path(args.viz)
        export.save_plane_overlays(scene, ann, viz)
        try:
            export.export_scene_3d(scene, ann, viz / "scene.glb")
            export.export_scene_3d(scene, ann, viz / "scene.ply")
        except ImportError as err:
            _say(args.quiet, f"skipping the 3D scene export: {err}")
    return out


def _summary(quiet: bool, ann: SceneAnnotation, out: Path, seconds: float) -> None:
    n_acc = sum(c.accepted for c in ann.candidates)
    _say(
        quiet,
        f"{len(ann.annotations)} plane(s) from {n_acc}/{len(ann.candidates)} accepted pairs "
        f"in {seconds:.1f} s -> {out}",
    )
    for i, a in enumerate(ann.annotations):
        n = [round(float(v), 4) for v in a.plane.normal]
        _say(
            quiet,
            f"  plane {i}: normal {n} offset {float(a.plane.offset):.4f} support {a.support:.0f} "
            f"({a.n_pairs} pairs)",
        )


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 on success, 2 for bad input (empty folder, unreadable image, bad arguments), 1 when
        the reconstruction registers too few images or another step fails.

    Raises
    ------
    SystemExit
        From argparse on ``--help`` or unknown options.

    Shapes
    ------
    - not applicable

    Examples
    --------
    >>> import tempfile
    >>> main(["annotate", tempfile.mkdtemp(), "--out", "x.json", "--quiet"])
    2
    """
    args = build_parser().parse_args(argv)
    from .annotate.scene import AnnotationInputError
    from .errors import SymplaneError

    try:
        if args.command == "annotate":
            return _annotate(args)
    except AnnotationInputError as err:
        msg = str(err)
        print(f"symplane: error: {msg}", file=sys.stderr)
        return EXIT_FAILED if "registered" in msg else EXIT_BAD_INPUT
    except ImportError as err:
        print(f"symplane: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (SymplaneError, OSError, ValueError) as err:
        print(f"symplane: error: {type(err).__name__}: {err}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("symplane: interrupted", file=sys.stderr)
        return 130
    return EXIT_BAD_INPUT


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
