"""Mirror planes and rotation axes of meshes and point clouds (temporary header)."""

from __future__ import annotations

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
