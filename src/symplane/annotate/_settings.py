"""The settings of an annotation run, resolved once and shared by the candidate and scene steps.

:class:`CandidateSettings` (public as :class:`symplane.annotate.CandidateSettings`, documented
in :mod:`symplane.annotate.candidates`) holds the per-pair thresholds; :class:`RunSettings` is
every choice of a run of :func:`~symplane.annotate.candidate_planes` with its defaults filled
in, made by :func:`resolve_run` (the one place the defaults are decided).
"""

from __future__ import annotations

from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Literal

from .._checks import check_int
from ..errors import InvalidArgumentError
from .matchers import FeatureMatcher, Matcher, SiftMatcher
from .scene import SceneImages

__all__ = ["CandidateSettings", "ExecutorLike", "RunSettings", "check_workers", "resolve_run"]

ExecutorLike = Executor | Literal["process", "serial"]


@dataclass(frozen=True)
class CandidateSettings:
    """Thresholds of the per-pair fit.

    Attributes
    ----------
    threshold : float
        RANSAC inlier threshold on ``|X_i - R(X_j)|``, relative to the scene scale.
    min_inliers : int
        Fewest RANSAC inliers for a pair to propose a plane.
    min_inlier_ratio : float
        Fewest inliers as a fraction of the lifted correspondences.
    sparse_radius : float
        Pixel radius of the nearest-keypoint lookup for sparse geometry.
    max_trials : int
        RANSAC hypotheses per pair.

    Examples
    --------
    >>> CandidateSettings().min_inliers
    12
    """

    threshold: float = 0.02
    min_inliers: int = 12
    min_inlier_ratio: float = 0.15
    sparse_radius: float = 3.0
    max_trials: int = 1000


@dataclass(frozen=True, eq=False)
class RunSettings:
    """The resolved choices of one run over image pairs (no ``None`` left).

    Examples
    --------
    >>> import numpy as np
    >>> from symplane.annotate import SceneImages
    >>> empty = SceneImages([], np.zeros((0, 3)))
    >>> run = resolve_run(empty, None, None, None, "serial", None, 0, False)
    >>> type(run.matcher).__name__, run.scale, run.uses_features
    ('SiftMatcher', 1.0, True)
    """

    matcher: Matcher
    settings: CandidateSettings
    scale: float
    executor: ExecutorLike
    n_workers: int | None
    seed: int
    progress: bool

    @property
    def uses_features(self) -> bool:
        """Whether the matcher works on features extracted once per image."""
        return isinstance(self.matcher, FeatureMatcher)


def check_workers(n_workers: int | None) -> None:
    """Reject a pool size below one (``None`` picks the default size).

    Examples
    --------
    >>> check_workers(0)
    Traceback (most recent call last):
    ...
    symplane.errors.InvalidArgumentError: n_workers must be >= 1; got 0
    """
    if n_workers is not None and n_workers < 1:
        raise InvalidArgumentError(f"n_workers must be >= 1; got {n_workers}")


def resolve_run(
    scene: SceneImages,
    matcher: Matcher | None,
    settings: CandidateSettings | None,
    scale: float | None,
    executor: ExecutorLike,
    n_workers: int | None,
    seed: int,
    progress: bool,
) -> RunSettings:
    """Fill in the defaults: a :class:`SiftMatcher`, default thresholds, the scene's scale.

    The arguments are those of :func:`~symplane.annotate.candidate_planes`, in its order.
    Values that are given are kept as they are, so resolving a resolved run changes nothing.
    The default matcher takes the run's ``seed`` (that of its approximate search).

    Examples
    --------
    >>> import numpy as np
    >>> from symplane.annotate import SceneImages
    >>> empty = SceneImages([], np.zeros((0, 3)))
    >>> resolve_run(empty, None, None, 2, "serial", None, 0, False).scale
    2.0
    """
    check_workers(n_workers)
    check_int(seed, "annotate", "seed", low=0)  # numpy's generators refuse negative seeds
    return RunSettings(
        matcher=matcher if matcher is not None else SiftMatcher(seed=seed),
        settings=settings if settings is not None else CandidateSettings(),
        scale=float(scale) if scale is not None else scene.scale(),
        executor=executor,
        n_workers=n_workers,
        seed=seed,
        progress=progress,
    )
