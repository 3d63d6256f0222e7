"""The scene annotation: candidates of all pairs, clustered into the scene's symmetry planes."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from .._internal.checks import (
    check_bool,
    check_callable,
    check_instance,
    check_int,
    check_real,
    optional_real,
)
from .._internal.types import FloatArray, IntArray
from ..cluster import cluster_planes, complete_dihedral
from ..errors import ArgumentTypeError
from ..plane import Plane
from ..plane._sets import angles_deg
from ._diagnosis import Diagnosis, diagnose
from ._settings import CandidateSettings, ExecutorLike, RunSettings, check_image_pairs, resolve_run
from .candidates import PairCandidate, ProgressFn, candidate_planes, extract_features
from .depth import DepthMaps, DepthSettings
from .depth_io import check_depth_option, dense_depth
from .matchers import FeatureMatcher, Features, Matcher
from .pairs import (
    ImagePair,
    SimilarityFn,
    covisibility_similarity,
    descriptor_similarity,
    select_pairs,
)
from .scene import SceneImages

__all__ = ["PlaneAnnotation", "SceneAnnotation", "annotate_scene"]


@dataclass(frozen=True, eq=False)
class PlaneAnnotation:
    """One annotated symmetry plane and the evidence behind it.

    Attributes
    ----------
    plane : Plane
        The plane (batch shape ``()``, canonical sign), world frame.
    support : float
        Total RANSAC inliers of the member pairs (0 for a plane added by dihedral completion).
    n_pairs : int
        Number of member pairs.
    members : ndarray of int64
        Indices of the member candidates in :attr:`SceneAnnotation.candidates`.
    completed : bool
        Added by :func:`symplane.complete_dihedral` rather than observed.
    angle_spread_deg : float
        Largest angle between a member's plane and this plane (consistency across pairs).
    offset_spread : float
        Largest sign-aligned offset difference of a member, relative to the scene scale.

    Shapes
    ------
    - ``plane``: ``()``; ``members``: ``(n_pairs,)``

    Examples
    --------
    >>> a = PlaneAnnotation(Plane([1.0, 0, 0], 0.0), 40.0, 2, np.array([0, 3]))
    >>> a.completed, a.n_pairs
    (False, 2)
    """

    plane: Plane[Any]
    support: float
    n_pairs: int
    members: IntArray
    completed: bool = False
    angle_spread_deg: float = 0.0
    offset_spread: float = 0.0


@dataclass(frozen=True, eq=False)
class SceneAnnotation:
    """The symmetry planes of a scene with per-pair provenance.

    Attributes
    ----------
    annotations : list of PlaneAnnotation
        By decreasing support (completed planes last).
    candidates : list of PairCandidate
        Every pair tried, accepted or not.
    labels : ndarray of int64
        Index into ``annotations`` of each candidate's cluster, ``-1`` for rejected pairs and
        noise.
    scale : float
        The scene scale all tolerances were relative to.
    names : list of str
        Frame names (pair indices refer to them).
    timings : dict
        Seconds per stage: ``"depth"``, ``"features"``, ``"similarity"``, ``"matching"``,
        ``"lifting"``, ``"fitting"`` (summed over workers), ``"clustering"`` and the
        wall-clock ``"total"``.
    settings : dict
        The settings used, for the JSON export.
    depth : DepthMaps or None
        The dense depth the matches were lifted with (None: sparse SfM points only); written
        next to ``planes.json`` by the command line. ``depth.apply(scene)`` gives the scene with
        these maps, e.g. for :func:`~symplane.annotate.image_labels`.
    diagnosis : Diagnosis or None
        Why no plane was found (None when there are planes).

    Shapes
    ------
    - ``planes``: ``(K,)``; ``support``: ``(K,)``; ``labels``: ``(len(candidates),)``

    Examples
    --------
    >>> ann = SceneAnnotation([], [], np.zeros(0, np.int64), 1.0, [])
    >>> ann.planes.shape, ann.support.shape
    ((0,), (0,))
    """

    annotations: list[PlaneAnnotation]
    candidates: list[PairCandidate]
    labels: IntArray
    scale: float
    names: list[str]
    timings: dict[str, float] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)
    depth: DepthMaps | None = None
    diagnosis: Diagnosis | None = None

    @property
    def planes(self) -> Plane[Any]:
        """All planes as one batch ``(K,)``."""
        return Plane.stack([a.plane for a in self.annotations])

    @property
    def support(self) -> FloatArray:
        """Support of each plane, ``(K,)``."""
        return np.array([a.support for a in self.annotations], dtype=np.float64)

    @property
    def pairs(self) -> list[ImagePair]:
        """The pairs tried, in candidate order."""
        return [c.pair for c in self.candidates]


def _spread(
    plane: Plane[Any], members: Sequence[PairCandidate], scale: float
) -> tuple[float, float]:
    n0, d0 = np.asarray(plane.normal), float(plane.offset)
    ang, off = 0.0, 0.0
    for c in members:
        if c.plane is None:
            continue
        n, d = np.asarray(c.plane.normal), float(c.plane.offset)
        dot = float(n @ n0)
        sgn = 1.0 if dot >= 0 else -1.0
        ang = max(ang, float(angles_deg(n[None], n0[None])[0, 0]))
        off = max(off, abs(sgn * d - d0) / scale)
    return ang, off


#: The stages timed by :func:`annotate_scene`, in report order (``"total"`` comes last).
_STAGES = ("depth", "features", "similarity", "matching", "lifting", "fitting", "clustering")

_FeaturePair = tuple[list[Features], list[Features]]


@dataclass(frozen=True, eq=False)
class _Choices:
    """Every choice of one :func:`annotate_scene` run, resolved once."""

    run: RunSettings
    n_neighbors: int
    within_view: bool
    angle_eps_deg: float
    offset_eps: float
    min_pairs: int
    core_weight: float  # DBSCAN core weight in inliers
    dihedral: bool
    depth: str | Path

    def record(self) -> dict[str, Any]:
        """The settings as stored in :attr:`SceneAnnotation.settings` (and the JSON)."""
        st = self.run.settings
        return {
            "depth": self.depth if isinstance(self.depth, str) else "folder",
            "matcher": type(self.run.matcher).__name__,
            "n_neighbors": self.n_neighbors,
            "within_view": self.within_view,
            "ransac_threshold": st.threshold,
            "min_inliers": st.min_inliers,
            "min_inlier_ratio": st.min_inlier_ratio,
            "sparse_radius": st.sparse_radius,
            "angle_eps_deg": self.angle_eps_deg,
            "offset_eps": self.offset_eps,
            "min_pairs": self.min_pairs,
            "dihedral": self.dihedral,
            "seed": self.run.seed,
        }


def annotate_scene(
    scene: SceneImages,
    *,
    matcher: Matcher | None = None,
    similarity: SimilarityFn | Literal["auto"] | None = "auto",
    n_neighbors: int = 10,
    within_view: bool = True,
    pairs: Sequence[ImagePair] | None = None,
    settings: CandidateSettings | None = None,
    angle_eps_deg: float = 2.0,
    offset_eps: float = 0.02,
    min_pairs: int = 2,
    min_support: float | None = None,
    dihedral: bool = False,
    executor: ExecutorLike = "process",
    n_workers: int | None = None,
    seed: int = 0,
    progress: bool = False,
    depth: str | Path = "stereo",
    depth_settings: DepthSettings | None = None,
    on_progress: ProgressFn | None = None,
) -> SceneAnnotation:
    """Annotate a scene with its symmetry planes (the paper's dataset-curation pipeline).

    0. Dense depth (``depth``, :func:`~symplane.annotate.dense_depth`): by default the paper's
       dense depth map per image, from plane-sweep stereo
       (:func:`~symplane.annotate.stereo_depth`) for the frames that carry none (photos with
       SfM points; a synthetic scene keeps its rendered depth), or read from a folder, or none
       (``"sparse"``: the SfM points lift the matches).
    1. Features of every image and every flipped image (when the matcher is a
       :class:`~symplane.annotate.matchers.FeatureMatcher`).
    2. Pairs: within-view ``(i, i)`` and, per image, the flips of the ``n_neighbors`` most
       similar images under ``similarity``.
    3. Per pair, in ``executor``: match, lift, robust fit
       (:func:`~symplane.annotate.candidates.candidate_planes`).
    4. Clustering of the accepted pairs' planes with :func:`symplane.cluster_planes`, weighted
       by inliers, in a scale-aware neighbourhood: angles within ``angle_eps_deg`` and offsets
       within ``offset_eps`` times the scene scale (:meth:`SceneImages.scale`, the median
       camera-to-point distance: SfM scale is arbitrary). Clusters with fewer than
       ``min_pairs`` pairs are dropped.
    5. Optionally, :func:`symplane.complete_dihedral` adds the missing planes of k-fold groups.

    Parameters
    ----------
    scene : SceneImages
        The frames with their geometry.
    matcher : Matcher, optional
        Default :class:`~symplane.annotate.matchers.SiftMatcher`.
    similarity : callable, "auto" or None
        Pair ranking (:data:`~symplane.annotate.pairs.SimilarityFn`). ``"auto"``: descriptor
        similarity when features exist, else co-visibility for sparse scenes, else none (all
        pairs rank equally).
    n_neighbors : int
        Cross-view partners per image.
    within_view : bool
        Include each image with its own flip.
    pairs : sequence of ImagePair, optional
        Explicit pairs (overrides the selection).
    settings : CandidateSettings, optional
        Per-pair thresholds.
    angle_eps_deg, offset_eps : float
        Clustering radii (degrees; fraction of the scene scale).
    min_pairs : int
        Fewest member pairs of a reported plane.
    min_support : float, optional
        DBSCAN core weight in inliers; default ``2 * settings.min_inliers``.
    dihedral : bool
        Complete dihedral groups.
    executor : {"process", "serial"} or Executor
        ``"process"`` (default): a new process pool; ``"serial"``: in this process; or any
        :class:`concurrent.futures.Executor` (e.g. a thread pool, or an adapter to a cluster).
    n_workers : int, optional
        Pool size for ``"process"`` (default ``min(4, cpu_count)``).
    seed : int
        Seed of RANSAC (pair ``(i, j)`` draws from ``[seed, i, j]``), of the vocabulary and
        of the default matcher's approximate search. For the same scene and seed the result
        is the same whatever the executor, the worker count or the order in which the pairs
        finish (see the Determinism section of the annotation guide).
    progress : bool
        Show progress bars (tqdm).
    depth : {"stereo", "sparse"} or path
        The dense depth to lift with (step 0): ``"stereo"`` (default), ``"sparse"`` or a folder
        of depth maps (COLMAP ``.bin``, ``.npy``, 16-bit PNG in mm; aligned to the SfM points).
        Pixels the dense depth cannot lift are lifted from the SfM points.
    depth_settings : DepthSettings, optional
        Settings of the stereo.
    on_progress : callable, optional
        Called as ``on_progress(stage, done, total)`` while the run goes: ``"depth"`` (frames),
        ``"features"`` (images and flipped images), ``"pairs"``, then ``"clustering"`` (0 of
        1, then 1 of 1).

    Returns
    -------
    SceneAnnotation
        Planes by support with provenance, the dense depth used, and a
        :class:`~symplane.annotate.Diagnosis` when no plane was found.

    Raises
    ------
    AnnotationInputError
        If a frame has no geometry, or ``depth`` names no folder (or one that misses maps).
    FileFormatError
        If a depth map of the folder is unreadable, of another size or holds negative or
        non-finite depths (the message names the file).
    ValueError
        On invalid settings.

    Shapes
    ------
    - ``result.planes``: ``(K,)``

    Examples
    --------
    >>> pytest = __import__("pytest")
    >>> _ = pytest.importorskip("trimesh"), pytest.importorskip("cv2")
    >>> from symplane.synthetic import make_scene, render_views
    >>> from symplane.annotate import scene_from_views
    >>> scene = make_scene("facade", seed=0)
    >>> s = scene_from_views(render_views(scene, 4, size=(240, 320), seed=0))
    >>> ann = annotate_scene(s, executor="serial")
    >>> tol = 0.01 * scene.scale
    >>> bool(ann.planes[0].isclose(scene.planes[0], angle_tol_deg=1.0, offset_tol=tol))
    True
    """
    func = "annotate_scene"
    check_instance(scene, SceneImages, func, name="scene")
    _check_similarity(similarity)
    if pairs is not None:
        pairs = check_image_pairs(pairs, len(scene.frames), func)
    depth_choice = check_depth_option(depth, func)
    if depth_settings is not None:
        check_instance(depth_settings, DepthSettings, func, name="depth_settings")
    if on_progress is not None:
        check_callable(on_progress, func, "on_progress")
    t_start = time.perf_counter()
    # The scale is the scene's own here; candidate_planes accepts another.
    run = resolve_run(
        scene,
        matcher,
        settings,
        scale=None,
        executor=executor,
        n_workers=n_workers,
        seed=seed,
        progress=progress,
        func=func,
    )
    support = optional_real(min_support, func, "min_support", low=0.0)
    ch = _Choices(
        run,
        check_int(n_neighbors, func, "n_neighbors", low=0),
        check_bool(within_view, func, "within_view"),
        check_real(angle_eps_deg, func, "angle_eps_deg", low=0.0, low_open=True),
        check_real(offset_eps, func, "offset_eps", low=0.0, low_open=True),
        check_int(min_pairs, func, "min_pairs", low=1),
        support if support is not None else 2.0 * run.settings.min_inliers,
        check_bool(dihedral, func, "dihedral"),
        depth_choice,
    )
    timings = dict.fromkeys(_STAGES, 0.0)
    t0 = time.perf_counter()
    dmaps = dense_depth(
        scene,
        depth_choice,
        settings=depth_settings,
        executor=run.executor,
        n_workers=run.n_workers,
        progress=run.progress,
        on_progress=on_progress,
    )
    timings["depth"] = time.perf_counter() - t0
    lifted = dmaps.apply(scene) if dmaps is not None else scene
    features = _features(lifted, run, timings, on_progress=on_progress)
    if pairs is None:
        pairs = _choose_pairs(lifted, ch, features, similarity=similarity, timings=timings)
    cands = _fit_candidates(
        lifted, list(pairs), run, features=features, timings=timings, on_progress=on_progress
    )
    t0 = time.perf_counter()
    if on_progress is not None:
        on_progress("clustering", 0, 1)
    labels, annotations = _cluster(cands, ch)
    annotations += _complete_groups(annotations, ch)
    if on_progress is not None:
        on_progress("clustering", 1, 1)
    timings["clustering"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - t_start
    why = None if annotations else _diagnose(cands, ch, dmaps)
    record = ch.record()
    if dmaps is not None:
        record["depth_settings"] = dict(dmaps.settings)
    return SceneAnnotation(
        annotations, cands, labels, run.scale, scene.names, timings, record, dmaps, why
    )


def _diagnose(cands: Sequence[PairCandidate], ch: _Choices, dmaps: DepthMaps | None) -> Diagnosis:
    """Why no plane came out (:mod:`~symplane.annotate._diagnosis`)."""
    st = ch.run.settings
    return diagnose(
        cands,
        min_inliers=st.min_inliers,
        min_inlier_ratio=st.min_inlier_ratio,
        min_pairs=ch.min_pairs,
        min_support=ch.core_weight,
        angle_eps_deg=ch.angle_eps_deg,
        offset_eps=ch.offset_eps,
        scale=ch.run.scale,
        dense=dmaps is not None,
        coverage=dmaps.median_coverage if dmaps is not None else None,
        matcher=ch.run.matcher,
    )


def _check_similarity(similarity: Any) -> None:
    """``similarity`` is ``"auto"``, None or a ranking function."""
    if similarity is None or callable(similarity):
        return
    if not (isinstance(similarity, str) and similarity == "auto"):
        raise ArgumentTypeError(
            "annotate_scene: `similarity` must be 'auto', None or a function (scene, features, "
            f"flipped_features) -> (M, M) array; got {type(similarity).__name__} {similarity!r}"
        )


def _features(
    scene: SceneImages,
    run: RunSettings,
    timings: dict[str, float],
    on_progress: ProgressFn | None = None,
) -> _FeaturePair | None:
    """Step 1: features of every image and flipped image, once, for a feature matcher."""
    if not isinstance(run.matcher, FeatureMatcher):
        return None
    fa, fb, sec = extract_features(
        scene,
        run.matcher,
        executor=run.executor,
        n_workers=run.n_workers,
        progress=run.progress,
        on_progress=on_progress,
    )
    timings["features"] = sec
    return fa, fb


def _choose_pairs(
    scene: SceneImages,
    ch: _Choices,
    features: _FeaturePair | None,
    similarity: SimilarityFn | Literal["auto"] | None,
    timings: dict[str, float],
) -> list[ImagePair]:
    """Step 2: within-view pairs and each image's most similar flipped partners."""
    t0 = time.perf_counter()
    sim: FloatArray | None = None
    if similarity == "auto":
        if features is not None:
            sim = descriptor_similarity(scene, features[0], features[1], seed=ch.run.seed)
        elif any(f.sparse is not None for f in scene.frames):
            sim = covisibility_similarity(scene)
    elif similarity is not None:
        sim = np.asarray(similarity(scene, *(features or ([], []))), dtype=np.float64)
    pairs = select_pairs(
        len(scene.frames), sim, n_neighbors=ch.n_neighbors, within_view=ch.within_view
    )
    timings["similarity"] = time.perf_counter() - t0
    return pairs


def _fit_candidates(
    scene: SceneImages,
    pairs: list[ImagePair],
    run: RunSettings,
    features: _FeaturePair | None,
    timings: dict[str, float],
    on_progress: ProgressFn | None = None,
) -> list[PairCandidate]:
    """Step 3: one robust plane per pair, with the run's resolved settings handed down."""
    cands = candidate_planes(
        scene,
        pairs,
        matcher=run.matcher,
        features=features,
        settings=run.settings,
        scale=run.scale,
        executor=run.executor,
        n_workers=run.n_workers,
        seed=run.seed,
        progress=run.progress,
        on_progress=on_progress,
    )
    for c in cands:
        for k in ("matching", "lifting", "fitting"):
            timings[k] += c.timings.get(k, 0.0)
    return cands


def _cluster(
    cands: Sequence[PairCandidate], ch: _Choices
) -> tuple[IntArray, list[PlaneAnnotation]]:
    """Step 4: cluster the accepted planes; clusters of fewer than ``min_pairs`` are dropped."""
    labels = np.full(len(cands), -1, np.int64)
    annotations: list[PlaneAnnotation] = []
    acc = [(i, c.plane) for i, c in enumerate(cands) if c.plane is not None]
    if not acc:
        return labels, annotations
    stacked = Plane.stack([p for _, p in acc])
    res = cluster_planes(
        # Plane() normalises the (already unit) normals once more, which moves them by an ulp
        # or so; kept so that the planes found stay bit-identical to earlier versions.
        Plane(stacked.normal, stacked.offset),
        angle_eps_deg=ch.angle_eps_deg,
        offset_eps=ch.offset_eps,
        min_samples=max(1, math.ceil(ch.core_weight)),
        scale=ch.run.scale,
        weights=np.array([cands[i].support for i, _ in acc]),
    )
    for cl in res:
        members = np.array([acc[int(i)][0] for i in cl.members], dtype=np.int64)
        if len(members) < ch.min_pairs:
            continue
        ang, off = _spread(cl.plane, [cands[i] for i in members], ch.run.scale)
        labels[members] = len(annotations)
        annotations.append(
            PlaneAnnotation(cl.plane, float(cl.support), len(members), members, False, ang, off)
        )
    return labels, annotations


def _complete_groups(annotations: Sequence[PlaneAnnotation], ch: _Choices) -> list[PlaneAnnotation]:
    """Step 5 (``dihedral``): the planes that complete k-fold groups, with no support."""
    if not ch.dihedral or len(annotations) < 2:
        return []
    comp = complete_dihedral(
        Plane.stack([a.plane for a in annotations]),
        angle_tol_deg=ch.angle_eps_deg,
        distance_tol=ch.offset_eps * ch.run.scale,
    )
    return [
        PlaneAnnotation(comp.added[j].canonical(), 0.0, 0, np.zeros(0, np.int64), completed=True)
        for j in range(comp.added.shape[0])
    ]
