r"""Mirror planes and rotation axes of meshes and point clouds, with no correspondences given.

- :func:`find_mirror_planes`: the planes :math:`\Pi` whose reflection :math:`R_\Pi` maps the
  shape onto itself (:class:`MirrorPlanes`: planes, scores, SDE, coverage, and the rotation
  axes they imply, including surfaces of revolution).
- :func:`mirror_error`: the symmetry-distance error (PRS-Net's SDE) and the inlier fraction of
  given planes (:class:`MirrorError`), to rank planes by the library's measure.
- :func:`find_rotation_axes`: the rotation axes and their orders, 0 for a surface of
  revolution (:class:`RotationSymmetry`).
- :func:`sample_surface`: points sampled by area on a mesh, with the face normals.

The search (the docs page "Mirror planes of shapes" has the details, the defaults and the
benchmark), all in a frame where the points are centred and the diagonal of their
principal-axes bounding box is 1, so it is equivariant under similarities:

1. **Prepare** (:mod:`~symplane.mirror._cloud`): two nested random subsets (20,000 target
   points in a KD-tree built once, 2,000 coarse ones), normals, descriptors at three scales,
   the noise level and the open boundary of the observed surface.
2. **Seeds** (:mod:`~symplane.mirror._candidates`): the three principal planes through the
   centroid (always scored: every mirror plane of a complete shape is one of them or, where
   two variances are equal, a plane of their ring), rings or a hemisphere of planes where the
   principal axes are undetermined, and the peaks of the bisector votes of descriptor-matched
   point pairs.
3. **Score** (:mod:`~symplane.mirror._scoring`): the fraction of the points whose reflection
   lands on the surface within the tolerance with an agreeing normal. A reflection that lands
   beyond the open boundary of the observed surface is not observable and weighs a quarter
   (``partial``), so cropped and scanned shapes keep their planes.
4. **Refine** (:mod:`~symplane.mirror._refine`): trimmed symmetric ICP with
   :func:`symplane.fit_reflection`, then point-to-plane Gauss-Newton steps, all planes in
   lockstep (one KD-tree search per step), on more points at each stage; planes that can no
   longer be returned are dropped as soon as that is certain.
5. **Select** (:mod:`~symplane.mirror._search`): every plane within an absolute margin of the
   best one's score (``score_gap``), or a symmetry to the tolerance by its SDE, and the planes
   their dihedral groups imply (:func:`symplane.complete_dihedral`). A line through which
   planes at every angle pass is a surface of revolution: it is reported, with two of its
   planes.

Rotation axes (:mod:`~symplane.mirror._rotation`): the principal axes and the mirror planes'
lines are the candidates, their orders come from circular harmonics of the points about them,
and each is refined by ICP of its rotation and tested.
"""

from __future__ import annotations

import numpy as np  # noqa: F401 - the doctests of the names documented here use it

from ._axes import find_rotation_axes
from ._error import MirrorError, mirror_error
from ._find import MirrorPlanes, find_mirror_planes
from ._rotation import RotationSymmetry
from ._surface import sample_surface

__all__ = [
    "MirrorError",
    "MirrorPlanes",
    "RotationSymmetry",
    "find_mirror_planes",
    "find_rotation_axes",
    "mirror_error",
    "sample_surface",
]
