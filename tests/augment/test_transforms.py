"""``fit_size`` and ``patch_size``: backbone-sized samples whose K, points and planes agree."""

from __future__ import annotations

import numpy as np
import pytest

from symplane import Plane
from symplane.augment import DetectionSample, fit_size, patch_size
from symplane.errors import InvalidArgumentError


def _sample(h: int, w: int) -> DetectionSample:
    k = np.array([[0.9 * w, 0.0, (w - 1) / 2 + 1.3], [0.0, 0.9 * w, (h - 1) / 2 - 0.7], [0, 0, 1]])
    v, u = np.mgrid[0:h, 0:w].astype(float)
    z = 2.0 + 0.01 * u + 0.02 * v
    rays = np.linalg.solve(k, np.stack([u, v, np.ones_like(u)], -1).reshape(-1, 3).T).T
    points = (rays * z.reshape(-1, 1)).reshape(h, w, 3)
    rng = np.random.default_rng(0)
    return DetectionSample(
        rng.integers(0, 256, (h, w, 3), dtype=np.uint8),
        points,
        np.ones((h, w), bool),
        Plane([[1.0, 0, 0], [0.0, 1.0, 0.2]], [-0.1, 0.3]),
        np.array([True, True]),
        k,
    )


@pytest.mark.parametrize(("h", "w", "size"), [(60, 80, (28, 28)), (81, 50, 56), (30, 30, (42, 14))])
def test_points_project_to_their_pixels(h: int, w: int, size) -> None:
    out = fit_size(_sample(h, w), size)
    oh, ow = out.image.shape[:2]
    assert oh % 14 == 0
    assert ow % 14 == 0
    if isinstance(size, tuple):
        assert (oh, ow) == size
    uvw = out.points.reshape(-1, 3) @ out.K.T
    v, u = np.mgrid[0:oh, 0:ow]
    # nearest-neighbour geometry: within half an input pixel of its new centre
    # (the resize before the crop scales by s = max(oh / h, ow / w), rounded per side)
    sc = max(oh / h, ow / w)
    hr, wr = max(oh, int(np.floor(h * sc + 0.5))), max(ow, int(np.floor(w * sc + 0.5)))
    tol = 0.5 * max(hr / h, wr / w) + 1e-9
    assert np.abs(uvw[:, 0] / uvw[:, 2] - u.ravel()).max() <= tol
    assert np.abs(uvw[:, 1] / uvw[:, 2] - v.ravel()).max() <= tol
    assert out.planes is not None
    assert out.planes.isclose(_sample(h, w).planes).all()


def test_aspect_ratio_is_kept() -> None:
    out = fit_size(_sample(40, 80), (28, 28))  # resized to 28 x 56, then the central 28
    assert out.K[0, 0] == pytest.approx(out.K[1, 1])
    assert fit_size(_sample(28, 28), 28) is not None
    same = _sample(28, 42)
    assert fit_size(same, (28, 42)) is same


def test_patch_size() -> None:
    assert patch_size(2448, 3264, 518) == (392, 518)
    assert patch_size(3264, 2448, 518) == (518, 392)
    assert patch_size(10, 1000, 100) == (14, 98)
    with pytest.raises(InvalidArgumentError, match="long_side"):
        patch_size(10, 10, 13)


def test_sizes_must_be_multiples() -> None:
    with pytest.raises(InvalidArgumentError, match="multiples of `multiple` = 14"):
        fit_size(_sample(30, 30), (28, 30))
    with pytest.raises(InvalidArgumentError, match="multiple of `multiple` = 14"):
        fit_size(_sample(30, 30), 30)
    assert fit_size(_sample(30, 30), (20, 10), multiple=1).image.shape == (20, 10, 3)
