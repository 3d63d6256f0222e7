"""
Planes from predicted signed distances
======================================

A symmetry detector predicts, for every pixel, a 3D point and its signed distance to each
symmetry plane. :func:`~symplane.fit_plane_to_sdf` recovers each plane exactly (unit normal,
global optimum, batched over instances) from those two maps. Here the maps come from a
synthetic depth image and are corrupted by noise; the confidence weights down-weight the
noisiest pixels.
"""

# %%
import matplotlib.pyplot as plt
import numpy as np

from symplane import Plane, fit_plane_to_sdf, sdf_map

rng = np.random.default_rng(2)
h, w = 96, 128
# A point map of a tilted wall with a bump, seen by a camera at the origin (z forward).
v, u = np.mgrid[0:h, 0:w]
x, y = (u - w / 2) / 80.0, (v - h / 2) / 80.0
z = 4.0 + 0.8 * x + 0.3 * np.exp(-((x - 0.2) ** 2 + y**2) * 20)
point_map = np.stack([x * z, y * z, z], axis=-1)

planes = Plane([[1.0, 0.0, 0.2], [0.0, 1.0, 0.1]], [-0.3, 0.2])  # two symmetry planes
exact = sdf_map(point_map, planes)  # (2, H, W)
noise = rng.normal(size=exact.shape) * rng.uniform(0.0, 0.3, size=exact.shape)
predicted = exact + noise
confidence = 1.0 / (0.05 + np.abs(noise))  # an oracle confidence, for illustration

flat_points = point_map.reshape(-1, 3)
fit = fit_plane_to_sdf(flat_points, predicted.reshape(2, -1), weights=confidence.reshape(2, -1))
for m in range(2):
    print(
        f"plane {m}: {float(fit[m].angle_to(planes[m])):.3f}° and "
        f"{float(fit[m].offset_difference(planes[m])):.4f} from the truth"
    )

# %%
# Predicted maps (top) and the maps of the fitted planes (bottom): the fit averages the noise
# away while keeping the normal exactly unit length.
fig, axes = plt.subplots(2, 2, figsize=(8, 5.5), constrained_layout=True)
refit = sdf_map(point_map, fit)
for m in range(2):
    vmax = np.abs(exact[m]).max()
    for row, img, title in ((0, predicted[m], "predicted"), (1, refit[m], "fitted plane")):
        im = axes[row, m].imshow(img, cmap="RdBu", vmin=-vmax, vmax=vmax)
        axes[row, m].contour(img, levels=[0.0], colors="k", linewidths=1.0)
        axes[row, m].set_title(f"plane {m}: {title}")
        axes[row, m].axis("off")
    fig.colorbar(im, ax=axes[:, m], shrink=0.8, label="signed distance")
plt.show()
