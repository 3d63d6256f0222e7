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
   fit on the predicted point map) or :func:`~symplane.torch.extract_direct_planes`, at the
   library's default thresholds. The GT points and planes are moved into the predicted frame
   by the similarity of step 3; geodesic distance and Alg. 2's F-score
   (``matching="hungarian"``) on the angles; E_dense on the moved **ground-truth** points with
   ρ the largest distance of a GT point to the GT plane. Per scene the median over its images,
   then the mean over scenes; per variant the mean ± standard deviation over seeds. Beside
   them: precision and recall, the numbers of predicted, GT and visible GT planes per image and
   of near-duplicate predictions (5°, 0.02 of the scene scale), a sweep of the logit and
   confidence thresholds, duplicate suppression, a breakdown by view type (facade-like and
   tower-like buildings; full, partial and zoomed-in framings), validation learning curves,
   and the statistics that explain the oracle (exact-map fits, residuals, the similarity).

Run ``python examples/train_detector.py --quick`` (CI: one seed, all variants, no sweeps,
about two minutes on 2 cores), ``--gallery`` (what the docs gallery runs: a tiny setting,
SymmetryHead only, in one process and one thread, with the training curves as a figure; 96 s
at a load average of 5, about a minute alone; its numbers are far from the full study's) or
without either for the full study (3 seeds × 7 variants, heads in parallel processes).
``--seeds 0 1`` and ``--variants symmetryhead direct`` select parts of it;
``--double`` doubles the training scenes and steps; ``--size``, ``--train-scenes``,
``--backbone-steps`` and ``--head-steps`` set them. A run writes ``results.md``,
``results.json``, ``curves.png``, ``learning_curves.png`` (not with ``--quick``) and
``detector.pt`` (used by ``examples/detect_and_complete.py``) to ``--out``;
``python docs/make_detection_results.py OUT`` turns them into the docs' results section.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import shutil
import sys
import tempfile
import time
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
from sklearn.metrics import roc_auc_score
from threadpoolctl import threadpool_limits
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data import DataLoader, DistributedSampler

from symplane import Plane, sdf_map, sdf_targets
from symplane.augment import DetectionSample, augment, normalize_scale
from symplane.dataset import read_dataset, view_entries, write_dataset
from symplane.metrics import evaluate, summarize
from symplane.synthetic import SCENE_KINDS, make_scene, render_views
from symplane.torch import (
    DEFAULT_CONF_THRESHOLD,
    DEFAULT_LOGIT_THRESHOLD,
    DirectCriterion,
    DirectPlaneHead,
    FrozenBackboneDetector,
    PlaneDataset,
    SymmetryCriterion,
    SymmetryHead,
    SymmetryMatcher,
    TinyVGGT,
    extract_direct_planes,
    extract_planes,
    load_vggt_point_head,
    save_detector,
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
    "symmetryhead": "SymmetryHead",
    "sign-invariant": "sign-invariant loss",
    "sign-as-given": "annotation's sign",
    "direct": "Direct",
    "wo-film": "w/o FiLM",
    "w-gt-targets": "w/ GT targets",
    "oracle-direct": "Direct, GT frame",
}
#: The paper's numbers (ArchSym test set, 19 scenes, VGGT-1B): Table 1 and Table A2.
PAPER = {
    "Direct": (5.06, 0.16, 0.64, 0.81, 0.18),
    "ArchSym (full)": (3.71, 0.25, 0.70, 0.84, 0.13),
    "w/o FiLM": (6.72, 0.16, 0.51, 0.73, 0.20),
    "w/ GT targets": (6.99, 0.13, 0.48, 0.73, 0.19),
}
CONF_SWEEP = (1.0, 1.5, 2.0, 3.0, 5.0)
#: Eq. 9 logit thresholds evaluated on every split (the default is chosen on validation).
LOGIT_SWEEP = (-2.0, -1.5, -1.0, -0.5, 0.0, 0.5, 1.0)
#: Near-duplicate predictions: within 5° and 0.02 of the image's scene scale (the mean distance
#: of its points to the camera), for the counts and for the duplicate-suppression option.
DUPLICATE_DEG, DUPLICATE_REL = 5.0, 0.02
#: The view types of the breakdown: building families and framings (see `framing`).
TOWER_LIKE = ("tower", "octagon")
FRAMINGS = ("full", "partial", "zoomed")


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
    curve_points: int  # validation evaluations during a head's training (learning curves)
    sweeps: bool = True  # also score every logit and confidence threshold of the sweeps
    sampler: str = "steps"  # the batches: "steps" (the study's draws) or "epochs" (see batches)


QUICK = Config(84, 3, 1, 1, 4, 1, 150, 120, 8, 48, 4, 16, 2, 2, sweeps=False)
# The docs gallery's run: the smallest setting whose curves still fall visibly, in one process
# (one scene per kind, a 56-pixel image, one variant).
GALLERY = Config(56, 1, 1, 1, 3, 1, 200, 200, 8, 32, 2, 16, 2, 4)
FULL = Config(112, 12, 2, 4, 6, 1, 1200, 2400, 8, 64, 4, 16, 2, 10)
HEAD_KW: dict[str, Any] = {
    "num_queries": 8,
    "embed_dim": 64,
    "decoder_layers": 2,
    "num_heads": 4,
    "ffn_dim": 128,
}
#: BCE weight of unmatched queries: 1, the paper's "matched positive, unmatched negative" as it
#: reads (and the criteria's default). DETR's 0.1 moves the logit that marks "probability 0.5"
#: to a match probability of 0.09, so that nearly every query was kept (see the docs).
NEG_WEIGHT = 1.0


# --------------------------------------------------------------------------- data
def framing(building: np.ndarray) -> str:
    """The framing of a view, from its building pixels (``View.building``).

    ``"zoomed"``: the building reaches the left, right and top edges of the image (the frame
    lies inside its outline); ``"partial"``: it reaches one or two of them (cut by the frame);
    ``"full"``: it reaches none (the whole building is in view, the ground line aside).
    """
    edges = (bool(building[:, 0].any()), bool(building[:, -1].any()), bool(building[0].any()))
    return "zoomed" if all(edges) else "partial" if any(edges) else "full"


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
        "kind": "",
        "framing": "",
        "source": "synthetic",
    }


#: The synthetic scenes of each split: (split, first scene seed, view seed offset, config field).
SYNTHETIC_SPLITS = (
    ("train", 0, 0, "train_scenes"),
    ("val", 2000, 700, "val_scenes"),
    ("test", 1000, 500, "test_scenes"),
)


def synthetic_entries(kinds: list[str], seeds: range, cfg: Config, view_seed: int) -> Any:
    """The dataset entries of ``cfg.views`` varied views of each scene (tagged, in order)."""
    for kind in kinds:
        for seed in seeds:
            scene = make_scene(kind, seed=seed)
            views = render_views(
                scene, cfg.views, size=cfg.size, seed=view_seed + seed, variety="wide"
            )
            tags = {"kind": kind, "source": "synthetic"}
            made = view_entries(views, f"{kind}-{seed}", tags=tags)
            for v, e in zip(views, made, strict=True):
                yield replace(e, tags={**e.tags, "framing": framing(v.building)})


def render(kinds: list[str], seeds: range, cfg: Config, view_seed: int) -> list[dict[str, Any]]:
    """The records of :func:`synthetic_entries` in memory, without the dataset folder.

    The same records, to the bit, as writing the entries with :func:`synthetic_dataset` and
    reading them back with :func:`load_records` (what the study does): the tests' shortcut.
    """
    return [
        pack_record(e.sample, e.scene, e.name, e.tags)
        for e in synthetic_entries(kinds, seeds, cfg, view_seed)
    ]


def pack_record(sample: DetectionSample, scene: str, name: str, tags: dict) -> dict[str, Any]:
    """A training record: the sample in VGGT's normalisation, packed, with its tags."""
    sample, _ = normalize_scale(sample)  # VGGT's normalisation: mean distance of points = 1
    packed = _pack(sample, scene, f"{scene}-{name}")
    source = tags.get("source", "synthetic")
    packed.update(
        kind=tags.get("kind", "real" if source != "synthetic" else ""),
        framing=tags.get("framing", ""),
        source="synthetic" if source == "synthetic" else "real",
        key=f"{scene}/{name}",
    )
    return packed


def synthetic_dataset(folder: Path, cfg: Config, kinds: list[str]) -> Path:
    """Render the study's scenes into a dataset folder (:mod:`symplane.dataset`).

    ``cfg.views`` varied views (``variety="wide"``) of each building; training, validation
    and held-out scenes are different buildings (seeds 0.., 2000.. and 1000..), split by scene.
    Each sample is tagged with its building ``kind``, its ``framing`` and ``source``.
    """
    splits = {
        f"{kind}-{seed}": split
        for split, first, _, field in SYNTHETIC_SPLITS
        for kind in kinds
        for seed in range(first, first + getattr(cfg, field))
    }

    def entries() -> Any:
        for _, first, view_seed, field in SYNTHETIC_SPLITS:
            yield from synthetic_entries(
                kinds, range(first, first + getattr(cfg, field)), cfg, view_seed
            )

    meta = {"made_by": "examples/train_detector.py", "config": asdict(cfg)}
    write_dataset(folder, entries(), splits=splits, metadata=meta)
    return folder


def load_records(
    folder: Path, split: str | None, cfg: Config, exclude: set[str] = frozenset()
) -> list[dict[str, Any]]:
    """The samples of ``split`` of a dataset folder as training records, at the study's size.

    Each sample is brought to ``cfg.size`` squared (:func:`symplane.augment.fit_size`: a no-op
    for the rendered scenes) and to VGGT's normalisation (:func:`normalize_scale`: mean
    distance of the points 1). ``exclude`` names samples (``scene/name``) to leave out.
    """
    data = PlaneDataset(folder, split=split, size=(cfg.size, cfg.size))
    out = []
    for i in range(len(data)):
        rec = data.record(i)
        if f"{rec.scene}/{rec.name}" not in exclude:
            out.append(pack_record(data[i], rec.scene, rec.name, rec.tags))
    return out


def augmented(data: list[dict[str, Any]], cfg: Config, seed: int) -> list[dict[str, Any]]:
    """``cfg.augment_copies`` augmented copies of every training image (the paper's recipe)."""
    out = []
    for i, rec in enumerate(data):
        for c in range(cfg.augment_copies):
            rng = np.random.default_rng([seed, i, c])
            s, _ = normalize_scale(augment(rec["sample"], rng, size=cfg.size))
            copy = _pack(s, rec["scene"], f"{rec['name']}-aug{c}")
            copy.update(kind=rec["kind"], framing=rec["framing"], source=rec["source"])
            out.append(copy)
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


# --------------------------------------------------------------------------- distribution
def dist_info() -> tuple[int, int]:
    """``(rank, world size)``: ``(0, 1)`` unless run under ``torchrun``."""
    if dist.is_available() and dist.is_initialized():
        return dist.get_rank(), dist.get_world_size()
    return 0, 1


def reduce_sum(x: torch.Tensor) -> float:
    """The sum of ``x`` over the ranks (``x`` itself in one process), as a float."""
    _, world = dist_info()
    if world == 1:
        return float(x)
    y = x.detach().to(torch.float64).reshape(1).clone()
    dist.all_reduce(y)
    return float(y)


def barrier() -> None:
    """Wait for every rank (nothing in one process)."""
    if dist_info()[1] > 1:
        dist.barrier()


class StepSampler(DistributedSampler):
    """The study's batches as a ``DistributedSampler``: a fresh draw of the global batch per step.

    Each step draws ``batch`` distinct indices from ``numpy.random.default_rng([seed,
    stream])`` (the same on every rank) and each rank keeps every ``world``-th of them, so
    that the global batches do not depend on the number of processes; in one process these
    are the study's batches, index for index. ``--sampler epochs`` uses torch's
    ``DistributedSampler`` itself (shuffled epochs), whose global batches do not depend on
    the number of processes either.
    """

    def __init__(self, data: Any, *, batch: int, steps: int, seed: int, stream: int) -> None:
        rank, world = dist_info()
        super().__init__(data, num_replicas=world, rank=rank, shuffle=False)
        self.batch, self.steps, self.stream, self.base_seed = batch, steps, stream, seed

    def __iter__(self) -> Any:
        gen = np.random.default_rng([self.base_seed, self.stream])
        for _ in range(self.steps):
            idx = gen.choice(len(self.dataset), self.batch, replace=False)
            yield from idx[self.rank :: self.num_replicas].tolist()

    def __len__(self) -> int:
        return self.steps * (self.batch // self.num_replicas)


def batches(data: list[Any], cfg: Config, seed: int, stream: int, steps: int) -> Any:
    """The share of this rank of each step's global batch of ``cfg.batch`` items (``steps`` steps).

    A ``DataLoader`` over ``data`` with a ``DistributedSampler``: :class:`StepSampler`
    (``cfg.sampler == "steps"``, the study's) or torch's own with shuffled epochs
    (``"epochs"``: ``set_epoch`` each epoch, the last incomplete batch dropped).
    """
    rank, world = dist_info()
    if cfg.batch % world:
        raise SystemExit(f"the batch ({cfg.batch}) must be a multiple of the {world} processes")
    per_rank = cfg.batch // world
    if cfg.sampler == "steps":
        sampler: DistributedSampler = StepSampler(
            data, batch=cfg.batch, steps=steps, seed=seed, stream=stream
        )
        yield from DataLoader(data, batch_size=per_rank, sampler=sampler, collate_fn=list)
        return
    sampler = DistributedSampler(
        data,
        num_replicas=world,
        rank=rank,
        shuffle=True,
        seed=1000 * seed + stream,
        drop_last=True,
    )
    loader = DataLoader(data, batch_size=per_rank, sampler=sampler, collate_fn=list, drop_last=True)
    if len(loader) == 0:
        raise SystemExit(f"{len(data)} samples make no batch of {cfg.batch}")
    done, epoch = 0, 0
    while True:
        sampler.set_epoch(epoch)
        epoch += 1
        for items in loader:
            yield items
            done += 1
            if done == steps:
                return


def wrap(model: torch.nn.Module) -> torch.nn.Module:
    """``model`` in DistributedDataParallel under ``torchrun``, else itself."""
    if dist_info()[1] == 1:
        return model
    return DistributedDataParallel(model, find_unused_parameters=True)


def global_objective(losses: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
    """The loss to back-propagate, and the logged values, of the global batch.

    A criterion's loss is its matched term (a sum over the matched pairs of its images over
    their number) plus the classification term (a mean over its B·M queries). In one process
    that is the loss itself. Over W ranks, DistributedDataParallel averages the gradients,
    so each rank back-propagates its matched sum times ``W / N`` (``N`` the matched pairs of
    the whole batch) plus its classification term: the average is then the gradient of the
    global batch's loss, and the curves match one process's to rounding.
    """
    _, world = dist_info()
    keys = [k for k in ("loss", "l1_sdf", "loss_cls") if k in losses]
    if world == 1:
        return losses["loss"], {k: float(losses[k].detach()) for k in keys}
    count = float(losses["num_matched"])
    total = max(reduce_sum(losses["num_matched"]), 1.0)
    matched = losses["loss"] - losses["loss_cls"]
    objective = matched * (count * world / total) + losses["loss_cls"]
    cls = reduce_sum(losses["loss_cls"]) / world
    logged = {"loss": reduce_sum(matched * count) / total + cls, "loss_cls": cls}
    if "l1_sdf" in losses:
        logged["l1_sdf"] = reduce_sum(losses["l1_sdf"] * count) / total
    return objective, logged


# --------------------------------------------------------------------------- stage A
def point_loss(points: torch.Tensor, conf: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor):
    """VGGT's confidence-aware point loss: c·‖p̂ − p‖ − 0.2·log c over valid pixels.

    Returns the loss to back-propagate and the mean point error, both of the global batch
    (over W ranks: each rank's sum times ``W / N``, ``N`` the batch's valid pixels, so that
    DistributedDataParallel's average is the global mean's gradient).
    """
    err = (points - gt).norm(dim=-1)
    _, world = dist_info()
    if world == 1:
        return (conf * err - 0.2 * conf.log())[valid].mean(), err[valid].mean()
    n = reduce_sum(valid.sum())
    loss = (conf * err - 0.2 * conf.log())[valid].sum() * (world / n)
    return loss, torch.tensor(reduce_sum(err[valid].sum()) / n)


def train_backbone(model: TinyVGGT, data: list[dict[str, Any]], cfg: Config, seed: int) -> list:
    """Stage A: fit the tiny backbone's point map (it is frozen afterwards)."""
    opt = torch.optim.AdamW(model.parameters(), lr=1e-3, weight_decay=0.05)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, 1e-3, total_steps=cfg.backbone_steps)
    net = wrap(model)
    model.train()
    errors = []
    for items in batches(data, cfg, seed, 0, cfg.backbone_steps):
        images = torch.stack([c["image"] for c in items])[:, None]
        out = net(images)
        loss, l2 = point_loss(
            out["world_points"][:, 0],
            out["world_points_conf"][:, 0],
            torch.stack([c["points"] for c in items]),
            torch.stack([c["valid"] for c in items]),
        )
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        errors.append(float(l2.detach()))
    return errors


def targets(tokens: list[torch.Tensor], pred: torch.Tensor, s: dict[str, Any], dr: int) -> dict:
    """One image's cache entry: its targets for every sign rule and the GT ablation.

    ``pred`` is the backbone's point map ``[H, W, 3]`` (float64). The similarity of Eq. 2 is
    fitted at full resolution; targets are subsampled by ``dr`` to the head's output
    resolution (``down_ratio``). The entry also records the similarity, the backbone's raw
    point error and the view's tags.
    """
    gt_pts = s["points"].double()
    valid = s["valid"]
    planes = Plane(torch.tensor(s["normal"]), torch.tensor(s["offset"]))
    cam = sdf_targets(pred, gt_pts, planes, valid=valid)
    given = sdf_targets(pred, gt_pts, planes, valid=valid, orientation="as_given")
    # w/ GT targets: n·x + d on the ground-truth points, planes oriented towards the camera
    gt_planes = planes.oriented_toward(torch.zeros(3, dtype=torch.float64))
    gt_sdf = sdf_map(gt_pts, gt_planes, valid=valid)
    vis = torch.from_numpy(s["visible"])
    sim = cam.similarity
    gt_moved = sim.apply(gt_pts[valid])
    rot = float(torch.arccos(((torch.trace(sim.rotation) - 1) / 2).clamp(-1.0, 1.0)))

    def lo(x: torch.Tensor, vis: torch.Tensor = vis) -> torch.Tensor:
        return x[vis][:, ::dr, ::dr].float().contiguous()

    return {
        "tokens": tokens,
        "points_lo": pred[::dr, ::dr].float().contiguous(),
        "valid": valid[::dr, ::dr].contiguous(),
        "sdf": {"camera": lo(cam.sdf), "as_given": lo(given.sdf), "gt": lo(gt_sdf)},
        "direct_planes": cam.planes[vis],  # indexing validates nothing: no device sync
        "eval_planes": cam.planes.as_numpy(),
        "eval_points": gt_moved.numpy(),
        # the oracle: ground-truth point map, planes and frame
        "gt_points_lo": gt_pts[::dr, ::dr].float().contiguous(),
        "gt_direct_planes": gt_planes[vis],
        "gt_eval_planes": gt_planes.as_numpy(),
        "gt_eval_points": gt_pts[valid].numpy(),
        "visible": s["visible"],
        "scene": s["scene"],
        "name": s["name"],
        "kind": s["kind"],
        "framing": s["framing"],
        "source": s["source"],
        "key": s.get("key", s["name"]),
        # scene scales for the duplicate tolerance: mean distance of the points to the camera
        "scale": float(gt_moved.norm(dim=1).mean()),
        "gt_scale": float(gt_pts[valid].norm(dim=1).mean()),
        "similarity": (sim.scale.item(), sim.rotation.numpy(), sim.translation.numpy()),
        "alignment": {
            "scale": float(sim.scale),
            "rotation_deg": math.degrees(rot),
            "point_error": float((pred[valid] - gt_pts[valid]).norm(dim=1).mean()),
            "variance_ratio": float(pred[valid].var(dim=0).sum() / gt_pts[valid].var(dim=0).sum()),
        },
    }


def cache(detector: FrozenBackboneDetector, data: list[dict[str, Any]], dr: int) -> list[dict]:
    """Run the frozen backbone once per image and build its cache entry (`targets`)."""
    out = []
    for s in data:
        tokens, _, points, _ = detector.backbone_outputs(s["image"][None, None])
        out.append(targets(tokens, points[0, 0].double(), s, dr))
    return out


def exact_fits(entries: list[dict]) -> dict[str, dict[str, float]]:
    """Eq. 9 on exact target maps, nothing trained: each kind of target, fitted on each map.

    Exact targets on the predicted points fitted on the predicted points, and exact GT targets
    fitted on the GT points, recover the planes exactly (0°): the frames of the protocol agree.
    The crossed fits measure how inconsistent the two point maps are.
    """
    out = {}
    for key, name in (("camera", "targets on predicted points"), ("gt", "targets on GT points")):
        for oracle in (False, True):
            preds = []
            for c in entries:
                sdf = c["sdf"][key].double()[None]
                outputs = {"sdf": sdf, "conf": torch.full_like(sdf, 3.0)}
                outputs["logits"] = torch.ones(sdf.shape[:2], dtype=torch.float64)
                preds.append(planes_of("symmetryhead", outputs, c, 0.0, 1.0, oracle))
            fit = "GT" if oracle else "predicted"
            out[f"{name}, fitted on {fit} points"] = score(preds, entries, oracle)
    return out


def backbone_config(cfg: Config) -> dict[str, Any]:
    """The tiny backbone's constructor arguments (kept in ``detector.pt``)."""
    return {
        "embed_dim": cfg.embed_dim,
        "depth": cfg.depth,
        "num_heads": 4,
        "features": cfg.features,
    }


def make_backbone(cfg: Config) -> TinyVGGT:
    """The tiny stand-in for VGGT."""
    return TinyVGGT(**backbone_config(cfg))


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
    if dist_info()[0] == 0:
        torch.save(
            {"backbone": backbone.state_dict(), "caches": caches, "errors": errors},
            Path(work) / f"seed{seed}.pt",
        )
    barrier()
    test = caches["test"]
    align = {k: float(np.mean([c["alignment"][k] for c in test])) for k in test[0]["alignment"]}
    align["scale_std"] = float(np.std([c["alignment"]["scale"] for c in test]))
    return {
        "seed": seed,
        "errors": errors,
        "point_error": float(np.mean(errors[-20:])),
        "alignment": align,
        "exact_fits": exact_fits(test),
        "time": time.time() - t0,
    }


# --------------------------------------------------------------------------- stage B
def make_head(variant: str, backbone: TinyVGGT, cfg: Config) -> torch.nn.Module:
    """The head of a variant (SymmetryHead's defaults are the paper's)."""
    if variant in ("direct", "oracle-direct"):
        return DirectPlaneHead(dim_in=2 * cfg.embed_dim, **HEAD_KW, mlp_hidden=64)
    head = SymmetryHead(**head_config(variant, backbone, cfg))
    # warm start of the shared DPT parts from the frozen point head, by name, as
    # load_vggt_point_head does for VGGT's point head
    load_vggt_point_head(head, backbone.point_head.state_dict())
    return head


def head_config(variant: str, backbone: TinyVGGT, cfg: Config) -> dict[str, Any]:
    """A SymmetryHead variant's constructor arguments (kept in ``detector.pt``)."""
    return {
        **backbone.head_config(),
        **HEAD_KW,
        "film_mlp_hidden": 64,
        "cls_hidden": 32,
        "down_ratio": cfg.down_ratio,
        "film_target": "none" if variant == "wo-film" else "path",
    }


def target_key(variant: str) -> str:
    """Which cached targets a variant trains on."""
    return {"sign-invariant": "as_given", "sign-as-given": "as_given", "w-gt-targets": "gt"}.get(
        variant, "camera"
    )


def stack_tokens(items: list[dict]) -> list[torch.Tensor]:
    """Concatenate cached token lists along the batch axis."""
    return [torch.cat([c["tokens"][k] for c in items]) for k in range(len(items[0]["tokens"]))]


def train_head(
    variant: str,
    head: torch.nn.Module,
    data: list[dict],
    cfg: Config,
    seed: int,
    val: list[dict] | None = None,
) -> dict[str, Any]:
    """Stage B: one head on the frozen tokens; same batches for every variant of a seed.

    With ``val``, the head is scored on it ``cfg.curve_points`` times at even intervals (the
    last at the end of training), at the default thresholds: the learning curves.
    """
    if variant in ("direct", "oracle-direct"):
        crit: torch.nn.Module = DirectCriterion(neg_weight=NEG_WEIGHT)
    else:
        matcher = SymmetryMatcher(
            num_points=1024, seed=seed, sign_invariant=variant == "sign-invariant"
        )
        crit = SymmetryCriterion(matcher, neg_weight=NEG_WEIGHT)
    lr = 1e-3
    opt = torch.optim.AdamW(head.parameters(), lr=lr, weight_decay=0.05)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, lr, total_steps=cfg.head_steps)
    hw = (cfg.size, cfg.size)
    key = target_key(variant)
    every = max(1, cfg.head_steps // max(cfg.curve_points, 1))
    net = wrap(head)
    head.train()
    log: dict[str, Any] = {"loss": [], "l1_sdf": [], "loss_cls": [], "curve_time": 0.0}
    curve: dict[str, list[float]] = {"step": [], "geo": [], "dense": [], "f5": []}
    leader = dist_info()[0] == 0
    stream = batches(data, cfg, seed, 1, cfg.head_steps)
    for step, items in enumerate(stream, start=1):
        out = net(stack_tokens(items), image_size=hw)
        if variant in ("direct", "oracle-direct"):
            key = "gt_direct_planes" if variant == "oracle-direct" else "direct_planes"
            losses = crit(out, [c[key].to(dtype=torch.float32) for c in items])
        else:
            losses = crit(out, [{"sdf": c["sdf"][key], "valid": c["valid"]} for c in items])
        objective, logged = global_objective(losses)
        opt.zero_grad()
        objective.backward()
        opt.step()
        sched.step()
        for k, v in logged.items():
            log[k].append(v)
        at_curve = step % every == 0 or step == cfg.head_steps
        if leader and val is not None and cfg.curve_points and at_curve:
            if curve["step"] and curve["step"][-1] == step:
                continue
            t_eval = time.time()
            head.eval()
            outs = outputs_of(head, val, cfg)
            at = score([planes_of(variant, o, c) for o, c in zip(outs, val, strict=True)], val)
            head.train()
            log["curve_time"] += time.time() - t_eval
            curve["step"].append(step)
            for k in ("geo", "dense", "f5"):
                curve[k].append(at[k])
    log["curve"] = curve
    return log


@torch.no_grad()
def outputs_of(head: Any, data: list[dict], cfg: Config) -> list[dict]:
    """The head's outputs for every image of a split (computed once, then thresholded)."""
    return [head(c["tokens"], image_size=(cfg.size, cfg.size)) for c in data]


def planes_of(
    variant: str,
    out: dict,
    c: dict,
    logit: float = DEFAULT_LOGIT_THRESHOLD,
    conf: float = DEFAULT_CONF_THRESHOLD,
    oracle: bool = False,
    dedup: bool = False,
) -> np.ndarray:
    """Planes of one image as ``(K, 4)`` equations: Eq. 9 for the SDF heads.

    ``oracle``: fitted on the ground-truth point map; ``dedup``: with duplicate suppression
    at 5° and 0.02 of the image's scene scale.
    """
    scale = c["gt_scale" if oracle else "scale"]
    tol = (DUPLICATE_DEG, DUPLICATE_REL * scale) if dedup else None
    if variant in ("direct", "oracle-direct"):
        found = extract_direct_planes(out, logit_threshold=logit, duplicate_tol=tol)
        return found[0].as_numpy().equation
    pts = c["gt_points_lo" if oracle else "points_lo"]
    planes = extract_planes(
        out,
        pts[None].to(out["sdf"].dtype),
        valid=c["valid"][None],
        logit_threshold=logit,
        conf_threshold=conf,
        duplicate_tol=tol,
    )
    return planes[0].as_numpy().equation


def score(
    preds: list[np.ndarray], data: list[dict], oracle: bool = False, records: list | None = None
) -> dict[str, Any]:
    """The paper's protocol on one split: per-scene medians, then the mean over scenes.

    Beside Geo, F and E_dense: precision and recall at 5° and 15°, the numbers of predicted,
    GT and visible GT planes per image and of near-duplicate prediction pairs (within 5° and
    0.02 of the scene scale), and the histograms of those counts.
    """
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
            duplicate_tol=(DUPLICATE_DEG, DUPLICATE_REL * c[f"{pre}scale"]),
        )
        for p, c in zip(preds, data, strict=True)
    ]
    if records is not None:  # the per-image records, with each image's source
        records.extend((r, c["source"]) for r, c in zip(recs, data, strict=True))
    o = summarize(recs).overall
    f = np.asarray(o.fscore, float)
    prec = np.asarray(o.precision, float)
    rec = np.asarray(o.recall, float)
    m = HEAD_KW["num_queries"]

    def hist(values: list[int]) -> list[int]:
        return np.bincount(np.minimum(values, m), minlength=m + 1).tolist()

    return {
        "geo": float(o.geodesic.value),
        "exactness": float(o.geodesic.exactness),
        "completeness": float(o.geodesic.completeness),
        "f1": float(f[0]),
        "f5": float(f[1]),
        "f15": float(f[2]),
        "dense": float(o.dense.value) if o.dense is not None else math.nan,
        "precision": {"5": float(prec[1]), "15": float(prec[2])},
        "recall": {"5": float(rec[1]), "15": float(rec[2])},
        "planes_per_image": float(o.planes_per_image),
        "gt_per_image": float(o.gt_per_image),
        "visible_gt_per_image": float(o.visible_gt_per_image),
        "duplicates_per_image": float(o.duplicates_per_image or 0.0),
        "hist": {
            "planes": hist([r.n_pred for r in recs]),
            "gt": hist([r.n_gt for r in recs]),
            "visible_gt": hist([r.n_visible for r in recs]),
        },
        "n_images": len(recs),
    }


def view_groups(data: list[dict]) -> dict[str, list[int]]:
    """Indices of the images of each view type: building family, then framing."""
    groups: dict[str, list[int]] = {}
    for i, c in enumerate(data):
        if c.get("source", "synthetic") != "synthetic":
            groups.setdefault("real", []).append(i)
            continue
        family = "tower-like" if c["kind"] in TOWER_LIKE else "facade-like"
        groups.setdefault(family, []).append(i)
        groups.setdefault(c["framing"], []).append(i)
    sources = {c.get("source", "synthetic") for c in data}
    if len(sources) > 1:  # mixed held-out data: synthetic and real images apart too
        for i, c in enumerate(data):
            groups.setdefault(f"source: {c['source']}", []).append(i)
    order = ("facade-like", "tower-like", *FRAMINGS, "real", "source: synthetic", "source: real")
    return {k: groups[k] for k in order if k in groups}


@torch.no_grad()
def residuals(variant: str, outs: list[dict], data: list[dict]) -> dict[str, float]:
    """Mean ``|ŝ - g|`` of the matched maps against targets on predicted and on GT points.

    Both targets are matched afresh (Hungarian on the full-resolution cost); images without a
    visible plane are skipped. A head whose maps are closer to the predicted-point targets
    than to its own training targets predicts distances consistent with the backbone's
    geometry, whatever it was trained on.
    """
    matcher = SymmetryMatcher(num_points=None)
    out: dict[str, float] = {}
    for key, name in (("camera", "vs_pred_point_targets"), ("gt", "vs_gt_point_targets")):
        errs = []
        for o, c in zip(outs, data, strict=True):
            g = c["sdf"][key]
            if g.shape[0] == 0:
                continue
            ((src, tgt),) = matcher(o, [{"sdf": g, "valid": c["valid"]}])
            for i, j in zip(src.tolist(), tgt.tolist(), strict=True):
                errs.append(float((o["sdf"][0, i] - g[j])[c["valid"]].abs().mean()))
        out[name] = float(np.mean(errs)) if errs else math.nan
    gap = [
        float((c["sdf"]["camera"] - c["sdf"]["gt"])[:, c["valid"]].abs().mean())
        for c in data
        if c["sdf"]["camera"].shape[0]
    ]
    out["pred_vs_gt_targets"] = float(np.mean(gap)) if gap else math.nan
    # how well the logits rank the queries that the matching picks (its own training targets)
    labels, logits = [], []
    for o, c in zip(outs, data, strict=True):
        g = c["sdf"][target_key(variant)]
        if g.shape[0] == 0:
            continue
        ((src, _),) = matcher(o, [{"sdf": g, "valid": c["valid"]}])
        y = np.zeros(int(o["logits"].shape[1]))
        y[src.numpy()] = 1.0
        labels.extend(y)
        logits.extend(o["logits"][0].tolist())
    ok = 0 < sum(labels) < len(labels)
    out["logit_auc"] = float(roc_auc_score(labels, logits)) if ok else math.nan
    return out


def evaluate_split(variant: str, head: Any, data: list[dict], cfg: Config) -> dict:
    """Every score of one split: defaults, the sweeps, duplicate suppression, the oracle."""
    sdf_head = variant not in ("direct", "oracle-direct")
    outs = outputs_of(head, data, cfg)
    res: dict[str, Any] = {}

    def at(**kw: Any) -> dict[str, Any]:
        preds = [planes_of(variant, o, c, **kw) for o, c in zip(outs, data, strict=True)]
        return score(preds, data, kw.get("oracle", False))

    records: list = []
    res[""] = score(
        [planes_of(variant, o, c) for o, c in zip(outs, data, strict=True)],
        data,
        records=records,
    )
    res["_records"] = records
    res["+dedup"] = at(dedup=True)
    for lt in LOGIT_SWEEP if cfg.sweeps else ():
        res[f"@logit={lt:g}"] = at(logit=lt)
    for conf in CONF_SWEEP if sdf_head and cfg.sweeps else ():
        res[f"@{conf}"] = at(conf=conf)
    if variant in ("w-gt-targets", "oracle-direct"):  # also with the GT point map and frame
        res["oracle"] = at(oracle=True)
    by_view = {}
    preds = [planes_of(variant, o, c) for o, c in zip(outs, data, strict=True)]
    for name, idx in view_groups(data).items():
        by_view[name] = score([preds[i] for i in idx], [data[i] for i in idx])
    res["_by_view"] = by_view
    if sdf_head:
        res["_residuals"] = residuals(variant, outs, data)
    return res


def score_head(variant: str, head: Any, caches: dict[str, list[dict]], cfg: Config) -> dict:
    """A trained head's entries of ``results.json``: ``val…``, ``test…`` and ``oracle-…``."""
    result: dict[str, Any] = {}
    for split in ("val", "test"):
        for suffix, value in evaluate_split(variant, head, caches[split], cfg).items():
            result[f"oracle-{split}" if suffix == "oracle" else f"{split}{suffix}"] = value
    return result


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
    t1 = time.time()
    log = train_head(variant, head, caches["train"], cfg, seed, caches["val"])
    train_s = time.time() - t1
    head.eval()
    result: dict[str, Any] = {"seed": seed, "variant": variant}
    if dist_info()[0] != 0:  # the leader scores and saves; the others only trained
        return result
    result.update(score_head(variant, head, caches, cfg))
    result["curve"] = log.pop("curve")
    result["loss_curve"] = list(log["loss"])
    result["time"] = time.time() - t0
    result["train_time"] = train_s
    # the training steps alone, without the learning curves' validation passes
    result["seconds_per_step"] = (train_s - log.pop("curve_time")) / cfg.head_steps
    result["log"] = log
    if variant == "symmetryhead" and seed == min(json.loads(os.environ["SEEDS"])):
        save_detector(
            Path(work) / "detector.pt",
            backbone,
            head,
            backbone_config=backbone_config(cfg),
            head_config=head_config(variant, backbone, cfg),
            image_size=(cfg.size, cfg.size),
            metadata={"made_by": "examples/train_detector.py", "config": asdict(cfg)},
        )
        (Path(work) / "curves.json").write_text(
            json.dumps({"backbone": blob["errors"], "head": log})
        )
    return result


# --------------------------------------------------------------------------- report
def _ms(values: list[float], digits: int) -> str:
    v = np.asarray(values, float)
    if v.size == 0 or not np.isfinite(v).all():
        return "—"
    if len(v) == 1:
        return f"{v[0]:.{digits}f}"
    return f"{v.mean():.{digits}f} ± {v.std(ddof=1):.{digits}f}"


@dataclass
class Table:
    """A report table: Markdown here, reST in ``docs/make_detection_results.py``."""

    title: str
    header: list[str]
    rows: list[list[str]]
    note: str = ""


def _get(entry: dict, key: str) -> float:
    """``entry[key]``, with ``"precision@5"`` reading ``entry["precision"]["5"]``."""
    name, _, t = key.partition("@")
    value = entry.get(name, math.nan)
    if isinstance(value, dict):
        return float(value.get(t, math.nan))
    return float(value)


def _cells(results: list[dict], variant: str, split: str, cols: list[tuple[str, int]]) -> list[str]:
    rows = [r[split] for r in results if r["variant"] == variant and split in r]
    return [_ms([_get(e, k) for e in rows], d) for k, d in cols]


def _present(results: list[dict], variants: tuple[str, ...] = VARIANTS) -> list[str]:
    return [v for v in variants if any(r["variant"] == v for r in results)]


def method_table(
    results: list[dict], title: str, header: list[str], cols: list[tuple[str, int]], split: str
) -> Table:
    """One row per variant (not the oracle ones), mean ± std over seeds of ``cols``."""
    rows = [
        [LABELS[v], *_cells(results, v, split, cols)]
        for v in _present(results)
        if v != "oracle-direct" and any(split in r for r in results if r["variant"] == v)
    ]
    return Table(title, ["Method", *header], rows)


def _gt_note(results: list[dict], split: str) -> str:
    first = [r[split] for r in results if split in r][:1]
    if not first:
        return ""
    e = first[0]
    return (
        f"GT planes per image: {e['gt_per_image']:.2f}, of which visible "
        f"{e['visible_gt_per_image']:.2f}."
    )


def sweep_table(results: list[dict], split: str) -> Table:
    """F@5 and planes per image against Eq. 9's logit threshold, SDF head and Direct."""
    variants = [v for v in ("symmetryhead", "direct") if v in _present(results)]
    header = ["logit >"]
    for v in variants:
        header += [f"{LABELS[v]} F@5°", "planes/img"]
    rows = []
    for lt in LOGIT_SWEEP:
        row = [f"{lt:g}"]
        for v in variants:
            row += _cells(results, v, f"{split}@logit={lt:g}", [("f5", 3), ("planes_per_image", 2)])
        rows.append(row)
    name = {"val": "validation", "test": "held-out"}[split]
    return Table(
        f"Eq. 9 logit threshold, {name} scenes (default {DEFAULT_LOGIT_THRESHOLD:g})",
        header,
        rows,
        _gt_note(results, split),
    )


def best_logit(results: list[dict], variant: str, split: str = "val") -> float:
    """The rule that chose ``DEFAULT_LOGIT_THRESHOLD``, applied to a study's sweep.

    F@5 hardly separates the thresholds of the sweep at this accuracy, so: among the
    thresholds whose mean F@5 over seeds is within one standard deviation (over seeds) of the
    best one's, take the one whose mean number of predicted planes per image is closest to the
    mean number of GT planes per image (ties: the lower threshold).
    """
    stats = []
    for lt in LOGIT_SWEEP:
        rows = [r[f"{split}@logit={lt:g}"] for r in results if r["variant"] == variant]
        if rows:
            f5 = np.array([e["f5"] for e in rows], float)
            count = float(np.mean([e["planes_per_image"] for e in rows]))
            gt = float(np.mean([e["gt_per_image"] for e in rows]))
            spread = float(f5.std(ddof=1)) if len(f5) > 1 else 0.0
            stats.append((lt, float(f5.mean()), spread, abs(count - gt)))
    if not stats:
        return math.nan
    top = max(stats, key=lambda x: x[1])
    near = [x for x in stats if x[1] >= top[1] - top[2]]
    return min(near, key=lambda x: x[3])[0]


def _run_logit(doc: dict[str, Any]) -> float:
    """The logit threshold the run used for its ``test`` entries."""
    return float(doc.get("defaults", {}).get("logit_threshold", DEFAULT_LOGIT_THRESHOLD))


def default_key(doc: dict[str, Any], split: str) -> str:
    """The entry holding ``split``'s scores at the library's current default thresholds.

    The run's ``split`` entry, or, for a run made with another logit threshold, the entry of
    the sweep at the current one (the sweep holds every score but the view breakdown and the
    duplicate suppression).
    """
    lt = _run_logit(doc)
    return split if lt == DEFAULT_LOGIT_THRESHOLD else f"{split}@logit={DEFAULT_LOGIT_THRESHOLD:g}"


def _at_run_logit(doc: dict[str, Any], title: str) -> str:
    """``title``, noting the run's logit threshold where it is not the current default."""
    lt = _run_logit(doc)
    return title if lt == DEFAULT_LOGIT_THRESHOLD else f"{title} (at the run's logit > {lt:g})"


def conf_table(results: list[dict], split: str) -> Table:
    """The default head's scores by Eq. 9's confidence threshold."""
    rows = []
    for conf in CONF_SWEEP:
        cols = [("geo", 2), ("f5", 3), ("dense", 3)]
        rows.append([f"{conf:g}", *_cells(results, "symmetryhead", f"{split}@{conf}", cols)])
    name = {"val": "validation", "test": "held-out"}[split]
    return Table(
        f"SymmetryHead by Eq. 9 confidence threshold, {name} scenes "
        f"(default {DEFAULT_CONF_THRESHOLD:g})",
        ["conf >=", "Geodesic (°) ↓", "F@5° ↑", "E_dense ↓"],
        rows,
    )


def dedup_table(results: list[dict]) -> Table:
    """F@5 with and without duplicate suppression, and the duplicates, held-out scenes."""
    rows = []
    for v in _present(results):
        if v == "oracle-direct":
            continue
        plain = _cells(results, v, "test", [("f5", 3), ("duplicates_per_image", 2)])
        dedup = _cells(results, v, "test+dedup", [("f5", 3)])
        rows.append([LABELS[v], plain[0], dedup[0], plain[1]])
    return Table(
        "Duplicate suppression (5°, 0.02 of the scene scale), held-out scenes",
        ["Method", "F@5°", "F@5°, suppressed", "duplicate pairs/img"],
        rows,
    )


def view_tables(results: list[dict]) -> list[Table]:
    """Held-out metrics by view type, SymmetryHead against Direct."""
    variants = [v for v in ("symmetryhead", "direct") if v in _present(results)]
    groups: list[str] = []
    for r in results:
        for g in r.get("test_by_view", {}):
            if g not in groups:
                groups.append(g)
    out = []
    metrics = (("geo", 2, "Geodesic (°) ↓"), ("f5", 3, "F@5° ↑"), ("dense", 3, "E_dense ↓"))
    for metric, digits, name in metrics:
        rows = []
        for g in groups:
            views = [r["test_by_view"][g] for r in results if g in r.get("test_by_view", {})]
            row = [f"{g} ({views[0]['n_images']})"]
            for v in variants:
                by = [r["test_by_view"][g] for r in results if r["variant"] == v]
                row.append(_ms([e[metric] for e in by if "n_images" in e], digits))
            rows.append(row)
        header = ["view type (images)", *(LABELS[v] for v in variants)]
        out.append(Table(f"{name} by view type, held-out scenes", header, rows))
    return out


def oracle_tables(doc: dict[str, Any]) -> list[Table]:
    """The oracle runs, the exact-map fits and the residuals that explain them."""
    results = doc["results"]
    cols = [("geo", 2), ("f5", 3), ("dense", 3)]
    header = ["Geodesic (°) ↓", "F@5° ↑", "E_dense ↓"]
    rows = []
    for v, label in (
        ("w-gt-targets", "w/ GT targets, fitted on GT points"),
        ("oracle-direct", "Direct, GT frame"),
    ):
        if any("oracle-test" in r for r in results if r["variant"] == v):
            rows.append([label, *_cells(results, v, "oracle-test", cols)])
    out = [
        Table("Oracle runs: the GT point map and frame, held-out scenes", ["Method", *header], rows)
    ]
    fits = [b["exact_fits"] for b in doc.get("backbones", [])]
    if fits:
        rows = [[name, *(_ms([f[name][k] for f in fits], d) for k, d in cols)] for name in fits[0]]
        out.append(
            Table(
                "Exact target maps, nothing trained, held-out scenes",
                ["Targets, fit", *header],
                rows,
            )
        )
    res = [(r["variant"], r["test_residuals"]) for r in results if "test_residuals" in r]
    if res:
        gaps = {
            r["seed"]: r["test_residuals"]["pred_vs_gt_targets"]
            for r in results
            if "test_residuals" in r
        }
        rows = []
        for v in _present(results):
            vals = [x for name, x in res if name == v]
            if vals:
                keys = ("vs_pred_point_targets", "vs_gt_point_targets")
                auc = _ms([x.get("logit_auc", math.nan) for x in vals], 2)
                rows.append([LABELS[v], *(_ms([x[k] for x in vals], 3) for k in keys), auc])
        out.append(
            Table(
                "Mean |ŝ − g| of the matched maps, held-out scenes",
                ["Method", "g on predicted points", "g on GT points", "logit AUC"],
                rows,
                f"The two kinds of target differ by {_ms(list(gaps.values()), 3)} on average. "
                "Logit AUC: how well the logits rank the queries that the matching picks "
                "(against the variant's own targets) above the others.",
            )
        )
    return out


def alignment_table(doc: dict[str, Any]) -> Table:
    """The backbone's point error and the similarity of Eq. 2, per seed (held-out scenes)."""
    rows = []
    for b in doc.get("backbones", []):
        a = b["alignment"]
        rows.append(
            [
                str(b["seed"]),
                f"{a['point_error']:.3f}",
                f"{a['variance_ratio']:.2f}",
                f"{a['scale']:.2f} ± {a['scale_std']:.2f}",
                f"{a['rotation_deg']:.1f}",
            ]
        )
    return Table(
        "The backbone's point maps and the similarity of Eq. 2, held-out scenes",
        ["seed", "‖x̂ − x‖", "Var x̂ / Var x", "scale", "rotation (°)"],
        rows,
        "‖x̂ − x‖: mean distance of the predicted to the GT points (before alignment); "
        "Var: total variance of the valid points; scale and rotation of the fitted similarity "
        "(mean over images).",
    )


def curve_trend(curve: dict[str, list[float]], key: str) -> float:
    """Change of a learning curve over its last half, per 1000 steps (least squares)."""
    steps = np.asarray(curve["step"], float)
    vals = np.asarray(curve[key], float)
    if steps.size == 0:
        return math.nan
    ok = (steps >= steps[-1] / 2) & np.isfinite(vals)
    if ok.sum() < 2:
        return math.nan
    return float(np.polyfit(steps[ok], vals[ok], 1)[0] * 1000)


def _trend(values: list[float], digits: int) -> str:
    """Mean slope and how many seeds' curves are still falling."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return "—"
    return f"{v.mean():+.{digits}f} ({int((v < 0).sum())}/{v.size})"


def curve_table(results: list[dict]) -> Table:
    """Validation Geo and E_dense at the end of training, and their slope over the last half."""
    rows = []
    for v in _present(results):
        rs = [r for r in results if r["variant"] == v and r.get("curve", {}).get("step")]
        if not rs:
            continue
        rows.append(
            [
                LABELS[v],
                _ms([r["curve"]["geo"][-1] for r in rs], 2),
                _trend([curve_trend(r["curve"], "geo") for r in rs], 2),
                _ms([r["curve"]["dense"][-1] for r in rs], 3),
                _trend([curve_trend(r["curve"], "dense") for r in rs], 3),
            ]
        )
    return Table(
        "Learning curves, validation scenes: the last value, and the slope per 1000 steps over "
        "the last half of training (seeds still falling)",
        ["Method", "Geo (°)", "slope", "E_dense", "slope"],
        rows,
    )


def paper_table() -> Table:
    """The paper's rows (ArchSym test set, VGGT-1B)."""
    rows = [[n, *(f"{x:.2f}" for x in v)] for n, v in PAPER.items()]
    header = ["Method", "Geodesic (°)", "F@1°", "F@5°", "F@15°", "E_dense"]
    return Table("The paper's Table 1 and Table A2 (ArchSym test set, VGGT-1B)", header, rows)


def tables(doc: dict[str, Any]) -> list[Table]:
    """Every table of the report, from the content of ``results.json``.

    Each has at most three columns of mean ± std with three decimals (or four with two), so
    that it fits the documentation's text column (``docs/make_detection_results.py`` checks).
    """
    results = doc["results"]
    test = default_key(doc, "test")
    out = [
        method_table(results, "Held-out scenes, default thresholds",
                     ["Geodesic (°) ↓", "F@5° ↑", "E_dense ↓"],
                     [("geo", 2), ("f5", 3), ("dense", 3)], test),
        method_table(results, "F@1°, F@15° and planes per image, held-out scenes",
                     ["F@1° ↑", "F@15° ↑", "planes/img"],
                     [("f1", 3), ("f15", 3), ("planes_per_image", 2)], test),
        method_table(results, "Precision and recall, held-out scenes",
                     ["P@5°", "R@5°", "P@15°", "R@15°"],
                     [("precision@5", 2), ("recall@5", 2), ("precision@15", 2),
                      ("recall@15", 2)], test),
        method_table(results, "Planes per image, held-out scenes",
                     ["predicted", "GT", "visible GT"],
                     [("planes_per_image", 2), ("gt_per_image", 2),
                      ("visible_gt_per_image", 2)], test),
        method_table(results, "The two halves of the geodesic distance, held-out scenes",
                     ["exactness (°)", "completeness (°)"],
                     [("exactness", 2), ("completeness", 2)], test),
        paper_table(),
    ]  # fmt: skip
    if any("val@logit=0" in r for r in results):  # not in --quick runs
        out += [sweep_table(results, "val"), sweep_table(results, "test")]
    # the view breakdown, suppression, confidence sweep, learning curves and oracle runs were
    # scored at the run's own logit threshold
    at_run = [dedup_table(results)]
    if any(r["variant"] == "symmetryhead" and "val@2.0" in r for r in results):
        at_run.append(conf_table(results, "val"))
    at_run += view_tables(results)
    at_run.append(curve_table(results))
    at_run += oracle_tables(doc)[:1]
    for t in at_run:
        t.title = _at_run_logit(doc, t.title)
    out += at_run
    out += oracle_tables(doc)[1:]
    out.append(alignment_table(doc))
    return [t for t in out if t.rows]


def markdown(table: Table) -> str:
    """A table as Markdown."""
    lines = [f"**{table.title}**", "", "| " + " | ".join(table.header) + " |"]
    lines.append("|---|" + "---:|" * (len(table.header) - 1))
    lines += ["| " + " | ".join(row) + " |" for row in table.rows]
    if table.note:
        lines += ["", table.note]
    return "\n".join(lines)


def histogram_text(results: list[dict], variant: str, key: str = "test") -> str:
    """Predicted planes per image against visible and all GT planes, summed over seeds."""
    rows = [r[key]["hist"] for r in results if r["variant"] == variant]
    if not rows:
        return ""
    total = {k: np.sum([h[k] for h in rows], axis=0).astype(int).tolist() for k in rows[0]}
    return (
        f"{LABELS[variant]}, images with k = 0..{len(total['planes']) - 1} planes (all seeds): "
        f"predicted {total['planes']}, GT {total['gt']}, visible GT {total['visible_gt']}"
    )


def report(doc: dict[str, Any]) -> str:
    """The study's Markdown report from its ``results.json`` content."""
    results, seeds = doc["results"], doc["seeds"]
    text = (
        f"Held-out {doc.get('test_label', 'synthetic')} scenes ({doc['n_test_images']} images, "
        f"{doc['n_test_scenes']} "
        f"scenes), mean ± std over seeds {seeds}; Eq. 9 thresholds logit > "
        f"{DEFAULT_LOGIT_THRESHOLD:g}, confidence >= {DEFAULT_CONF_THRESHOLD:g}.\n"
    )
    if _run_logit(doc) != DEFAULT_LOGIT_THRESHOLD:
        text += (
            f"\nThis run used logit > {_run_logit(doc):g}; the tables at the default read "
            f"its sweep entries ``test@logit={DEFAULT_LOGIT_THRESHOLD:g}``.\n"
        )
    for t in tables(doc):
        text += "\n" + markdown(t) + "\n"
    for v in ("symmetryhead", "direct"):
        hist = histogram_text(results, v, default_key(doc, "test"))
        if hist:
            text += f"\n{hist}\n"
    for v in ("symmetryhead", "direct"):
        if any(r["variant"] == v and "val@logit=0" in r for r in results):
            lt = best_logit(results, v)
            own = _cells(results, v, f"test@logit={lt:g}", [("f5", 3), ("planes_per_image", 2)])
            text += (
                f"\n{LABELS[v]}: the rule of DEFAULT_LOGIT_THRESHOLD (among the thresholds "
                f"within one seed-std of the best validation F@5, the count closest to the GT "
                f"count) picks logit > {lt:g}; there, held-out F@5 {own[0]}, {own[1]} planes "
                f"per image\n"
            )
    stats = doc["sign_statistics"]
    steps = [r["seconds_per_step"] for r in results if r["variant"] == "symmetryhead"]
    text += (
        f"\nSign statistics (held-out views): with the annotation's sign, "
        f"{stats['pairs_opposite']:.1%} of the view pairs of the same plane see the camera on "
        f"opposite sides; {stats['near_camera']:.1%} of (view, plane) have the camera within "
        f"0.05 normalised units of the plane.\n"
    )
    if steps:
        text += f"\nSymmetryHead training: {np.mean(steps):.3f} s per step (one thread).\n"
    text += f"\ntotal {doc['elapsed_s']:.0f} s, load average {doc.get('loadavg', '?')}\n"
    return text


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


def plot_learning_curves(results: list[dict], path: Path) -> None:
    """Validation Geo and E_dense against the training step, per variant (mean over seeds).

    Drawn on a bare ``Figure`` (no pyplot, no backend switch), so that the figure the docs
    gallery keeps open stays open.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 3.6))
    axes = fig.subplots(1, 2)
    for v in _present(results):
        rs = [r for r in results if r["variant"] == v and r.get("curve", {}).get("step")]
        if not rs:
            continue
        steps = np.asarray(rs[0]["curve"]["step"])
        for ax, key in zip(axes, ("geo", "dense"), strict=True):
            vals = np.array([r["curve"][key] for r in rs], float)
            with warnings.catch_warnings():  # a step where no seed predicted a plane is NaN
                warnings.simplefilter("ignore", RuntimeWarning)
                mean = np.nanmean(vals, axis=0)
                lo, hi = np.nanmin(vals, axis=0), np.nanmax(vals, axis=0)
            (line,) = ax.plot(steps, mean, marker="o", ms=3, label=LABELS[v])
            if len(rs) > 1:
                ax.fill_between(steps, lo, hi, color=line.get_color(), alpha=0.15, lw=0)
    axes[0].set(title="Validation geodesic distance", xlabel="step", ylabel="Geo (°)")
    axes[1].set(title="Validation E_dense", xlabel="step", ylabel="E_dense")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def _config(args: argparse.Namespace) -> Config:
    """The run's sizes: the mode's, scaled by ``--double``, then the explicit overrides."""
    cfg = GALLERY if args.gallery else QUICK if args.quick else FULL
    if args.double:
        cfg = replace(
            cfg,
            train_scenes=2 * cfg.train_scenes,
            backbone_steps=2 * cfg.backbone_steps,
            head_steps=2 * cfg.head_steps,
        )
    overrides = {
        "size": args.size,
        "train_scenes": args.train_scenes,
        "views": getattr(args, "views", None),
        "backbone_steps": args.backbone_steps,
        "head_steps": args.head_steps,
    }
    return replace(cfg, **{k: v for k, v in overrides.items() if v is not None})


def _loadavg() -> str:
    """The 1, 5 and 15 minute load averages (Linux), for the record beside the timings."""
    path = Path("/proc/loadavg")
    return " ".join(path.read_text().split()[:3]) if path.exists() else "?"


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer; got {value}")
    return value


def _size(text: str) -> int:
    value = _positive(text)
    if value % 14:
        raise argparse.ArgumentTypeError(f"must be a multiple of 14 (the patch size); got {value}")
    return value


def parse_args(argv: list[str] | None) -> tuple[argparse.Namespace, argparse.ArgumentParser]:
    """The command line (see the module docstring)."""
    ap = argparse.ArgumentParser(description="Train SymmetryHead, Direct and the ablations.")
    ap.add_argument("--quick", action="store_true", help="CI mode: one seed, short training")
    ap.add_argument(
        "--gallery",
        action="store_true",
        help="the docs gallery's run: tiny setting, seed 0, SymmetryHead only, in this process, "
        "training curves as a figure (output in a temporary folder unless --out is given)",
    )
    ap.add_argument("--out", type=Path, default=None, help="default: train_detector_out")
    ap.add_argument("--seeds", type=int, nargs="+", default=None, help="default: 0 (quick), 0 1 2")
    ap.add_argument("--variants", nargs="+", choices=VARIANTS, default=list(VARIANTS))
    ap.add_argument("--workers", type=int, default=2, help="parallel processes (1 thread each)")
    ap.add_argument(
        "--double",
        action="store_true",
        help="2x the training scenes and 2x the training steps (backbone and heads)",
    )
    ap.add_argument("--size", type=_size, help="image size (a multiple of 14)")
    ap.add_argument("--train-scenes", type=_positive, help="training scenes per building kind")
    ap.add_argument("--views", type=_positive, help="rendered views per synthetic scene")
    ap.add_argument("--backbone-steps", type=_positive, help="stage A steps")
    ap.add_argument("--head-steps", type=_positive, help="stage B steps per head")
    ap.add_argument(
        "--data",
        type=Path,
        action="append",
        default=[],
        metavar="DIR",
        help="a dataset folder (symplane.dataset) to train on (its train split) and validate on "
        "(its val split); repeatable; default: render the synthetic scenes into one first",
    )
    ap.add_argument(
        "--test",
        type=Path,
        action="append",
        default=[],
        metavar="DIR",
        help="a dataset folder to evaluate on (every sample); repeatable; default: the test "
        "split of the --data folders",
    )
    ap.add_argument(
        "--leave-out",
        action="append",
        default=[],
        metavar="SCENE/NAME",
        help="move this sample (or every sample of SCENE) of the --data folders from training "
        "to the held-out set; repeatable",
    )
    ap.add_argument(
        "--leave-one-out",
        type=Path,
        metavar="DIR",
        help="a dataset of real scenes: compare training on the synthetic data alone with "
        "training on it plus DIR, on held-out synthetic scenes and on DIR's frames, each "
        "frame held out in turn (one run per frame); writes loo.md and loo.json",
    )
    ap.add_argument(
        "--sampler",
        choices=("steps", "epochs"),
        default="steps",
        help="batches: a fresh draw of the global batch per step (the study's), or shuffled "
        "epochs of torch's DistributedSampler",
    )
    ap.add_argument(
        "--report", type=Path, help="only rewrite results.md from this results.json, no training"
    )
    return ap.parse_args(argv), ap


def _check_args(args: argparse.Namespace, ap: argparse.ArgumentParser) -> None:
    if args.workers < 1:
        ap.error(f"--workers must be >= 1; got {args.workers}")
    if len(set(args.seeds)) != len(args.seeds) or min(args.seeds) < 0:
        ap.error(f"--seeds must be distinct non-negative integers; got {args.seeds}")
    for folder in [*args.data, *args.test] + ([args.leave_one_out] if args.leave_one_out else []):
        if not (folder / "index.json").is_file():
            ap.error(f"{folder} is not a dataset folder (no index.json)")
    if args.leave_one_out is not None and args.leave_out:
        ap.error("--leave-one-out chooses the held-out frames itself; drop --leave-out")
    if args.leave_one_out is not None and "symmetryhead" not in args.variants:
        ap.error("--leave-one-out compares SymmetryHead: keep it in --variants")
    try:
        args.out.mkdir(parents=True, exist_ok=True)
        probe = args.out / f".write-test-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        ap.error(f"--out {args.out} is not writable: {err}")


def _shared_work_dir(out: Path) -> Path:
    """A fresh work folder in ``out``, made by rank 0 and known to every rank."""
    rank, world = dist_info()
    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)  # --leave-one-out's runs go to subfolders
    path = [str(Path(tempfile.mkdtemp(prefix=".work-", dir=out))) if rank == 0 else ""]
    if world > 1:
        dist.broadcast_object_list(path, src=0)
    return Path(path[0])


def _left_out(key: str, leave: set[str]) -> bool:
    """Whether the sample ``scene/name`` is left out (by its key or its scene)."""
    return key in leave or key.split("/", 1)[0] in leave


def gather_data(
    train_dirs: list[Path],
    test_dirs: list[Path],
    leave: set[str],
    cfg: Config,
    extra_train: tuple[Path, ...] = (),
    extra_test: tuple[Path, ...] = (),
) -> dict[str, list[dict[str, Any]]]:
    """Training, validation and held-out records from dataset folders (one code path).

    Training: the ``train`` split of each ``--data`` folder (and every sample of the
    ``extra_train`` folders); validation: their ``val`` split (the held-out set when none has
    one); held-out: every sample of the ``--test`` folders, or the ``test`` split of the
    ``--data`` folders, plus every sample of ``extra_test``, plus the left-out samples.
    """
    train, val, test, moved = [], [], [], []
    for d in extra_train:
        for rec in load_records(d, None, cfg):
            (moved if _left_out(rec["key"], leave) else train).append(rec)
    for d in extra_test:
        test += load_records(d, None, cfg)
    for d in train_dirs:
        for rec in load_records(d, "train", cfg):
            (moved if _left_out(rec["key"], leave) else train).append(rec)
        for rec in load_records(d, "val", cfg):
            (moved if _left_out(rec["key"], leave) else val).append(rec)
        if not test_dirs:
            test += load_records(d, "test", cfg)
    for d in test_dirs:
        test += load_records(d, None, cfg)
    test += moved
    if not train or not test:
        raise SystemExit(f"no {'training' if not train else 'held-out'} samples in the data")
    return {"train": train, "val": val or test, "test": test}


def run_study(
    args: argparse.Namespace,
    cfg: Config,
    seeds: list[int],
    out: Path,
    train_dirs: list[Path] | None,
    test_dirs: list[Path],
    leave: set[str],
    extra_train: tuple[Path, ...] = (),
    extra_test: tuple[Path, ...] = (),
) -> dict[str, Any]:
    """One study: data, backbones, heads, scores; ``out``'s results written by rank 0.

    Returns the document, with the held-out per-image records (``_records``, not written).
    """
    rank, _ = dist_info()
    os.environ["SEEDS"] = json.dumps(seeds)
    t0 = time.time()
    load_start = _loadavg()
    command = " ".join(
        [
            "python",
            "examples/train_detector.py",
            *(args.argv if args.argv is not None else sys.argv[1:]),
        ]
    )
    kinds = list(SCENE_KINDS)
    work = _shared_work_dir(out)
    try:
        if train_dirs is None:  # the synthetic scenes, rendered into the format first
            if rank == 0:
                synthetic_dataset(work / "synthetic", cfg, kinds)
            barrier()
            train_dirs = [work / "synthetic"]
        data = gather_data(train_dirs, test_dirs, leave, cfg, extra_train, extra_test)
        stats = sign_statistics(data["test"])
        if rank == 0:
            torch.save(data, work / "data.pt")
        barrier()
        mode = "gallery" if args.gallery else "quick" if args.quick else "full"
        sources = sorted({r["source"] for r in data["test"]})
        n_scenes = {k: len({r["scene"] for r in v}) for k, v in data.items()}
        if rank == 0:
            print(
                f"{mode} run{' (2x)' if args.double else ''}, seeds {seeds}, variants "
                f"{args.variants}: {len(data['train'])} training images (+{cfg.augment_copies} "
                f"augmented copies each) from {n_scenes['train']} scenes, {len(data['val'])} "
                f"validation and {len(data['test'])} held-out images from other scenes, "
                f"{cfg.size}×{cfg.size}, {cfg.backbone_steps} + {cfg.head_steps} steps "
                f"({time.time() - t0:.0f} s)",
                flush=True,
            )
        cfg_d = asdict(cfg)
        backbones, results = run_all(work, seeds, args.variants, cfg_d, args.workers, t0)
        records = {(r["seed"], r["variant"]): r.pop("test_records", None) for r in results}
        for r in results:
            r.pop("val_records", None)
        doc = {
            "config": cfg_d,
            "mode": mode,
            "double": bool(args.double),
            "seeds": seeds,
            "elapsed_s": time.time() - t0,
            "command": command,
            "loadavg_start": load_start,
            "loadavg": _loadavg(),
            "defaults": {
                "logit_threshold": DEFAULT_LOGIT_THRESHOLD,
                "conf_threshold": DEFAULT_CONF_THRESHOLD,
                "neg_weight": NEG_WEIGHT,
            },
            "data": {
                "train": [
                    str(d) for d in [*train_dirs, *extra_train] if not str(d).startswith(str(work))
                ],
                "test": [str(d) for d in [*test_dirs, *extra_test]],
                "left_out": sorted(leave),
            },
            "test_label": "synthetic"
            if sources == ["synthetic"]
            else "synthetic and real"
            if len(sources) > 1
            else "real",
            "n_test_images": len(data["test"]),
            "n_test_scenes": n_scenes["test"],
            "sign_statistics": stats,
            "backbones": backbones,
            "results": results,
        }
        if rank == 0:
            text = report(doc)
            print()
            print(text)
            # outputs are written only now that the whole run has succeeded
            curves = work / "curves.json"
            if not args.quick:
                if curves.exists():
                    plot_curves(
                        json.loads(curves.read_text()), out / "curves.png", not args.gallery
                    )
                plot_learning_curves(results, out / "learning_curves.png")
            (out / "results.json").write_text(json.dumps(doc, indent=1))
            (out / "results.md").write_text(text)
            if (work / "detector.pt").exists():
                (work / "detector.pt").replace(out / "detector.pt")
            print(f"wrote {out / 'results.md'}, results.json, detector.pt")
        doc["_records"] = records
        return doc
    finally:
        barrier()
        if rank == 0:
            shutil.rmtree(work, ignore_errors=True)


def main(argv: list[str] | None = None) -> None:
    """Data, backbones, every head variant, evaluation, the tables (under torchrun: DDP)."""
    args, ap = parse_args(argv)
    args.argv = argv
    if args.report is not None:
        doc = json.loads(args.report.read_text())
        text = report(doc)
        print(text)
        (args.report.parent / "results.md").write_text(text)
        return
    if args.gallery:
        args.seeds, args.variants, args.workers = [0], ["symmetryhead"], 1
    if args.out is None:
        default = Path("train_detector_out")
        args.out = Path(tempfile.mkdtemp(prefix="train_detector_")) if args.gallery else default
    if args.seeds is None:
        args.seeds = [0] if args.quick else [0, 1, 2]
    _check_args(args, ap)
    distributed = "RANK" in os.environ and "WORLD_SIZE" in os.environ  # started by torchrun
    if distributed:
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
        args.workers = 1  # the ranks are the parallelism
    try:
        cfg = replace(_config(args), sampler=args.sampler)
        train_dirs = list(args.data) or None
        if args.leave_one_out is None:
            run_study(args, cfg, args.seeds, args.out, train_dirs, args.test, set(args.leave_out))
        else:
            leave_one_out(args, cfg, train_dirs)
    finally:
        if distributed:
            dist.destroy_process_group()


LOO_METRICS = (("geo", "Geodesic (°) ↓", 2), ("f5", "F@5° ↑", 3), ("dense", "E_dense ↓", 3))


def _protocol(records: list[Any]) -> dict[str, float]:
    """Geo, F@5 and E_dense of per-image records: per-scene medians, then the scene mean."""
    o = summarize(records).overall
    return {
        "geo": float(o.geodesic.value),
        "f5": float(np.asarray(o.fscore, float)[1]),
        "dense": float(o.dense.value) if o.dense is not None else math.nan,
    }


def leave_one_out(args: argparse.Namespace, cfg: Config, train_dirs: list[Path] | None) -> None:
    """Synthetic only against synthetic + real, on held-out synthetic and real frames.

    Run 1 trains on the synthetic data (the ``--data`` folders, or the rendered scenes) and is
    evaluated on their held-out scenes and on every frame of the real dataset. Run ``k + 1``
    trains on the synthetic data plus every real frame but the ``k``-th, and is evaluated on
    the held-out synthetic scenes and on frame ``k``. The real frames' scores of runs
    ``2..n+1`` are pooled before the protocol's aggregation (per-scene median, then the mean
    over scenes), so that each frame is scored by the model that never saw it. Per seed, then
    mean ± std over seeds; written to ``loo.md`` and ``loo.json``.
    """
    real = args.leave_one_out
    index = read_dataset(real)
    keys = [f"{r.scene}/{r.name}" for r in index.samples]
    rank, _ = dist_info()
    base = run_study(
        args,
        cfg,
        args.seeds,
        args.out / "synthetic-only",
        train_dirs,
        [],
        set(),
        extra_test=(real,),
    )
    folds = [
        run_study(
            args,
            cfg,
            args.seeds,
            args.out / f"fold-{k}",
            train_dirs,
            [],
            {key},
            extra_train=(real,),
        )
        for k, key in enumerate(keys)
    ]
    table: dict[str, dict[str, list[float]]] = {}
    for label in ("synthetic only", "synthetic + real"):
        for split in ("synthetic", "real"):
            for m, _, _ in LOO_METRICS:
                table.setdefault(label, {})[f"{split}:{m}"] = []
    for seed in args.seeds:
        recs = base["_records"][(seed, "symmetryhead")]
        for split in ("synthetic", "real"):
            sel = [r for r, src in recs if src == split]
            for m, v in _protocol(sel).items():
                table["synthetic only"][f"{split}:{m}"].append(v)
        real_recs = [
            r for d in folds for r, src in d["_records"][(seed, "symmetryhead")] if src == "real"
        ]
        synth = [
            _protocol([r for r, src in d["_records"][(seed, "symmetryhead")] if src == "synthetic"])
            for d in folds
        ]
        for m, v in _protocol(real_recs).items():
            table["synthetic + real"][f"real:{m}"].append(v)
        for m, _, _ in LOO_METRICS:
            table["synthetic + real"][f"synthetic:{m}"].append(
                float(np.mean([x[m] for x in synth]))
            )
    if rank != 0:
        return
    header = [
        "Training data",
        *(f"{n}, {s}" for s in ("synthetic", "real") for _, n, _ in LOO_METRICS),
    ]
    rows = [
        [
            label,
            *(
                _ms(table[label][f"{s}:{m}"], d)
                for s in ("synthetic", "real")
                for m, _, d in LOO_METRICS
            ),
        ]
        for label in table
    ]
    t = Table(
        f"SymmetryHead, synthetic only against synthetic + real ({real.name}, each of its "
        f"{len(keys)} frames held out in turn), mean ± std over seeds {args.seeds}",
        header,
        rows,
        "synthetic: held-out synthetic scenes (for synthetic + real, the mean over the folds); "
        "real: every real frame, each scored by the run that did not train on it, per-scene "
        "median then the mean over scenes.",
    )
    text = markdown(t) + f"\n\n{len(keys) + 1} runs, load average {_loadavg()}\n"
    print(text)
    (args.out / "loo.md").write_text(text)
    (args.out / "loo.json").write_text(json.dumps({"table": table, "frames": keys}, indent=1))


def run_all(
    work: Path, seeds: list[int], variants: list[str], cfg_d: dict, workers: int, t0: float
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Backbones (one per seed) then every (seed, variant) head, in parallel processes.

    Returns the backbones' summaries (by seed) and the heads' results.
    """
    backbones: list[dict[str, Any]] = []
    results: list[dict[str, Any]] = []
    if workers == 1:  # in this process: also where spawned workers cannot import __main__
        for s in seeds:
            b, rs = _run_seed(work, s, variants, cfg_d, t0)
            backbones.append(b)
            results += rs
    else:
        ctx = mp.get_context("spawn")
        # workers × threads <= cores: oversubscribed BLAS threads wait on each other
        threads = max(1, (os.cpu_count() or 1) // workers)
        # the slow SDF heads first, so that the pool stays busy to the end
        order = sorted(variants, key=lambda v: v in ("direct", "oracle-direct", "wo-film"))
        with ProcessPoolExecutor(
            max_workers=workers, mp_context=ctx, initializer=_limit_threads, initargs=(threads,)
        ) as pool:
            pending = {pool.submit(backbone_task, str(work), s, cfg_d): s for s in seeds}
            heads = []
            for f in as_completed(pending):  # a seed's heads start once its backbone is done
                r = f.result()
                backbones.append(_backbone_done(r, t0))
                heads += [pool.submit(head_task, str(work), r["seed"], v, cfg_d) for v in order]
            for f in as_completed(heads):
                results.append(_head_done(f.result(), t0))
    backbones.sort(key=lambda b: b["seed"])
    results.sort(key=lambda r: (VARIANTS.index(r["variant"]), r["seed"]))
    return backbones, results


def _backbone_done(r: dict[str, Any], t0: float) -> dict[str, Any]:
    if dist_info()[0] != 0:
        return r
    a = r["alignment"]
    print(
        f"stage A seed {r['seed']}: point error {r['point_error']:.3f} (held-out "
        f"{a['point_error']:.3f}; similarity scale {a['scale']:.2f}, rotation "
        f"{a['rotation_deg']:.1f}°) ({r['time']:.0f} s; {time.time() - t0:.0f} s total)",
        flush=True,
    )
    return r


def _limit_threads(threads: int) -> None:
    """Pool worker initializer: BLAS/OpenMP (threadpoolctl) and torch at ``threads`` threads."""
    threadpool_limits(limits=threads)
    torch.set_num_threads(threads)


def _head_done(r: dict[str, Any], t0: float) -> dict[str, Any]:
    """Print one finished head's held-out scores; drop its training log."""
    r.pop("log", None)
    if dist_info()[0] != 0:
        return r
    t = r.get("test", {})
    print(
        f"  seed {r['seed']} {r['variant']:>15}: geo {t.get('geo', math.nan):6.2f}  "
        f"F@5 {t.get('f5', math.nan):.3f}  E_dense {t.get('dense', math.nan):.4f}  "
        f"planes {t.get('planes_per_image', math.nan):.2f}/{t.get('gt_per_image', math.nan):.2f}"
        f"  ({r['time']:.0f} s; {time.time() - t0:.0f} s total)",
        flush=True,
    )
    return r


def _run_seed(
    work: Path, seed: int, variants: list[str], cfg_d: dict, t0: float
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """One seed's backbone and heads, one after the other in this process."""
    threads = torch.get_num_threads()  # the tasks set 1 thread (for a pool); restore it after
    try:
        b = _backbone_done(backbone_task(str(work), seed, cfg_d), t0)
        return b, [_head_done(head_task(str(work), seed, v, cfg_d), t0) for v in variants]
    finally:
        torch.set_num_threads(threads)


if __name__ == "__main__":
    # The docs gallery (docs/conf.py sets SYMPLANE_GALLERY) runs the tiny setting.
    main(["--gallery"] if os.environ.get("SYMPLANE_GALLERY") else None)
