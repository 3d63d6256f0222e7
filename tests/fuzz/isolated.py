"""Run fuzz cases in subprocesses, each under a timeout and a memory limit.

A *case* is ``(id, kind, args)``: a loader (``kind``, a key of :data:`LOADERS`) called on
files prepared by the parent. Cases go to worker processes in chunks (starting one process per
case would cost a second of imports each); before each case a worker prints its id, arms
``SIGALRM`` with the default action (the process is killed, even inside native code such as
pycolmap's readers) and runs the loader under ``RLIMIT_AS`` (an allocation past the limit
fails instead of swapping). The outcome of a case is ``ok`` (loaded), ``refused <Class>`` (a
SymplaneError), ``error <Class>: <message>`` (anything else) or, when the worker died on it,
``killed <how>``; the parent restarts a worker after the dying case.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
TIMEOUT_S = 20
MEMORY_BYTES = 3 * 2**30

_WORKER = r"""
import json, resource, signal, sys
sys.setrecursionlimit(10_000)
limit = int(sys.argv[1])
timeout = int(sys.argv[2])
import numpy as np
from symplane.errors import SymplaneError
from symplane.annotate import Frame, SceneImages, read_image, list_images, read_index
from symplane.annotate.depth_io import read_depth_folder, read_depth_map
from symplane.annotate.colmap import read_colmap
from symplane.annotate.export import read_annotation_json
from symplane.synthetic import load_scene

LOADERS = {
    "read_colmap": lambda a: read_colmap(a[0], a[1]),
    "read_image": lambda a: read_image(a[0]),
    "list_images": lambda a: [read_image(p) for p in list_images(a[0])],
    "read_annotation_json": lambda a: read_annotation_json(a[0]),
    "read_index": lambda a: read_index(a[0]),
    "load_scene": lambda a: load_scene(a[0]),
    "read_depth_map": lambda a: read_depth_map(a[0]),
    # a folder of maps for one image ``a[1]`` of ``a[2]`` x ``a[3]`` pixels with its own depth
    "read_depth_folder": lambda a: read_depth_folder(
        a[0],
        SceneImages(
            [Frame(a[1], np.eye(3), np.eye(4), a[2], a[3], depth=np.ones((a[3], a[2])))],
            np.zeros((0, 3)),
        ),
    ),
}
resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
signal.signal(signal.SIGALRM, signal.SIG_DFL)
for line in sys.stdin:
    case = json.loads(line)
    print("start", case["id"], flush=True)
    signal.alarm(timeout)
    try:
        LOADERS[case["kind"]](case["args"])
        out = "ok"
    except SymplaneError as err:
        out = "refused " + type(err).__name__
    except BaseException as err:
        out = "error " + type(err).__name__ + ": " + " ".join(str(err).split())[:200]
    signal.alarm(0)
    print("done", case["id"], out, flush=True)
"""


def run_cases(cases: Sequence[dict[str, Any]]) -> dict[str, str]:
    """``{case id: outcome}`` of every case (see the module docstring)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), str(ROOT / "tests")])}
    outcomes: dict[str, str] = {}
    todo = list(cases)
    while todo:
        proc = subprocess.run(
            [sys.executable, "-c", _WORKER, str(MEMORY_BYTES), str(TIMEOUT_S)],
            input="".join(json.dumps(c) + "\n" for c in todo),
            capture_output=True,
            text=True,
            env=env,
            timeout=TIMEOUT_S * (len(todo) + 2),
            check=False,
        )
        started = None
        for line in proc.stdout.splitlines():
            word, case_id, *rest = line.split(" ", 2)
            if word == "start":
                started = case_id
            elif word == "done":
                outcomes[case_id] = rest[0]
                started = None
        if started is None and proc.returncode != 0:
            raise RuntimeError(f"fuzz worker failed before a case: {proc.stderr[-2000:]}")
        if started is not None:  # killed by the alarm (SIGALRM), the kernel, or a crash
            how = (
                f"signal {-proc.returncode}" if proc.returncode < 0 else f"status {proc.returncode}"
            )
            outcomes[started] = f"killed ({how}; {proc.stderr.strip()[-300:]})"
        todo = [c for c in todo if c["id"] not in outcomes]
    return outcomes


def failures(outcomes: dict[str, str], *, may_load: bool = False) -> list[str]:
    """The cases whose outcome is neither a SymplaneError nor (with ``may_load``) a load."""
    return sorted(
        f"{k}: {v}"
        for k, v in outcomes.items()
        if not (v.startswith("refused ") or (may_load and v == "ok"))
    )
