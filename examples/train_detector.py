"""
Training SymmetryHead against the Direct baseline and the paper's ablations
===========================================================================

Train the paper's detector, its Direct baseline and its two ablations on synthetic scenes, over
several seeds, and print one table in the format of the paper's Table 1 / Table A2.

The pipeline is ArchSym's, at toy scale, on a CPU:

1. **Data.** Procedural buildings (:mod:`symplane.synthetic`) with exact symmetry planes, seen
   from *varied* viewpoints (``variety="wide"``: distance, height, pitch, off-centre and
   zoomed-in partial views; each building has its own placement and yaw). Training,
   validation and held-out test scenes are different buildings. Training images get the
   paper's augmentation (:func:`symplane.augment.augment`: random centre crop, horizontal
   flip with the planes mirrored, colour jitter) as extra copies.
2. **Backbone.** :class:`~symplane.torch.TinyVGGT` stands in for VGGT (so that the example runs
   on a CPU with nothing to download): trained first (stage A) to predict camera-frame point
   maps in VGGT's normalisation, then frozen. One backbone per seed, shared by every head of
   that seed.
3. **Targets.** Each image's GT planes are moved into the frame of the backbone's *own* point
   map and evaluated on it (:func:`symplane.sdf_targets`, the paper's Eq. 2), with the sign
   rule of the variant (``orientation="camera"``: the camera on each plane's positive side).
4. **Heads** (stage B, same frozen tokens, steps and batches for all):

   - ``symmetryhead``: :class:`~symplane.torch.SymmetryHead` as the paper defines it (FiLM on
     the running fused feature, Eqs. 4-5), camera-oriented targets;
   - ``sign-invariant``: the same head, targets with the annotation's sign and a
     sign-invariant matching cost and loss (``SymmetryMatcher(sign_invariant=True)``);
   - ``sign-as-given``: the annotation's sign with the plain loss (the earlier behaviour);
   - ``direct``: :class:`~symplane.torch.DirectPlaneHead` (a normal and a point per query);
   - ``wo-film``: the "w/o FiLM" ablation, ``film_target="none"`` (one DPT pass whose output
     layer gives all M maps; queries give only the logits);
   - ``w-gt-targets``: the "w/ GT targets" ablation, targets ``n·x + d`` on the ground-truth
     points instead of the predicted ones.

5. **Protocol** (the paper's, Sec. 5 and Suppl. B): planes from
   :func:`~symplane.torch.extract_planes` (Eq. 9: logit and confidence thresholds, unweighted
   fit on the predicted point map) or :func:`~symplane.torch.extract_direct_planes`. The GT
   points and planes are moved into the predicted frame by the similarity of step 3; geodesic
   distance and Alg. 2's F-score (``matching="hungarian"``) on the angles; E_dense on the
   moved **ground-truth** points with ρ the largest distance of a GT point to the GT plane.
   Per scene the median over its images, then the mean over scenes; per variant the mean ±
   standard deviation over seeds.

Run ``python examples/train_detector.py --quick`` (CI: one seed, all variants, a few minutes on
2 cores), ``--gallery`` (what the docs gallery runs: a tiny setting, SymmetryHead only, about a
minute, with the training curves as a figure; its numbers are far from the full study's) or
without either for the full study (3 seeds × 6 variants, heads in parallel
processes). ``--seeds 0 1`` and ``--variants symmetryhead direct`` select parts of it. The full
run writes ``results.md``, ``results.json``, ``curves.png`` and ``detector.pt`` (used by
``examples/detect_and_complete.py``) to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import shutil
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from threadpoolctl import threadpool_limits

from symplane import Plane, sdf_map, sdf_targets
from symplane.augment import DetectionSample, augment, normalize_scale
from symplane.metrics import evaluate, summarize
from symplane.synthetic import SCENE_KINDS, make_scene, render_views
from symplane.torch import (
    DEFAULT_CONF_THRESHOLD,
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

VARIANTS = (
    "symmetryhead",
    "sign-invariant",
    "sign-as-given",
    "direct",
    "wo-film",
    "w-gt-targets",
    "oracle-direct",
)
LABELS = {
    "symmetryhead": "SymmetryHead (default: path FiLM, camera sign)",
    "sign-invariant": "SymmetryHead, sign-invariant loss",
    "sign-as-given": "SymmetryHead, annotation's sign",
    "direct": "Direct",
    "wo-film": "w/o FiLM",
    "w-gt-targets": "w/ GT targets",
    "oracle-direct": "Direct, ground-truth frame",
}
#: The paper's numbers (ArchSym test set, 19 scenes, VGGT-1B): Table 1 and Table A2.
PAPER = {
    "Direct": (5.06, 0.16, 0.64, 0.81, 0.18),
    "ArchSym (full)": (3.71, 0.25, 0.70, 0.84, 0.13),
    "w/o FiLM": (6.72, 0.16, 0.51, 0.73, 0.20),
    "w/ GT targets": (6.99, 0.13, 0.48, 0.73, 0.19),
}
CONF_SWEEP = (1.0, 1.5, 2.0, 3.0, 5.0)


@dataclass
class Config:
    """Sizes of a run."""

    size: int
    train_scenes: int  # per kind
    val_scenes: int  # per kind
    test_scenes: int  # per kind
    views: int
    augment_copies: int
    backbone_steps: int
    head_steps: int
    batch: int
    embed_dim: int
    depth: int
    features: int
    down_ratio: int


QUICK = Config(84, 3, 1, 1, 4, 1, 150, 120, 8, 48, 4, 16, 2)
# The docs gallery's run: the smallest setting whose curves still fall visibly, within about a
# minute on 2 cores in one process (one scene per kind, a 56-pixel image, one variant).
GALLERY = Config(56, 1, 1, 1, 3, 1, 200, 200, 8, 32, 2, 16, 2)
FULL = Config(112, 12, 2, 4, 6, 1, 1200, 2400, 8, 64, 4, 16, 2)
HEAD_KW: dict[str, Any] = {
    "num_queries": 8,
    "embed_dim": 64,
    "decoder_layers": 2,
    "num_heads": 4,
    "ffn_dim": 128,
}


# --------------------------------------------------------------------------- data
def _record(v: Any, kind: str, seed: int) -> dict[str, Any]:
    pts = v.points_cam()
    sample = DetectionSample(
        image=v.rgb, points=pts, valid=v.valid, planes=v.planes_cam, visible=v.visible, K=v.K
    )
    sample, _ = normalize_scale(sample)  # VGGT's normalisation: mean distance of points = 1
    return _pack(sample, f"{kind}-{seed}", f"{kind}-{seed}-{v.name}")


def _pack(s: DetectionSample, scene: str, name: str) -> dict[str, Any]:
    return {
        "image": torch.from_numpy(np.ascontiguousarray(s.image)).permute(2, 0, 1).float() / 255.0,
        "points": torch.from_numpy(np.ascontiguousarray(s.points)).float(),
        "valid": torch.from_numpy(np.ascontiguousarray(s.valid)),
        "normal": np.asarray(s.planes.normal, float),
        "offset": np.asarray(s.planes.offset, float),
        "visible": np.asarray(s.visible, bool),
        "scene": scene,
        "name": name,
        "sample": s,
    }


def render(kinds: list[str], seeds: range, cfg: Config, view_seed: int) -> list[dict[str, Any]]:
    """Render ``cfg.views`` varied views of each scene; points and offsets normalised."""
    out = []
    for kind in kinds:
        for seed in seeds:
            scene = make_scene(kind, seed=seed)
            views = render_views(
                scene, cfg.views, size=cfg.size, seed=view_seed + seed, variety="wide"
            )
            out.extend(_record(v, kind, seed) for v in views)
    return out


def augmented(data: list[dict[str, Any]], cfg: Config, seed: int) -> list[dict[str, Any]]:
    """``cfg.augment_copies`` augmented copies of every training image (the paper's recipe)."""
    out = []
    for i, rec in enumerate(data):
        for c in range(cfg.augment_copies):
            rng = np.random.default_rng([seed, i, c])
            s, _ = normalize_scale(augment(rec["sample"], rng, size=cfg.size))
            out.append(_pack(s, rec["scene"], f"{rec['name']}-aug{c}"))
    return out


def sign_statistics(data: list[dict[str, Any]]) -> dict[str, float]:
    """How often the same plane's camera-frame orientation changes between views of a scene.

    For every scene plane, the annotation's (world) sign is kept and the camera's side of the
    plane is read in each view. Returns the fraction of view pairs of the same plane with the
    camera on opposite sides (what a head must get right with ``orientation="as_given"``), and
    the fraction of (view, plane) with the camera within 0.05 normalised units of the plane
    (where the camera rule itself is unstable).
    """
    by_scene: dict[str, list[np.ndarray]] = {}
    near = []
    for rec in data:
        side = np.sign(rec["offset"])  # camera at the origin: its signed distance is d
        by_scene.setdefault(rec["scene"], []).append(side)
        near.extend(np.abs(rec["offset"]) < 0.05)
    pairs = differ = 0
    for sides in by_scene.values():
        s = np.stack(sides)  # [views, planes]
        for i in range(len(s)):
            for j in range(i + 1, len(s)):
                pairs += s.shape[1]
                differ += int((s[i] != s[j]).sum())
    return {"pairs_opposite": differ / max(pairs, 1), "near_camera": float(np.mean(near))}


# --------------------------------------------------------------------------- stage A
def point_loss(points: torch.Tensor, conf: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor):
    """VGGT's confidence-aware point loss: c·‖p̂ − p‖ − 0.2·log c over valid pixels."""
    err = (points - gt).norm(dim=-1)
    return (conf * err - 0.2 * conf.log())[valid].mean(), err[valid].mean()


def train_backbone(model: TinyVGGT, data: list[dict[str, Any]], cfg: Config, seed: int) -> list:
    """Stage A: fit the tiny backbone's point map (it is frozen afterwards)."""
    opt = torch.optim.AdamW(model.parameters(), lr=1e-3, weight_decay=0.05)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, 1e-3, total_steps=cfg.backbone_steps)
    gen = np.random.default_rng([seed, 0])
    model.train()
    errors = []
    for _ in range(cfg.backbone_steps):
        idx = gen.choice(len(data), cfg.batch, replace=False)
        images = torch.stack([data[i]["image"] for i in idx])[:, None]
        out = model(images)
        loss, l2 = point_loss(
            out["world_points"][:, 0],
            out["world_points_conf"][:, 0],
            torch.stack([data[i]["points"] for i in idx]),
            torch.stack([data[i]["valid"] for i in idx]),
        )
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        errors.append(float(l2.detach()))
    return errors


def cache(detector: FrozenBackboneDetector, data: list[dict[str, Any]], dr: int) -> list[dict]:
    """Run the frozen backbone once per image; targets for every sign rule and the GT ablation.

    The similarity is fitted at full resolution; targets are subsampled by ``dr`` to the head's
    output resolution (``down_ratio``).
    """
    out = []
    for s in data:
        tokens, _, points, _ = detector.backbone_outputs(s["image"][None, None])
        pred = points[0, 0].double()
        gt_pts = s["points"].double()
        planes = Plane(torch.tensor(s["normal"]), torch.tensor(s["offset"]))
        cam = sdf_targets(pred, gt_pts, planes, valid=s["valid"])
        given = sdf_targets(pred, gt_pts, planes, valid=s["valid"], orientation="as_given")
        # w/ GT targets: n·x + d on the ground-truth points, planes oriented towards the camera
        gt_planes = planes.oriented_toward(torch.zeros(3, dtype=torch.float64))
        gt_sdf = sdf_map(gt_pts, gt_planes, valid=s["valid"])
        vis = torch.from_numpy(s["visible"])
        sim = cam.similarity
        gt_moved = sim.apply(gt_pts[s["valid"]])

        def lo(x: torch.Tensor, vis: torch.Tensor = vis) -> torch.Tensor:
            return x[vis][:, ::dr, ::dr].float().contiguous()

        out.append(
            {
                "tokens": tokens,
                "points_lo": pred[::dr, ::dr].float().contiguous(),
                "valid": s["valid"][::dr, ::dr].contiguous(),
                "sdf": {"camera": lo(cam.sdf), "as_given": lo(given.sdf), "gt": lo(gt_sdf)},
                "direct_planes": cam.planes[vis],  # indexing validates nothing: no device sync
                "eval_planes": cam.planes.as_numpy(),
                "eval_points": gt_moved.numpy(),
                # the oracle: ground-truth point map, planes and frame
                "gt_points_lo": gt_pts[::dr, ::dr].float().contiguous(),
                "gt_direct_planes": gt_planes[vis],
                "gt_eval_planes": gt_planes.as_numpy(),
                "gt_eval_points": gt_pts[s["valid"]].numpy(),
                "visible": s["visible"],
                "scene": s["scene"],
                "name": s["name"],
            }
        )
    return out


def make_backbone(cfg: Config) -> TinyVGGT:
    """The tiny stand-in for VGGT."""
    return TinyVGGT(embed_dim=cfg.embed_dim, depth=cfg.depth, num_heads=4, features=cfg.features)


def backbone_task(work: str, seed: int, cfg_d: dict[str, Any]) -> dict[str, Any]:
    """Worker: train seed's backbone, cache tokens and targets of every split to disk."""
    torch.set_num_threads(1)
    torch.manual_seed(seed)
    cfg = Config(**cfg_d)
    t0 = time.time()
    data = torch.load(Path(work) / "data.pt", weights_only=False)
    train = data["train"] + augmented(data["train"], cfg, seed)
    backbone = make_backbone(cfg)
    errors = train_backbone(backbone, train, cfg, seed)
    backbone.eval()
    # only its backbone_outputs are used here: the head is a placeholder module
    detector = FrozenBackboneDetector(
        backbone.aggregator, torch.nn.Identity(), point_head=backbone.point_head
    )
    splits = {"train": train, "val": data["val"], "test": data["test"]}
    caches = {k: cache(detector, v, cfg.down_ratio) for k, v in splits.items()}
    torch.save(
        {"backbone": backbone.state_dict(), "caches": caches, "errors": errors},
        Path(work) / f"seed{seed}.pt",
    )
    return {"seed": seed, "point_error": float(np.mean(errors[-20:])), "time": time.time() - t0}


# --------------------------------------------------------------------------- stage B
def make_head(variant: str, backbone: TinyVGGT, cfg: Config) -> torch.nn.Module:
    """The head of a variant (SymmetryHead's defaults are the paper's)."""
    if variant in ("direct", "oracle-direct"):
        return DirectPlaneHead(dim_in=2 * cfg.embed_dim, **HEAD_KW, mlp_hidden=64)
    film = "none" if variant == "wo-film" else "path"
    head = SymmetryHead(
        **backbone.head_config(),
        **HEAD_KW,
        film_mlp_hidden=64,
        cls_hidden=32,
        down_ratio=cfg.down_ratio,
        film_target=film,
    )
    # warm start of the shared DPT parts from the frozen point head, by name, as
    # load_vggt_point_head does for VGGT's point head
    load_vggt_point_head(head, backbone.point_head.state_dict())
    return head


def target_key(variant: str) -> str:
    """Which cached targets a variant trains on."""
    return {"sign-invariant": "as_given", "sign-as-given": "as_given", "w-gt-targets": "gt"}.get(
        variant, "camera"
    )


def stack_tokens(items: list[dict]) -> list[torch.Tensor]:
    """Concatenate cached token lists along the batch axis."""
    return [torch.cat([c["tokens"][k] for c in items]) for k in range(len(items[0]["tokens"]))]


def train_head(variant: str, head: torch.nn.Module, data: list[dict], cfg: Config, seed: int):
    """Stage B: one head on the frozen tokens; same batches for every variant of a seed."""
    if variant in ("direct", "oracle-direct"):
        crit: torch.nn.Module = DirectCriterion(neg_weight=0.1)
    else:
        # DETR's down-weighting of unmatched ("no object") queries
        matcher = SymmetryMatcher(
            num_points=1024, seed=seed, sign_invariant=variant == "sign-invariant"
        )
        crit = SymmetryCriterion(matcher, neg_weight=0.1)
    lr = 1e-3
    opt = torch.optim.AdamW(head.parameters(), lr=lr, weight_decay=0.05)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, lr, total_steps=cfg.head_steps)
    hw = (cfg.size, cfg.size)
    key = target_key(variant)
    gen = np.random.default_rng([seed, 1])
    head.train()
    log: dict[str, list[float]] = {"loss": [], "l1_sdf": [], "loss_cls": []}
    for _ in range(cfg.head_steps):
        items = [data[i] for i in gen.choice(len(data), cfg.batch, replace=False)]
        out = head(stack_tokens(items), image_size=hw)
        if variant in ("direct", "oracle-direct"):
            key = "gt_direct_planes" if variant == "oracle-direct" else "direct_planes"
            losses = crit(out, [c[key].to(dtype=torch.float32) for c in items])
        else:
            losses = crit(out, [{"sdf": c["sdf"][key], "valid": c["valid"]} for c in items])
        opt.zero_grad()
        losses["loss"].backward()
        opt.step()
        sched.step()
        for k in log:
            if k in losses:
                log[k].append(float(losses[k].detach()))
    return log


@torch.no_grad()
def predict(
    variant: str, head: torch.nn.Module, c: dict, cfg: Config, conf: float, oracle: bool = False
) -> np.ndarray:
    """Planes of one image (Eq. 9 for the SDF heads), as ``(K, 4)`` equations."""
    out = head(c["tokens"], image_size=(cfg.size, cfg.size))
    if variant in ("direct", "oracle-direct"):
        return extract_direct_planes(out)[0].as_numpy().equation
    pts = c["gt_points_lo" if oracle else "points_lo"]
    planes = extract_planes(out, pts[None], valid=c["valid"][None], conf_threshold=conf)
    return planes[0].as_numpy().equation


def score(preds: list[np.ndarray], data: list[dict], oracle: bool = False) -> dict[str, float]:
    """The paper's protocol on one split: per-scene medians, then the mean over scenes."""
    pre = "gt_" if oracle else ""
    recs = [
        evaluate(
            p,
            c[f"{pre}eval_planes"],
            visible=c["visible"],
            points=c[f"{pre}eval_points"],
            scene=c["scene"],
            image=c["name"],
            thresholds_deg=(1.0, 5.0, 15.0),
        )
        for p, c in zip(preds, data, strict=True)
    ]
    o = summarize(recs).overall
    f = np.asarray(o.fscore, float)
    return {
        "geo": float(o.geodesic.value),
        "f1": float(f[0]),
        "f5": float(f[1]),
        "f15": float(f[2]),
        "dense": float(o.dense.value) if o.dense is not None else math.nan,
        "planes_per_image": float(np.mean([len(p) for p in preds])),
    }


def head_task(work: str, seed: int, variant: str, cfg_d: dict[str, Any]) -> dict[str, Any]:
    """Worker: train one variant on one seed's frozen backbone, score it on val and test."""
    torch.set_num_threads(1)
    torch.manual_seed(1000 + seed)
    cfg = Config(**cfg_d)
    t0 = time.time()
    blob = torch.load(Path(work) / f"seed{seed}.pt", weights_only=False)
    backbone = make_backbone(cfg)
    backbone.load_state_dict(blob["backbone"])
    caches = blob["caches"]
    head = make_head(variant, backbone, cfg)
    log = train_head(variant, head, caches["train"], cfg, seed)
    head.eval()
    result: dict[str, Any] = {"seed": seed, "variant": variant}
    sdf_head = variant not in ("direct", "oracle-direct")
    oracle = variant in ("w-gt-targets", "oracle-direct")
    for split in ("val", "test"):
        for conf in CONF_SWEEP if sdf_head else (DEFAULT_CONF_THRESHOLD,):
            preds = [predict(variant, head, c, cfg, conf) for c in caches[split]]
            result[f"{split}@{conf}"] = score(preds, caches[split])
            if oracle:  # also with the ground-truth point map, planes and frame
                preds = [predict(variant, head, c, cfg, conf, True) for c in caches[split]]
                result[f"oracle-{split}@{conf}"] = score(preds, caches[split], True)
    result["time"] = time.time() - t0
    result["log"] = log
    if variant == "symmetryhead" and seed == min(json.loads(os.environ["SEEDS"])):
        torch.save(
            {
                "config": asdict(cfg),
                "head_kw": {**HEAD_KW, "film_target": "path"},
                "backbone": blob["backbone"],
                "symmetry_head": head.state_dict(),
            },
            Path(work) / "detector.pt",
        )
        (Path(work) / "curves.json").write_text(
            json.dumps({"backbone": blob["errors"], "head": log})
        )
    return result


# --------------------------------------------------------------------------- report
def _ms(values: list[float], digits: int) -> str:
    v = np.asarray(values, float)
    if not np.isfinite(v).all():
        return "—"
    if len(v) == 1:
        return f"{v[0]:.{digits}f}"
    return f"{v.mean():.{digits}f} ± {v.std(ddof=1):.{digits}f}"


def results_table(
    results: list[dict],
    variants: list[str],
    conf: float,
    split: str = "test",
    paper: bool = True,
    labels: dict[str, str] | None = None,
) -> str:
    """One Markdown table: mean ± std over seeds per variant, the paper's rows below."""
    cols = (("geo", 2), ("f1", 3), ("f5", 3), ("f15", 3), ("dense", 4), ("planes_per_image", 2))
    lines = [
        "| Method | Geodesic (°) ↓ | F@1° ↑ | F@5° ↑ | F@15° ↑ | E_dense ↓ | planes/image |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for v in variants:
        rows = [_at(r, split, conf) for r in results if r["variant"] == v]
        rows = [r for r in rows if r is not None]
        if rows:
            cells = [_ms([r[k] for r in rows], d) for k, d in cols]
            lines.append(f"| {(labels or LABELS)[v]} | " + " | ".join(cells) + " |")
    for name, vals in PAPER.items() if paper else ():
        cells = [f"{x:.2f}" for x in vals]
        lines.append(
            f"| *paper: {name}* | {cells[0]} | {cells[1]} | {cells[2]} | {cells[3]} | "
            f"{cells[4]} | |"
        )
    return "\n".join(lines)


def _at(r: dict, split: str, conf: float) -> dict | None:
    """A result's scores on ``split`` at threshold ``conf`` (Direct has no threshold)."""
    if f"{split}@{conf}" in r:
        return r[f"{split}@{conf}"]
    return r.get(f"{split}@{DEFAULT_CONF_THRESHOLD}")


def sweep_table(results: list[dict], split: str) -> str:
    """The default head's scores by Eq. 9's confidence threshold."""
    lines = [
        "| conf_threshold | Geodesic (°) | F@5° | E_dense | planes/image |",
        "|---|---:|---:|---:|---:|",
    ]
    for conf in CONF_SWEEP:
        rows = [r[f"{split}@{conf}"] for r in results if r["variant"] == "symmetryhead"]
        if rows:
            lines.append(
                f"| {conf:g} | {_ms([r['geo'] for r in rows], 2)} | "
                f"{_ms([r['f5'] for r in rows], 3)} | {_ms([r['dense'] for r in rows], 4)} | "
                f"{_ms([r['planes_per_image'] for r in rows], 2)} |"
            )
    return "\n".join(lines)


def plot_curves(curves: dict, path: Path, close: bool = True) -> None:
    """Training curves of the default run (moving averages); ``close=False`` keeps the figure."""
    import matplotlib

    if close:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def smooth(x: list[float], k: int = 25 if close else 9) -> np.ndarray:
        a = np.asarray(x, float)
        return a if len(a) < k else np.convolve(a, np.ones(k) / k, mode="valid")

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    axes[0].plot(smooth(curves["backbone"]))
    axes[0].set(title="Stage A: backbone point error", xlabel="step", ylabel="mean ‖p̂ − p‖")
    axes[1].plot(smooth(curves["head"]["l1_sdf"]), label="L1 |ŝ − s|")
    axes[1].plot(smooth(curves["head"]["loss"]), label="loss (confidence-aware)")
    axes[1].plot(smooth(curves["head"]["loss_cls"]), label="BCE", ls="--")
    axes[1].set(title="Stage B: SymmetryHead (default)", xlabel="step")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    if close:
        plt.close(fig)


def report(doc: dict[str, Any], conf: float) -> str:
    """The study's Markdown report from its ``results.json`` content."""
    results, seeds = doc["results"], doc["seeds"]
    variants = [v for v in VARIANTS if any(r["variant"] == v for r in results)]
    main_variants = [v for v in variants if v != "oracle-direct"]
    text = (
        f"Held-out synthetic scenes ({doc['n_test_images']} images, {doc['n_test_scenes']} "
        f"scenes), mean ± std over seeds {seeds}, Eq. 9 confidence threshold {conf:g}; paper "
        f"rows: ArchSym test set, VGGT-1B backbone.\n\n"
        f"{results_table(results, main_variants, conf)}\n"
    )
    oracle = [r for r in results if any(k.startswith("oracle-test") for k in r)]
    if oracle:
        labels = {
            "w-gt-targets": "SymmetryHead, GT targets, fit on GT points",
            "oracle-direct": "Direct, GT-frame planes",
        }
        table = results_table(oracle, list(labels), conf, "oracle-test", False, labels)
        text += (
            "\nOracle: both heads with the ground-truth point map (targets, plane fit and "
            f"evaluation in the ground-truth camera frame):\n\n{table}\n"
        )
    if any(r["variant"] == "symmetryhead" for r in results):
        text += (
            "\nSymmetryHead (default) by Eq. 9 confidence threshold, validation scenes:\n\n"
            f"{sweep_table(results, 'val')}\n\nthe same, held-out scenes:\n\n"
            f"{sweep_table(results, 'test')}\n"
        )
    stats = doc["sign_statistics"]
    text += (
        f"\nSign statistics (held-out views): with the annotation's sign, "
        f"{stats['pairs_opposite']:.1%} of the view pairs of the same plane see the camera on "
        f"opposite sides; {stats['near_camera']:.1%} of (view, plane) have the camera within "
        f"0.05 normalised units of the plane.\n\ntotal {doc['elapsed_s']:.0f} s\n"
    )
    return text


def main(argv: list[str] | None = None) -> None:
    """Render, train backbones, train every head variant, evaluate, print the table."""
    ap = argparse.ArgumentParser(description="Train SymmetryHead, Direct and the ablations.")
    ap.add_argument("--quick", action="store_true", help="CI mode: one seed, short training")
    ap.add_argument(
        "--gallery",
        action="store_true",
        help="the docs gallery's run: tiny setting, seed 0, SymmetryHead only, in this process, "
        "output in a temporary folder, training curves as a figure",
    )
    ap.add_argument("--out", type=Path, default=Path("train_detector_out"))
    ap.add_argument("--seeds", type=int, nargs="+", default=None, help="default: 0 (quick), 0 1 2")
    ap.add_argument("--variants", nargs="+", choices=VARIANTS, default=list(VARIANTS))
    ap.add_argument("--workers", type=int, default=2, help="parallel processes (1 thread each)")
    ap.add_argument(
        "--conf-threshold",
        type=float,
        default=DEFAULT_CONF_THRESHOLD,
        choices=CONF_SWEEP,
        help="Eq. 9 threshold used in the main table (every value of the sweep is evaluated)",
    )
    ap.add_argument(
        "--report", type=Path, help="only rewrite results.md from this results.json, no training"
    )
    args = ap.parse_args(argv)
    if args.gallery:
        args.seeds, args.variants, args.workers = [0], ["symmetryhead"], 1
        args.out = Path(tempfile.mkdtemp(prefix="train_detector_"))
    if args.report is not None:
        doc = json.loads(args.report.read_text())
        text = report(doc, args.conf_threshold)
        print(text)
        (args.report.parent / "results.md").write_text(text)
        return
    cfg = GALLERY if args.gallery else QUICK if args.quick else FULL
    seeds = args.seeds if args.seeds is not None else ([0] if args.quick else [0, 1, 2])
    if args.workers < 1:
        ap.error(f"--workers must be >= 1; got {args.workers}")
    if len(set(seeds)) != len(seeds) or min(seeds) < 0:
        ap.error(f"--seeds must be distinct non-negative integers; got {seeds}")
    try:
        args.out.mkdir(parents=True, exist_ok=True)
        probe = args.out / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        ap.error(f"--out {args.out} is not writable: {err}")
    os.environ["SEEDS"] = json.dumps(seeds)
    t0 = time.time()
    kinds = list(SCENE_KINDS)
    data = {
        "train": render(kinds, range(cfg.train_scenes), cfg, view_seed=0),
        "val": render(kinds, range(2000, 2000 + cfg.val_scenes), cfg, view_seed=700),
        "test": render(kinds, range(1000, 1000 + cfg.test_scenes), cfg, view_seed=500),
    }
    stats = sign_statistics(data["test"])
    work = Path(tempfile.mkdtemp(prefix=".work-", dir=args.out))
    torch.save(data, work / "data.pt")
    mode = "gallery" if args.gallery else "quick" if args.quick else "full"
    print(
        f"{mode} run, seeds {seeds}, variants {args.variants}: "
        f"{len(data['train'])} training images (+{cfg.augment_copies} augmented copies each) "
        f"from {cfg.train_scenes * len(kinds)} scenes, {len(data['val'])} validation and "
        f"{len(data['test'])} held-out images from other scenes, {cfg.size}×{cfg.size} "
        f"({time.time() - t0:.0f} s)",
        flush=True,
    )
    cfg_d = asdict(cfg)
    try:
        results = run_all(work, seeds, args.variants, cfg_d, args.workers, t0)
        doc = {
            "config": cfg_d,
            "seeds": seeds,
            "elapsed_s": time.time() - t0,
            "n_test_images": len(data["test"]),
            "n_test_scenes": cfg.test_scenes * len(kinds),
            "sign_statistics": stats,
            "results": results,
        }
        text = report(doc, args.conf_threshold)
        print()
        print(text)
        # outputs are written only now that the whole run has succeeded
        curves = work / "curves.json"
        if not args.quick and curves.exists():
            plot_curves(json.loads(curves.read_text()), args.out / "curves.png", not args.gallery)
        (args.out / "results.json").write_text(json.dumps(doc, indent=1))
        (args.out / "results.md").write_text(text)
        if (work / "detector.pt").exists():
            (work / "detector.pt").replace(args.out / "detector.pt")
        print(f"wrote {args.out / 'results.md'}, results.json, detector.pt")
    finally:
        shutil.rmtree(work, ignore_errors=True)


def run_all(
    work: Path, seeds: list[int], variants: list[str], cfg_d: dict, workers: int, t0: float
) -> list[dict[str, Any]]:
    """Backbones (one per seed) then every (seed, variant) head, in parallel processes."""
    if workers == 1:  # in this process: also where spawned workers cannot import __main__
        results = [r for s in seeds for r in _run_seed(work, s, variants, cfg_d, t0)]
        results.sort(key=lambda r: (VARIANTS.index(r["variant"]), r["seed"]))
        return results
    ctx = mp.get_context("spawn")
    # workers × threads <= cores: oversubscribed BLAS threads wait on each other
    threads = max(1, (os.cpu_count() or 1) // workers)
    results = []
    # the slow SDF heads first, so that the pool stays busy to the end
    order = sorted(variants, key=lambda v: v in ("direct", "oracle-direct", "wo-film"))
    with ProcessPoolExecutor(
        max_workers=workers, mp_context=ctx, initializer=_limit_threads, initargs=(threads,)
    ) as pool:
        backbones = {pool.submit(backbone_task, str(work), s, cfg_d): s for s in seeds}
        heads = []
        for f in as_completed(backbones):  # a seed's heads start as soon as its backbone is done
            r = f.result()
            print(
                f"stage A seed {r['seed']}: point error {r['point_error']:.3f} "
                f"({r['time']:.0f} s; {time.time() - t0:.0f} s total)",
                flush=True,
            )
            heads += [pool.submit(head_task, str(work), r["seed"], v, cfg_d) for v in order]
        for f in as_completed(heads):
            results.append(_head_done(f.result(), t0))
    results.sort(key=lambda r: (VARIANTS.index(r["variant"]), r["seed"]))
    return results


def _limit_threads(threads: int) -> None:
    """Pool worker initializer: BLAS/OpenMP (threadpoolctl) and torch at ``threads`` threads."""
    threadpool_limits(limits=threads)
    torch.set_num_threads(threads)


def _head_done(r: dict[str, Any], t0: float) -> dict[str, Any]:
    """Print one finished head's held-out scores; drop its training log."""
    r.pop("log", None)
    t = _at(r, "test", DEFAULT_CONF_THRESHOLD) or {}
    print(
        f"  seed {r['seed']} {r['variant']:>15}: geo {t.get('geo', math.nan):6.2f}  "
        f"F@5 {t.get('f5', math.nan):.3f}  E_dense {t.get('dense', math.nan):.4f}  "
        f"({r['time']:.0f} s; {time.time() - t0:.0f} s total)",
        flush=True,
    )
    return r


def _run_seed(
    work: Path, seed: int, variants: list[str], cfg_d: dict, t0: float
) -> list[dict[str, Any]]:
    """One seed's backbone and heads, one after the other in this process."""
    threads = torch.get_num_threads()  # the tasks set 1 thread (for a pool); restore it after
    try:
        r = backbone_task(str(work), seed, cfg_d)
        print(f"stage A seed {seed}: point error {r['point_error']:.3f} ({r['time']:.0f} s)")
        return [_head_done(head_task(str(work), seed, v, cfg_d), t0) for v in variants]
    finally:
        torch.set_num_threads(threads)


if __name__ == "__main__":
    # The docs gallery (docs/conf.py sets SYMPLANE_GALLERY) runs the tiny setting.
    main(["--gallery"] if os.environ.get("SYMPLANE_GALLERY") else None)
