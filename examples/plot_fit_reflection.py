"""
Fitting a symmetry plane to correspondences
===========================================

Pairs of points related by a mirror symmetry determine the mirror plane.
:func:`~symplane.fit_reflection` returns the global least-squares plane in closed form;
:func:`~symplane.fit_reflection_ransac` does the same when most pairs are wrong matches, as they
are when image features are matched against a flipped image.
"""

# %%
import matplotlib.pyplot as plt
import numpy as np

from symplane import Plane, fit_reflection, fit_reflection_ransac
from symplane.viz import plot_planes_3d

rng = np.random.default_rng(1)
truth = Plane.from_point_normal([0.2, 0.0, 0.0], [1.0, 0.15, -0.1])

# One half of a symmetric "facade": points on the positive side of the plane.
half = rng.uniform([0.3, -1.0, 0.0], [1.5, 1.0, 2.0], size=(400, 3))
half = truth.project(half) + np.abs(truth.signed_distance(half))[:, None] * truth.normal
mirror = truth.reflect(half)

# Correspondences with noise, and 60 % of them replaced by wrong matches.
src = mirror + 0.01 * rng.normal(size=mirror.shape)
dst = half + 0.01 * rng.normal(size=half.shape)
wrong = rng.permutation(len(src))[:240]
src[wrong] = rng.uniform(mirror.min(0), mirror.max(0), size=(240, 3))

naive = fit_reflection(src, dst)
robust = fit_reflection_ransac(src, dst, threshold=0.05, rng=0)
print(f"least squares on everything: {float(naive.plane.angle_to(truth)):6.2f}° off")
print(
    f"RANSAC + closed-form refit:  {float(robust.plane.angle_to(truth)):6.3f}° off, "
    f"{int(robust.inliers.sum())} inliers of {len(src)}, {robust.n_trials} hypotheses"
)

# %%
# The inlier pairs, and both planes: the least-squares fit is dragged away by the wrong
# matches, the robust fit is not.
fig = plt.figure(figsize=(7, 5))
ax = fig.add_subplot(projection="3d")
inl = robust.inliers
for a, b in zip(src[inl][::6], dst[inl][::6], strict=True):
    ax.plot(*np.c_[a, b], color="0.6", lw=0.5)
ax.scatter(*dst.T, s=3, c="C0", label="points")
ax.scatter(*src[inl].T, s=3, c="C2", label="inlier partners")
ax.scatter(*src[~inl].T, s=3, c="C3", alpha=0.4, label="wrong matches")
centre = 0.5 * (src.mean(0) + dst.mean(0))
plot_planes_3d(
    ax,
    Plane.stack([naive.plane, robust.plane]),
    center=centre,
    size=2.2,
    colors=["C3", "C2"],
    labels=["least squares", "RANSAC"],
)
ax.view_init(elev=20, azim=-60)
ax.legend(loc="upper left", fontsize=8)
plt.show()
