"""The ArchSym detector in torch: SymmetryHead, its matcher and loss, plane extraction.

``symplane.torch`` needs torch (``pip install 'symplane[torch]'``); ``import symplane`` never
imports it. Contents:

- :class:`SymmetryHead`: per instance query, a signed-distance map, a confidence map and a
  logit, from VGGT's aggregator tokens or any backbone's feature pyramid.
- :class:`SymmetryMatcher`, :class:`SymmetryCriterion`: Hungarian matching and the
  confidence-aware signed-distance loss with classification.
- :func:`extract_planes`, :func:`extract_detections`: planes from the predicted maps, by the
  exact plane fit :func:`symplane.fit_plane_to_sdf`.
- :class:`DirectPlaneHead`, :class:`DirectMatcher`, :class:`DirectCriterion`: the paper's
  Direct baseline (a normal and a point per query).
- :class:`DPTHead`: a single-instance DPT head; :class:`TinyVGGT`, :class:`TinyAggregator`: a
  small CPU backbone with VGGT's output layout; :func:`load_vggt_point_head`,
  :class:`FrozenBackboneDetector`: the frozen-VGGT code path.
"""

from __future__ import annotations

from .._internal.optional import require_torch

require_torch("symplane.torch")

from .backbone import TinyAggregator, TinyVGGT  # noqa: E402
from .direct import (  # noqa: E402
    DirectCriterion,
    DirectMatcher,
    DirectPlaneHead,
    extract_direct_planes,
)
from .extract import (  # noqa: E402
    DEFAULT_CONF_THRESHOLD,
    DEFAULT_LOGIT_THRESHOLD,
    PlaneDetections,
    extract_detections,
    extract_planes,
)
from .head import DPTHead, SymmetryHead, SymmetryHeadConfig  # noqa: E402
from .loss import SymmetryCriterion, SymmetryMatcher, SymmetryTarget  # noqa: E402
from .vggt import FrozenBackboneDetector, VGGTLoadReport, load_vggt_point_head  # noqa: E402

__all__ = [
    "DEFAULT_CONF_THRESHOLD",
    "DEFAULT_LOGIT_THRESHOLD",
    "DPTHead",
    "DirectCriterion",
    "DirectMatcher",
    "DirectPlaneHead",
    "FrozenBackboneDetector",
    "PlaneDetections",
    "SymmetryCriterion",
    "SymmetryHead",
    "SymmetryHeadConfig",
    "SymmetryMatcher",
    "SymmetryTarget",
    "TinyAggregator",
    "TinyVGGT",
    "VGGTLoadReport",
    "extract_detections",
    "extract_direct_planes",
    "extract_planes",
    "load_vggt_point_head",
]
