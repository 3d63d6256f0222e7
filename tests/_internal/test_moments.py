"""The chunked moment loops against the dense two-pass moments they stand in for."""

from __future__ import annotations

import numpy as np
import pytest

from symplane._internal import moments as _moments

N = 2 * _moments._CHUNK + 1234  # two full chunks and a zero-padded one


@pytest.fixture
def data() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(7)
    far = np.array([1e4, -2e4, 3e4])  # far from the origin: the shift must do its work
    return {
        "s": rng.normal(size=(2, N, 3)) * [2.0, 1.0, 0.5] + far,
        "t": rng.normal(size=(2, N, 3)) + far,
        "v": rng.normal(size=(N, 1)),
        "w": rng.uniform(0.0, 2.0, size=(2, N)),
    }


@pytest.mark.parametrize("weighted", [False, True])
def test_chunked_moments_equal_dense(data: dict[str, np.ndarray], weighted: bool) -> None:
    blocks = [data["s"], np.broadcast_to(data["v"], (2, N, 1))]
    w = data["w"] if weighted else None
    chunked = _moments._moments_chunked(blocks, w, (2,), N, "f")
    dense = _moments._moments_dense(blocks, w, (2,), "f")
    np.testing.assert_allclose(chunked.weight, dense.weight, rtol=1e-12)
    np.testing.assert_allclose(chunked.mean, dense.mean, rtol=1e-12)
    scale = np.abs(dense.scatter).max()
    np.testing.assert_allclose(chunked.scatter, dense.scatter, rtol=0, atol=1e-11 * scale)


@pytest.mark.parametrize("weighted", [False, True])
def test_chunked_cross_moments_equal_dense(data: dict[str, np.ndarray], weighted: bool) -> None:
    s, t = data["s"], data["t"]
    w = data["w"] if weighted else None
    chunked = _moments._cross_chunked(s, t, w, (2,), N, "f")
    dense = _moments._cross_dense(s, t, w, (2,), N, "f")
    for name in ("weight", "mean_s", "mean_t", "sq_diff"):
        np.testing.assert_allclose(getattr(chunked, name), getattr(dense, name), rtol=1e-12)
    scale = np.abs(dense.cross).max()
    np.testing.assert_allclose(chunked.cross, dense.cross, rtol=0, atol=1e-11 * scale)
