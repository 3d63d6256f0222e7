"""Seconds per image pair by stage of the annotation pipeline, on Berlin and on synthetic scenes.

Run: ``python benchmarks/bench_annotate.py [--data ../shared/data] [--kinds facade,...]``.

Stages: features (SIFT on each image and each flipped image, amortised per pair), matching
(ratio test + epipolar RANSAC), lifting (depth map or nearest triangulated keypoint), fitting
(RANSAC reflection fit), clustering (share of the total). Berlin also reports the SfM time.
Everything runs serially in one process so that stage times add up. For each synthetic kind the
script also prints the recovery numbers of the test suite (12 views, 240x320): angle and offset
error of every GT plane and the strongest spurious support relative to the weakest true plane.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from symplane.annotate import SceneAnnotation, SiftMatcher, annotate_scene, scene_from_views

STAGES = ("features", "matching", "lifting", "fitting")


def report(name: str, ann: SceneAnnotation, extra: str = "") -> None:
    n = max(1, len(ann.candidates))
    t = ann.timings
    per = {k: t.get(k, 0.0) / n for k in STAGES}
    total = t["total"]
    print(
        f"{name:10s} pairs {n:4d}  "
        + "  ".join(f"{k} {1e3 * v:7.2f} ms" for k, v in per.items())
        + f"  total/pair {1e3 * total / n:7.2f} ms  total {total:6.2f} s"
        + f"  clustering {100 * t['clustering'] / total:5.2f} %  similarity {t['similarity']:.2f} s"
        + (f"  {extra}" if extra else "")
    )


def synthetic(kind: str, n_views: int, size: tuple[int, int]) -> None:
    from symplane.synthetic import make_scene, render_views

    scene = make_scene(kind, seed=0)
    views = render_views(scene, n_views, size=size, seed=0)
    ann = annotate_scene(scene_from_views(views), executor="serial")
    errs = []
    true_idx = set()
    for g in range(scene.planes.shape[0]):
        gp = scene.planes[g]
        best: tuple[float, float, int] | None = None
        for k, a in enumerate(ann.annotations):
            dot = float(np.asarray(a.plane.normal) @ np.asarray(gp.normal))
            ang = math.degrees(math.acos(min(1.0, abs(dot))))
            off = abs(math.copysign(1.0, dot) * float(a.plane.offset) - float(gp.offset))
            if ang <= 1.0 and off <= 0.01 * scene.scale and (best is None or ang < best[0]):
                best = (ang, off / scene.scale, k)
        if best is not None:
            errs.append(f"{best[0]:.3f}°/{100 * best[1]:.3f}%")
            true_idx.add(best[2])
        else:
            errs.append("missed")
    weakest = min((ann.annotations[k].support for k in true_idx), default=float("nan"))
    spur = max((a.support for k, a in enumerate(ann.annotations) if k not in true_idx), default=0.0)
    report(
        kind,
        ann,
        f"recovered {len(true_idx)}/{scene.planes.shape[0]} [{', '.join(errs)}] "
        f"spurious/weakest {spur / weakest:.2f}",
    )


def berlin(data: Path) -> None:
    from symplane.annotate.colmap import run_sfm

    t0 = time.perf_counter()
    scene = run_sfm(data / "berlin", max_image_size=1024)
    sfm = time.perf_counter() - t0
    ann = annotate_scene(
        scene, matcher=SiftMatcher(max_size=1024, n_features=8000), executor="serial"
    )
    top = ann.annotations[0] if ann.annotations else None
    desc = (
        f"SfM {sfm:.1f} s; top plane {top.n_pairs} pairs, spread {top.angle_spread_deg:.2f}°"
        if top is not None
        else f"SfM {sfm:.1f} s; no plane"
    )
    report("berlin", ann, desc)


def main(argv: Any = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--data", default=str(Path(__file__).resolve().parents[1].parent / "shared" / "data")
    )
    ap.add_argument("--kinds", default="facade,hall,tower,octagon")
    ap.add_argument("--views", type=int, default=12)
    args = ap.parse_args(argv)
    data = Path(args.data)
    if (data / "berlin").is_dir():
        berlin(data)
    else:
        print(f"berlin: {data / 'berlin'} is absent, skipped")
    for kind in args.kinds.split(","):
        synthetic(kind, args.views, (240, 320))


if __name__ == "__main__":
    main()
