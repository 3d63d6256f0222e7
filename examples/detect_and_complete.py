"""
Single-image detection and symmetry completion
==============================================

One image → symmetry planes → the point cloud completed by reflection (ArchSym's application).

A single view sees only part of a building. Reflecting the visible points across the detected
symmetry planes (and across the compositions of those reflections, i.e. the symmetry group
they generate, capped at 16 elements) fills in unseen parts. Only the building's pixels are
completed (the renderer's building mask stands in for a segmentation; ground and clutter are
not symmetric about the building's planes). The result is written as a PLY
point cloud, as GLB when trimesh is installed, and as a figure.

Where the planes come from (the script prints which one it used):

- ``--checkpoint train_detector_out/detector.pt`` (written by ``examples/train_detector.py``):
  the trained tiny backbone predicts the point map and the trained :class:`SymmetryHead`
  predicts signed-distance maps; planes come from :func:`symplane.torch.extract_planes`.
  This is the real pipeline.
- Without a checkpoint (the default, so that the example runs in a few seconds with nothing
  trained): the renderer's **exact** planes and the exact depth map stand in for a detector,
  showing the completion step alone. The docs gallery runs it this way (its outputs then go
  to a temporary folder).

Run ``python examples/detect_and_complete.py [--checkpoint PATH] [--kind octagon]``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from symplane import Plane, reflection_matrix
from symplane.synthetic import make_scene, render_views


def group_transforms(planes: Plane[Any], max_elements: int = 16) -> list[np.ndarray]:
    """Identity, the reflections and their products (breadth first, deduplicated, capped)."""
    gens = [reflection_matrix(planes[i]) for i in range(planes.shape[0])]
    elems = [np.eye(4)]
    frontier = [np.eye(4)]
    while frontier and len(elems) < max_elements:
        nxt = []
        for a in frontier:
            for g in gens:
                c = g @ a
                if all(np.abs(c - e).max() > 1e-3 for e in elems):
                    elems.append(c)
                    nxt.append(c)
                    if len(elems) >= max_elements:
                        return elems
        frontier = nxt
    return elems


def write_ply(path: Path, points: np.ndarray, colors: np.ndarray) -> None:
    """A binary little-endian PLY with float32 xyz and uint8 rgb."""
    rec = np.zeros(
        len(points), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("r", "u1"), ("g", "u1"),
                            ("b", "u1")]
    )  # fmt: skip
    rec["x"], rec["y"], rec["z"] = points.T.astype(np.float32)
    rec["r"], rec["g"], rec["b"] = colors.T
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(points)}\n"
        "property float x\nproperty float y\nproperty float z\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
    )
    with open(path, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(rec.tobytes())


def detect_with_checkpoint(path: Path, view: Any) -> tuple[Plane[Any], np.ndarray, np.ndarray]:
    """Planes (camera frame, the model's normalised units) and the predicted point map."""
    from symplane.torch import load_detector

    detector = load_detector(path)  # symplane.torch.save_detector's checkpoint
    (found,) = detector.detect([view.rgb])  # resized to its input size (a no-op here)
    return found.planes, found.points, view.valid


def main() -> None:
    """Detect (or take exact) planes on one view, complete its points, write PLY/GLB/PNG."""
    # (not __doc__: the docs gallery runs the code without its docstring)
    ap = argparse.ArgumentParser(description="Single-image detection and symmetry completion.")
    ap.add_argument("--checkpoint", type=Path, help="detector.pt from train_detector.py")
    ap.add_argument("--kind", default="octagon", choices=["facade", "hall", "tower", "octagon"])
    ap.add_argument("--seed", type=int, default=2024, help="scene seed (not a training scene)")
    # The docs gallery (docs/conf.py sets SYMPLANE_GALLERY) keeps the source tree clean.
    gallery = bool(os.environ.get("SYMPLANE_GALLERY"))
    out = Path(tempfile.mkdtemp(prefix="detect_and_complete_")) if gallery else None
    ap.add_argument("--out", type=Path, default=out or Path("detect_and_complete_out"))
    args = ap.parse_args()
    t0 = time.time()
    args.out.mkdir(parents=True, exist_ok=True)
    size = 112
    if args.checkpoint is not None:
        from symplane.torch import load_detector

        size = load_detector(args.checkpoint).image_size[0]
    scene = make_scene(args.kind, seed=args.seed)
    view = render_views(scene, 1, size=size, seed=args.seed)[0]
    if args.checkpoint is not None:
        planes, point_map, valid = detect_with_checkpoint(args.checkpoint, view)
        source = f"trained SymmetryHead from {args.checkpoint}"
    else:
        visible = np.asarray(view.visible, bool)
        planes = Plane(view.planes_cam.normal[visible], view.planes_cam.offset[visible])
        point_map, valid = view.points_cam(), view.valid
        source = "exact planes of the renderer (fallback: no --checkpoint given)"
    print(f"planes from: {source}; {planes.shape[0]} plane(s)")
    keep = valid & view.building  # the symmetric building (the renderer's mask), not clutter
    pts = point_map[keep]
    cols = view.rgb[keep]
    transforms = group_transforms(planes)
    completed = np.concatenate([pts @ t[:3, :3].T + t[:3, 3] for t in transforms])
    colors = np.concatenate([cols] * len(transforms))
    copy_id = np.repeat(np.arange(len(transforms)), len(pts))
    print(
        f"{len(pts)} visible points → {len(completed)} after completion "
        f"({len(transforms)} group elements)"
    )
    write_ply(args.out / "completed.ply", completed, colors)
    written = ["completed.ply"]
    try:
        import trimesh

        cloud = trimesh.PointCloud(completed, colors=np.c_[colors, np.full(len(colors), 255)])
        trimesh.Scene(cloud).export(args.out / "completed.glb")
        written.append("completed.glb")
    except ImportError:
        pass

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(12, 4))
    ax0 = fig.add_subplot(1, 3, 1)
    ax0.imshow(view.rgb)
    ax0.set(title=f"input view ({args.kind})", xticks=[], yticks=[])
    rng = np.random.default_rng(0)
    for k, (data, ids, title) in enumerate(
        (
            (pts, np.zeros(len(pts), int), "visible building points"),
            (completed, copy_id, f"completed: {len(transforms)} copies"),
        )
    ):
        ax = fig.add_subplot(1, 3, 2 + k, projection="3d")
        sel = rng.choice(len(data), min(len(data), 6000), replace=False)
        # camera frame (x right, y down, z forward), drawn with y up
        ax.scatter(data[sel, 0], data[sel, 2], -data[sel, 1], s=0.3, c=ids[sel], cmap="tab20",
                   vmin=0, vmax=19)  # fmt: skip
        ax.set(title=title, xlabel="x", ylabel="z", zlabel="−y")
        ax.view_init(elev=35, azim=-60)
        ax.set_box_aspect((1, 1, 0.7))
    fig.suptitle(f"planes: {source}", fontsize=9)
    fig.tight_layout()
    fig.savefig(args.out / "completion.png", dpi=110)
    written.append("completion.png")
    print(f"wrote {', '.join(str(args.out / w) for w in written)} ({time.time() - t0:.1f} s)")


if __name__ == "__main__":
    main()
