"""symplane: exact, batched 3D reflective-symmetry primitives on numpy and torch.

The core (planes, reflections, symmetry-plane fits, signed-distance maps, similarity alignment)
imports only numpy and scipy. Every function takes numpy arrays or torch tensors and returns the
kind it was given.
"""

from __future__ import annotations

from . import errors
from .plane import Plane, random_planes

__version__ = "0.1.0.dev0"

__all__ = [
    "Plane",
    "__version__",
    "errors",
    "random_planes",
]
