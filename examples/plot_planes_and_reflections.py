"""
Planes and reflections
======================

A :class:`~symplane.Plane` is a batch of unit normals and offsets. This example reflects a point
cloud across a plane, checks that the reflection is an involution and an isometry, and shows that
the two orientations of a plane describe the same mirror.
"""

# %%
import matplotlib.pyplot as plt
import numpy as np

from symplane import Plane, reflect, reflection_matrix
from symplane.viz import plot_planes_3d

rng = np.random.default_rng(0)
# A lopsided cloud: a blob and a short arm, so that its mirror image is clearly different.
blob = rng.normal(size=(300, 3)) * [0.4, 0.8, 0.6] + [1.2, 0.0, 0.0]
arm = np.c_[np.linspace(0.4, 1.6, 60), np.linspace(0.0, 1.5, 60), np.zeros(60)]
cloud = np.vstack([blob, arm + 0.03 * rng.normal(size=arm.shape)])

mirror = Plane.from_point_normal([0.0, 0.0, 0.0], [1.0, 0.3, 0.0])
image = reflect(cloud, mirror)

# %%
# The reflection is its own inverse, keeps distances, and does not depend on the orientation
# of the plane.
print("involution error:", np.abs(reflect(image, mirror) - cloud).max())
d_before = np.linalg.norm(cloud[0] - cloud[1:], axis=1)
d_after = np.linalg.norm(image[0] - image[1:], axis=1)
print("isometry error:  ", np.abs(d_before - d_after).max())
print("orientation-free:", np.abs(reflect(cloud, mirror.flipped()) - image).max())
print("4x4 matrix:\n", np.round(reflection_matrix(mirror), 3))

# %%
# Drawn together: the cloud, its mirror image, and the plane.
fig = plt.figure(figsize=(6, 5))
ax = fig.add_subplot(projection="3d")
ax.scatter(*cloud.T, s=4, c="C0", label="points")
ax.scatter(*image.T, s=4, c="C1", label="reflected")
plot_planes_3d(ax, mirror, center=[0, 0, 0], size=3.5, colors=["0.4"], labels=["mirror"])
ax.set_box_aspect((1, 1, 0.7))
ax.view_init(elev=25, azim=-30)
ax.legend(loc="upper left")
ax.set_title("reflection across n·x + d = 0")
plt.show()
