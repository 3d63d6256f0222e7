"""What the sub-commands share: exit statuses, option parsing, early checks, messages."""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn

from ..annotate._staging import existing_ancestor
from ..errors import InvalidArgumentError

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
#: A run ended by a signal exits with 128 + the signal number, as a shell reports it.
EXIT_INTERRUPTED = 128 + signal.SIGINT
EXIT_TERMINATED = 128 + signal.SIGTERM

# The least value of each numeric option, and why: SiftMatcher needs a 16-pixel working image;
# a reconstruction has at least two registered images (COLMAP's initial pair); a negative seed
# is rejected by numpy; 0 neighbours leaves the within-view pairs.
AT_LEAST = {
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
EXTRA_OF = {
    "cv2": "opencv",
    "pycolmap": "colmap",
    "trimesh": "synthetic",
    "tqdm": "annotate",
    "distributed": "dask",
    "torch": "torch",
    "matplotlib": "plot",
}


class Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line, like the program's other errors."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"symplane: error: {message} (see '{self.prog} --help')\n")


def int_at_least(low: int) -> Callable[[str], int]:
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


def number(
    parser: argparse.ArgumentParser, flag: str, default: int | None, text: str, shown: object = None
) -> None:
    """An integer option with its least value (``AT_LEAST``) checked and shown in ``--help``."""
    low = AT_LEAST[flag[2:].replace("-", "_")]
    parser.add_argument(
        flag,
        type=int_at_least(low),
        default=default,
        metavar="N",
        help=f"{text} (>= {low}, default {default if shown is None else shown})",
    )


def stderr(msg: str) -> None:
    print(msg, file=sys.stderr)


def say(quiet: bool, msg: str) -> None:
    if not quiet:
        stderr(msg)


# --------------------------------------------------------------------------- checks
def check_folder(folder: Path, flag: str) -> None:
    """Raise unless files can be created in ``folder``, or in the folder it would be made in.

    The check creates a nameless temporary file (an unlinked one where the system cannot) and
    so leaves nothing behind.
    """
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


def check_out_file(out: Path) -> None:
    """``--out`` names a file (not a folder) in a folder this process can write to."""
    if out.is_dir():
        raise InvalidArgumentError(f"argument --out: {str(out)!r} is a folder, not a file")
    check_folder(out.parent, "--out")


def check_dependencies(needs: dict[str, str], command: str) -> None:
    """Import the optional modules this run needs; name every missing one in one message."""
    missing = []
    for module in needs:
        try:
            importlib.import_module(module)
        except ImportError:
            missing.append(module)
    if missing:
        extras = {EXTRA_OF[m] for m in missing}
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
