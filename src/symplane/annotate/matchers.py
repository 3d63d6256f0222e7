r"""Image matchers: two images in, pixel correspondences with scores out.

The pipeline matches an image against the *horizontally flipped* copy of another (or the same)
image: a feature of a mirror-symmetric building in image ``i`` looks like the mirrored patch of
its symmetric counterpart in image ``j``, so it matches in the flipped image ``j``.

**The protocol.** Any object with ``match(image_a, image_b) -> Matches`` is a :class:`Matcher`;
the pipeline calls it with image ``i`` and the flipped image ``j`` and maps the second end back
with :func:`symplane.camera.flip_pixels`. Matchers that can describe each image once and match
descriptors later also implement :class:`FeatureMatcher` (``extract`` and ``match_features``);
the pipeline then computes the features of each image and of each flipped image once.

**Plugging in a dense matcher** (MASt3R, RoMa, LoFTR, ...): wrap it in a class with a ``match``
method that runs the network on the pair, keeps the confident correspondences (for MASt3R,
reciprocal nearest neighbours of the dense descriptors with confidence above a threshold) and
returns them as :class:`Matches` in *full-resolution OpenCV pixel coordinates* of the two
inputs, with the confidences as ``scores``. Nothing else changes: lifting, RANSAC and clustering
consume the same arrays. A dense matcher that also predicts depth can be paired with
:func:`symplane.annotate.scene.scene_from_views`-style frames that carry those depth maps.

Example (documentation only; ``mast3r`` is not a dependency)::

    class Mast3rMatcher:
        def __init__(self, model, *, min_conf=1.5):
            self.model, self.min_conf = model, min_conf

        def match(self, image_a, image_b):
            out = run_mast3r(self.model, image_a, image_b)        # your inference code
            keep = out.confidence >= self.min_conf
            return Matches(out.uv_a[keep], out.uv_b[keep], out.confidence[keep], int(keep.size))
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from .._internal.checks import check_image, check_instance, check_int, check_real, real_array
from .._internal.optional import require
from .._internal.types import FloatArray
from ..errors import ShapeError

__all__ = ["FeatureMatcher", "Features", "Matcher", "Matches", "SiftMatcher"]

# cv2.setRNGSeed takes a C int: larger seeds are folded into its non-negative range.
_CV_SEED_MODULUS = 2**31


@dataclass(frozen=True, eq=False)
class Matches:
    """Pixel correspondences between two images.

    Attributes
    ----------
    uv_a, uv_b : ndarray
        Matched pixels in the first and second image (OpenCV centres, each image's full
        resolution).
    scores : ndarray
        Confidence of each match, larger is better (for SIFT: ``1 - ratio``, in ``[0, 1]``).
    n_candidates : int
        Tentative matches before the geometric check (equal to ``len`` without one).

    Shapes
    ------
    - ``uv_a``, ``uv_b``: ``(N, 2)``; ``scores``: ``(N,)``

    Raises
    ------
    ShapeError
        If the arrays do not have matching ``(N, 2)``/``(N,)`` shapes.

    Examples
    --------
    >>> m = Matches(np.zeros((3, 2)), np.ones((3, 2)), np.full(3, 0.5), 10)
    >>> len(m), m.n_candidates
    (3, 10)
    >>> len(Matches.empty())
    0
    """

    uv_a: FloatArray
    uv_b: FloatArray
    scores: FloatArray
    n_candidates: int = 0

    def __post_init__(self) -> None:
        func = "Matches"
        a, b = real_array(self.uv_a, func, "uv_a"), real_array(self.uv_b, func, "uv_b")
        s = real_array(self.scores, func, "scores")
        check_int(self.n_candidates, func, "n_candidates", low=0)
        n = a.shape[0] if a.ndim == 2 else -1
        if a.shape != (n, 2) or b.shape != (n, 2) or s.shape != (n,):
            raise ShapeError(
                f"Matches: need uv_a, uv_b of shape (N, 2) and scores (N,); got {a.shape}, "
                f"{b.shape}, {s.shape}"
            )

    def __len__(self) -> int:
        return int(self.uv_a.shape[0])

    @classmethod
    def empty(cls, n_candidates: int = 0) -> Matches:
        """No matches."""
        return cls(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), n_candidates)


@dataclass(frozen=True, eq=False)
class Features:
    """Local features of one image.

    Attributes
    ----------
    uv : ndarray
        Keypoint positions (OpenCV centres, full resolution of the image given to ``extract``).
    descriptors : ndarray of float32
        One descriptor per keypoint.
    size : (int, int)
        ``(height, width)`` of the image they were extracted from.

    Shapes
    ------
    - ``uv``: ``(N, 2)``; ``descriptors``: ``(N, D)``

    Examples
    --------
    >>> f = Features(np.zeros((0, 2)), np.zeros((0, 128), np.float32), (4, 4))
    >>> len(f)
    0
    """

    uv: FloatArray
    descriptors: npt.NDArray[np.float32]
    size: tuple[int, int]

    def __len__(self) -> int:
        return int(self.uv.shape[0])


@runtime_checkable
class Matcher(Protocol):
    """Anything that matches two images.

    ``match(image_a, image_b)`` takes two RGB uint8 images ``(H, W, 3)`` and returns
    :class:`Matches` in their full-resolution OpenCV pixel coordinates. Implementations must be
    picklable to run in a process pool.
    """

    def match(self, image_a: npt.NDArray[np.uint8], image_b: npt.NDArray[np.uint8]) -> Matches:
        """Correspondences between ``image_a`` and ``image_b``."""
        ...


@runtime_checkable
class FeatureMatcher(Matcher, Protocol):
    """A :class:`Matcher` that can cache features per image.

    It describes each image once (``extract``) and matches the descriptions
    (``match_features``).
    """

    def extract(self, image: npt.NDArray[np.uint8]) -> Features:
        """Local features of one image."""
        ...

    def match_features(self, a: Features, b: Features) -> Matches:
        """Correspondences between two feature sets."""
        ...


@dataclass(frozen=True)
class SiftMatcher:
    r"""OpenCV SIFT with Lowe's ratio test and a fundamental-matrix RANSAC check.

    Images are converted to grayscale and downscaled so that their longer side is at most
    ``max_size`` (keypoints are mapped back to full resolution). Tentative matches are the
    nearest neighbours whose distance is below ``ratio`` times the second nearest; the geometric
    check keeps the inliers of a fundamental matrix estimated by RANSAC (MAGSAC++) with a
    threshold of ``ransac_px`` pixels at the working resolution.

    **Why epipolar geometry holds against a flipped image.** Let the scene be invariant under a
    reflection :math:`M` (linear part :math:`A`, :math:`\det A = -1`) and let :math:`F` be the
    horizontal pixel flip. The flipped image of camera :math:`P = K[R \mid t]` shows the scene
    point :math:`X` at :math:`F P X = (F P M)(M X)`, and :math:`M X` is again a scene point.
    With :math:`D = \mathrm{diag}(-1, 1, 1)`, :math:`F P M = K' [R' \mid t']` where
    :math:`K' = F K D` is a valid intrinsic matrix (principal point at :math:`W - 1 - c_x`) and
    :math:`R' = D R A` is a rotation (:math:`\det D = \det A = -1`). So the flipped image is an
    ordinary view of the *same* scene from a real camera (the mirror image of the original), and
    matches between image ``i`` and flipped image ``j`` obey a fundamental matrix. Many
    epipolar inliers indicate a symmetric scene; a non-symmetric one yields few. (When the camera
    lies on the mirror plane, the mirrored camera coincides with it and the matches follow a
    homography, which a fundamental matrix also explains.)

    Parameters
    ----------
    n_features : int
        Maximum number of SIFT keypoints per image.
    ratio : float
        Lowe ratio, in ``(0, 1]``.
    max_size : int
        Longest image side used for detection.
    ransac_px : float
        Epipolar RANSAC threshold in working-resolution pixels.
    min_matches : int
        Fewer tentative matches than this (at least 8) return no matches.
    contrast_threshold : float
        SIFT contrast threshold (OpenCV's default 0.04; lower finds more keypoints on
        synthetic, low-texture images).
    flann_above : int
        Use approximate (FLANN kd-tree) instead of brute-force nearest neighbours when both
        images have more keypoints than this.
    seed : int
        Seed of the randomised kd-trees of the approximate search (``>= 0``).

    Raises
    ------
    ValueError
        On out-of-range settings.
    ImportError
        If OpenCV (``symplane[opencv]``) is missing when used.

    Shapes
    ------
    - images: ``(H, W, 3)`` uint8; matches ``(N, 2)``

    Notes
    -----
    **Determinism.** The matches of two images depend on the two images (or feature sets) and
    the settings only, not on what the process matched before, nor on the thread or the
    number of threads:

    - SIFT detection and description, the brute-force search and OpenCV's MAGSAC++ (which
      seeds its own generator on each call) are deterministic.
    - FLANN's randomised kd-trees draw from OpenCV's random generator of the calling thread
      (``cv::theRNG``), which nothing seeds: its state is whatever the earlier calls in that
      thread left, so the same pair matched in another order, process or pool worker got
      other trees and other matches. :meth:`match_features` therefore reseeds that generator
      (:func:`cv2.setRNGSeed`) with ``seed`` right before every approximate search. The
      generator is thread-local, so threads matching at the same time do not disturb each
      other; code that relies on OpenCV's generator in the same thread sees it reseeded.

    Examples
    --------
    >>> cv2 = __import__("pytest").importorskip("cv2")
    >>> rng = np.random.default_rng(0)
    >>> img = cv2.GaussianBlur((rng.random((120, 160, 3)) * 255).astype(np.uint8), (5, 5), 0)
    >>> m = SiftMatcher().match(img, img)
    >>> len(m) > 20, bool(np.abs(m.uv_a - m.uv_b).max() < 1e-6)
    (True, True)
    """

    n_features: int = 4000
    ratio: float = 0.8
    max_size: int = 1600
    ransac_px: float = 1.5
    min_matches: int = 12
    contrast_threshold: float = 0.02
    flann_above: int = 3000
    seed: int = 0

    def __post_init__(self) -> None:
        func = "SiftMatcher"
        check_int(self.n_features, func, "n_features", low=1)
        check_real(self.ratio, func, "ratio", low=0.0, high=1.0, low_open=True)
        check_int(self.max_size, func, "max_size", low=16)
        check_real(self.ransac_px, func, "ransac_px", low=0.0, low_open=True)
        # 8 correspondences: the fewest the fundamental-matrix RANSAC can work with
        check_int(self.min_matches, func, "min_matches", low=8)
        check_real(self.contrast_threshold, func, "contrast_threshold", low=0.0)
        check_int(self.flann_above, func, "flann_above", low=0)
        check_int(self.seed, func, "seed", low=0)

    def _working_scale(self, h: int, w: int) -> float:
        return min(1.0, self.max_size / max(h, w))

    def extract(self, image: npt.NDArray[np.uint8]) -> Features:
        """SIFT keypoints and descriptors of one RGB or grayscale image.

        Parameters
        ----------
        image : ndarray of uint8
            The image.

        Returns
        -------
        Features
            Keypoints in full-resolution OpenCV coordinates.

        Raises
        ------
        ShapeError
            If ``image`` is not ``(H, W)`` or ``(H, W, 3)``, or is empty.
        InvalidArgumentError
            If it is not an array of 8-bit pixel values (:class:`ArgumentTypeError` for
            complex, object or string arrays; :class:`NonFiniteInputError` for NaN or inf).

        Shapes
        ------
        - ``image``: ``(H, W, 3)`` or ``(H, W)``
        """
        return self._extract(check_image(image, "SiftMatcher.extract", "image"))

    def _extract(self, img: npt.NDArray[np.uint8]) -> Features:
        """:meth:`extract` of an image already checked by ``check_image``."""
        cv2 = require("cv2", "SiftMatcher.extract")
        gray = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY) if img.ndim == 3 else img
        h, w = gray.shape
        s = self._working_scale(h, w)
        if s < 1.0:
            size = (max(1, round(w * s)), max(1, round(h * s)))
            gray = cv2.resize(gray, size, interpolation=cv2.INTER_AREA)
            sx, sy = size[0] / w, size[1] / h
        else:
            sx = sy = 1.0
        sift = cv2.SIFT_create(
            nfeatures=int(self.n_features), contrastThreshold=float(self.contrast_threshold)
        )
        kps, desc = sift.detectAndCompute(gray, None)
        if desc is None or not kps:
            return Features(np.zeros((0, 2)), np.zeros((0, 128), np.float32), (h, w))
        pts = np.array([k.pt for k in kps], dtype=np.float64).reshape(-1, 2)
        # Resizing maps pixel centres as u' = (u + 0.5) s - 0.5; invert it.
        full = np.stack([(pts[:, 0] + 0.5) / sx - 0.5, (pts[:, 1] + 0.5) / sy - 0.5], axis=1)
        return Features(full, np.asarray(desc, dtype=np.float32), (h, w))

    def match_features(self, a: Features, b: Features) -> Matches:
        """Ratio-test matches of two feature sets, filtered by epipolar RANSAC.

        Parameters
        ----------
        a, b : Features
            Features of the two images.

        Returns
        -------
        Matches
            The epipolar inliers, scored by ``1 - ratio``; empty when there are fewer than
            ``min_matches`` tentative matches or RANSAC fails.

        Shapes
        ------
        - return: ``(N, 2)`` pixel arrays
        """
        cv2 = require("cv2", "SiftMatcher.match_features")
        check_instance(a, Features, "SiftMatcher.match_features", name="a")
        check_instance(b, Features, "SiftMatcher.match_features", name="b")
        if len(a) < 2 or len(b) < 2:
            return Matches.empty()
        if min(len(a), len(b)) > self.flann_above:
            # Approximate nearest neighbours (randomised kd-trees) for large feature sets.
            index = {"algorithm": 1, "trees": 4}
            nn = cv2.FlannBasedMatcher(index, {"checks": 64})
            # The trees are drawn from this thread's OpenCV generator when the index is built
            # (in knnMatch): reseeded, they no longer depend on the earlier calls (Notes).
            cv2.setRNGSeed(self.seed % _CV_SEED_MODULUS)
        else:
            nn = cv2.BFMatcher(cv2.NORM_L2)
        knn = nn.knnMatch(a.descriptors, b.descriptors, k=2)
        ia, ib, sc = [], [], []
        for pair in knn:
            if len(pair) < 2:
                continue
            m, n = pair
            if n.distance > 0 and m.distance < self.ratio * n.distance:
                ia.append(m.queryIdx)
                ib.append(m.trainIdx)
                sc.append(1.0 - m.distance / n.distance)
        n_cand = len(ia)
        if n_cand < self.min_matches:
            return Matches.empty(n_cand)
        ua, ub = a.uv[np.array(ia)], b.uv[np.array(ib)]
        scores = np.array(sc)
        # One-to-one: keep the best-scoring match per keypoint of b.
        order = np.argsort(-scores, kind="stable")
        _, first = np.unique(np.array(ib)[order], return_index=True)
        keep = np.sort(order[first])
        ua, ub, scores = ua[keep], ub[keep], scores[keep]
        if len(ua) < 8:
            return Matches.empty(n_cand)
        s = self._working_scale(*a.size)
        thr = self.ransac_px / s
        try:
            _, mask = cv2.findFundamentalMat(
                ua.astype(np.float64), ub.astype(np.float64), cv2.USAC_MAGSAC, thr, 0.999, 10000
            )
        except cv2.error:
            mask = None
        if mask is None:
            return Matches.empty(n_cand)
        inl = np.asarray(mask).ravel().astype(bool)[: len(ua)]
        return Matches(ua[inl], ub[inl], scores[inl], n_cand)

    def match(self, image_a: npt.NDArray[np.uint8], image_b: npt.NDArray[np.uint8]) -> Matches:
        """Extract and match (see :meth:`extract` and :meth:`match_features`).

        Parameters
        ----------
        image_a, image_b : ndarray of uint8
            The two images.

        Returns
        -------
        Matches
            Epipolar-consistent matches.

        Shapes
        ------
        - images: ``(H, W, 3)``; return arrays ``(N, 2)``
        """
        img_a = check_image(image_a, "SiftMatcher.match", "image_a")
        img_b = check_image(image_b, "SiftMatcher.match", "image_b")
        return self.match_features(self._extract(img_a), self._extract(img_b))
