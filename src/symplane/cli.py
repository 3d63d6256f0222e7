"""The ``symplane`` command line.

``symplane annotate IMAGES_DIR [--reconstruction DIR] --out planes.json [--viz DIR]``

``IMAGES_DIR`` is either a folder of photos (structure from motion runs with pycolmap on the CPU
unless ``--reconstruction`` points at an existing COLMAP model) or a saved synthetic scene
folder (it has a ``scene.json``; its depth maps and cameras are used, no SfM). The planes go to
``--out`` as versioned JSON (schema in :mod:`symplane.annotate.export`); ``--viz`` adds one PNG
per image with the planes drawn over it and ``scene.glb``/``scene.ply``.

Every option is checked before anything slow starts: the numbers (``--max-size`` at least 16,
``--features``, ``--min-pairs`` and ``--workers`` at least 1, ``--neighbors`` and ``--seed`` at
least 0, ``--min-registered`` at least 2), that files can be created where ``--out``,
``--viz`` and ``--work-dir`` point (nothing is left behind by the check), and that the optional
dependencies the run needs are installed (all missing ones are named in one message).

Outputs are committed only when the whole run succeeds: they are written into hidden staging
folders next to their destinations, then moved into place, the ``--viz`` files first and
``planes.json`` last. A failed or interrupted run leaves the previous outputs and no temporary
files.

Exit status: 0 on success; 2 for bad input (a bad option or folder, an empty folder, an
unreadable image, a missing dependency), with one ``symplane: error: ...`` line on stderr; 1 when
the reconstruction registers too few images or another step fails; 130 (128 + SIGINT) after
Ctrl-C and 143 (128 + SIGTERM) after SIGTERM, which is handled like Ctrl-C: the process pool is
stopped, temporary folders are removed and ``symplane: interrupted`` is printed. Never a
traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import secrets
import shutil
import signal
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, NoReturn

if TYPE_CHECKING:
    from .annotate import SceneAnnotation, SceneImages, SiftMatcher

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
}
# The extra of ``pip install 'symplane[...]'`` that provides each optional module (pyproject.toml).
_EXTRA_OF = {"cv2": "opencv", "pycolmap": "colmap", "trimesh": "synthetic", "tqdm": "annotate"}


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


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``symplane``.

    Numeric options are parsed by ``type`` callables that reject values below their minimum
    (shown in ``--help``); a usage error is one line on stderr and ``SystemExit(2)``.

    Returns
    -------
    argparse.ArgumentParser
        With the ``annotate`` sub-command.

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
    """
    parser = _Parser(prog="symplane", description="3D reflective-symmetry tools (symplane).")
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

    def number(flag: str, default: int | None, text: str, shown: object = None) -> None:
        low = _AT_LEAST[flag[2:].replace("-", "_")]
        ann.add_argument(
            flag,
            type=_int_at_least(low),
            default=default,
            metavar="N",
            help=f"{text} (>= {low}, default {default if shown is None else shown})",
        )

    number("--max-size", 1024, "longest side for SIFT")
    number("--features", 8000, "SIFT features per image")
    number("--neighbors", 10, "cross-view pairs per image")
    number("--min-pairs", 2, "pairs needed per plane")
    number("--min-registered", 2, "fewest registered images accepted")
    ann.add_argument("--dihedral", action="store_true", help="complete k-fold plane groups")
    number("--workers", None, "process-pool size", "min(4, CPUs)")
    ann.add_argument("--serial", action="store_true", help="run in this process (no pool)")
    number("--seed", 0, "random seed")
    ann.add_argument("--quiet", action="store_true", help="no progress bars or summary")
    return parser


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr)


def _say(quiet: bool, msg: str) -> None:
    if not quiet:
        _stderr(msg)


# --------------------------------------------------------------------------- checks
def _existing_ancestor(path: Path) -> Path:
    """``path`` or its nearest ancestor that exists (what a ``mkdir -p`` would create in)."""
    while not (path.exists() or path.is_symlink()) and path.parent != path:
        path = path.parent
    return path


def _check_folder(folder: Path, flag: str) -> None:
    """Raise unless files can be created in ``folder``, or in the folder it would be made in.

    The check creates a nameless temporary file (an unlinked one where the system cannot) and
    so leaves nothing behind.
    """
    from .errors import InvalidArgumentError

    base = _existing_ancestor(folder)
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


def _check_paths(args: argparse.Namespace, photos: bool) -> None:
    """``IMAGES_DIR`` is a folder; ``--out``, ``--viz`` and ``--work-dir`` are writable."""
    from .errors import AnnotationInputError, InvalidArgumentError

    images_dir = Path(args.images_dir)
    if not images_dir.is_dir():
        raise AnnotationInputError(f"{str(images_dir)!r} is not a directory")
    out = Path(args.out)
    if out.is_dir():
        raise InvalidArgumentError(f"argument --out: {str(out)!r} is a folder, not a file")
    _check_folder(out.parent, "--out")
    if args.viz is not None:
        _check_folder(Path(args.viz), "--viz")
    if args.work_dir is not None and photos and args.reconstruction is None:
        _check_folder(Path(args.work_dir), "--work-dir")


def _check_dependencies(args: argparse.Namespace, photos: bool) -> None:
    """Import the optional modules this run needs; name every missing one in one message."""
    needs = {"cv2": "SIFT matching"}
    if photos:
        needs["pycolmap"] = "photos: cameras and points"
    if args.viz is not None:
        needs["trimesh"] = "--viz: scene.glb/.ply"
    if not args.quiet:
        needs["tqdm"] = "progress bars; or pass --quiet"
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
            f"symplane annotate needs {what} that {verb} not installed: {listed}; install {it} "
            f"with: pip install 'symplane[{','.join(sorted(extras))}]'"
        )


def _prepare(args: argparse.Namespace) -> SiftMatcher:
    """Every check that can fail before the slow steps; returns the matcher to use."""
    from .annotate import SiftMatcher, is_synthetic_folder

    photos = not is_synthetic_folder(args.images_dir)
    _check_paths(args, photos)
    _check_dependencies(args, photos)
    return SiftMatcher(max_size=args.max_size, n_features=args.features)


# --------------------------------------------------------------------------- the run
def _annotate(args: argparse.Namespace, matcher: SiftMatcher) -> int:
    from .annotate import annotate_scene, load_scene_images

    t0 = time.perf_counter()
    scene = load_scene_images(
        args.images_dir,
        reconstruction=args.reconstruction,
        work_dir=args.work_dir,
        max_image_size=max(args.max_size, 1024),  # SfM needs enough resolution to register
        min_registered=args.min_registered,
        log=None if args.quiet else _stderr,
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
    )
    out = _write_outputs(args, scene, ann)
    _summary(args.quiet, ann, out, time.perf_counter() - t0)
    return EXIT_OK


def _staging_folder(folder: Path, label: str) -> Path:
    """A new hidden folder for files bound for ``folder``, on the same file system.

    Moving the files into place is then a rename. Inside ``folder`` when it exists, else in
    the nearest existing folder above it. Made with :func:`os.mkdir`'s default mode, so a
    folder renamed into place gets the permissions an ordinary ``mkdir`` would have given it.
    """
    base = folder if folder.is_dir() else _existing_ancestor(folder.parent)
    while True:
        staging = base / f".symplane-{label}-{secrets.token_hex(4)}.tmp"
        try:
            staging.mkdir()
        except FileExistsError:
            continue
        return staging


def _commit_folder(staging: Path, dest: Path) -> None:
    """Move the staged files into ``dest`` (replacing same-named ones), or make it ``dest``."""
    if dest.is_dir():
        for p in sorted(staging.iterdir()):
            os.replace(p, dest / p.name)
        staging.rmdir()
    else:
        dest.parent.mkdir(parents=True, exist_ok=True)
        os.replace(staging, dest)


def _write_outputs(args: argparse.Namespace, scene: SceneImages, ann: SceneAnnotation) -> Path:
    """Stage ``--out`` (JSON) and ``--viz``, then move them into place, ``planes.json`` last."""
    from .annotate import export

    out = Path(args.out)
    staged: list[Path] = []
    try:
        json_dir = _staging_folder(out.parent, out.name)
        staged.append(json_dir)
        export.write_annotation_json(json_dir / out.name, ann, scene)
        if args.viz is not None:
            viz = Path(args.viz)
            viz_dir = _staging_folder(viz, viz.name)
            staged.append(viz_dir)
            export.save_plane_overlays(scene, ann, viz_dir)
            export.export_scene_3d(scene, ann, viz_dir / "scene.glb")
            export.export_scene_3d(scene, ann, viz_dir / "scene.ply")
            _commit_folder(viz_dir, viz)
        out.parent.mkdir(parents=True, exist_ok=True)
        os.replace(json_dir / out.name, out)
    finally:
        for folder in staged:  # gone already where committed
            shutil.rmtree(folder, ignore_errors=True)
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
        try:
            matcher = _prepare(args)
        except (AnnotationInputError, InvalidArgumentError, ImportError) as err:
            _error(err)  # nothing slow has started: always bad input
            return EXIT_BAD_INPUT
        # Installed after _prepare imported pycolmap: its glog installs a SIGTERM handler
        # that prints a stack trace and kills the process, replacing one installed earlier.
        with _sigterm_as_interrupt(received):
            return _annotate(args, matcher)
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
        when the reconstruction registers too few images or another step fails; 130 after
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
        if args.command == "annotate":
            return _run(args, received)
    except KeyboardInterrupt:
        _stderr("symplane: interrupted")
        return EXIT_TERMINATED if received[0] == signal.SIGTERM else EXIT_INTERRUPTED
    return EXIT_BAD_INPUT


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
