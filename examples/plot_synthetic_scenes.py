"""
Synthetic symmetric scenes
==========================

:mod:`symplane.synthetic` builds procedural buildings whose reflective-symmetry planes are known
exactly, surrounds them with clutter that is *not* symmetric (ground, trees, cars, lamp posts,
other buildings), and renders them on the CPU with a ray caster. Each view comes with RGB,
z-depth, a valid mask, OpenCV-convention intrinsics and pose, the planes in the camera frame and
which of them are visible.

This example makes one scene of each kind, renders a view, and draws the ground-truth planes:
each plane's cut through the building's bounding box, projected into the image.
"""

# %%
# One scene of each kind
# ----------------------
# ``"facade"`` has 1 plane, ``"hall"`` 2, ``"tower"`` 4 and ``"octagon"`` 8. A plane drawn with
# a solid outline is visible in the view by the ArchSym rule (enough valid depth on both sides
# in the central 80 % crop); a dashed one is not.

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon

from symplane.synthetic import SCENE_KINDS, make_scene, plane_polygons, render_views

fig, axes = plt.subplots(2, 2, figsize=(9, 7), layout="constrained")
colours = plt.get_cmap("tab10").colors
for ax, kind in zip(axes.ravel(), SCENE_KINDS, strict=True):
    scene = make_scene(kind, seed=1)
    view = render_views(scene, 1, size=(192, 256), seed=2, antialias=3)[0]
    ax.imshow(view.rgb)
    for i, poly in enumerate(plane_polygons(view, scene)):
        if len(poly):
            ax.add_patch(
                Polygon(
                    poly,
                    closed=True,
                    facecolor=(*colours[i % 10], 0.18),
                    edgecolor=colours[i % 10],
                    linewidth=1.5,
                    linestyle="-" if view.visible[i] else "--",
                )
            )
    ax.set_xlim(-0.5, view.width - 0.5)
    ax.set_ylim(view.height - 0.5, -0.5)
    ax.set_title(f"{kind}: {scene.planes.shape[0]} planes, {int(view.visible.sum())} visible")
    ax.set_axis_off()

# %%
# What a view contains
# --------------------
# The depth is the z coordinate in the camera frame (x right, y down, z forward), zero where a
# ray hits nothing. ``view.building`` marks the pixels of the symmetric building, as opposed to
# clutter and sky. Because the textures are folded into the fundamental domain of the symmetry
# group and the light is replicated over the group's orbit, the horizontally flipped image is
# itself a view of the same scene from a mirrored camera: this is what flipped-image feature
# matching relies on.

scene = make_scene("octagon", seed=4)
view = render_views(scene, 1, size=(192, 256), seed=0)[0]
fig, axes = plt.subplots(1, 4, figsize=(12, 2.6), layout="constrained")
axes[0].imshow(view.rgb)
axes[0].set_title("rgb")
depth = np.where(view.valid, view.depth, np.nan)
im = axes[1].imshow(depth, cmap="viridis")
axes[1].set_title("depth (m)")
fig.colorbar(im, ax=axes[1], shrink=0.8)
axes[2].imshow(view.building, cmap="gray")
axes[2].set_title("building mask")
axes[3].imshow(view.rgb[:, ::-1])
axes[3].set_title("horizontal flip")
for ax in axes:
    ax.set_axis_off()

# %%
# The GT planes in the camera frame are a batched :class:`symplane.Plane`:

print(view.planes_cam)
print("visible:", view.visible)
print("K =\n", view.K.round(2))

plt.show()
