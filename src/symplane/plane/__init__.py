"""The :class:`Plane` value type and random planes.

:class:`Plane` is a batch of oriented planes ``n·x + d = 0`` with unit normals, on numpy or
torch; :func:`random_planes` draws normals uniform on the sphere. The package's modules:
``_plane`` (the class, whole), ``_random`` (random planes) and ``_sets`` (host-side helpers for
sets of planes that the matching, the metrics, the clustering and the visibility test share).
"""

from ._plane import Plane
from ._random import random_planes

__all__ = ["Plane", "random_planes"]
