"""Forward time and peak memory of SymmetryHead (M instances) against a single-instance DPT head.

Both heads have VGGT's size (dim_in 2048, features 256, out channels (256, 512, 1024, 1024)) and
read 24 random token tensors ``[1, 1, 5 + 37·37, 2048]`` at 518×518 (VGGT's layout). Every
configuration runs in a fresh subprocess: the forward time is the median of ``--repeats`` runs
under ``torch.no_grad()`` after one warm-up run; the extra peak memory is the process's peak
resident set size (``ru_maxrss``) after the runs minus its resident set size just before the
first forward (weights and inputs already allocated), i.e. an RSS delta.

Run::

    python benchmarks/bench_head.py              # 518×518, M = 8, 3 repeats
    python benchmarks/bench_head.py --quick      # 126×126, 1 repeat (smoke test)
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from typing import Any

CONFIGS = {
    "single": "DPTHead, 1 instance (reference)",
    "fold": "SymmetryHead, all M folded into the batch",
    "chunk4": "SymmetryHead, instance_chunk_size=4",
    "chunk2": "SymmetryHead, instance_chunk_size=2",
    "chunk1": "SymmetryHead, instance_chunk_size=1",
}


def _rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def worker(config: str, size: int, m: int, repeats: int, threads: int) -> dict[str, Any]:
    import torch

    from symplane.torch import DPTHead, SymmetryHead

    torch.set_num_threads(threads)
    torch.manual_seed(0)
    head: torch.nn.Module
    if config == "single":
        head = DPTHead(dim_in=2048, output_dim=4)
    else:
        chunk = {"fold": None, "chunk4": 4, "chunk2": 2, "chunk1": 1}[config]
        head = SymmetryHead(num_queries=m, instance_chunk_size=chunk)
    head.eval()
    p = size // 14
    one = torch.randn(1, 1, 5 + p * p, 2048)
    tokens = [one] * 24  # VGGT's layout; only 5 of the 24 are read
    images = torch.zeros(1, 1, 3, size, size)
    params = sum(x.numel() for x in head.parameters())
    before = _rss_bytes()
    times = []
    with torch.no_grad():
        for i in range(repeats + 1):
            t0 = time.perf_counter()
            head(tokens, images, 5)
            if i:  # the first run is a warm-up
                times.append(time.perf_counter() - t0)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # KiB on Linux
    times.sort()
    return {
        "config": config,
        "median_s": times[len(times) // 2],
        "min_s": times[0],
        "extra_peak_mib": max(peak - before, 0) / 2**20,
        "params": params,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=518)
    ap.add_argument("--m", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--configs", default="single,fold,chunk4,chunk2")
    ap.add_argument("--quick", action="store_true", help="126×126, 1 repeat")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.quick:
        args.size, args.repeats = 126, 1
    if args.worker:
        res = worker(args.worker, args.size, args.m, args.repeats, args.threads)
        print(json.dumps(res))
        return
    rows = []
    for config in args.configs.split(","):
        cmd = [sys.executable, __file__, "--worker", config, "--size", str(args.size)]
        cmd += ["--m", str(args.m), "--repeats", str(args.repeats), "--threads", str(args.threads)]
        out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
        rows.append(json.loads(out.strip().splitlines()[-1]))
    import torch

    ref = next((r for r in rows if r["config"] == "single"), None)
    print(
        f"# SymmetryHead benchmark: {args.size}×{args.size}, M = {args.m}, B = S = 1, "
        f"fp32, no_grad, {args.threads} threads, median of {args.repeats}"
    )
    print(
        f"# {platform.machine()} {os.cpu_count()} CPUs, Python {platform.python_version()}, "
        f"torch {torch.__version__}; memory = peak-RSS delta (ru_maxrss − RSS before forward)"
    )
    print()
    print("| configuration | params | median | min | × single | extra peak memory |")
    print("|---|---:|---:|---:|---:|---:|")
    for r in rows:
        ratio = f"{r['median_s'] / ref['median_s']:.2f}×" if ref else "–"
        print(
            f"| {CONFIGS[r['config']]} | {r['params'] / 1e6:.2f} M | {r['median_s']:.2f} s | "
            f"{r['min_s']:.2f} s | {ratio} | {r['extra_peak_mib']:.0f} MiB |"
        )


if __name__ == "__main__":
    main()
