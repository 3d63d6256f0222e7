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
- :func:`save_detector`, :func:`load_detector`, :class:`Detector`: a trained detector in one
  file (``symplane detect`` runs it); :func:`build_vggt`: VGGT's own architecture at any
  width, from the ``vggt`` package.
- :class:`PlaneDataset`, :func:`collate_samples`, :class:`PlaneBatch`: a dataset folder
  (:mod:`symplane.dataset`) as a torch ``Dataset``, resized to multiples of 14 and augmented.
"""

from __future__ import annotations

from .._internal.optional import require_torch

require_torch("symplane.torch")

from .backbone import TinyAggregator, TinyVGGT  # noqa: E402
from .checkpoint import (  # noqa: E402
    DETECTOR_FORMAT,
    DETECTOR_VERSION,
    Detector,
    ImageDetections,
    StateDictDiff,
    compare_state_dict,
    load_detector,
    save_detector,
)
from .data import PlaneBatch, PlaneDataset, collate_samples  # noqa: E402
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
from .vggt import (  # noqa: E402
    FrozenBackboneDetector,
    VGGTLoadReport,
    build_vggt,
    load_vggt_point_head,
    vggt_head_config,
)

__all__ = [
    "DEFAULT_CONF_THRESHOLD",
    "DEFAULT_LOGIT_THRESHOLD",
    "DETECTOR_FORMAT",
    "DETECTOR_VERSION",
    "DPTHead",
    "Detector",
    "DirectCriterion",
    "DirectMatcher",
    "DirectPlaneHead",
    "FrozenBackboneDetector",
    "ImageDetections",
    "PlaneBatch",
    "PlaneDataset",
    "PlaneDetections",
    "StateDictDiff",
    "SymmetryCriterion",
    "SymmetryHead",
    "SymmetryHeadConfig",
    "SymmetryMatcher",
    "SymmetryTarget",
    "TinyAggregator",
    "TinyVGGT",
    "VGGTLoadReport",
    "build_vggt",
    "collate_samples",
    "compare_state_dict",
    "extract_detections",
    "extract_direct_planes",
    "extract_planes",
    "load_detector",
    "load_vggt_point_head",
    "save_detector",
    "vggt_head_config",
]
