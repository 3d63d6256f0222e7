"""
Training SymmetryHead against the Direct baseline
=================================================

Train SymmetryHead and the Direct baseline on synthetic scenes; print the paper's Table 1.

The pipeline is ArchSym's, at toy scale, on a CPU:

1. Render synthetic buildings (:mod:`symplane.synthetic`) with exact symmetry planes; scenes are
   split by seed into training and held-out scenes (no held-out scene is seen in training).
2. Backbone: :class:`~symplane.torch.TinyVGGT`, a small model with VGGT's output layout (24 →
   ``depth`` token layers, 5 special tokens, a DPT point head). VGGT's weights cannot be
   downloaded here, so the backbone is **trained first** (stage A) to predict camera-frame point
   maps in VGGT's normalisation (mean distance of valid points to the camera = 1), with VGGT's
   confidence-aware point loss, and then **frozen**.
3. Targets: the GT planes of each image are moved into the frame of the backbone's *own* point
   prediction and evaluated on it (:func:`symplane.sdf_targets`), as in the paper.
4. Stage B: :class:`~symplane.torch.SymmetryHead` (signed-distance maps, confidence, logits;
   :class:`~symplane.torch.SymmetryCriterion`) and :class:`~symplane.torch.DirectPlaneHead`
   (a normal and a point per query; :class:`~symplane.torch.DirectCriterion`) are trained on the
   same frozen tokens, for the same number of steps and batches.
5. Held-out images: planes from :func:`~symplane.torch.extract_planes` (exact SDF plane fit on
   the predicted point map) and :func:`~symplane.torch.extract_direct_planes`, scored against the
   GT planes in the same frame with :func:`symplane.metrics.evaluate` (ArchSym's definitions:
   exactness over all GT planes, completeness over visible ones; dense error over the image's
   predicted points), aggregated with :func:`symplane.metrics.summarize`.

Run ``python examples/train_detector.py --quick`` (CI, < 3 minutes on 2 cores) or without
``--quick`` for the full run (16–20 minutes on a shared 2-core CPU), which also writes
``curves.png`` and ``detector.pt`` (used by ``examples/detect_and_complete.py``).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from symplane import Plane, sdf_targets
from symplane.metrics import evaluate, summarize, table1_markdown
from symplane.synthetic import SCENE_KINDS, make_scene, render_views
from symplane.torch import (
    DirectCriterion,
    DirectPlaneHead,
    FrozenBackboneDetector,
    SymmetryCriterion,
    SymmetryHead,
    SymmetryMatcher,
    TinyVGGT,
    extract_direct_planes,
    extract_planes,
    load_vggt_point_head,
)


@dataclass
class Config:
    """Sizes of a run."""

    size: int
    train_scenes: int  # per kind
    test_scenes: int  # per kind
    views: int
    backbone_steps: int
    head_steps: int
    batch: int
    embed_dim: int
    depth: int
    features: int
    down_ratio: int


QUICK = Config(84, 3, 1, 4, 150, 150, 8, 48, 4, 16, 2)
FULL = Config(112, 12, 3, 6, 1200, 2400, 8, 64, 4, 16, 2)


@dataclass
class Sample:
    """One rendered image with its normalised ground truth."""

    image: torch.Tensor  # [3, H, W] in [0, 1]
    points: torch.Tensor  # GT camera-frame points [H, W, 3], normalised
    valid: torch.Tensor  # [H, W]
    planes: Plane[Any]  # all scene planes in the camera frame (normalised units), numpy
    visible: np.ndarray
    scene: str
    name: str


def render(kinds: list[str], seeds: range, cfg: Config, view_seed: int) -> list[Sample]:
    """Render ``cfg.views`` views of each scene; points and offsets in VGGT's normalisation."""
    out = []
    for kind in kinds:
        for seed in seeds:
            scene = make_scene(kind, seed=seed)
            views = render_views(scene, cfg.views, size=cfg.size, seed=view_seed + seed)
            for v in views:
                pts = v.points_cam()
                valid = v.valid
                scale = float(np.linalg.norm(pts[valid], axis=1).mean())  # VGGT's normalisation
                planes = v.planes_cam
                planes = Plane(planes.normal, planes.offset / scale)
                out.append(
                    Sample(
                        torch.from_numpy(v.rgb).permute(2, 0, 1).float() / 255.0,
                        torch.from_numpy(pts / scale).float(),
                        torch.from_numpy(valid),
                        planes,
                        np.asarray(v.visible, bool),
                        f"{kind}-{seed}",
                        f"{kind}-{seed}-{v.name}",
                    )
                )
    return out


def point_loss(points: torch.Tensor, conf: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor):
    """VGGT's confidence-aware point loss: c·‖p̂ − p‖ − 0.2·log c over valid pixels."""
    err = (points - gt).norm(dim=-1)
    return (conf * err - 0.2 * conf.log())[valid].mean(), err[valid].mean()


def train_backbone(model: TinyVGGT, data: list[Sample], cfg: Config, log: dict[str, list]):
    """Stage A: fit the tiny backbone's point map (it is frozen afterwards)."""
    opt = torch.optim.AdamW(model.parameters(), lr=1e-3, weight_decay=0.05)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, 1e-3, total_steps=cfg.backbone_steps)
    gen = np.random.default_rng(0)
    model.train()
    for step in range(cfg.backbone_steps):
        idx = gen.choice(len(data), cfg.batch, replace=False)
        images = torch.stack([data[i].image for i in idx])[:, None]
        out = model(images)
        loss, l2 = point_loss(
            out["world_points"][:, 0],
            out["world_points_conf"][:, 0],
            torch.stack([data[i].points for i in idx]),
            torch.stack([data[i].valid for i in idx]),
        )
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        log["backbone_step"].append(step)
        log["backbone_point_error"].append(float(l2.detach()))


@dataclass
class Cached:
    """Frozen-backbone outputs and SDF targets of one image."""

    tokens: list[torch.Tensor]  # [1, 1, P, C] per layer
    pred_points: torch.Tensor  # [H, W, 3], full resolution
    valid_full: torch.Tensor  # [H, W]
    sdf: torch.Tensor  # [N_visible, h, w] targets on the predicted points, at the head's output
    planes_pred: Plane[Any]  # visible GT planes in the predicted frame (torch)
    all_planes_pred: Plane[Any]  # all GT planes in the predicted frame
    points_lo: torch.Tensor  # [h, w, 3] predicted points at the head's output resolution
    valid: torch.Tensor  # [h, w]


def cache(detector: FrozenBackboneDetector, data: list[Sample], dr: int) -> list[Cached]:
    """Run the frozen backbone once per image; build the self-consistent SDF targets.

    The similarity is fitted at full resolution; targets are subsampled by ``dr`` to the head's
    output resolution (``down_ratio``).
    """
    out = []
    for s in data:
        tokens, _, points, _ = detector.backbone_outputs(s.image[None, None])
        pred = points[0, 0].double()
        all_planes = Plane(torch.tensor(s.planes.normal), torch.tensor(s.planes.offset))
        tgt = sdf_targets(pred, s.points.double(), all_planes, valid=s.valid)
        vis = torch.from_numpy(s.visible)
        moved = tgt.planes
        out.append(
            Cached(
                tokens,
                pred.float(),
                s.valid,
                tgt.sdf[vis][:, ::dr, ::dr].float().contiguous(),
                Plane(moved.normal[vis], moved.offset[vis]),
                moved,
                pred[::dr, ::dr].float().contiguous(),
                s.valid[::dr, ::dr].contiguous(),
            )
        )
    return out


def batches(n: int, size: int, steps: int, seed: int):
    """Random mini-batches of indices (without replacement within a batch)."""
    gen = np.random.default_rng(seed)
    for _ in range(steps):
        yield gen.choice(n, size, replace=False)


def stack_tokens(items: list[Cached]) -> list[torch.Tensor]:
    """Concatenate cached token lists along the batch axis."""
    return [torch.cat([c.tokens[k] for c in items]) for k in range(len(items[0].tokens))]


def train_heads(
    sym: SymmetryHead, direct: DirectPlaneHead, data: list[Cached], cfg: Config, log: dict
) -> None:
    """Stage B: train both heads on the same frozen tokens and batches."""
    # DETR's down-weighting of unmatched ("no object") queries, for both heads
    crit = SymmetryCriterion(
        SymmetryMatcher(num_points=1024, seed=0), loss_points=None, neg_weight=0.1
    )
    dcrit = DirectCriterion(neg_weight=0.1)
    lr = 1e-3
    opts = [torch.optim.AdamW(m.parameters(), lr=lr, weight_decay=0.05) for m in (sym, direct)]
    scheds = [torch.optim.lr_scheduler.OneCycleLR(o, lr, total_steps=cfg.head_steps) for o in opts]
    hw = (cfg.size, cfg.size)
    sym.train()
    direct.train()
    for step, idx in enumerate(batches(len(data), cfg.batch, cfg.head_steps, 1)):
        items = [data[i] for i in idx]
        tokens = stack_tokens(items)
        out = sym(tokens, image_size=hw)
        losses = crit(out, [{"sdf": c.sdf, "valid": c.valid} for c in items])
        dout = direct(tokens, image_size=hw)
        dlosses = dcrit(dout, [c.planes_pred.to(dtype=torch.float32) for c in items])
        for opt, sched, loss in zip(opts, scheds, (losses["loss"], dlosses["loss"]), strict=True):
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
        log["head_step"].append(step)
        for key in ("loss", "l1_sdf", "loss_cls"):
            log[f"sym_{key}"].append(float(losses[key].detach()))
        for key in ("loss", "loss_normal", "loss_point", "loss_cls"):
            log[f"direct_{key}"].append(float(dlosses[key].detach()))
        if step % max(cfg.head_steps // 10, 1) == 0:
            print(
                f"  step {step:5d}  SymmetryHead loss {log['sym_loss'][-1]:+.4f} "
                f"(L1 {log['sym_l1_sdf'][-1]:.4f})  Direct loss {log['direct_loss'][-1]:.4f}",
                flush=True,
            )


@torch.no_grad()
def evaluate_heads(
    sym: SymmetryHead, direct: DirectPlaneHead, data: list[Cached], samples: list[Sample], cfg
):
    """Extract planes on held-out images and score them (ArchSym definitions)."""
    sym.eval()
    direct.eval()
    hw = (cfg.size, cfg.size)
    recs: dict[str, list] = {"SymmetryHead": [], "Direct": []}
    counts = {"SymmetryHead": 0, "Direct": 0}
    for c, s in zip(data, samples, strict=True):
        tokens = c.tokens
        out = sym(tokens, image_size=hw)
        planes = extract_planes(out, c.points_lo[None], valid=c.valid[None])[0]
        dplanes = extract_direct_planes(direct(tokens, image_size=hw))[0]
        pts = c.pred_points[c.valid_full].double().numpy()
        gt = c.all_planes_pred.as_numpy()
        for name, pred in (("SymmetryHead", planes), ("Direct", dplanes)):
            pred_np = pred.as_numpy()
            counts[name] += pred_np.shape[0]
            recs[name].append(
                evaluate(
                    pred_np,
                    gt,
                    visible=s.visible,
                    points=pts,
                    scene=s.scene,
                    image=s.name,
                    thresholds_deg=(1.0, 5.0, 15.0),
                )
            )
    return {k: summarize(v) for k, v in recs.items()}, counts


def plot_curves(log: dict, path: Path) -> None:
    """Training curves of both stages (moving averages)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def smooth(x: list[float], k: int = 25) -> np.ndarray:
        a = np.asarray(x, float)
        if len(a) < k:
            return a
        return np.convolve(a, np.ones(k) / k, mode="valid")

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    axes[0].plot(smooth(log["backbone_point_error"]))
    axes[0].set(title="Stage A: backbone point error", xlabel="step", ylabel="mean ‖p̂ − p‖")
    axes[1].plot(smooth(log["sym_l1_sdf"]), label="SymmetryHead L1 |ŝ − s|")
    axes[1].plot(smooth(log["sym_loss"]), label="SymmetryHead loss (conf-aware)")
    axes[1].set(title="Stage B: SymmetryHead", xlabel="step")
    axes[1].legend()
    axes[2].plot(smooth(log["direct_loss_normal"]), label="Direct normal L1")
    axes[2].plot(smooth(log["direct_loss_point"]), label="Direct point-to-plane")
    axes[2].plot(smooth(log["sym_loss_cls"]), label="SymmetryHead BCE", ls="--")
    axes[2].plot(smooth(log["direct_loss_cls"]), label="Direct BCE", ls="--")
    axes[2].set(title="Stage B: Direct and classification", xlabel="step")
    axes[2].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    """Render, train the backbone, train both heads, evaluate, print Table 1."""
    ap = argparse.ArgumentParser(description="Train SymmetryHead and Direct on synthetic scenes.")
    ap.add_argument("--quick", action="store_true", help="CI mode, < 3 minutes")
    ap.add_argument("--out", type=Path, default=Path("train_detector_out"))
    ap.add_argument(
        "--threads", type=int, default=1, help="torch threads (1: robust on a shared CPU)"
    )
    ap.add_argument(
        "--film-target",
        choices=("lateral", "skip", "path"),
        default="skip",
        help="what FiLM modulates in each fusion block (SymmetryHead's film_target)",
    )
    args = ap.parse_args()
    cfg = QUICK if args.quick else FULL
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    kinds = list(SCENE_KINDS)
    train = render(kinds, range(cfg.train_scenes), cfg, view_seed=0)
    test = render(kinds, range(1000, 1000 + cfg.test_scenes), cfg, view_seed=500)
    print(
        f"{'quick' if args.quick else 'full'} run: {len(train)} training images from "
        f"{cfg.train_scenes * len(kinds)} scenes, {len(test)} held-out images from "
        f"{cfg.test_scenes * len(kinds)} other scenes, {cfg.size}×{cfg.size} "
        f"({time.time() - t0:.0f} s)",
        flush=True,
    )
    log: dict[str, list] = {k: [] for k in ("backbone_step", "backbone_point_error", "head_step")}
    for k in ("loss", "l1_sdf", "loss_cls"):
        log[f"sym_{k}"] = []
    for k in ("loss", "loss_normal", "loss_point", "loss_cls"):
        log[f"direct_{k}"] = []

    backbone = TinyVGGT(
        embed_dim=cfg.embed_dim, depth=cfg.depth, num_heads=4, features=cfg.features
    )
    train_backbone(backbone, train, cfg, log)
    err = np.mean(log["backbone_point_error"][-20:])
    print(
        f"stage A (backbone, trained then frozen): point error {err:.3f} ({time.time() - t0:.0f} s)"
    )

    head_kw: dict[str, Any] = {
        "num_queries": 8,
        "embed_dim": 64,
        "decoder_layers": 2,
        "num_heads": 4,
        "ffn_dim": 128,
    }
    sym = SymmetryHead(
        **backbone.head_config(),
        **head_kw,
        film_mlp_hidden=64,
        cls_hidden=32,
        down_ratio=cfg.down_ratio,
        film_target=args.film_target,
    )
    # Warm start of the shared DPT parts from the (trained, frozen) point head, by name, as
    # load_vggt_point_head does for VGGT's point head.
    report = load_vggt_point_head(sym, backbone.point_head.state_dict())
    print(
        f"warm start: {len(report.used)} tensors from the point head, {len(report.ignored)} ignored"
    )
    direct = DirectPlaneHead(dim_in=2 * cfg.embed_dim, **head_kw, mlp_hidden=64)
    detector = FrozenBackboneDetector(backbone.aggregator, sym, point_head=backbone.point_head)
    train_c = cache(detector, train, cfg.down_ratio)
    test_c = cache(detector, test, cfg.down_ratio)
    train_heads(sym, direct, train_c, cfg, log)
    print(f"stage B done ({time.time() - t0:.0f} s)")
    summaries, counts = evaluate_heads(sym, direct, test_c, test, cfg)
    table = table1_markdown(summaries)
    print()
    print(f"Held-out synthetic scenes ({len(test)} images, {cfg.test_scenes * len(kinds)} scenes):")
    print(table)
    print(
        f"planes predicted per image: SymmetryHead {counts['SymmetryHead'] / len(test):.2f}, "
        f"Direct {counts['Direct'] / len(test):.2f}; GT per image "
        f"{np.mean([s.visible.sum() for s in test]):.2f} visible, "
        f"{np.mean([len(s.visible) for s in test]):.2f} total"
    )
    elapsed = time.time() - t0
    print(f"total {elapsed:.0f} s")
    (args.out / "table1.md").write_text(table + "\n")
    torch.save(
        {
            "config": cfg.__dict__,
            "head_kw": {**head_kw, "film_target": args.film_target},
            "backbone": backbone.state_dict(),
            "symmetry_head": sym.state_dict(),
        },
        args.out / "detector.pt",
    )
    (args.out / "log.json").write_text(json.dumps({"config": cfg.__dict__, "elapsed_s": elapsed}))
    if not args.quick:
        plot_curves(log, args.out / "curves.png")
        print(f"wrote {args.out / 'curves.png'}")
    if not math.isfinite(summaries["SymmetryHead"].overall.geodesic.value):
        print("note: SymmetryHead predicted no plane on any held-out image")


if __name__ == "__main__":
    main()
