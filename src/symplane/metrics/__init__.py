r"""Evaluation metrics for predicted symmetry planes: ArchSym's and Reflect3D's.

Two behaviours share one code path, chosen with ``mode``:

``"archsym"`` (the paper's text)
    Angles ``atan2(|a × b|, |a · b|)`` in degrees (sign-invariant). Exactness averages, over
    predictions, the distance to the closest of **all** GT planes; completeness averages, over
    **visible** GT planes, the distance to the closest prediction. The F-score matches
    predictions to all GT one-to-one (Hungarian on the angle), then a matched pair under the
    threshold is a true positive if its GT is visible and *ignored* if not;
    ``fp = |pred| - tp - ignored``, ``fn = |visible| - tp``, ``F = 2tp / (2tp + fp + fn)``.
    Aggregation: per scene the median of the distances and the mean of F; overall the mean over
    scenes.

``"reflect3d"`` (Reflect3D's ``example_eval.py``)
    Angles ``arccos(clip(|a · b|, 0, 1))``; visibility is not modelled. Nearest-neighbour
    precision/recall: ``P = #{GT with nearest prediction < t} / |GT|``,
    ``R = #{predictions with nearest GT < t} / |pred|``, ``F = 2PR / (P + R)`` (0 when
    ``P + R = 0``). An image without predictions or without GT gets ``F = 0`` and is left out of
    the angle means. Aggregation: plain means over images. Reflect3D computes in float32, which
    resolves angles only to about 0.02° near 0°; symplane uses float64.

Thresholds are strict (``<``) by default in both modes (``strict=False`` gives ``<=``). All
functions accept numpy or torch input, compute on the host in float64 and return numpy or Python
floats; they are not differentiable.
"""

from __future__ import annotations

from ._evaluate import ImageRecord, evaluate, evaluate_batch
from ._reports import SceneSummary, Summary, summarize, table1_markdown
from ._scores import (
    ARCHSYM_THRESHOLDS_DEG,
    REFLECT3D_THRESHOLDS_DEG,
    DistanceRecord,
    FScoreCounts,
    dense_symmetry_error,
    f_score,
    f_score_counts,
    geodesic_distance,
)

# The option types of the signatures stay importable from here, as from the old module.
from ._scores import Matching as Matching
from ._scores import Mode as Mode

__all__ = [
    "ARCHSYM_THRESHOLDS_DEG",
    "REFLECT3D_THRESHOLDS_DEG",
    "DistanceRecord",
    "FScoreCounts",
    "ImageRecord",
    "SceneSummary",
    "Summary",
    "dense_symmetry_error",
    "evaluate",
    "evaluate_batch",
    "f_score",
    "f_score_counts",
    "geodesic_distance",
    "summarize",
    "table1_markdown",
]
