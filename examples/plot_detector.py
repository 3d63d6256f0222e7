"""
Signed-distance maps, confidence and extracted planes of a SymmetryHead
========================================================================

:class:`~symplane.torch.SymmetryHead` predicts, for each of its instance queries, a map of the
signed distance from every pixel's 3D point to one symmetry plane, a confidence map
(``≥ 1``) and a logit. Planes are then recovered exactly from those maps and the point map by
:func:`~symplane.torch.extract_planes` (the paper's Eq. 9: queries with a positive logit,
pixels with confidence at least 2, an unweighted fit).

To stay within a few seconds this example does not train a detector across scenes (that is
``examples/train_detector.py``): a tiny head sits on a frozen, randomly initialised toy
backbone and is fitted for a few seconds to the exact signed-distance targets of **one**
synthetic view (the renderer's camera-frame point map plays the role of the backbone's
predicted one). It shows what the outputs look like and how planes come out of them.
"""

# %%
# One synthetic view and its targets
# ----------------------------------
import matplotlib.pyplot as plt
import numpy as np
import torch

from symplane import Plane, sdf_map
from symplane.synthetic import make_scene, render_views
from symplane.torch import (
    SymmetryCriterion,
    SymmetryHead,
    SymmetryMatcher,
    TinyAggregator,
    extract_detections,
)

torch.manual_seed(0)
torch.set_num_threads(1)
size = 56
view = render_views(make_scene("hall", seed=3), 1, size=size, seed=3)[0]
visible = np.asarray(view.visible, bool)
valid = torch.from_numpy(view.valid)
# camera-frame points in VGGT's normalisation: mean distance of valid points to the camera = 1
pts = view.points_cam()
scale = float(np.linalg.norm(pts[view.valid], axis=1).mean())
points = torch.from_numpy(pts / scale).float()  # [H, W, 3]
truth = Plane(torch.from_numpy(view.planes_cam.normal[visible]).float(),
              torch.from_numpy(view.planes_cam.offset[visible] / scale).float())  # fmt: skip
target = sdf_map(points, truth, valid=valid)  # [N, H, W]
print(f"{truth.shape[0]} visible symmetry planes")

# %%
# A tiny head on a frozen toy backbone
# ------------------------------------
backbone = TinyAggregator(embed_dim=16, depth=4, num_heads=2).eval().requires_grad_(False)
image = torch.from_numpy(view.rgb).permute(2, 0, 1).float()[None, None] / 255.0
with torch.no_grad():
    tokens, start = backbone(image)
head = SymmetryHead(dim_in=32, num_queries=4, embed_dim=16, decoder_layers=1, num_heads=2,
                    ffn_dim=32, features=16, out_channels=(8, 8, 16, 16), film_mlp_hidden=16,
                    cls_hidden=8, intermediate_layer_idx=(0, 1, 2, 3))  # fmt: skip
criterion = SymmetryCriterion(SymmetryMatcher(num_points=None))
opt = torch.optim.Adam(head.parameters(), lr=3e-3)
steps = 600
sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)
for _ in range(steps):
    out = head(tokens, image, start)
    losses = criterion(out, [{"sdf": target, "valid": valid}])
    opt.zero_grad()
    losses["loss"].backward()
    opt.step()
    sched.step()
print(f"after {steps} steps: mean |ŝ − s| = {float(losses['l1_sdf']):.3f}")

# %%
# Predicted maps and extracted planes
# -----------------------------------
# Each column is one query. Matched queries reproduce a target's signed-distance map (zero on
# the symmetry plane: the white band), unmatched ones get a low score.
head.eval()
with torch.no_grad():
    out = head(tokens, image, start)
det = extract_detections(out, points[None], valid=valid[None])[0]
for k in range(det.planes.shape[0]):
    err = [float(det.planes[k].angle_to(truth[j])) for j in range(truth.shape[0])]
    print(f"query {int(det.query_index[k])}: score {float(det.scores[k]):.2f}, "
          f"{min(err):.2f}° from the nearest true plane")  # fmt: skip

m = out["sdf"].shape[1]
fig, axes = plt.subplots(3, m + 1, figsize=(2.3 * (m + 1), 7))
lim = float(np.percentile(target[:, valid].abs().numpy(), 95))  # colour range
axes[0, 0].imshow(view.rgb)
axes[0, 0].set_title("input")
for j in range(2):
    tj = target[j % truth.shape[0]].numpy()
    axes[1 + j, 0].imshow(np.where(view.valid, tj, np.nan), cmap="RdBu", vmin=-lim, vmax=lim)
    axes[1 + j, 0].set_title(f"target {j % truth.shape[0]}")
for i in range(m):
    s = out["sdf"][0, i].numpy()
    c = out["conf"][0, i].numpy()
    p = float(torch.sigmoid(out["logits"][0, i]))
    axes[0, i + 1].axis("off")
    axes[0, i + 1].text(0.5, 0.5, f"query {i}\np = {p:.2f}", ha="center", va="center")
    axes[1, i + 1].imshow(np.where(view.valid, s, np.nan), cmap="RdBu", vmin=-lim, vmax=lim)
    axes[1, i + 1].set_title("signed distance")
    axes[2, i + 1].imshow(np.where(view.valid, c, np.nan), cmap="viridis")
    axes[2, i + 1].set_title("confidence")
for ax in axes.ravel():
    ax.set_xticks([])
    ax.set_yticks([])
fig.tight_layout()
plt.show()
