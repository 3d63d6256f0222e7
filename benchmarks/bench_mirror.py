"""Benchmark find_mirror_planes: time on 100,000 points, against a brute-force grid search.

Run: ``python benchmarks/bench_mirror.py`` (about a minute on a 2-core machine).

- ``find_mirror_planes`` on 100,000 points sampled on a generated octagonal tower (8 planes)
  and a box (3 planes), against the brute-force baseline measured in the same run on the same
  data: ``--grid`` normals (default 2,000, about 3° apart) on a hemisphere lattice, each plane
  through the centroid scored by the same KD-tree scorer on as many points as the final scoring
  of ``find_mirror_planes`` (15,000), after the same preparation (normals, KD-tree). Its best
  plane is only as good as the grid: the table gives its angle to the nearest true plane.
- The accuracy table on the meshes of ``../shared/data/meshes`` (skipped when absent) under a
  random similarity: clean, and with 1 % noise and 30 % of the surface cropped away.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
import trimesh
from _timing import HEADER, machine, median_time, row
from scipy.spatial.transform import Rotation

from symplane import Plane
from symplane._mirror_ops import Settings, brute_force_planes, normalise, prepare_cloud
from symplane.mirror import find_mirror_planes, sample_surface

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "meshes"
TRUTH = {"teapot.stl": Plane([0.0, 1.0, 0.0], 0.0), "suzanne.ply": Plane([1.0, 0.0, 0.0], 0.0)}


def _tower() -> trimesh.Trimesh:
    k = np.arange(8) * np.pi / 4
    ring = np.c_[np.cos(k), np.sin(k)]
    verts = np.r_[np.c_[ring, np.zeros(8)], np.c_[ring, np.full(8, 2.0)], [[0.0, 0.0, 3.0]]]
    return trimesh.convex.convex_hull(verts)


def _brute(points: np.ndarray, count: int) -> np.ndarray:
    """The baseline's best normal (the default settings of find_mirror_planes)."""
    st = Settings(0.01, 20.0, False, 30_000, 3_000, 300, 15_000, 30, 2.0, 0.01)
    x, _, _ = normalise(points, "brute")
    perm = np.random.default_rng(0).permutation(len(x))
    cloud, _ = prepare_cloud(x, None, perm, st)
    # the same scorer on as many points as the final scoring of find_mirror_planes
    best, _ = brute_force_planes(cloud, count, st, 15_000)
    return best


def _angle_deg(normal: np.ndarray, truth: np.ndarray) -> float:
    """Angle between a normal and the nearest of the true normals (rows), in degrees."""
    return float(np.degrees(np.arccos(np.clip(np.abs(truth @ normal).max(), -1.0, 1.0))))


def bench_speed(n: int, repeats: int, grid: int) -> None:
    print(f"\n### find_mirror_planes, N = {n:,} points (median of {repeats} runs)\n")
    print(HEADER)
    phi = np.arange(8) * np.pi / 8
    shapes = (
        ("octagonal tower", _tower(), np.c_[np.cos(phi), np.sin(phi), np.zeros(8)]),
        ("box", trimesh.creation.box((1, 1.6, 2.3)), np.eye(3)),
    )
    for name, mesh, truth in shapes:
        pts, _ = sample_surface(mesh, n, rng=0)
        ours = median_time(lambda pts=pts: find_mirror_planes(pts, rng=0), repeats)
        res = find_mirror_planes(pts, rng=0)
        worst = max(_angle_deg(np.asarray(p), truth) for p in res.planes.normal)
        start = time.perf_counter()  # one run: it takes seconds
        off = _angle_deg(_brute(pts, grid), truth)
        base = time.perf_counter() - start
        note = f"{len(res.planes)} planes, worst {worst:.4f}° off"
        print(row(f"find_mirror_planes, {name}", ours, 1.0, note))
        label = f"brute force: {grid:,} normals x 15,000 points, {name}"
        print(row(label, base, base / ours, f"slower; 1 plane, {off:.2f}° off"))


def bench_accuracy() -> None:
    if not DATA.is_dir():
        print(f"\n(accuracy table skipped: {DATA} is absent)")
        return
    print("\n### accuracy on the meshes (random similarity; 20,000 / 30,000 points)\n")
    print("| mesh | case | planes | best score | angle (°) | offset (% diag) |")
    print("|---|---|---:|---:|---:|---:|")
    for name in ("teapot.stl", "suzanne.ply", "bunny.ply"):
        mesh = trimesh.load(DATA / name)
        for case in ("clean", "1 % noise, 30 % cropped"):
            rng = np.random.default_rng(3)
            pts, _ = sample_surface(mesh, 20_000 if case == "clean" else 30_000, rng=3)
            diag = float(np.linalg.norm(pts.max(0) - pts.min(0)))
            if case != "clean":
                v = np.array([0.0, 0.0, -1.0]) if name == "teapot.stl" else rng.normal(size=3)
                h = pts @ (v / np.linalg.norm(v))
                pts = pts[h < np.quantile(h, 0.7)]
                pts = pts + 0.01 * diag * rng.normal(size=pts.shape)
            rot = Rotation.random(random_state=1).as_matrix()
            t, s = np.array([3.0, -1.0, 2.0]), 2.5
            res = find_mirror_planes(s * pts @ rot.T + t, rng=0)
            best = f"{float(res.score[0]):.3f}" if len(res.planes) else "-"
            ang = off = "-"
            if name in TRUTH and len(res.planes):
                truth = TRUTH[name].transform(rot, t, s)
                ang = f"{float(res.planes[0].angle_to(truth)):.4f}"
                off = f"{100 * abs(float(res.planes[0].offset_difference(truth))) / (s * diag):.4f}"
            print(f"| {name} | {case} | {len(res.planes)} | {best} | {ang} | {off} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--points", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--grid", type=int, default=2000, help="normals of the baseline's grid")
    args = parser.parse_args()
    print(machine())
    print("load average (1, 5, 15 min): " + ", ".join(f"{x:.2f}" for x in os.getloadavg()))
    bench_speed(args.points, args.repeats, args.grid)
    bench_accuracy()


if __name__ == "__main__":
    main()
