"""
The mirror plane of a mesh
==========================

:func:`~symplane.mirror.find_mirror_planes` finds the mirror planes of a mesh or a point cloud
with no correspondences given: pairs of points with matching local shape vote for their
bisector planes, :func:`~symplane.cluster_planes` finds the peaks, symmetric ICP with
:func:`~symplane.fit_reflection` refines them, and each plane is scored by the fraction of the
points its reflection maps back onto the surface. Here: a generated house (a box with a gable
roof and a chimney on one side) has exactly one mirror plane; a moved and rotated copy gives
the same plane, moved and rotated.
"""

# %%
import matplotlib.pyplot as plt
import numpy as np
import trimesh
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from symplane.mirror import find_mirror_planes, sample_surface
from symplane.viz import plot_planes_3d

# A house: walls and a gable roof (symmetric under x -> -x and y -> -y), and a chimney on the
# ridge at y > 0 that leaves x = 0 as the only mirror plane.
walls = trimesh.creation.box(extents=(2.0, 3.0, 1.5))
roof = trimesh.convex.convex_hull(
    [
        [-1, -1.5, 0.75],
        [1, -1.5, 0.75],
        [-1, 1.5, 0.75],
        [1, 1.5, 0.75],
        [0, -1.5, 1.6],
        [0, 1.5, 1.6],
    ]
)
chimney = trimesh.creation.box(extents=(0.5, 0.6, 1.4))
chimney.apply_translation([0.0, 0.9, 1.6])
house = trimesh.util.concatenate([walls, roof, chimney])

rot = Rotation.from_euler("zyx", [35.0, 10.0, -5.0], degrees=True).as_matrix()
house.apply_transform(np.r_[np.c_[rot, [4.0, -2.0, 1.0]], [[0, 0, 0, 1]]])
points, normals = sample_surface(house, 20_000, rng=0)

res = find_mirror_planes(points, normals, rng=0)
truth = rot @ [1.0, 0.0, 0.0]
for plane, score in zip(res.planes, res.score, strict=True):
    angle = np.degrees(np.arccos(min(1.0, abs(float(plane.normal @ truth)))))
    print(f"plane {np.round(plane.normal, 4)}, score {score:.3f}, {angle:.4f}° from the truth")

# %%
# The points, coloured by whether their reflection lands back on the surface (within
# ``res.tolerance``), and the plane; the score is the fraction of blue points.
plane = res.planes[0]
mirrored = plane.reflect(points)
dist, _ = cKDTree(points).query(mirrored)
on = dist <= res.tolerance
fig = plt.figure(figsize=(7, 5))
ax = fig.add_subplot(projection="3d")
sub = np.random.default_rng(1).permutation(len(points))[:3000]
ax.scatter(*points[sub][on[sub]].T, s=1, c="C0", alpha=0.6, label="reflection on the surface")
ax.scatter(*points[~on].T, s=4, c="C3", label="reflection off the surface")
plot_planes_3d(ax, res.planes, center=points.mean(0), size=3.5, alpha=0.3, colors=["C1"])
ax.set_box_aspect(np.ptp(points, axis=0))
# look at the plane obliquely: the house was turned 35° about z, so its plane faces azimuth 35°
ax.view_init(elev=20, azim=-15)
ax.legend(loc="upper left", fontsize=8)
plt.show()
