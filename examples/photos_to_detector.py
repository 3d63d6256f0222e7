"""
From photos to a trained detector: annotate, export, train, detect, evaluate
============================================================================

The whole ArchSym pipeline at toy scale, on a CPU, in one script:

1. **Annotate** a photo collection with dense depth (:func:`symplane.annotate.annotate_scene`):
   the real Berlin Cathedral photos of ``../shared/data`` when they are present (structure
   from motion with pycolmap, then the plane-sweep stereo depth of the annotation pipeline),
   otherwise rendered photos of a synthetic building whose renderer gives the depth.
2. **Export** the annotated scene as a training dataset (``symplane export-dataset``:
   :mod:`symplane.dataset`): one sample per photo with its camera-frame points, the planes in
   its camera and their visibility.
3. **Train** a tiny detector on all photos but one (:class:`~symplane.torch.PlaneDataset`
   with the paper's augmentation): a :class:`~symplane.torch.TinyVGGT` backbone (stage A:
   point maps), frozen, then a :class:`~symplane.torch.SymmetryHead` on the self-consistent
   targets of Eq. 2 (stage B), saved with :func:`~symplane.torch.save_detector`.
4. **Detect** the planes of the held-out photo (:func:`~symplane.torch.load_detector`, what
   ``symplane detect`` runs).
5. **Evaluate** them against the annotation's planes in that photo's camera with the paper's
   metrics (:mod:`symplane.metrics`), after moving them into the frame of the predicted point
   map (:func:`symplane.sdf_targets`' similarity).

A detector trained on a handful of photos for a minute is not a good detector: the point of
the example is the pipeline, every stage of which runs here on real data as it would at
scale. ``python examples/photos_to_detector.py --quick --out DIR`` (what CI runs) leaves
``DIR/detector.pt``, ``DIR/dataset/`` and ``DIR/planes.json``; then ``symplane detect
DIR/heldout.png --checkpoint DIR/detector.pt --out DIR/found.json`` runs the detector again.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch

from symplane import sdf_targets
from symplane.annotate import annotate_scene, load_scene_images, write_depth_maps
from symplane.annotate.export import write_annotation_json
from symplane.augment import fit_size, normalize_scale
from symplane.cli import main as symplane_cli
from symplane.metrics import evaluate
from symplane.synthetic import make_scene, render_views, save_scene, write_png
from symplane.torch import (
    FrozenBackboneDetector,
    PlaneDataset,
    SymmetryCriterion,
    SymmetryHead,
    SymmetryMatcher,
    TinyVGGT,
    collate_samples,
    load_detector,
    load_vggt_point_head,
    save_detector,
)


def shared_data() -> Path | None:
    """``../shared/data`` beside the repository (or ``$SYMPLANE_TEST_DATA``), if present."""
    env = os.environ.get("SYMPLANE_TEST_DATA")
    try:
        here = Path(__file__).resolve().parents[1]
    except NameError:  # run by a tool without __file__
        here = Path.cwd()
    path = Path(env) if env else here.parent / "shared" / "data"
    return path if (path / "berlin").is_dir() else None


def synthetic_photos(folder: Path, size: tuple[int, int], n_views: int) -> Path:
    """Render a symmetric building as a saved scene (photos, cameras, exact depth)."""
    world = make_scene("facade", seed=3)
    views = render_views(world, n_views, size=size, seed=2)
    return save_scene(folder, world, views)


# --------------------------------------------------------------------------- training
def to_batch(samples: list) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, list]:
    """Images ``[B, 1, 3, H, W]``, points, valid masks and planes of normalised samples."""
    batch = collate_samples(samples)
    return batch.images[:, None], batch.points, batch.valid, batch.plane_list()


def train(dataset: PlaneDataset, steps: tuple[int, int], size: int, log: list) -> tuple:
    """Stage A (the backbone's point maps), then stage B (the head on the frozen backbone)."""
    torch.manual_seed(0)
    cfg = {"embed_dim": 32, "depth": 2, "num_heads": 4, "features": 16}
    backbone = TinyVGGT(**cfg)
    loader = torch.utils.data.DataLoader(
        dataset,
        batch_size=min(4, len(dataset)),
        shuffle=True,
        collate_fn=list,
        generator=torch.Generator().manual_seed(0),
    )

    def forever():
        epoch = 0
        while True:
            dataset.set_epoch(epoch)
            epoch += 1
            yield from loader

    opt = torch.optim.AdamW(backbone.parameters(), lr=2e-3)
    stream = forever()
    for _ in range(steps[0]):
        images, points, valid, _ = to_batch(next(stream))
        out = backbone(images)
        err = (out["world_points"][:, 0] - points).norm(dim=-1)
        conf = out["world_points_conf"][:, 0]
        loss = (conf * err - 0.2 * conf.log())[valid].mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        log.append(("A", float(err.detach()[valid].mean())))
    backbone.eval()
    head_cfg = {
        **backbone.head_config(),
        "num_queries": 4,
        "embed_dim": 32,
        "decoder_layers": 1,
        "num_heads": 4,
        "ffn_dim": 64,
        "film_mlp_hidden": 32,
        "cls_hidden": 16,
        "down_ratio": 2,
    }
    head = SymmetryHead(**head_cfg)
    load_vggt_point_head(head, backbone.point_head.state_dict())  # warm start, as for VGGT
    model = FrozenBackboneDetector(backbone.aggregator, head, point_head=backbone.point_head)
    crit = SymmetryCriterion(SymmetryMatcher(num_points=512, seed=0))
    opt = torch.optim.AdamW(head.parameters(), lr=1e-3)
    model.train()
    for _ in range(steps[1]):
        images, points, valid, planes = to_batch(next(stream))
        out = model(images)
        targets = []
        for b in range(len(planes)):  # Eq. 2: GT planes moved onto the predicted points
            t = sdf_targets(
                out["points"][b].double(), points[b].double(), planes[b], valid=valid[b]
            )
            targets.append({"sdf": t.sdf[:, ::2, ::2].float(), "valid": valid[b, ::2, ::2]})
        losses = crit(out, targets)
        opt.zero_grad()
        losses["loss"].backward()
        opt.step()
        log.append(("B", float(losses["l1_sdf"])))
    return backbone, cfg, head, head_cfg


# --------------------------------------------------------------------------- the pipeline
def run(out: Path, quick: bool) -> dict:
    """Annotate, export, train, detect and evaluate; the training log and what was found."""
    t0 = time.time()
    size = 56 if quick else 112
    data = shared_data()
    print("photos:", "Berlin Cathedral (../shared/data)" if data else "rendered synthetic building")
    if data is not None:
        photos = out / "photos"
        photos.mkdir(parents=True, exist_ok=True)
        for p in sorted((data / "berlin").glob("*.jpg")):
            (photos / p.name).write_bytes(p.read_bytes())  # a copy: never beside the originals
        scene = load_scene_images(photos, max_image_size=1024)
    else:
        photos = synthetic_photos(
            out / "photos", (120, 160) if quick else (180, 240), 8 if quick else 10
        )
        scene = load_scene_images(photos)

    # 1. annotate (the synthetic photos carry the renderer's dense depth)
    annotation = annotate_scene(scene, executor="serial", n_neighbors=3)
    print(f"annotated {len(annotation.annotations)} planes ({time.time() - t0:.0f} s)")
    # the dense depth maps beside planes.json, as `symplane annotate` writes them: the
    # photos' export reads them (stereo depth; the synthetic photos' rendered depth)
    labelled, folder = scene, None
    if annotation.depth is not None:
        write_depth_maps(out / "depth", annotation.depth)
        labelled, folder = annotation.depth.apply(scene), "depth"
    write_annotation_json(out / "planes.json", annotation, labelled, depth_folder=folder)

    # 2. export the training dataset, as `symplane export-dataset` does
    code = symplane_cli(
        [
            "export-dataset",
            str(photos),
            "--annotation",
            str(out / "planes.json"),
            "--out",
            str(out / "dataset"),
            "--scene",
            "scene",
            "--overwrite",
            "--quiet",
        ]
    )
    assert code == 0, "export-dataset failed"

    # 3. train on every photo but the last
    every = PlaneDataset(out / "dataset", size=(size, size))
    held = len(every) - 1
    train_set = PlaneDataset(
        out / "dataset", size=(size, size), augment=True, transform=lambda s: normalize_scale(s)[0]
    )
    train_set.indices = [i for i in train_set.indices if i != held]
    log: list = []
    steps = (200, 300) if quick else (600, 900)
    backbone, bcfg, head, hcfg = train(train_set, steps, size, log)
    save_detector(
        out / "detector.pt",
        backbone,
        head,
        backbone_config=bcfg,
        head_config=hcfg,
        image_size=(size, size),
        metadata={"made_by": "photos_to_detector.py"},
    )
    print(f"trained on {len(train_set)} photos, {sum(steps)} steps ({time.time() - t0:.0f} s)")

    # 4. detect in the held-out photo
    record = every.record(held)
    photo = every.index.load(record.index).image  # the exported photo, at the dataset's size
    write_png(out / "heldout.png", photo)
    detector = load_detector(out / "detector.pt")
    (found,) = detector.detect([photo])

    # 5. evaluate against the annotation's planes in that camera, in the predicted frame
    truth, _ = normalize_scale(fit_size(every.index.load(record.index), (size, size)))
    pred_pts = torch.from_numpy(found.points)
    gt = sdf_targets(
        pred_pts,
        torch.from_numpy(truth.points),
        truth.planes.as_torch(),
        valid=torch.from_numpy(truth.valid),
    )
    moved = gt.similarity.apply(torch.from_numpy(truth.points[truth.valid]))
    rec = evaluate(
        found.planes,
        gt.planes.as_numpy(),
        visible=truth.visible,
        points=moved.numpy(),
        scene="scene",
        image=record.name,
    )
    result = {
        "planes": len(found.scores),
        "confidence": np.round(found.scores, 2).tolist(),
        "geodesic_deg": float(rec.geodesic.value),
        "f_score": np.round(rec.fscore, 3).tolist(),
        "seconds": time.time() - t0,
    }
    print(f"held-out photo {record.name}: {result}")
    return {"log": log, "found": found, "result": result}


def figure(res: dict, path: Path | None) -> None:
    """The held-out photo, its predicted depth with the planes' traces, the training curves."""
    found, log = res["found"], res["log"]
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4))
    axes[0].imshow(found.image)
    axes[0].set_title("held-out photo (network input)")
    z = found.points[..., 2]
    axes[1].imshow(z, cmap="viridis")
    axes[1].set_title(f"predicted depth, {len(found.scores)} planes")
    for plane, colour in zip(found.planes, ("r", "c", "m", "y"), strict=False):
        sdf = found.points @ np.asarray(plane.normal) + float(plane.offset)
        axes[1].contour(sdf, levels=[0.0], colors=colour)
    for stage, name in (("A", "stage A: point error"), ("B", "stage B: |ŝ − g|")):
        axes[2].plot([v for s, v in log if s == stage], label=name)
    axes[2].set_xlabel("step")
    axes[2].legend(fontsize=8)
    for ax in axes[:2]:
        ax.axis("off")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=100)


def main(argv: list[str] | None = None) -> None:
    """The command line: ``--quick`` and ``--out``."""
    ap = argparse.ArgumentParser(
        description="From photos to a trained detector: annotate, export, train, detect, evaluate."
    )
    ap.add_argument("--quick", action="store_true", help="CI mode: small images, short training")
    ap.add_argument("--out", type=Path, help="output folder (default: a temporary one)")
    args = ap.parse_args(argv)
    out = args.out or Path(tempfile.mkdtemp(prefix="photos_to_detector_"))
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)  # tiny models: more threads only wait on each other
    res = run(out, args.quick)
    figure(res, out / "summary.png")
    print(f"wrote {out / 'detector.pt'}, {out / 'dataset'}, {out / 'summary.png'}")


if __name__ == "__main__":
    # The docs gallery (docs/conf.py sets SYMPLANE_GALLERY) runs the quick setting.
    main(["--quick"] if os.environ.get("SYMPLANE_GALLERY") else None)
