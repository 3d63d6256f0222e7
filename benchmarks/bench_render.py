"""Benchmark the synthetic-scene renderer: one view at 256×256 and 512×512, embreex vs numpy.

Run: ``python benchmarks/bench_render.py`` (about half a minute on a 2-core machine).

For each scene kind and image size, the median time of ``render_view`` (ray casting, exact
float64 depth, texture and shading, visibility) and of the ray casting alone, with the embreex
backend (through trimesh) and with the pure-numpy backend (no acceleration library). "Rays/s"
is pixels (one ray per pixel) divided by the full render time.
"""

from __future__ import annotations

import argparse

from _timing import machine, median_time

from symplane.synthetic import SCENE_KINDS, has_embree, make_scene, render_view, sample_cameras
from symplane.synthetic._raycast import cast as cast_rays


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--kinds", nargs="*", default=["tower", "octagon"], choices=SCENE_KINDS)
    args = parser.parse_args()
    backends = ["embree", "numpy"] if has_embree() else ["numpy"]
    print(machine())
    print()
    print("| scene | size | faces | backend | render | cast only | rays/s |")
    print("|---|---|---:|---|---:|---:|---:|")
    for kind in args.kinds:
        scene = make_scene(kind, seed=0)
        for size in (256, 512):
            cam = sample_cameras(scene, 1, size=size, seed=0)[0]
            for backend in backends:
                reps = args.repeats if size == 256 else max(3, args.repeats // 2)
                full = median_time(lambda: render_view(scene, cam, backend=backend), reps)  # noqa: B023
                cast = median_time(
                    lambda: cast_rays(scene, cam.K, cam.cam_from_world, size, size, backend),  # noqa: B023
                    reps,
                )
                rays = size * size / full
                print(
                    f"| {kind} | {size}×{size} | {len(scene.mesh.faces)} | {backend} "
                    f"| {full * 1e3:.0f} ms | {cast * 1e3:.0f} ms | {rays / 1e6:.2f} M |"
                )


if __name__ == "__main__":
    main()
