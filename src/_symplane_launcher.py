"""The ``symplane`` console script: Ctrl-C is one line and exit 130, during start-up too.

``[project.scripts]`` points here. Importing :mod:`symplane.cli` first imports numpy, scipy and
scikit-learn (about a second), and a Ctrl-C in that second ended in a ``KeyboardInterrupt``
traceback from the import machinery, since no code of the command line was running yet to
catch it. This module lives outside the ``symplane`` package so that it runs before any of
it: it installs a SIGINT handler that prints the command line's one line and exits 130 at
once (nothing has been written yet, so there is nothing to clean up), imports the command
line, and puts Python's own handler back as :func:`symplane.cli.main`, which handles Ctrl-C
itself for the rest of the run, starts; once it has returned, SIGINT is ignored while the
interpreter shuts down. A Ctrl-C during the interpreter's own start-up, before
this module's first line, is beyond any program's reach.

It is the one module of the distribution outside ``symplane``, and it holds nothing else;
``python -m symplane.cli`` behaves the same once its imports are done.
"""

from __future__ import annotations

import os
import signal
import sys
from types import FrameType

_INTERRUPTED = 128 + signal.SIGINT


def _during_start_up(signum: int, frame: FrameType | None) -> None:
    os.write(2, b"symplane: interrupted\n")
    os._exit(_INTERRUPTED)


try:
    _PREVIOUS = signal.signal(signal.SIGINT, _during_start_up)
except ValueError:  # imported outside the main thread: not the console script
    _PREVIOUS = None

from symplane.cli import main as _main  # noqa: E402  (after the handler, on purpose)


def main() -> int:
    """Run ``symplane`` (:func:`symplane.cli.main`) with Python's SIGINT handler back."""
    try:
        if _PREVIOUS is not None:
            signal.signal(signal.SIGINT, _PREVIOUS)
        status = _main()
        if _PREVIOUS is not None:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
    except KeyboardInterrupt:  # between the handler's return and main's own ``try``
        sys.stderr.write("symplane: interrupted\n")
        status = _INTERRUPTED
    # The run is over: a Ctrl-C while the interpreter shuts down has nothing left to stop and
    # would only print a traceback (SIGINT is ignored from the line above on).
    return status


if __name__ == "__main__":
    raise SystemExit(main())
