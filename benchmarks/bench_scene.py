"""Benchmarks for the scene-level code: clustering, batched evaluation, dense error.

Run: ``python benchmarks/bench_scene.py``. Prints median wall times over repeats and ratios.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable

import numpy as np
from sklearn.cluster import DBSCAN

from symplane import Plane
from symplane.cluster import cluster_planes
from symplane.metrics import dense_symmetry_error, evaluate_batch

ANGLE_EPS, OFFSET_EPS, MIN_SAMPLES = 2.0, 0.05, 5
KW = {
    "angle_eps_deg": ANGLE_EPS,
    "offset_eps": OFFSET_EPS,
    "min_samples": MIN_SAMPLES,
    "scale": 1.0,
}


def median_time(fn: Callable[[], object], repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def candidates(n: int, n_true: int = 40, outliers: float = 0.2, seed: int = 0) -> Plane:
    """``n`` noisy candidates (0.5°, 0.005) of ``n_true`` planes plus uniform outliers."""
    rng = np.random.default_rng(seed)
    true_n = rng.normal(size=(n_true, 3))
    true_n /= np.linalg.norm(true_n, axis=1, keepdims=True)
    true_d = rng.uniform(-1, 1, n_true)
    n_in = int(n * (1 - outliers))
    k = rng.integers(0, n_true, n_in)
    normals = np.vstack([true_n[k] + math.radians(0.5) * rng.normal(size=(n_in, 3)),
                         rng.normal(size=(n - n_in, 3))])  # fmt: skip
    offsets = np.concatenate([true_d[k] + 0.005 * rng.normal(size=n_in),
                              rng.uniform(-1, 1, n - n_in)])  # fmt: skip
    signs = rng.choice([-1.0, 1.0], n)
    return Plane(normals * signs[:, None], offsets * signs)


def callable_baseline(planes: Plane) -> np.ndarray:
    """scikit-learn DBSCAN with a Python callable sign-invariant metric (the slow baseline)."""

    def metric(u: np.ndarray, v: np.ndarray) -> float:
        dot = float(u[:3] @ v[:3])
        ang = math.degrees(math.atan2(float(np.linalg.norm(np.cross(u[:3], v[:3]))), abs(dot)))
        off = abs(u[3] - math.copysign(1.0, dot) * v[3])
        return max(ang / ANGLE_EPS, off / OFFSET_EPS)

    x = np.column_stack([planes.normal, planes.offset])
    return DBSCAN(eps=1.0, min_samples=MIN_SAMPLES, metric=metric).fit(x).labels_


def main() -> None:
    big = candidates(20_000)
    t_ours = median_time(
        lambda: cluster_planes(big, angle_eps_deg=ANGLE_EPS, offset_eps=OFFSET_EPS,
                               min_samples=MIN_SAMPLES, scale=1.0), 5)  # fmt: skip
    t_skl = median_time(lambda: cluster_planes(big, **KW, algorithm="sklearn"), 3)  # type: ignore[arg-type]
    res = cluster_planes(big, angle_eps_deg=ANGLE_EPS, offset_eps=OFFSET_EPS,
                         min_samples=MIN_SAMPLES, scale=1.0)  # fmt: skip
    print(f"cluster_planes, 20,000 candidates ({len(res)} clusters, {len(res.noise)} noise):")
    print(f"  algorithm='graph'   median {t_ours * 1e3:8.1f} ms")
    print(f"  algorithm='sklearn' median {t_skl * 1e3:8.1f} ms")

    sub_n = 1_000
    sub = candidates(sub_n, seed=1)
    t_sub = median_time(
        lambda: cluster_planes(sub, angle_eps_deg=ANGLE_EPS, offset_eps=OFFSET_EPS,
                               min_samples=MIN_SAMPLES, scale=1.0), 5)  # fmt: skip
    t0 = time.perf_counter()
    labels = callable_baseline(sub)
    t_call = time.perf_counter() - t0
    ours = cluster_planes(sub, angle_eps_deg=ANGLE_EPS, offset_eps=OFFSET_EPS,
                          min_samples=MIN_SAMPLES, scale=1.0)  # fmt: skip
    same_noise = set(np.nonzero(labels < 0)[0]) == set(ours.noise.tolist())
    # The callable metric's cost is dominated by Python metric calls, at least ~N log N of them
    # through the ball tree and up to N^2 in dense regions; extrapolate with N^2 (upper) and
    # N log N (lower) from the subsample.
    scale_sq = (20_000 / sub_n) ** 2
    scale_nlogn = (20_000 * math.log(20_000)) / (sub_n * math.log(sub_n))
    print(f"callable-metric DBSCAN on a {sub_n:,}-candidate subsample (one run):")
    print(f"  callable {t_call * 1e3:10.1f} ms   ours {t_sub * 1e3:6.2f} ms   "
          f"ratio {t_call / t_sub:8.0f}x   (same noise: {same_noise})")  # fmt: skip
    print(f"  extrapolated to 20,000: {t_call * scale_nlogn:8.1f} s (N log N) .. "
          f"{t_call * scale_sq:8.1f} s (N^2); ratio vs ours at 20,000: "
          f"{t_call * scale_nlogn / t_ours:8.0f}x .. "
          f"{t_call * scale_sq / t_ours:8.0f}x")  # fmt: skip

    rng = np.random.default_rng(0)
    b = 10_000
    pred, gt = rng.normal(size=(b, 8, 3)), rng.normal(size=(b, 4, 3))
    vis = rng.random((b, 4)) < 0.7
    for mode in ("archsym", "reflect3d"):
        t_eval = median_time(lambda m=mode: evaluate_batch(pred, gt, visible=vis, mode=m), 3)
        print(f"evaluate_batch, {b:,} images x 8 pred x 4 GT, mode={mode!r}: "
              f"median {t_eval * 1e3:7.1f} ms")  # fmt: skip

    pts = rng.normal(size=(100_000, 3))
    pp = Plane(rng.normal(size=(8, 3)), rng.normal(size=8))
    gp = Plane(rng.normal(size=(4, 3)), rng.normal(size=4))
    t_dense = median_time(lambda: dense_symmetry_error(pp, gp, pts, rho="max_distance"), 5)
    print(f"dense_symmetry_error, 100,000 points x 8 pred x 4 GT (one image): "
          f"median {t_dense * 1e3:7.1f} ms")  # fmt: skip


if __name__ == "__main__":
    main()
