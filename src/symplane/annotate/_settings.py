"""The settings of an annotation run, resolved once and shared by the candidate and scene steps.

:class:`CandidateSettings` (public as :class:`symplane.annotate.CandidateSettings`, documented
in :mod:`symplane.annotate.candidates`) holds the per-pair thresholds; :class:`RunSettings` is
every choice of a run of :func:`~symplane.annotate.candidate_planes` with its defaults filled
in, made by :func:`resolve_run` (the one place the defaults are decided).
"""

from __future__ import annotations

from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Any, Literal, NoReturn

from .._internal.checks import (
    check_bool,
    check_instance,
    check_int,
    check_items,
    check_real,
    optional_real,
)
from ..errors import ArgumentTypeError, InvalidArgumentError
from .matchers import FeatureMatcher, Matcher, SiftMatcher
from .pairs import ImagePair
from .scene import SceneImages

__all__ = [
    "CandidateSettings",
    "ExecutorLike",
    "RunSettings",
    "bad_executor",
    "check_executor",
    "check_image_pairs",
    "check_matcher",
    "check_workers",
    "resolve_run",
]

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

    threshold: float = 0.01
    min_inliers: int = 12
    min_inlier_ratio: float = 0.15
    sparse_radius: float = 3.0
    max_trials: int = 1000

    def __post_init__(self) -> None:
        func = "CandidateSettings"
        check_real(self.threshold, func, "threshold", low=0.0, low_open=True)
        check_int(self.min_inliers, func, "min_inliers", low=1)
        check_real(self.min_inlier_ratio, func, "min_inlier_ratio", low=0.0, high=1.0)
        # inf: the nearest keypoint however far (the k-d tree's own default bound)
        check_real(self.sparse_radius, func, "sparse_radius", low=0.0, allow_inf=True)
        check_int(self.max_trials, func, "max_trials", low=1)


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


def check_workers(n_workers: Any, func: str = "annotate", name: str = "n_workers") -> int | None:
    """A pool size of at least one, or None (the default size).

    Examples
    --------
    >>> check_workers(0)
    Traceback (most recent call last):
    ...
    symplane.errors.InvalidArgumentError: annotate: `n_workers` must be an integer >= 1; got 0
    """
    return None if n_workers is None else check_int(n_workers, func, name, low=1)


def bad_executor(executor: Any, func: str) -> NoReturn:
    """Raise the error of an ``executor`` that is none of the three kinds."""
    raise InvalidArgumentError(
        f"{func}: `executor` must be 'process', 'serial' or a concurrent.futures.Executor; "
        f"got {executor!r}"
    )


def check_executor(executor: Any, func: str) -> ExecutorLike:
    """``"process"``, ``"serial"`` or a :class:`concurrent.futures.Executor`."""
    if isinstance(executor, Executor):
        return executor
    if isinstance(executor, str) and executor in ("process", "serial"):
        return "process" if executor == "process" else "serial"
    bad_executor(executor, func)


def check_image_pairs(pairs: Any, m: int, func: str) -> list[ImagePair]:
    """``pairs`` as a list of :class:`ImagePair` of frame indices in ``[0, m)``.

    A plain ``(query, flipped)`` tuple of two integers counts as a pair.
    """
    out: list[ImagePair] = []
    for k, p in enumerate(check_items(pairs, func, "pairs")):
        if not (isinstance(p, tuple) and len(p) == 2):
            raise ArgumentTypeError(
                f"{func}: `pairs[{k}]` must be an ImagePair (query, flipped); got "
                f"{type(p).__name__} {p!r}"
            )
        q = check_int(p[0], func, f"pairs[{k}].query")
        f = check_int(p[1], func, f"pairs[{k}].flipped")
        if not (0 <= q < m and 0 <= f < m):
            raise InvalidArgumentError(
                f"{func}: pair {(q, f)} of `pairs` is out of range for {m} frames"
            )
        out.append(ImagePair(q, f))
    return out


def check_matcher(matcher: Any, func: str, *, features: bool = False) -> Any:
    """``matcher`` itself if it is a :class:`Matcher` (a :class:`FeatureMatcher` if asked)."""
    kind, proto = ("FeatureMatcher", FeatureMatcher) if features else ("Matcher", Matcher)
    if not isinstance(matcher, proto):
        need = "extract(image) and match_features(a, b)" if features else "match(a, b)"
        raise ArgumentTypeError(
            f"{func}: `matcher` must be a {kind} (an object with {need} methods, e.g. a "
            f"SiftMatcher); got {type(matcher).__name__}"
        )
    return matcher


def resolve_run(
    scene: SceneImages,
    matcher: Matcher | None,
    settings: CandidateSettings | None,
    scale: float | None,
    executor: ExecutorLike,
    n_workers: int | None,
    seed: int,
    progress: bool,
    func: str = "annotate",
) -> RunSettings:
    """Fill in the defaults: a :class:`SiftMatcher`, default thresholds, the scene's scale.

    The arguments are those of :func:`~symplane.annotate.candidate_planes`, in its order, and
    the name of the public function for the messages. Every argument is checked here, before
    any slow step. Values that are given are kept as they are, so resolving a resolved run
    changes nothing.
    The default matcher takes the run's ``seed`` (that of its approximate search).

    Examples
    --------
    >>> import numpy as np
    >>> from symplane.annotate import SceneImages
    >>> empty = SceneImages([], np.zeros((0, 3)))
    >>> resolve_run(empty, None, None, 2, "serial", None, 0, False).scale
    2.0
    """
    check_instance(scene, SceneImages, func, name="scene")
    if matcher is not None:
        check_matcher(matcher, func)
    if settings is not None:
        check_instance(settings, CandidateSettings, func, name="settings")
    optional_real(scale, func, "scale", low=0.0, low_open=True)
    check_executor(executor, func)
    check_workers(n_workers, func)
    check_int(seed, func, "seed", low=0)  # numpy's generators refuse negative seeds
    check_bool(progress, func, "progress")
    return RunSettings(
        matcher=matcher if matcher is not None else SiftMatcher(seed=seed),
        settings=settings if settings is not None else CandidateSettings(),
        scale=float(scale) if scale is not None else scene.scale(),
        executor=executor,
        n_workers=n_workers,
        seed=seed,
        progress=progress,
    )
