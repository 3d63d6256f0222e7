"""symplane quick start: recover a building's mirror planes from generated views.

Run ``python examples/quickstart.py --out quickstart.png`` (needs ``symplane[synthetic,plot]``;
no downloads, well under a minute on a laptop CPU). It

1. makes a procedural building with known symmetry planes (a two-plane hall by default) and
   renders a few views of it: colour, depth and cameras;
2. lifts every view's depth map to world points;
3. recovers each plane from 3D *mirror correspondences*: every surface point is paired with the
   nearest observed point to its mirror image, and most such pairs are wrong (clutter, occlusion,
   the other plane's symmetry), so the robust fit :func:`symplane.fit_reflection_ransac` is used;
4. recovers each plane a second way, from noisy per-pixel *signed distances* such as a detector
   predicts, with the exact constrained fit :func:`symplane.fit_plane_to_sdf`;
5. prints the errors and writes a figure with the true and recovered planes drawn over the views.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from symplane import Plane, fit_plane_to_sdf, fit_reflection_ransac, sdf_map


def main() -> None:
    """Run the quick start (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("quickstart.png"), help="figure path")
    parser.add_argument("--kind", default="hall", choices=["facade", "hall", "tower", "octagon"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--views", type=int, default=4)
    parser.add_argument("--size", type=int, default=192, help="image side in pixels")
    args = parser.parse_args()

    from symplane.synthetic import make_scene, plane_polygons, render_views

    start = time.perf_counter()
    scene = make_scene(args.kind, seed=args.seed)
    views = render_views(scene, args.views, size=args.size, seed=args.seed)
    truth = scene.planes
    print(
        f"scene '{args.kind}' (seed {args.seed}): {truth.shape[0]} symmetry planes, "
        f"{len(views)} views of {args.size}×{args.size}, "
        f"rendered in {time.perf_counter() - start:.1f} s"
    )

    # -- 2. all observed surface points, in world coordinates
    points = np.concatenate([v.points_world()[v.valid] for v in views])
    tree = cKDTree(points)
    rng = np.random.default_rng(args.seed)
    sample = points[rng.choice(len(points), size=min(4000, len(points)), replace=False)]
    threshold = 0.01 * scene.scale

    rows = []
    fitted_corr, fitted_sdf = [], []
    for k in range(truth.shape[0]):
        plane = truth[k]
        # -- 3. mirror correspondences: the nearest observed point to each sample's mirror image
        _, idx = tree.query(plane.reflect(sample))
        partner = points[idx]
        # Scramble half of the pairs as a matcher's wrong matches would be.
        wrong = rng.uniform(size=len(sample)) < 0.5
        partner[wrong] = points[rng.integers(0, len(points), int(wrong.sum()))]
        robust = fit_reflection_ransac(partner, sample, threshold=threshold, rng=args.seed)
        fitted_corr.append(robust.plane)

        # -- 4. signed-distance maps of one view, with noise, fitted with the exact solver
        view = max(views, key=lambda v: int(v.building.sum()))
        pm = view.points_world()
        noisy = sdf_map(pm, plane) + rng.normal(scale=0.02 * scene.scale, size=view.depth.shape)
        mask = view.building
        via_sdf = fit_plane_to_sdf(pm[mask], noisy[mask])
        fitted_sdf.append(via_sdf)
        rows.append((k, robust.plane, via_sdf, plane, int(robust.inliers.sum()), len(sample)))

    print("\n| plane | method | angle error | offset error / scene scale | inliers |")
    print("|---|---|---:|---:|---:|")
    for k, corr, via_sdf, plane, n_in, n in rows:
        for name, fit, extra in (
            ("correspondences + RANSAC", corr, f"{n_in}/{n}"),
            ("signed distances", via_sdf, ""),
        ):
            ang = float(fit.angle_to(plane))
            off = float(fit.offset_difference(plane)) / scene.scale
            print(f"| {k} | {name} | {ang:.3f}° | {off:.2e} | {extra} |")

    _figure(args.out, scene, views, Plane.stack(fitted_corr), plane_polygons)
    print(f"\nwrote {args.out} in {time.perf_counter() - start:.1f} s total")


def _figure(out: Path, scene: Any, views: list[Any], fitted: Plane, plane_polygons: Any) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    n = len(views)
    fig, axes = plt.subplots(1, n, figsize=(3.2 * n, 3.6), constrained_layout=True)
    axes = np.atleast_1d(axes)
    # The recovered planes drawn with the same clipping as the truth: a scene copy with them.
    fitted_scene = _with_planes(scene, fitted)
    for ax, view in zip(axes, views, strict=True):
        ax.imshow(view.rgb)
        true_polys = plane_polygons(view, scene)
        fit_polys = plane_polygons(view, fitted_scene)
        for k, (tp, fp) in enumerate(zip(true_polys, fit_polys, strict=True)):
            colour = f"C{k}"
            if len(tp):
                ax.add_patch(Polygon(tp, closed=True, fill=False, ec=colour, lw=1.0, ls="--"))
            if len(fp):
                ax.add_patch(
                    Polygon(fp, closed=True, fill=True, fc=colour, ec=colour, alpha=0.25, lw=1.5)
                )
        ax.set_xlim(0, view.width)
        ax.set_ylim(view.height, 0)
        ax.set_title(f"{view.name}: visible {view.visible.astype(int).tolist()}", fontsize=8)
        ax.axis("off")
    fig.suptitle("symmetry planes: recovered (filled) and true (dashed)", fontsize=10)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)


def _with_planes(scene: Any, planes: Plane) -> Any:
    """A shallow copy of ``scene`` whose ``planes`` are replaced (for drawing only)."""
    import dataclasses

    return dataclasses.replace(scene, planes=planes)


if __name__ == "__main__":
    main()
