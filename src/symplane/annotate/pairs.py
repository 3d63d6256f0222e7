"""Which images to match against which flipped images.

A pair ``(i, j)`` means "image ``i`` against the horizontally flipped image ``j``". Within-view
pairs ``(i, i)`` reveal a symmetry seen by one image (its two halves); cross-view pairs
``(i, j)`` reveal one seen across images (the mirror of camera ``j`` is near camera ``i``). The
paper ranks the candidates ``j`` of each ``i`` by image retrieval (ASMK); here the ranking is a
replaceable function returning an ``(M, M)`` similarity matrix, with two implementations:

- :func:`descriptor_similarity`: a global bag-of-visual-words similarity (tf-idf, cosine)
  between image ``i`` and flipped image ``j``, from the local features already extracted;
- :func:`covisibility_similarity`: the number of sparse 3D points two images share in a
  reconstruction.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from .._internal.checks import check_bool, check_instance, check_int, real_array
from .._internal.types import FloatArray
from ..errors import ShapeError
from ._features import check_feature_list
from .matchers import Features
from .scene import SceneImages

__all__ = [
    "ImagePair",
    "SimilarityFn",
    "covisibility_similarity",
    "descriptor_similarity",
    "select_pairs",
]


#: A ranking function: ``(scene, features, flipped_features) -> (M, M)`` similarity, where
#: entry ``[i, j]`` scores image ``i`` against the flipped image ``j`` (larger is more similar).
SimilarityFn = Callable[[SceneImages, Sequence[Features], Sequence[Features]], FloatArray]


class ImagePair(NamedTuple):
    """Image ``query`` matched against the flipped image ``flipped`` (frame indices).

    Examples
    --------
    >>> ImagePair(0, 2).within_view, ImagePair(1, 1).within_view
    (False, True)
    """

    query: int
    flipped: int

    @property
    def within_view(self) -> bool:
        """Whether the pair is an image with its own flip."""
        return self.query == self.flipped


def select_pairs(
    n_images: int,
    similarity: npt.ArrayLike | None = None,
    *,
    n_neighbors: int = 10,
    within_view: bool = True,
) -> list[ImagePair]:
    """Within-view pairs, and for each image the flips of its most similar other images.

    Parameters
    ----------
    n_images : int
        Number of images ``M``.
    similarity : array_like, optional
        ``(M, M)`` scores (``[i, j]``: image ``i`` against flipped image ``j``). ``None`` ranks
        all others equally (ties go to the lower index), i.e. exhaustive when
        ``n_neighbors >= M - 1``.
    n_neighbors : int
        Cross-view partners per image (``0`` for within-view pairs only).
    within_view : bool
        Include ``(i, i)``.

    Returns
    -------
    list of ImagePair
        Sorted by ``(query, flipped)``, without duplicates.

    Raises
    ------
    ShapeError
        If ``similarity`` is not ``(M, M)`` (or not a rectangular array).
    InvalidArgumentError
        If ``n_images < 1`` or ``n_neighbors < 0`` (:class:`ArgumentTypeError` for a
        non-integer, a non-bool ``within_view`` or a complex ``similarity``).

    Shapes
    ------
    - ``similarity``: ``(M, M)``; return: at most ``M (1 + n_neighbors)`` pairs

    Examples
    --------
    >>> select_pairs(3, n_neighbors=1)
    [ImagePair(query=0, flipped=0), ImagePair(query=0, flipped=1), ImagePair(query=1, flipped=0), \
ImagePair(query=1, flipped=1), ImagePair(query=2, flipped=0), ImagePair(query=2, flipped=2)]
    >>> sim = np.array([[0, 1, 5], [1, 0, 0], [5, 2, 0]])
    >>> [p for p in select_pairs(3, sim, n_neighbors=1, within_view=False)]
    [ImagePair(query=0, flipped=2), ImagePair(query=1, flipped=0), ImagePair(query=2, flipped=0)]
    """
    func = "select_pairs"
    n_images = check_int(n_images, func, "n_images", low=1)
    n_neighbors = check_int(n_neighbors, func, "n_neighbors", low=0)
    within_view = check_bool(within_view, func, "within_view")
    if similarity is None:
        sim = np.zeros((n_images, n_images))
    else:
        sim = real_array(similarity, func, "similarity")
        if sim.shape != (n_images, n_images):
            raise ShapeError(
                f"{func}: `similarity` must have shape ({n_images}, {n_images}); got {sim.shape}"
            )
    pairs: set[ImagePair] = set()
    for i in range(n_images):
        if within_view:
            pairs.add(ImagePair(i, i))
        others = np.array([j for j in range(n_images) if j != i], dtype=np.int64)
        if len(others) == 0 or n_neighbors == 0:
            continue
        order = np.lexsort((others, -np.nan_to_num(sim[i, others], nan=-np.inf)))
        for j in others[order[:n_neighbors]]:
            pairs.add(ImagePair(i, int(j)))
    return sorted(pairs)


def descriptor_similarity(
    scene: SceneImages,
    features: Sequence[Features],
    flipped_features: Sequence[Features],
    *,
    vocabulary_size: int = 256,
    max_descriptors: int = 6000,
    seed: int = 0,
) -> FloatArray:
    """Bag-of-visual-words similarity of each image to each flipped image.

    A vocabulary of ``vocabulary_size`` words is learnt by k-means (8 Lloyd steps) on (a sample of)
    all descriptors; each image and each flipped image becomes a tf-idf weighted,
    L2-normalised word histogram; the similarity is the cosine of the histograms of image ``i``
    and flipped image ``j``. It is a small classical stand-in for ASMK retrieval.

    Parameters
    ----------
    scene : SceneImages
        The scene (unused except for its size; part of the :data:`SimilarityFn` signature).
    features, flipped_features : sequence of Features
        Features of each image and of each flipped image.
    vocabulary_size : int
        Number of visual words (reduced when there are few descriptors).
    max_descriptors : int
        Descriptors sampled to learn the vocabulary.
    seed : int
        Seed of the sampling and of k-means.

    Returns
    -------
    ndarray
        ``(M, M)`` similarities in ``[0, 1]``.

    Raises
    ------
    ShapeError
        If the feature lists do not have one entry per frame.
    InvalidArgumentError
        If ``vocabulary_size`` or ``max_descriptors`` is below 1 or ``seed`` negative
        (:class:`ArgumentTypeError` for a non-integer, or a list holding no Features).

    Shapes
    ------
    - return: ``(M, M)``

    Examples
    --------
    >>> from symplane.annotate.scene import Frame
    >>> rng = np.random.default_rng(0)
    >>> d = [rng.random((50, 8)).astype(np.float32) for _ in range(2)]
    >>> feats = [Features(np.zeros((50, 2)), x, (9, 9)) for x in d]
    >>> scene = SceneImages([Frame(str(i), np.eye(3), np.eye(4), 9, 9) for i in range(2)],
    ...                     np.zeros((0, 3)))
    >>> s = descriptor_similarity(scene, feats, feats, vocabulary_size=8)
    >>> s.shape, bool(np.allclose(np.diag(s), 1.0))
    ((2, 2), True)
    """
    func = "descriptor_similarity"
    check_instance(scene, SceneImages, func, name="scene")
    m = len(scene.frames)
    features = check_feature_list(features, m, func, name="features")
    flipped_features = check_feature_list(flipped_features, m, func, name="flipped_features")
    check_int(vocabulary_size, func, "vocabulary_size", low=1)
    check_int(max_descriptors, func, "max_descriptors", low=1)
    check_int(seed, func, "seed", low=0)  # numpy's generators refuse negative seeds
    all_desc = [f.descriptors for f in (*features, *flipped_features) if len(f)]
    if not all_desc:
        return np.zeros((m, m))
    stacked = np.concatenate(all_desc).astype(np.float32)
    rng = np.random.default_rng(seed)
    if len(stacked) > max_descriptors:
        stacked = stacked[rng.choice(len(stacked), max_descriptors, replace=False)]
    k = int(max(2, min(vocabulary_size, len(stacked) // 4)))
    if len(stacked) < k:
        return np.zeros((m, m))
    words = _kmeans(stacked.astype(np.float64), k, rng)

    def hist(f: Features) -> FloatArray:
        if not len(f):
            return np.zeros(k)
        return np.bincount(_nearest(f.descriptors.astype(np.float64), words), minlength=k).astype(
            np.float64
        )

    h_a = np.stack([hist(f) for f in features])
    h_b = np.stack([hist(f) for f in flipped_features])
    df = ((h_a > 0).sum(0) + (h_b > 0).sum(0)).astype(np.float64)
    idf = np.log((2 * m + 1) / (df + 1)) + 1.0  # smoothed: a word in every image still counts
    wa, wb = h_a * idf, h_b * idf
    wa /= np.maximum(np.linalg.norm(wa, axis=1, keepdims=True), 1e-12)
    wb /= np.maximum(np.linalg.norm(wb, axis=1, keepdims=True), 1e-12)
    out: FloatArray = np.clip(wa @ wb.T, 0.0, 1.0)
    return out


def _nearest(x: FloatArray, centres: FloatArray) -> npt.NDArray[np.intp]:
    """Index of the nearest centre of each row (squared Euclidean, by one matrix product)."""
    d = (centres * centres).sum(1)[None, :] - 2.0 * (x @ centres.T)
    return np.asarray(np.argmin(d, axis=1))


def _kmeans(x: FloatArray, k: int, rng: np.random.Generator, iterations: int = 8) -> FloatArray:
    """Lloyd's k-means from ``k`` distinct random samples (a small, deterministic vocabulary)."""
    centres = x[rng.choice(len(x), k, replace=False)].copy()
    for _ in range(iterations):
        lab = _nearest(x, centres)
        counts = np.bincount(lab, minlength=k)
        sums = np.zeros_like(centres)
        np.add.at(sums, lab, x)
        filled = counts > 0
        centres[filled] = sums[filled] / counts[filled, None]
    return centres


def covisibility_similarity(
    scene: SceneImages,
    features: Sequence[Features] = (),
    flipped_features: Sequence[Features] = (),
) -> FloatArray:
    """The number of sparse 3D points each pair of images shares (co-visibility).

    Images that see the same points were taken from nearby viewpoints; for a bilateral facade
    photographed from the front, the mirror of such a neighbour is near the image too. Frames
    without sparse geometry share nothing.

    Parameters
    ----------
    scene : SceneImages
        The scene.
    features, flipped_features : sequence of Features
        Unused (part of the :data:`SimilarityFn` signature).

    Returns
    -------
    ndarray
        ``(M, M)`` shared-point counts (the diagonal holds each image's own count).

    Raises
    ------
    ShapeError
        Never for a well-formed scene.

    Shapes
    ------
    - return: ``(M, M)``

    Examples
    --------
    >>> from symplane.annotate.scene import Frame, SparseGeometry
    >>> def fr(name, ids):
    ...     g = SparseGeometry(np.zeros((len(ids), 2)), np.zeros((len(ids), 3)), np.array(ids))
    ...     return Frame(name, np.eye(3), np.eye(4), 9, 9, sparse=g)
    >>> s = SceneImages([fr("a", [1, 2, 3]), fr("b", [2, 3]), fr("c", [9])], np.zeros((0, 3)))
    >>> covisibility_similarity(s)
    array([[3., 2., 0.],
           [2., 2., 0.],
           [0., 0., 1.]])
    """
    check_instance(scene, SceneImages, "covisibility_similarity", name="scene")
    sets = [
        set(f.sparse.point_ids.tolist()) if f.sparse is not None else set() for f in scene.frames
    ]
    m = len(sets)
    out = np.zeros((m, m))
    for i in range(m):
        for j in range(i, m):
            out[i, j] = out[j, i] = len(sets[i] & sets[j])
    return out
