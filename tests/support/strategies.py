"""Hypothesis strategies for well-conditioned geometric test data."""

from __future__ import annotations

import numpy as np
from hypothesis import assume
from hypothesis import strategies as st

from symplane import Plane

finite = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)


@st.composite
def unit_vectors(draw: st.DrawFn) -> np.ndarray:
    v = np.array([draw(finite), draw(finite), draw(finite)])
    norm = float(np.linalg.norm(v))
    assume(norm > 0.1)
    return v / norm


@st.composite
def planes(draw: st.DrawFn, offset_scale: float = 3.0) -> Plane:
    n = draw(unit_vectors())
    d = draw(st.floats(-offset_scale, offset_scale, allow_nan=False))
    return Plane(n, d)


@st.composite
def rotations(draw: st.DrawFn) -> np.ndarray:
    q = np.array([draw(finite) for _ in range(4)])
    norm = float(np.linalg.norm(q))
    assume(norm > 0.1)
    w, x, y, z = q / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


@st.composite
def similarities(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, float]:
    rot = draw(rotations())
    t = np.array([draw(st.floats(-5, 5)) for _ in range(3)])
    s = draw(st.floats(0.2, 5.0))
    return rot, t, s


@st.composite
def point_clouds(draw: st.DrawFn, n_min: int = 8, n_max: int = 60) -> np.ndarray:
    """Points spread in 3D: condition number of the centred scatter bounded by 1e3."""
    seed = draw(st.integers(0, 2**32 - 1))
    n = draw(st.integers(n_min, n_max))
    rng = np.random.default_rng(seed)
    axes = np.array([draw(st.floats(0.3, 3.0)) for _ in range(3)])
    pts = rng.normal(size=(n, 3)) * axes + rng.uniform(-3, 3, size=3)
    sv = np.linalg.svd(pts - pts.mean(0), compute_uv=False)
    assume(sv[-1] / sv[0] > 1e-3)
    return pts


def seeds() -> st.SearchStrategy[int]:
    return st.integers(0, 2**32 - 1)
