"""Forward time and peak memory of SymmetryHead (M instances) against a single-instance DPT head.

Both heads have VGGT's size (dim_in 2048, features 256, out channels (256, 512, 1024, 1024)) and
read 24 random token tensors ``[1, 1, 5 + 37·37, 2048]`` at 518×518 (VGGT's layout). Every
configuration runs in a fresh subprocess: the forward time is the median of ``--repeats`` runs
under ``torch.no_grad()`` after one warm-up run; the extra peak memory is the process's peak
resident set size (``ru_maxrss``) after the runs minus its resident set size just before the
first forward (weights and inputs already allocated), i.e. an RSS delta.

Each row also gives the multiply-accumulates of the forward (convolutions and matrix products,
counted with ``torch.utils.flop_counter`` on the meta device). Their ratio to the single head is
the floor of the time ratio wherever those products are compute-bound, whatever the
implementation; elementwise and resampling work comes on top. Configurations: ``single``
(:class:`~symplane.torch.DPTHead`), ``single-vggt`` (the same head computed in VGGT's order of
operations: resize before the 1×1 projection, 1×1 convolutions as convolutions), and
``<film_target>-<fold|chunkN|m1>`` for :class:`~symplane.torch.SymmetryHead` (``path``, the
paper's Eqs. 4–5, is the default head; ``none-fold`` is the "w/o FiLM" ablation, one DPT pass
with 2·M output maps, which has no instances to chunk); ``+bf16`` runs a row under CPU autocast
to bfloat16 and compares it with ``single+bf16``.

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

FILM = {
    "path": "FiLM on paths (default, Eqs. 4–5)",
    "skip": "FiLM on refined skips",
    "lateral": "FiLM on laterals",
    "none": "no FiLM (w/o FiLM ablation, 2·M maps in one pass)",
}


def describe(config: str) -> str:
    """A row label for ``single``, ``single-vggt``, ``<film_target>-<fold|chunkN|m1>``.

    A ``+bf16`` suffix runs the configuration under CPU autocast to bfloat16.
    """
    if config.endswith("+bf16"):
        return describe(config.removesuffix("+bf16")) + ", bf16 autocast"
    if config == "single":
        return "DPTHead, 1 instance (reference)"
    if config == "single-vggt":
        return "DPTHead in VGGT's order of operations, 1 instance"
    film, mode = config.split("-")
    if mode == "m1":
        return f"SymmetryHead M = 1, {FILM[film]}"
    if film == "none":  # one pass for all M: no instances to fold or chunk
        return f"SymmetryHead, {FILM[film]}"
    how = "all M folded" if mode == "fold" else f"chunks of {mode.removeprefix('chunk')}"
    return f"SymmetryHead, {FILM[film]}, {how}"


def _vggt_order_head() -> Any:
    """A DPTHead computing exactly as VGGT writes it: resize, then 1×1 convs as convolutions."""
    import torch.nn.functional as F

    from symplane.torch import DPTHead
    from symplane.torch._layers import FusionBlock

    def finish(self: FusionBlock, x: Any, size: Any = None) -> Any:
        x = self.resConfUnit2(x)
        if size is None:
            x = F.interpolate(x, scale_factor=2.0, mode="bilinear", align_corners=True)
        else:
            x = F.interpolate(x, size=tuple(size), mode="bilinear", align_corners=True)
        return self.out_conv(x)

    head = DPTHead(dim_in=2048, output_dim=4)
    for block in (
        head.scratch.refinenet1,
        head.scratch.refinenet2,
        head.scratch.refinenet3,
        head.scratch.refinenet4,
    ):
        block.finish = finish.__get__(block)  # type: ignore[method-assign]
    head.output_maps = head.scratch.output_conv2  # type: ignore[method-assign,assignment]
    return head


def build(config: str, m: int) -> Any:
    """The head a configuration names (on the current default device)."""
    from symplane.torch import DPTHead, SymmetryHead

    config = config.removesuffix("+bf16")
    if config == "single":
        return DPTHead(dim_in=2048, output_dim=4)
    if config == "single-vggt":
        return _vggt_order_head()
    film, mode = config.split("-")
    chunk = None if mode in ("fold", "m1") else int(mode.removeprefix("chunk"))
    num = 1 if mode == "m1" else m
    return SymmetryHead(num_queries=num, instance_chunk_size=chunk, film_target=film)


def count_gmac(config: str, size: int, m: int) -> float:
    """Multiply-accumulates (10⁹) of one forward: convolutions and matrix products.

    Counted by ``torch.utils.flop_counter`` on the meta device, so no arithmetic runs.
    """
    import torch
    from torch.utils.flop_counter import FlopCounterMode

    with torch.device("meta"):
        head = build(config, m).requires_grad_(False)
        p = size // 14
        tokens = [torch.empty(1, 1, 5 + p * p, 2048)] * 24
        with FlopCounterMode(display=False) as counter, torch.no_grad():
            head(tokens, image_size=(size, size), patch_start_idx=5)
    return counter.get_total_flops() / 2e9


def _rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def worker(config: str, size: int, m: int, repeats: int, threads: int) -> dict[str, Any]:
    import torch

    torch.set_num_threads(threads)
    torch.manual_seed(0)
    gmac = count_gmac(config, size, m)
    head = build(config, m).eval()
    p = size // 14
    one = torch.randn(1, 1, 5 + p * p, 2048)
    tokens = [one] * 24  # VGGT's layout; only 5 of the 24 are read
    images = torch.zeros(1, 1, 3, size, size)
    params = sum(x.numel() for x in head.parameters())
    before = _rss_bytes()
    times = []
    autocast = torch.autocast("cpu", dtype=torch.bfloat16, enabled=config.endswith("+bf16"))
    with torch.no_grad(), autocast:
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
        "gmac": gmac,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=518)
    ap.add_argument("--m", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument(
        "--configs",
        default="single,single-vggt,path-m1,path-fold,path-chunk2,skip-fold,skip-chunk2,"
        "lateral-chunk2,none-fold,single+bf16,path-chunk2+bf16",
    )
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
    print(
        "| configuration | params | GMAC | GMAC × single | median | min | × single "
        "| extra peak memory |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    refs = {r["config"]: r for r in rows if r["config"].startswith("single")}
    for r in rows:
        # bf16 rows are compared with the bf16 single head when it was measured
        same = refs.get("single+bf16") if r["config"].endswith("+bf16") else ref
        ratio = f"{r['median_s'] / same['median_s']:.2f}×" if same else "–"
        mac_ratio = f"{r['gmac'] / ref['gmac']:.2f}×" if ref else "–"
        print(
            f"| {describe(r['config'])} | {r['params'] / 1e6:.2f} M | {r['gmac']:.1f} | "
            f"{mac_ratio} | {r['median_s']:.2f} s | {r['min_s']:.2f} s | {ratio} | "
            f"{r['extra_peak_mib']:.0f} MiB |"
        )
    print()
    print(
        "GMAC: multiply-accumulates of convolutions and matrix products per forward (meta-device "
        "count). Their ratio is the floor of the time ratio wherever the convolutions are "
        "compute-bound, whatever the implementation."
    )


if __name__ == "__main__":
    main()
