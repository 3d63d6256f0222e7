"""Why a run found no plane: the main rejection reason, with figures, and the option that helps.

Every pair of a run ends with a status (:class:`~symplane.annotate.PairCandidate`): too few
matches, too few lifted matches, no RANSAC consensus or too low an inlier ratio, or accepted.
When no plane comes out, :func:`diagnose` names the stage that stopped the most pairs (or, when
pairs were accepted, the clustering) with its figures, and the option most likely to help.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..plane._sets import angles_deg
from .candidates import PairCandidate

__all__ = ["Diagnosis", "diagnose"]

# The stage of each status (by its first words) and the order stages run in (ties go first).
_STAGE_OF = (
    ("too few matches", "matching"),
    ("too few lifted", "lifting"),
    ("no consensus", "fitting"),
    ("inlier ratio", "fitting"),
)
_ORDER = ("matching", "lifting", "fitting")


@dataclass(frozen=True)
class Diagnosis:
    """Why a run found no plane.

    Attributes
    ----------
    stage : str
        Where most pairs stopped: ``"pairs"`` (none tried), ``"matching"``, ``"lifting"``,
        ``"fitting"`` or ``"clustering"`` (pairs were accepted, but did not make a plane).
    reason : str
        The reason with its figures, e.g. ``"14 of 16 pairs had fewer than 12 lifted matches
        (median 3 of 140 matches lifted)"``.
    hint : str
        What may help, e.g. ``"try `--depth stereo`"``.
    option : str or None
        The command-line option of the hint (``"--depth stereo"``).
    keyword : str or None
        The same as a keyword of :func:`~symplane.annotate.annotate_scene`
        (``"depth='stereo'"``).
    counts : dict
        Pairs per stage they stopped at (``"accepted"`` for the others).

    Examples
    --------
    >>> d = Diagnosis("lifting", "3 of 3 pairs had fewer than 12 lifted matches", "try x")
    >>> d.message
    '3 of 3 pairs had fewer than 12 lifted matches; try x'
    """

    stage: str
    reason: str
    hint: str
    option: str | None = None
    keyword: str | None = None
    counts: dict[str, int] = field(default_factory=dict)

    @property
    def message(self) -> str:
        """``reason; hint``, one line."""
        return f"{self.reason}; {self.hint}"

    def to_dict(self) -> dict[str, Any]:
        """The ``diagnosis`` of ``planes.json``."""
        return {
            "stage": self.stage,
            "reason": self.reason,
            "hint": self.hint,
            "message": self.message,
            "option": self.option,
            "keyword": self.keyword,
            "counts": {k: int(v) for k, v in self.counts.items()},
        }


def _stage(status: str) -> str:
    if status == "accepted":
        return "accepted"
    for start, stage in _STAGE_OF:
        if status.startswith(start):
            return stage
    return "fitting"


def _median(values: Sequence[float]) -> float:
    return float(np.median(values)) if len(values) else 0.0


def _largest_group(
    cands: Sequence[PairCandidate], angle_deg: float, offset: float
) -> tuple[int, float]:
    """Pairs in the largest set of accepted planes within the radii of one of them, its support."""
    acc = [(c.plane, c.support) for c in cands if c.plane is not None]
    if not acc:
        return 0, 0.0
    n = np.stack([np.asarray(p.normal, dtype=np.float64) for p, _ in acc])
    d = np.array([float(p.offset) for p, _ in acc])
    w = np.array([s for _, s in acc])
    ang = angles_deg(n, n)  # sign-invariant, in [0, 90]
    sign = np.where(n @ n.T >= 0, 1.0, -1.0)
    near = (ang <= angle_deg) & (np.abs(sign * d[None, :] - d[:, None]) <= offset)
    sizes = near.sum(1)
    k = int(np.argmax(sizes))
    return int(sizes[k]), float(w[near[k]].sum())


def diagnose(
    cands: Sequence[PairCandidate],
    *,
    min_inliers: int,
    min_inlier_ratio: float,
    min_pairs: int,
    min_support: float,
    angle_eps_deg: float,
    offset_eps: float,
    scale: float,
    dense: bool,
    coverage: float | None,
    matcher: Any = None,
) -> Diagnosis:
    """The main reason a run with these candidates found no plane (module docstring).

    ``dense`` says whether the frames were lifted with dense depth, ``coverage`` is the maps'
    median coverage; ``matcher`` (a :class:`~symplane.annotate.SiftMatcher`) sizes the hints.

    Examples
    --------
    >>> from symplane.annotate import ImagePair
    >>> c = [PairCandidate(ImagePair(0, 0), ("a", "a"), None, "too few lifted matches (3 < 12)",
    ...                    n_matches=40, n_lifted=3)]
    >>> d = diagnose(c, min_inliers=12, min_inlier_ratio=0.15, min_pairs=2, min_support=24.0,
    ...              angle_eps_deg=2.0, offset_eps=0.02, scale=1.0, dense=False, coverage=None)
    >>> d.reason
    '1 of 1 pairs had fewer than 12 lifted matches (median 3 of 40 matches lifted)'
    >>> d.hint, d.keyword
    ('try `--depth stereo`', "depth='stereo'")
    """
    total = len(cands)
    stages = [_stage(c.status) for c in cands]
    counts = dict(Counter(stages))
    if total == 0:
        return Diagnosis(
            "pairs",
            "no image pair was tried (one image without its flip, or no neighbours)",
            "try more photos, or `--neighbors 1`",
            "--neighbors 1",
            "n_neighbors=1",
            counts,
        )
    n_acc = counts.get("accepted", 0)
    if n_acc:
        groups = _largest_group(cands, angle_eps_deg, offset_eps * scale)
        radii = f"within {angle_eps_deg:g}° and {offset_eps:.0%} of the scene scale"
        return _clustering(
            groups,
            n_acc,
            total,
            min_pairs=min_pairs,
            min_support=min_support,
            radii=radii,
            counts=counts,
        )
    stage = max(_ORDER, key=lambda s: (counts.get(s, 0), -_ORDER.index(s)))
    mine = [c for c, s in zip(cands, stages, strict=True) if s == stage]
    k = len(mine)
    if stage == "matching":
        feats = getattr(matcher, "n_features", None)
        size = getattr(matcher, "max_size", None)
        reason = (
            f"{k} of {total} pairs had fewer than {min_inliers} matches against the flipped "
            f"image (median {_median([c.n_matches for c in mine]):g} of "
            f"{_median([c.n_candidates for c in mine]):g} tentative matches)"
        )
        if feats is not None and size is not None:
            more, larger = 2 * int(feats), min(2 * int(size), 3200)
            return Diagnosis(
                stage,
                reason,
                f"try `--features {more}` or `--max-size {larger}`",
                f"--features {more}",
                f"matcher=SiftMatcher(n_features={more})",
                counts,
            )
        return Diagnosis(stage, reason, "try a matcher that finds more matches", None, None, counts)
    if stage == "lifting":
        reason = (
            f"{k} of {total} pairs had fewer than {min_inliers} lifted matches (median "
            f"{_median([c.n_lifted for c in mine]):g} of {_median([c.n_matches for c in mine]):g} "
            "matches lifted)"
        )
        if not dense:
            return Diagnosis(
                stage, reason, "try `--depth stereo`", "--depth stereo", "depth='stereo'", counts
            )
        cov = "" if coverage is None else f" (the depth maps cover a median {coverage:.0%})"
        return Diagnosis(
            stage,
            reason + cov,
            "try `--depth DIR` with denser depth maps (e.g. COLMAP's dense stereo), or more photos",
            "--depth DIR",
            "depth='DIR'",
            counts,
        )
    ratios = [c.n_inliers / c.n_lifted for c in mine if c.n_lifted]
    reason = (
        f"{k} of {total} pairs found no mirror plane that their lifted matches agree on (median "
        f"{_median([c.n_inliers for c in mine]):g} RANSAC inliers of "
        f"{_median([c.n_lifted for c in mine]):g}, inlier ratio {_median(ratios):.2f} < "
        f"{min_inlier_ratio:g})"
    )
    return Diagnosis(
        stage,
        reason,
        "the views may not show a mirror-symmetric building; try more cross-view pairs "
        "(`--neighbors 20`) or photos from both sides of the axis",
        "--neighbors 20",
        "n_neighbors=20",
        counts,
    )


def _clustering(
    group: tuple[int, float],
    n_acc: int,
    total: int,
    min_pairs: int,
    min_support: float,
    radii: str,
    counts: dict[str, int],
) -> Diagnosis:
    """Pairs were accepted: the largest agreeing group was too small, or its support."""
    size, support = group
    if size < min_pairs:
        return Diagnosis(
            "clustering",
            f"{n_acc} of {total} pairs proposed a plane, but at most {size} of them agree "
            f"({radii}), fewer than the {min_pairs} a plane needs",
            f"try `--min-pairs {max(1, size)}`, or more cross-view pairs (`--neighbors 20`)",
            f"--min-pairs {max(1, size)}",
            f"min_pairs={max(1, size)}",
            counts,
        )
    return Diagnosis(
        "clustering",
        f"{n_acc} of {total} pairs proposed a plane and {size} agree ({radii}), but their "
        f"{support:g} RANSAC inliers are fewer than the {min_support:g} a plane needs",
        f"try `min_support={math.floor(support)}` (annotate_scene), or more photos",
        None,
        f"min_support={math.floor(support)}",
        counts,
    )
