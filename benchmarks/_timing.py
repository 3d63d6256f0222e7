"""Timing helpers shared by the benchmark scripts: medians of repeated runs, machine facts."""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable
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
