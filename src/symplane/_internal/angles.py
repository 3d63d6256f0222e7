r"""The angle between two planes, written once.

The sign-invariant angle of two unit normals is :math:`\operatorname{atan2}(\lVert a\times
b\rVert, |a\cdot b|)`: it ignores the normals' signs (a plane and its flip are the same set) and,
unlike :math:`\arccos |a\cdot b|`, keeps full precision near 0°, where the arccos of a dot
product within one ulp of 1 jumps by about 1e-6 degrees. Every angle between planes in the library
(:meth:`Plane.angle_to`, matching costs, metrics, clustering, rotation axes) calls
:func:`angle_rad` or :func:`angle_deg`. Reflect3D's protocol, which the metrics reproduce on
request, uses the clipped arccos instead: :func:`reflect3d_angle_deg`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .backend import cross, xp_of

__all__ = ["angle_deg", "angle_rad", "reflect3d_angle_deg"]


def angle_rad(n1: Any, n2: Any) -> Any:
    """Sign-invariant angles in radians between unit normals ``(..., 3)`` (broadcast)."""
    xp = xp_of(n1, n2)
    c = cross(n1, n2)
    return xp.arctan2(xp.sqrt((c * c).sum(-1)), xp.abs((n1 * n2).sum(-1)))


def angle_deg(n1: Any, n2: Any) -> Any:
    """:func:`angle_rad` in degrees."""
    return angle_rad(n1, n2) * (180.0 / math.pi)


def reflect3d_angle_deg(n1: Any, n2: Any) -> Any:
    """Reflect3D's angles ``arccos(clip(|a · b|, 0, 1))`` in degrees (host numpy, broadcast)."""
    dots = np.abs((np.asarray(n1) * np.asarray(n2)).sum(-1))
    return np.degrees(np.arccos(np.clip(dots, 0.0, 1.0)))
