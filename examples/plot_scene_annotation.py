"""
Scene annotations: clustering candidate planes and scoring a prediction
=======================================================================

Noisy candidate mirror planes (as image matching would produce them) are generated around a
few true planes, with outliers and random normal signs. :func:`symplane.cluster.cluster_planes`
groups them with a sign-invariant DBSCAN, the cluster centres become the scene's annotation, and
a prediction is scored against it with :mod:`symplane.metrics`.
"""

# %%
# Candidates around four true planes
# ----------------------------------
import math

import matplotlib.pyplot as plt
import numpy as np

from symplane import Plane
from symplane.cluster import cluster_planes, complete_dihedral
from symplane.metrics import evaluate, summarize

rng = np.random.default_rng(0)
angles = np.radians([0.0, 45.0, 90.0, 135.0])  # four of the planes of a 4-fold group
true = Plane(np.stack([np.cos(angles), np.sin(angles), np.zeros(4)], axis=1), np.zeros(4))
k = rng.integers(0, 3, 300)  # only three of them are seen in the images
normals = np.asarray(true.normal)[k] + math.radians(0.7) * rng.normal(size=(300, 3))
offsets = 0.01 * rng.normal(size=300)
normals = np.vstack([normals, rng.normal(size=(60, 3))])  # outliers
offsets = np.concatenate([offsets, rng.uniform(-1, 1, 60)])
signs = rng.choice([-1.0, 1.0], len(offsets))
candidates = Plane(normals * signs[:, None], offsets * signs)

# %%
# Cluster them
# ------------
clusters = cluster_planes(candidates, angle_eps_deg=2.5, offset_eps=0.05, min_samples=8, scale=1.0)
print(f"{len(clusters)} clusters, {len(clusters.noise)} noise candidates")
for c in clusters:
    print(f"  support {c.support:5.0f}  normal {np.round(c.plane.normal, 3)}")

# %%
# Normals on the sphere (sign-canonicalised), coloured by cluster
# ----------------------------------------------------------------
canon = np.asarray(candidates.canonical().normal)
lon = np.degrees(np.arctan2(canon[:, 1], canon[:, 0]))
lat = np.degrees(np.arcsin(np.clip(canon[:, 2], -1, 1)))
fig, ax = plt.subplots(figsize=(6, 3.5))
ax.scatter(lon[clusters.noise], lat[clusters.noise], s=6, c="lightgray", label="noise")
for r, c in enumerate(clusters):
    ax.scatter(lon[c.members], lat[c.members], s=8, label=f"cluster {r}")
ax.set_xlabel("longitude (°)")
ax.set_ylabel("latitude (°)")
ax.legend(fontsize=7)
fig.tight_layout()

# %%
# Complete the 4-fold group: the missing plane at 135° is added
# --------------------------------------------------------------
completion = complete_dihedral(clusters.planes, angle_tol_deg=1.5, distance_tol=0.05)
print("order", completion.groups[0].order, "added", np.round(completion.added.normal, 3))

# %%
# Score a prediction against the annotation
# -----------------------------------------
annotation = completion.planes
visible = np.array([True, True, True, False])[: len(annotation)]
pred = Plane(np.asarray(true.normal)[[0, 1, 1]] + 0.01 * rng.normal(size=(3, 3)), 0.0)
pts = rng.normal(size=(2000, 3))
rec = evaluate(pred, annotation, visible=visible, points=pts, scene="tomb", image="img0")
print(summarize([rec]).to_markdown("example"))
