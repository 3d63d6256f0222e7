"""Benchmark the closed-form fits against a BLAS floor and a generic optimiser.

Run: ``python benchmarks/bench_core.py`` (about a minute on a 2-core machine).

Every ratio is measured in the same run against a baseline on the same data:

- ``fit_reflection`` on 10⁶ float64 correspondences, against one BLAS pass ``x.T @ x`` over a
  10⁶×3 array (the floor: any exact method reads the data at least once) and against
  ``scipy.optimize.minimize`` (BFGS over a normal and an offset) on the same objective.
- ``fit_plane_to_sdf`` on 8 instances × 518×518 points, against one batched pass ``P.mT @ P``
  and against SLSQP with the constraint |n| = 1.

``--contended`` runs everything, floors included, while two CPU-bound numpy processes run
beside it (a busy machine, as under a test suite, a Dask or process-pool neighbour):
``benchmarks/bench_contended.py`` prints the idle and contended ratios side by side.
"""

from __future__ import annotations

import argparse
from contextlib import nullcontext

import numpy as np
from _timing import HEADER, contention, load_average, machine, median_time, row
from scipy.optimize import minimize

from symplane import Plane, fit_plane_to_sdf, fit_reflection, reflection_objective, sdf_objective


def bench_fit_reflection(n: int, repeats: int) -> None:
    rng = np.random.default_rng(0)
    plane = Plane([0.3, -0.5, 0.81], 0.7)
    dst = rng.normal(size=(n, 3)) * [2.0, 1.0, 0.5] + [1.0, 2.0, 3.0]
    src = plane.reflect(dst) + 0.01 * rng.normal(size=dst.shape)
    w = rng.uniform(0.0, 1.0, n)

    floor = median_time(lambda: dst.T @ dst, 3 * repeats)
    ours = median_time(lambda: fit_reflection(src, dst), repeats)
    ours_w = median_time(lambda: fit_reflection(src, dst, weights=w), repeats)
    src32, dst32 = src.astype(np.float32), dst.astype(np.float32)
    ours32 = median_time(lambda: fit_reflection(src32, dst32), repeats)

    u = src - dst
    mid = 0.5 * (src + dst)

    def objective(x: np.ndarray) -> float:
        nrm = x[:3] / np.linalg.norm(x[:3])
        # |s - R(t)|² = |u|² - (n·u)² + 4 (n·m + d)², vectorised over all pairs
        nu = u @ nrm
        dm = mid @ nrm + x[3]
        return float((u * u).sum() - (nu * nu).sum() + 4.0 * (dm * dm).sum())

    x0 = np.array([1.0, 0.0, 0.0, 0.0])
    result: dict[str, object] = {}

    def run_scipy() -> None:
        result["res"] = minimize(objective, x0, method="BFGS", options={"gtol": 1e-10})

    generic = median_time(run_scipy, 1, warmup=0)
    res = result["res"]
    fit = fit_reflection(src, dst)
    x_ours = np.r_[fit.plane.normal, fit.plane.offset]
    x_scipy = np.asarray(res.x)  # type: ignore[attr-defined]
    # Both minimisers evaluated by the same two evaluators (the split form used by BFGS and the
    # direct |s - R(t)|² sum), so that the comparison does not depend on evaluation rounding.
    ours_obj = objective(x_ours)
    scipy_obj = objective(x_scipy)
    direct_ours = float(reflection_objective(src, dst, fit.plane))
    unit = x_scipy[:3] / np.linalg.norm(x_scipy[:3])
    direct_scipy = float(
        reflection_objective(src, dst, Plane.from_unit(unit, x_scipy[3], validate=False))
    )

    print(f"\n### fit_reflection, N = {n:,} correspondences (float64)\n")
    print(HEADER)
    print(row("floor: x.T @ x on (N, 3) float64", floor, 1.0))
    print(row("fit_reflection", ours, ours / floor, "ratio to the floor"))
    print(row("fit_reflection, weighted", ours_w, ours_w / floor, "ratio to the floor"))
    print(row("fit_reflection, float32 input", ours32, ours32 / floor, "ratio to the floor"))
    print(
        row(
            "scipy.optimize.minimize (BFGS)",
            generic,
            generic / ours,
            f"slower than fit_reflection; {res.nfev} evaluations",  # type: ignore[attr-defined]
        )
    )
    print(
        f"\nobjective, split form: fit_reflection {ours_obj:.15g}, BFGS {scipy_obj:.15g}, "
        f"(BFGS - ours) / ours = {(scipy_obj - ours_obj) / ours_obj:.3g}"
    )
    print(
        f"objective, direct sum: fit_reflection {direct_ours:.15g}, BFGS {direct_scipy:.15g}, "
        f"(BFGS - ours) / ours = {(direct_scipy - direct_ours) / direct_ours:.3g}"
    )


def bench_fit_plane_to_sdf(m: int, side: int, repeats: int) -> None:
    rng = np.random.default_rng(1)
    n = side * side
    pts = rng.normal(size=(m, n, 3)) * [2.0, 1.0, 3.0] + [0.0, 0.0, 5.0]
    truth = Plane(rng.normal(size=(m, 3)), rng.normal(size=m))
    sdf = truth.signed_distance(pts) + 0.01 * rng.normal(size=(m, n))

    floor = median_time(lambda: pts.swapaxes(-1, -2) @ pts, 2 * repeats)
    ours = median_time(lambda: fit_plane_to_sdf(pts, sdf), repeats)
    conf = rng.uniform(1.0, 2.0, size=(m, n))
    ours_w = median_time(lambda: fit_plane_to_sdf(pts, sdf, weights=conf), repeats)
    shared = pts[0]
    ours_shared = median_time(lambda: fit_plane_to_sdf(shared, sdf), repeats)
    pts32, sdf32 = pts.astype(np.float32), sdf.astype(np.float32)
    ours32 = median_time(lambda: fit_plane_to_sdf(pts32, sdf32), repeats)

    results: list[object] = []

    def run_slsqp() -> None:
        results.clear()
        for k in range(m):
            p, s = pts[k], sdf[k]

            def f(x: np.ndarray, p: np.ndarray = p, s: np.ndarray = s) -> float:
                r = p @ x[:3] + x[3] - s
                return float(r @ r)

            cons = {"type": "eq", "fun": lambda x: float(x[:3] @ x[:3] - 1.0)}
            results.append(
                minimize(
                    f,
                    np.array([0.0, 0.0, 1.0, 0.0]),
                    method="SLSQP",
                    constraints=[cons],
                    options={"ftol": 1e-14, "maxiter": 500},
                )
            )

    generic = median_time(run_slsqp, 1, warmup=0)
    fit = fit_plane_to_sdf(pts, sdf)
    ours_obj = sdf_objective(pts, sdf, fit)
    slsqp_obj = np.array([r.fun for r in results])  # type: ignore[attr-defined]

    print(f"\n### fit_plane_to_sdf, {m} instances × {side}×{side} points (float64)\n")
    print(HEADER)
    print(row("floor: P.mT @ P on (M, N, 3) float64", floor, 1.0))
    print(row("fit_plane_to_sdf", ours, ours / floor, "ratio to the floor"))
    print(row("fit_plane_to_sdf, weighted", ours_w, ours_w / floor, "ratio to the floor"))
    print(
        row(
            "fit_plane_to_sdf, one point set, M sdf maps",
            ours_shared,
            ours_shared / floor,
            "ratio to the floor",
        )
    )
    print(row("fit_plane_to_sdf, float32 input", ours32, ours32 / floor, "ratio to the floor"))
    print(row("SLSQP, |n| = 1 constraint", generic, generic / ours, "slower than fit_plane_to_sdf"))
    rel = (slsqp_obj - ours_obj) / ours_obj
    print(
        f"\nobjective (SLSQP - ours) / ours per instance: min {rel.min():.3g}, max {rel.max():.3g}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller sizes, fewer repeats")
    parser.add_argument(
        "--contended",
        action="store_true",
        help="run beside two CPU-bound numpy processes (floors measured under the same load)",
    )
    args = parser.parse_args()
    print(f"machine: {machine()}; load average {load_average()} before the run")
    with contention() if args.contended else nullcontext():
        if args.contended:
            print("contended: two CPU-bound numpy processes run beside every measurement")
        if args.quick:
            bench_fit_reflection(100_000, 3)
            bench_fit_plane_to_sdf(2, 128, 3)
        else:
            bench_fit_reflection(1_000_000, 9)
            bench_fit_plane_to_sdf(8, 518, 7)


if __name__ == "__main__":
    main()
