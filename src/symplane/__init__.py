"""symplane: exact, batched 3D reflective-symmetry primitives on numpy and torch.

The core (planes, reflections, symmetry-plane fits, signed-distance maps, similarity alignment)
imports only numpy and scipy. Every function takes numpy arrays or torch tensors and returns the
kind it was given.
"""

from __future__ import annotations

from . import augment, camera, cluster, errors, matching, metrics, mirror, options, visibility, viz
from .cluster import PlaneCluster, PlaneClustering, cluster_planes, complete_dihedral, rotation_axes
from .fitting import (
    RansacReflectionFit,
    ReflectionFit,
    fit_plane,
    fit_reflection,
    fit_reflection_ransac,
    reflection_objective,
)
from .matching import PlaneMatching, match_planes
from .mirror import (
    MirrorError,
    MirrorPlanes,
    RotationSymmetry,
    find_mirror_planes,
    find_rotation_axes,
    mirror_error,
)
from .options import value_checks, value_checks_enabled
from .plane import Plane, random_planes
from .reflection import plane_from_reflection, reflect, reflection_matrix
from .sdf import fit_plane_to_sdf, sdf_map, sdf_objective
from .similarity import SDFTargets, Similarity, align_similarity, sdf_targets
from .visibility import visible_planes

__version__ = "0.1.0"

__all__ = [
    "MirrorError",
    "MirrorPlanes",
    "Plane",
    "PlaneCluster",
    "PlaneClustering",
    "PlaneMatching",
    "RansacReflectionFit",
    "ReflectionFit",
    "RotationSymmetry",
    "SDFTargets",
    "Similarity",
    "__version__",
    "align_similarity",
    "augment",
    "camera",
    "cluster",
    "cluster_planes",
    "complete_dihedral",
    "errors",
    "find_mirror_planes",
    "find_rotation_axes",
    "fit_plane",
    "fit_plane_to_sdf",
    "fit_reflection",
    "fit_reflection_ransac",
    "match_planes",
    "matching",
    "metrics",
    "mirror",
    "mirror_error",
    "options",
    "plane_from_reflection",
    "random_planes",
    "reflect",
    "reflection_matrix",
    "reflection_objective",
    "rotation_axes",
    "sdf_map",
    "sdf_objective",
    "sdf_targets",
    "value_checks",
    "value_checks_enabled",
    "visibility",
    "visible_planes",
    "viz",
]
