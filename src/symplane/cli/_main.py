"""The entry point: the parser of every sub-command, then check, run and report."""

from __future__ import annotations

import argparse
import os
import signal
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from types import FrameType
from typing import Any

from .. import __version__
from ..errors import AnnotationInputError, FileFormatError, InvalidArgumentError, SymplaneError
from ._annotate import add_annotate, add_batch, annotate, annotate_batch, prepare, prepare_batch
from ._common import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_INTERRUPTED, EXIT_TERMINATED, Parser, stderr
from ._dataset import add_export, export, prepare_export
from ._detect import add_detect, detect, prepare_detect
from ._mirror import add_mirror, mirror, prepare_mirror

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``symplane``.

    Numeric options are parsed by ``type`` callables that reject values below their minimum
    (shown in ``--help``); a usage error is one line on stderr and ``SystemExit(2)``.

    Returns
    -------
    argparse.ArgumentParser
        With the ``annotate``, ``annotate-batch``, ``mirror``, ``export-dataset`` and
        ``detect`` sub-commands.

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
    (16, 0.58, 20000)
    """
    parser = Parser(prog="symplane", description="3D reflective-symmetry tools (symplane).")
    parser.add_argument("--version", action="version", version=f"symplane {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    add_annotate(sub)
    add_batch(sub)
    add_mirror(sub)
    add_export(sub)
    add_detect(sub)
    return parser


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
    stderr(f"symplane: error: {kind}{err}")


# Each sub-command in two halves: every check before anything slow (returning what the work
# needs), then the work (returning the exit status).
_COMMANDS: dict[
    str, tuple[Callable[[argparse.Namespace], Any], Callable[[argparse.Namespace, Any], int]]
] = {
    "annotate": (prepare, annotate),
    "annotate-batch": (prepare_batch, annotate_batch),
    "mirror": (prepare_mirror, mirror),
    "export-dataset": (prepare_export, export),
    "detect": (prepare_detect, detect),
}


def _run(args: argparse.Namespace, received: list[int]) -> int:
    """Check, then run; every error becomes one line on stderr and an exit status."""
    try:
        work: Callable[[], int]
        check, run = _COMMANDS[args.command]  # the parser admits no other command
        try:
            job = check(args)
            work = lambda: run(args, job)  # noqa: E731
        except (AnnotationInputError, FileFormatError, InvalidArgumentError, ImportError) as err:
            _error(err)  # nothing slow has started: always bad input
            return EXIT_BAD_INPUT
        # Installed after the checks imported pycolmap: its glog installs a SIGTERM handler
        # that prints a stack trace and kills the process, replacing one installed earlier.
        with _sigterm_as_interrupt(received):
            return work()
    except AnnotationInputError as err:
        _error(err)
        return EXIT_FAILED if "registered" in str(err) else EXIT_BAD_INPUT
    except FileFormatError as err:  # a malformed input file (scene.json, a model, an image)
        _error(err)
        return EXIT_BAD_INPUT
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
        folder, an unreadable image, a malformed input file (a
        :class:`~symplane.errors.FileFormatError`), a missing dependency); 1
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
    received = [int(signal.SIGINT)]  # what a KeyboardInterrupt means unless SIGTERM raised it
    try:
        try:
            args = build_parser().parse_args(argv)
        except SystemExit as exc:
            if exc.code in (0, None):  # --help
                raise
            return EXIT_BAD_INPUT  # argparse printed the one-line message
        if args.command in ("annotate", "annotate-batch", "mirror", "export-dataset", "detect"):
            return _run(args, received)
    except KeyboardInterrupt:
        stderr("symplane: interrupted")
        if received[0] == signal.SIGTERM:
            # Terminated on request, with the outputs and temporary folders already cleaned up
            # by the unwinding: exit now. Interpreter shutdown could otherwise wait on the queue
            # threads of killed pool workers.
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(EXIT_TERMINATED)
        return EXIT_INTERRUPTED
    return EXIT_BAD_INPUT
