"""examples/train_detector.py under torchrun: 2 processes give 1 process's loss curves.

Both runs use the gloo backend on the CPU and the same global batch (8 images); with two
processes each rank trains on 4 of them in DistributedDataParallel, and the losses the ranks
back-propagate are scaled so that the averaged gradient is the global batch's. The stage A
point errors and the stage B losses then agree with the single process's to float32
rounding. Tiny setting: 28-pixel images, 4 + 4 steps, SymmetryHead only.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("trimesh")

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "train_detector.py"
TINY = [
    "--quick",
    "--size",
    "28",
    "--train-scenes",
    "1",
    "--views",
    "2",
    "--backbone-steps",
    "4",
    "--head-steps",
    "4",
    "--variants",
    "symmetryhead",
    "--seeds",
    "0",
]

pytestmark = pytest.mark.skipif(not EXAMPLE.is_file(), reason="examples/ is absent")


def _run(n: int, out: Path, sampler: str) -> dict:
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]),
        "OMP_NUM_THREADS": "1",
    }
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--standalone",
        f"--nproc_per_node={n}",
        str(EXAMPLE),
        *TINY,
        "--sampler",
        sampler,
        "--out",
        str(out),
    ]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600, cwd=out.parent)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads((out / "results.json").read_text())


def test_two_processes_give_the_loss_curve_of_one(tmp_path: Path) -> None:
    one = _run(1, tmp_path / "one", "epochs")
    two = _run(2, tmp_path / "two", "epochs")
    a, b = one["backbones"][0]["errors"], two["backbones"][0]["errors"]
    assert len(a) == len(b) == 4
    np.testing.assert_allclose(b, a, rtol=1e-5)
    a, b = one["results"][0]["loss_curve"], two["results"][0]["loss_curve"]
    assert len(a) == len(b) == 4
    np.testing.assert_allclose(b, a, rtol=1e-5)
    assert (tmp_path / "two" / "detector.pt").is_file()


def test_the_study_sampler_shards_the_global_batch(monkeypatch: pytest.MonkeyPatch) -> None:
    spec = importlib.util.spec_from_file_location("train_detector_ddp", EXAMPLE)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "train_detector_ddp", module)  # dataclasses look it up
    spec.loader.exec_module(module)
    data = list(range(20))

    def draws(rank: int, world: int) -> list[int]:
        monkeypatch.setattr(module, "dist_info", lambda: (rank, world))
        return list(module.StepSampler(data, batch=8, steps=3, seed=4, stream=1))

    whole = draws(0, 1)
    gen = np.random.default_rng([4, 1])
    assert whole == [i for _ in range(3) for i in gen.choice(20, 8, replace=False).tolist()]
    shards = [draws(r, 2) for r in (0, 1)]
    for step in range(3):
        union = shards[0][4 * step : 4 * step + 4] + shards[1][4 * step : 4 * step + 4]
        assert sorted(union) == sorted(whole[8 * step : 8 * step + 8])
