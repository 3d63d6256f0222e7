"""The fits and the clustering on an idle and on a busy machine, each against its floor.

Run: ``python benchmarks/bench_contended.py`` (about two minutes on a 2-core machine).

Each case is timed twice, idle and then *contended* (two CPU-bound numpy processes, matrix
products on BLAS's default thread count, run beside it), and its baseline is measured in the
same state, so each ratio compares like with like:

- ``fit_reflection``, 10⁶ float64 correspondences, against one BLAS pass ``x.T @ x`` over one
  of its (10⁶, 3) arrays;
- ``fit_plane_to_sdf``, 8 instances × 518² points, against one batched pass ``P.mT @ P``;
- ``cluster_planes``, the dense 20,000-candidate scene of ``bench_scene.py``, against
  scikit-learn's DBSCAN on a sign-folded embedding (the naive, inexact baseline there).

The goals: the fits within 2× their floor idle and 3× contended; the clustering's idle time
within 1.5× of its last release's (0.044 s on the reference machine).
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import nullcontext
from typing import Any

import numpy as np
from _timing import contention, load_average, machine, median_time
from bench_scene import DENSE_KW, dense_candidates, naive_dbscan

from symplane import Plane, fit_plane_to_sdf, fit_reflection
from symplane.cluster import cluster_planes

Case = tuple[str, Callable[[], Any], Callable[[], Any], str, int]


def cases() -> list[Case]:
    rng = np.random.default_rng(0)
    plane = Plane([0.3, -0.5, 0.81], 0.7)
    dst = rng.normal(size=(1_000_000, 3)) * [2.0, 1.0, 0.5] + [1.0, 2.0, 3.0]
    src = plane.reflect(dst) + 0.01 * rng.normal(size=dst.shape)
    pts = rng.normal(size=(8, 518 * 518, 3)) * [2.0, 1.0, 3.0] + [0.0, 0.0, 5.0]
    truth = Plane(rng.normal(size=(8, 3)), rng.normal(size=8))
    sdf = truth.signed_distance(pts) + 0.01 * rng.normal(size=pts.shape[:-1])
    planes = dense_candidates(3, 6_000, 2_000)
    return [
        ("fit_reflection, 10⁶ pairs", lambda: fit_reflection(src, dst), lambda: dst.T @ dst,
         "x.T @ x", 9),
        ("fit_plane_to_sdf, 8 × 518²", lambda: fit_plane_to_sdf(pts, sdf),
         lambda: pts.swapaxes(-1, -2) @ pts, "P.mT @ P", 7),
        ("cluster_planes, 20k dense", lambda: cluster_planes(planes, **DENSE_KW),  # type: ignore[arg-type]
         lambda: naive_dbscan(planes, DENSE_KW), "sklearn DBSCAN", 5),
    ]  # fmt: skip


def measure(contended: bool) -> dict[str, tuple[float, float]]:
    out = {}
    with contention() if contended else nullcontext():
        for name, ours, floor, _, repeats in cases():
            out[name] = (median_time(ours, repeats), median_time(floor, repeats))
    return out


def main() -> None:
    print(f"machine: {machine()}; load average {load_average()} before the run\n")
    idle = measure(contended=False)
    busy = measure(contended=True)
    print("| case | baseline | idle: ours | idle: ratio | contended: ours | contended: ratio |")
    print("|---|---|---:|---:|---:|---:|")
    for name, _, _, base, _ in cases():
        (oi, fi), (ob, fb) = idle[name], busy[name]
        print(
            f"| {name} | {base} | {oi * 1e3:.1f} ms | {oi / fi:.2f}× | {ob * 1e3:.1f} ms "
            f"| {ob / fb:.2f}× |"
        )
    print("\nratio: median time of the case / median time of its baseline, in the same state")


if __name__ == "__main__":
    main()
