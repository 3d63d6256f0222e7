"""One candidate symmetry plane per image pair: match, lift, robust fit.

For a pair ``(i, j)`` (image ``i`` against the flipped image ``j``), each match ``(a, b)`` is
mapped back into image ``j`` (``b -> flip(b)``), both ends are lifted to 3D (depth map or
nearest triangulated keypoint), and the 3D pairs ``(X_i, X_j)`` -- related by the unknown
reflection, ``X_i = R(X_j)`` -- go into :func:`symplane.fit_reflection_ransac`. A pair whose
evidence is too thin is kept with ``plane = None`` and a ``status`` saying why, so that the
provenance of every decision survives.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field, replace
from typing import Any, TypeVar

import numpy as np

from .._internal.checks import check_bool, check_callable, check_instance
from .._internal.types import FloatArray, IntArray
from ..camera import flip_image, flip_pixels
from ..errors import ArgumentTypeError, DegenerateInputError
from ..fitting import fit_reflection_ransac
from ..plane import Plane
from ._features import check_feature_list
from ._parallel import kill_me_with_parent, map_in_pool
from ._settings import (
    CandidateSettings,
    ExecutorLike,
    RunSettings,
    bad_executor,
    check_executor,
    check_image_pairs,
    check_matcher,
    check_workers,
    resolve_run,
)
from .lifting import lift
from .matchers import FeatureMatcher, Features, Matcher, Matches
from .pairs import ImagePair
from .scene import Frame, SceneImages

__all__ = [
    "CandidateSettings",
    "ExecutorLike",
    "PairCandidate",
    "candidate_planes",
    "extract_features",
]

_T = TypeVar("_T")
_R = TypeVar("_R")


@dataclass(frozen=True, eq=False)
class PairCandidate:
    """The outcome of one image pair, accepted or not, with its provenance.

    Attributes
    ----------
    pair : ImagePair
        Frame indices ``(query, flipped)``.
    names : (str, str)
        The two frames' names.
    plane : Plane or None
        The fitted plane (batch shape ``()``), None when rejected.
    status : str
        ``"accepted"`` or the reason for rejection.
    n_candidates : int
        Tentative matches (before the matcher's geometric check).
    n_matches : int
        Matches returned by the matcher.
    n_lifted : int
        Matches whose two ends were lifted to distinct 3D points.
    n_inliers : int
        RANSAC inliers (0 when rejected before fitting).
    rms : float
        RMS of ``|X_i - R(X_j)|`` over the inliers (``nan`` when not fitted).
    residuals : ndarray
        ``|X_i - R(X_j)|`` of the inliers.
    uv_query, uv_flipped : ndarray
        Inlier pixels in image ``query`` and in the *unflipped* image ``flipped``.
    points_query, points_flipped : ndarray
        The inlier 3D pairs ``X_i``, ``X_j``.
    point_ids : ndarray of int64
        Sparse point ids of both ends of each inlier (``-1`` for depth lifting).
    timings : dict
        Seconds spent in ``"matching"``, ``"lifting"`` and ``"fitting"``.

    Shapes
    ------
    - ``residuals``: ``(K,)``; ``uv_*``: ``(K, 2)``; ``points_*``: ``(K, 3)``;
      ``point_ids``: ``(K, 2)``

    Examples
    --------
    >>> c = PairCandidate(ImagePair(0, 1), ("a", "b"), None, "too few matches (3 < 12)")
    >>> c.accepted, c.support
    (False, 0.0)
    """

    pair: ImagePair
    names: tuple[str, str]
    plane: Plane[Any] | None
    status: str
    n_candidates: int = 0
    n_matches: int = 0
    n_lifted: int = 0
    n_inliers: int = 0
    rms: float = math.nan
    residuals: FloatArray = field(default_factory=lambda: np.zeros(0))
    uv_query: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    uv_flipped: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    points_query: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    points_flipped: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    point_ids: IntArray = field(default_factory=lambda: np.zeros((0, 2), np.int64))
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def accepted(self) -> bool:
        """Whether the pair proposes a plane."""
        return self.plane is not None

    @property
    def support(self) -> float:
        """The evidence of the pair: its number of inliers (0 when rejected)."""
        return float(self.n_inliers) if self.accepted else 0.0


# --------------------------------------------------------------------------- executors
# Arms the kernel's death signal in each pool worker; a module attribute, looked up when a pool
# starts, so that a test can stand in for a platform without prctl.
_kill_me_with_parent = kill_me_with_parent


def _in_pool(fn: Callable[[_T], _R], items: Sequence[_T], workers: int, tick: Any) -> list[_R]:
    """``fn`` over ``items`` in a new process pool whose workers do not outlive this process."""
    jobs = map_in_pool(fn, items, workers, die_with_parent=_kill_me_with_parent)
    try:
        results: list[_R] = list(tick(jobs))
    finally:
        jobs.close()  # an interrupt outside the generator still stops the pool now
    return results


#: A progress callback: ``(stage, done, total)``, called as the items of a stage finish.
ProgressFn = Callable[[str, int, int], None]


def _iterate(
    fn: Callable[[_T], _R],
    items: Sequence[_T],
    executor: ExecutorLike,
    n_workers: int | None,
    progress: bool,
    desc: str,
    on_progress: ProgressFn | None = None,
) -> list[_R]:
    """Map ``fn`` over ``items`` serially, in a new process pool, or in a given executor.

    ``on_progress(desc, done, len(items))`` is called before the first item and after each.
    """
    bar: Any = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(items), desc=desc, unit="item", leave=False)
    if on_progress is not None:
        on_progress(desc, 0, len(items))

    def tick(results: Iterable[_R]) -> Iterator[_R]:
        for done, r in enumerate(results, 1):
            if bar is not None:
                bar.update(1)
            if on_progress is not None:
                on_progress(desc, done, len(items))
            yield r

    try:
        if executor == "serial" or len(items) <= 1:
            return list(tick(map(fn, items)))
        if executor == "process":
            # No more workers than jobs: a fork pool starts all of its workers at once.
            workers = min(n_workers or min(4, os.cpu_count() or 1), len(items))
            if workers <= 1:
                return list(tick(map(fn, items)))
            return _in_pool(fn, items, workers, tick=tick)
        if not isinstance(executor, Executor):
            bad_executor(executor, desc)
        return list(tick(executor.map(fn, items)))
    finally:
        if bar is not None:
            bar.close()


# --------------------------------------------------------------------------- features
def _extract_job(job: tuple[Any, Frame, bool]) -> tuple[Features, float]:
    matcher, frame, flipped = job
    t0 = time.perf_counter()
    img = frame.load_image()
    feats = matcher.extract(flip_image(img) if flipped else img)
    return feats, time.perf_counter() - t0


def extract_features(
    scene: SceneImages,
    matcher: FeatureMatcher,
    *,
    executor: ExecutorLike = "serial",
    n_workers: int | None = None,
    progress: bool = False,
    on_progress: ProgressFn | None = None,
) -> tuple[list[Features], list[Features], float]:
    """Features of every image and of every flipped image.

    Parameters
    ----------
    scene : SceneImages
        The scene.
    matcher : FeatureMatcher
        The feature extractor.
    executor : {"process", "serial"} or Executor
        How to run the ``2 M`` extractions; ``"process"``: a new process pool whose workers
        never outlive this process (see the Notes of :func:`candidate_planes`).
    n_workers : int, optional
        Worker count for ``"process"`` (at most one per extraction).
    progress : bool
        Show a progress bar.
    on_progress : callable, optional
        ``on_progress("features", done, 2 M)`` as the extractions finish.

    Returns
    -------
    tuple
        ``(features, flipped_features, seconds)``: seconds summed over the extractions.

    Raises
    ------
    AnnotationInputError
        If an image cannot be read.

    Shapes
    ------
    - two lists of ``M`` :class:`Features`

    Examples
    --------
    >>> _ = __import__("pytest").importorskip("cv2")
    >>> from symplane.annotate import Frame, SiftMatcher
    >>> img = (np.random.default_rng(0).random((64, 64, 3)) * 255).astype(np.uint8)
    >>> s = SceneImages([Frame("a", np.eye(3), np.eye(4), 64, 64, image=img)], np.zeros((0, 3)))
    >>> f, ff, sec = extract_features(s, SiftMatcher())
    >>> len(f), len(ff)
    (1, 1)
    """
    func = "extract_features"
    check_instance(scene, SceneImages, func, name="scene")
    check_matcher(matcher, func, features=True)
    check_executor(executor, func)
    check_workers(n_workers, func)
    check_bool(progress, func, "progress")
    if on_progress is not None:
        check_callable(on_progress, func, "on_progress")
    jobs = [(matcher, f, flipped) for flipped in (False, True) for f in scene.frames]
    out = _iterate(
        _extract_job,
        jobs,
        executor,
        n_workers=n_workers,
        progress=progress,
        desc="features",
        on_progress=on_progress,
    )
    m = len(scene.frames)
    feats = [o[0] for o in out]
    return feats[:m], feats[m:], float(sum(o[1] for o in out))


# --------------------------------------------------------------------------- one pair
@dataclass(frozen=True, eq=False)
class _PairJob:
    pair: ImagePair
    query: Frame
    flipped: Frame
    matcher: Any
    features: tuple[Features, Features] | None
    settings: CandidateSettings
    scale: float
    seed: int


def _strip(frame: Frame, keep_image: bool) -> Frame:
    # Workers that only match cached features need the geometry, not the pixels.
    return frame if keep_image else replace(frame, image=None)


def _run_pair(job: _PairJob) -> PairCandidate:
    fq, ff, st = job.query, job.flipped, job.settings
    names = (fq.name, ff.name)
    timings = {"matching": 0.0, "lifting": 0.0, "fitting": 0.0}
    t0 = time.perf_counter()
    matches: Matches
    if job.features is not None:
        matches = job.matcher.match_features(*job.features)
    else:
        matches = job.matcher.match(fq.load_image(), flip_image(ff.load_image()))
    timings["matching"] = time.perf_counter() - t0
    base: dict[str, Any] = {
        "n_candidates": int(matches.n_candidates),
        "n_matches": len(matches),
        "timings": timings,
    }
    if len(matches) < st.min_inliers:
        return PairCandidate(
            job.pair,
            names,
            None,
            f"too few matches ({len(matches)} < {st.min_inliers})",
            **base,
        )
    t0 = time.perf_counter()
    uv_q = np.asarray(matches.uv_a, dtype=np.float64)
    uv_f = np.asarray(flip_pixels(np.asarray(matches.uv_b, dtype=np.float64), ff.width))
    lq = lift(fq, uv_q, sparse_radius=st.sparse_radius)
    lf = lift(ff, uv_f, sparse_radius=st.sparse_radius)
    ok = lq.ok & lf.ok
    # The same sparse point on both ends proposes nothing (a self-match on the mirror plane).
    ok &= ~((lq.point_ids >= 0) & (lq.point_ids == lf.point_ids))
    ok &= np.linalg.norm(lq.points - lf.points, axis=1) > 1e-9 * job.scale
    idx = np.flatnonzero(ok)
    timings["lifting"] = time.perf_counter() - t0
    base["n_lifted"] = len(idx)
    if len(idx) < st.min_inliers:
        return PairCandidate(
            job.pair, names, None, f"too few lifted matches ({len(idx)} < {st.min_inliers})", **base
        )
    src, dst = lq.points[idx], lf.points[idx]
    t0 = time.perf_counter()
    try:
        fit = fit_reflection_ransac(
            src,
            dst,
            threshold=st.threshold * job.scale,
            rng=np.random.default_rng([job.seed, job.pair.query, job.pair.flipped]),
            max_trials=st.max_trials,
            min_inliers=st.min_inliers,
        )
    except DegenerateInputError as err:
        timings["fitting"] = time.perf_counter() - t0
        return PairCandidate(job.pair, names, None, f"no consensus: {err}", **base)
    timings["fitting"] = time.perf_counter() - t0
    inl = np.asarray(fit.inliers, dtype=bool)
    k = int(inl.sum())
    res = np.linalg.norm(src[inl] - np.asarray(fit.plane.reflect(dst[inl])), axis=1)
    sel = idx[inl]
    detail: dict[str, Any] = {
        **base,
        "n_inliers": k,
        "rms": float(fit.rms),
        "residuals": res,
        "uv_query": uv_q[sel],
        "uv_flipped": uv_f[sel],
        "points_query": src[inl],
        "points_flipped": dst[inl],
        "point_ids": np.stack([lq.point_ids[sel], lf.point_ids[sel]], axis=1),
    }
    ratio = k / len(idx)
    if ratio < st.min_inlier_ratio:
        return PairCandidate(
            job.pair,
            names,
            None,
            f"inlier ratio {ratio:.2f} < {st.min_inlier_ratio:g}",
            **detail,
        )
    return PairCandidate(job.pair, names, fit.plane.canonical(), "accepted", **detail)


def candidate_planes(
    scene: SceneImages,
    pairs: Sequence[ImagePair],
    *,
    matcher: Matcher | None = None,
    features: tuple[Sequence[Features], Sequence[Features]] | None = None,
    settings: CandidateSettings | None = None,
    scale: float | None = None,
    executor: ExecutorLike = "serial",
    n_workers: int | None = None,
    seed: int = 0,
    progress: bool = False,
    on_progress: ProgressFn | None = None,
) -> list[PairCandidate]:
    """One robust symmetry-plane fit per image pair, with support, residuals and provenance.

    Parameters
    ----------
    scene : SceneImages
        The frames (with depth or sparse geometry).
    pairs : sequence of ImagePair
        The pairs, e.g. from :func:`~symplane.annotate.pairs.select_pairs`.
    matcher : Matcher, optional
        Default :class:`~symplane.annotate.matchers.SiftMatcher`. A :class:`FeatureMatcher`
        uses ``features`` (computed here when not given).
    features : (list of Features, list of Features), optional
        Precomputed features of the images and of the flipped images.
    settings : CandidateSettings, optional
        Thresholds (RANSAC threshold relative to ``scale``).
    scale : float, optional
        Scene scale; default :meth:`SceneImages.scale`.
    executor : {"process", "serial"} or Executor
        How to run the pairs: ``"process"``, a new process pool (see Notes); ``"serial"``, in
        this process; or any :class:`concurrent.futures.Executor`, used as it is.
    n_workers : int, optional
        Workers for ``"process"`` (default ``min(4, cpu_count)``, at most one per pair).
    seed : int
        Base seed; pair ``(i, j)`` uses RANSAC seed ``[seed, i, j]`` (never a generator
        shared across pairs, so the results do not depend on the executor); also the seed of
        the default matcher.
    progress : bool
        Show progress bars.
    on_progress : callable, optional
        ``on_progress("pairs", done, len(pairs))`` as the pairs finish (and ``"features"`` for
        features extracted here).

    Returns
    -------
    list of PairCandidate
        One per pair, in the order of ``pairs`` (rejected ones included).

    Raises
    ------
    AnnotationInputError
        If a frame has no geometry to lift with.
    ValueError
        On an unknown executor or a pair index out of range.

    Shapes
    ------
    - ``len(pairs)`` candidates

    Notes
    -----
    The ``"process"`` pool forks (spawns on Windows) workers that never outlive the calling
    process, so that a killed run does not leave them (hundreds of MB each) behind:

    - On Linux each worker asks the kernel to ``SIGKILL`` it when its parent dies
      (``prctl(PR_SET_PDEATHSIG)``), even by ``kill -9``, and then checks that the parent has
      not already gone. The kernel ties this to the thread that started the pool: the thread
      calling this function, which waits in it until the pool is done.
    - On other POSIX systems a daemon thread in each worker polls ``os.getppid()`` every 0.5 s
      and ends the worker once the parent has changed (the orphan was re-parented).
    - Workers ignore ``SIGINT`` (Ctrl-C reaches the whole process group; the parent stops the
      pool) and end on ``SIGTERM``.
    - If the caller is interrupted (``KeyboardInterrupt``) or a job raises, the jobs not yet
      started are cancelled and the workers killed before the exception propagates.
    - While the workers are forked, ``SIGINT`` and ``SIGTERM`` are held back and delivered
      right after (Python ignores a ``KeyboardInterrupt`` raised inside its fork hooks).

    Examples
    --------
    >>> pytest = __import__("pytest")
    >>> _ = pytest.importorskip("trimesh"), pytest.importorskip("cv2")
    >>> from symplane.synthetic import make_scene, render_views
    >>> from symplane.annotate import scene_from_views, select_pairs
    >>> views = render_views(make_scene("facade", seed=0), 2, size=(240, 320), seed=0)
    >>> s = scene_from_views(views)
    >>> cands = candidate_planes(s, select_pairs(len(s)))
    >>> len(cands), sum(c.accepted for c in cands) >= 1
    (4, True)
    """
    func = "candidate_planes"
    check_instance(scene, SceneImages, func, name="scene")
    pairs = check_image_pairs(pairs, len(scene.frames), func)
    run = resolve_run(
        scene,
        matcher,
        settings,
        scale=scale,
        executor=executor,
        n_workers=n_workers,
        seed=seed,
        progress=progress,
        func=func,
    )
    if features is not None:
        features = _check_features(features, len(scene.frames), func)
    if on_progress is not None:
        check_callable(on_progress, func, "on_progress")
    if features is None and isinstance(run.matcher, FeatureMatcher):
        fa, fb, _ = extract_features(
            scene,
            run.matcher,
            executor=executor,
            n_workers=n_workers,
            progress=progress,
            on_progress=on_progress,
        )
        features = (fa, fb)
    return _fit_pairs(scene, pairs, run, features=features, on_progress=on_progress)


def _check_features(features: Any, m: int, func: str) -> tuple[list[Features], list[Features]]:
    """``features`` as ``(features of the images, features of the flipped images)``."""
    if not (isinstance(features, tuple | list) and len(features) == 2):
        raise ArgumentTypeError(
            f"{func}: `features` must be a pair (features, flipped_features); got "
            f"{type(features).__name__}"
        )
    fa = check_feature_list(features[0], m, func, name="features[0]")
    return fa, check_feature_list(features[1], m, func, name="features[1]")


def _fit_pairs(
    scene: SceneImages,
    pairs: Sequence[ImagePair],
    run: RunSettings,
    features: tuple[Sequence[Features], Sequence[Features]] | None,
    on_progress: ProgressFn | None = None,
) -> list[PairCandidate]:
    """One job per pair, mapped over ``run.executor``; ``features`` serve feature matchers only."""
    jobs = [
        _PairJob(
            pair=p,
            query=_strip(scene.frames[p.query], not run.uses_features),
            flipped=_strip(scene.frames[p.flipped], not run.uses_features),
            matcher=run.matcher,
            features=(features[0][p.query], features[1][p.flipped])
            if run.uses_features and features is not None
            else None,
            settings=run.settings,
            scale=run.scale,
            seed=run.seed,
        )
        for p in pairs
    ]
    return _iterate(
        _run_pair,
        jobs,
        run.executor,
        n_workers=run.n_workers,
        progress=run.progress,
        desc="pairs",
        on_progress=on_progress,
    )
