"""Timing helpers shared by the benchmark scripts: medians of repeated runs, machine facts."""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np


def median_time(func: Callable[[], Any], repeats: int, warmup: int = 1) -> float:
    """Median wall time of ``func()`` in seconds over ``repeats`` runs (after ``warmup`` runs)."""
    for _ in range(warmup):
        func()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        func()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


#: The load of ``--contended`` runs: CPU-bound numpy work on BLAS's default thread count, as a
#: test suite or another numeric job beside the benchmark would be.
_BUSY = (
    "import numpy as np\na = np.random.default_rng(0).random((600, 600))\nwhile True:\n    a @ a\n"
)


@contextmanager
def contention(processes: int = 2) -> Iterator[None]:
    """Run the block while ``processes`` CPU-bound numpy processes run beside it."""
    procs = [subprocess.Popen([sys.executable, "-c", _BUSY]) for _ in range(processes)]
    try:
        time.sleep(1.0)  # started, imported numpy, multiplying
        yield
    finally:
        for p in procs:
            p.kill()
        for p in procs:
            p.wait()


def load_average() -> str:
    """The 1-minute load average, for the record (``n/a`` where the OS does not tell)."""
    try:
        return f"{os.getloadavg()[0]:.2f}"
    except OSError:
        return "n/a"


def machine() -> str:
    """One line describing the machine: CPU count, Python, numpy and its BLAS."""
    blas = "unknown BLAS"
    try:
        from threadpoolctl import threadpool_info

        libs = [f"{i['internal_api']} ({i.get('num_threads')} threads)" for i in threadpool_info()]
        blas = ", ".join(libs) or blas
    except ImportError:
        pass
    return (
        f"{platform.machine()} {os.cpu_count()} CPUs, Python {platform.python_version()}, "
        f"numpy {np.__version__}, {blas}"
    )


def row(name: str, seconds: float, ratio: float | None = None, note: str = "") -> str:
    """A Markdown table row."""
    r = f"{ratio:8.2f}×" if ratio is not None else "        "
    return f"| {name:<46} | {seconds * 1e3:11.2f} ms | {r} | {note} |"


HEADER = "| case | median | ratio | note |\n|---|---:|---:|---|"
