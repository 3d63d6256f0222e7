"""Benchmarks for the scene-level code: clustering, batched evaluation, dense error.

Run: ``python benchmarks/bench_scene.py``. Prints median wall times over repeats and ratios.

Clustering cases: the sparse scene (20,000 candidates of 40 planes, 0.5° and 0.005 noise, 20 %
outliers), the dense scene (3 clusters of 6,000 candidates, 0.5° and 0.02 noise, plus 2,000
outliers) and 200,000 candidates with 90 % in two clusters (run in a child process, which reports
its peak memory). Each beside a naive baseline: scikit-learn's DBSCAN on a sign-folded Euclidean
embedding, which is *not* the exact neighbourhood (it misses neighbours across the fold and uses
a ball instead of the angle-and-offset cylinder).
"""

from __future__ import annotations

import json
import math
import resource
import statistics
import subprocess
import sys
import time
import tracemalloc
from collections.abc import Callable

import numpy as np
from _timing import machine
from sklearn.cluster import DBSCAN
from sklearn.metrics import adjusted_rand_score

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


def dense_candidates(
    n_clusters: int, per: int, n_out: int, seed: int = 0, spread_deg: float = 0.5
) -> Plane:
    """Tight clusters (``spread_deg``, offset noise 0.02, random signs) plus uniform outliers."""
    rng = np.random.default_rng(seed)
    true_n = rng.normal(size=(n_clusters, 3))
    true_n /= np.linalg.norm(true_n, axis=1, keepdims=True)
    k = np.repeat(np.arange(n_clusters), per)
    normals = np.vstack([true_n[k] + math.radians(spread_deg) * rng.normal(size=(len(k), 3)),
                         rng.normal(size=(n_out, 3))])  # fmt: skip
    offsets = np.concatenate([rng.uniform(-3, 3, n_clusters)[k] + 0.02 * rng.normal(size=len(k)),
                              rng.uniform(-3, 3, n_out)])  # fmt: skip
    signs = rng.choice([-1.0, 1.0], len(offsets))
    return Plane(normals * signs[:, None], offsets * signs)


#: The dense scenes' settings (offset radius 0.05 * 3 = 0.15).
DENSE_KW = {"angle_eps_deg": 2.0, "offset_eps": 0.05, "min_samples": 10, "scale": 3.0}


def naive_dbscan(planes: Plane, kw: dict[str, float]) -> np.ndarray:
    """scikit-learn DBSCAN on ``(s n, s d c / tau)``, ``s`` folding ``n`` into one hemisphere.

    ``c = 2 sin(eps/2)`` is the chord of the angular radius and ``tau = offset_eps * scale``:
    close to the exact neighbourhood but not equal to it (a Euclidean ball, and no neighbours
    across the fold), and it holds every neighbourhood in memory at once.
    """
    n, d = np.asarray(planes.normal), np.asarray(planes.offset)
    fold = np.where(n @ np.array([0.53, 0.62, 0.58]) >= 0, 1.0, -1.0)
    c = 2 * math.sin(math.radians(kw["angle_eps_deg"]) / 2)
    lam = c / (kw["offset_eps"] * kw["scale"])
    x = np.column_stack([n * fold[:, None], lam * d * fold])
    return DBSCAN(eps=c, min_samples=int(kw["min_samples"])).fit(x).labels_


def compare_with_naive(name: str, planes: Plane, kw: dict[str, float], repeats: int) -> float:
    """Print the median times of ``cluster_planes`` and of the naive baseline, and their ratio."""
    t_ours = median_time(lambda: cluster_planes(planes, **kw), repeats)  # type: ignore[arg-type]
    res = cluster_planes(planes, **kw)  # type: ignore[arg-type]
    t_naive = median_time(lambda: naive_dbscan(planes, kw), max(1, repeats // 2))
    naive = naive_dbscan(planes, kw)
    ari = adjusted_rand_score(res.labels, naive)
    print(f"{name} ({len(res)} clusters, {len(res.noise)} noise):")
    print(f"  cluster_planes (exact)           median {t_ours * 1e3:9.1f} ms")
    noise = int((naive < 0).sum())
    print(f"  naive sklearn DBSCAN (not exact) median {t_naive * 1e3:9.1f} ms   "
          f"ratio naive/ours {t_naive / t_ours:6.1f}x   "
          f"(ARI vs exact {ari:.4f}, noise {noise} vs {len(res.noise)})")  # fmt: skip
    return t_ours


def peak_rss_kib() -> int:
    """Peak resident memory of the current process in KiB.

    Linux's ``VmHWM`` is reset by ``exec``; ``ru_maxrss`` is not (a child started from a big
    parent reports the parent's peak), so it is only the fallback.
    """
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)


def big_child() -> None:
    """The 200,000-candidate case, run in a child process: times and peak memory as JSON."""
    planes = dense_candidates(2, 90_000, 20_000)
    base_rss = peak_rss_kib()
    t = median_time(lambda: cluster_planes(planes, **DENSE_KW), 3)  # type: ignore[arg-type]
    rss = peak_rss_kib()
    tracemalloc.start()
    res = cluster_planes(planes, **DENSE_KW)  # type: ignore[arg-type]
    traced = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    sizes = [c.support for c in res]
    print(json.dumps({"t": t, "rss_kb": rss, "base_rss_kb": base_rss, "traced": traced,
                      "sizes": sizes, "noise": len(res.noise)}))  # fmt: skip


def big_case() -> None:
    out = subprocess.run([sys.executable, __file__, "--big-child"], check=True,
                         capture_output=True, text=True).stdout  # fmt: skip
    r = json.loads(out.strip().splitlines()[-1])
    pairs = sum(s * s for s in r["sizes"])  # about every pair of a 0.5° cluster is within 2°
    print(
        f"cluster_planes, 200,000 candidates, 90 % in two clusters ({len(r['sizes'])} clusters "
        f"of {', '.join(f'{s:,.0f}' for s in r['sizes'])}; {r['noise']:,} noise), child process:"
    )
    print(f"  cluster_planes (exact)           median {r['t'] * 1e3:9.1f} ms   (target < 15 s)")
    print(
        f"  peak RSS {r['rss_kb'] / 1024:7.1f} MiB (input and imports alone "
        f"{r['base_rss_kb'] / 1024:.1f} MiB; target < 2 GB); numpy peak in one call "
        f"(tracemalloc) {r['traced'] / 2**20:.1f} MiB"
    )
    print(f"  naive sklearn DBSCAN (not exact) not run: it would hold ~{pairs:.1e} neighbour "
          f"indices at once (~{pairs * 8 / 2**30:,.0f} GiB)")  # fmt: skip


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
    print(machine())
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
    compare_with_naive("the same sparse scene, 20,000 candidates", big, KW, 5)
    t_dense = compare_with_naive(
        "dense scene, 20,000 candidates (3 x 6,000 + 2,000 outliers)",
        dense_candidates(3, 6_000, 2_000),
        DENSE_KW,
        5,
    )
    print(f"  target < 1 s: {'met' if t_dense < 1.0 else 'MISSED'}")
    big_case()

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
    if "--big-child" in sys.argv:
        big_child()
    else:
        main()
