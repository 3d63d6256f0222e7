"""symplane.mirror._surface: closest points on triangles, degenerate ones included."""

from __future__ import annotations

import warnings

import numpy as np

from symplane.mirror._surface import closest_on_triangles


def test_closest_points_match_a_dense_sampling_of_each_triangle() -> None:
    rng = np.random.default_rng(0)
    a, b, c = (rng.normal(size=(50, 3)) for _ in range(3))
    x = rng.normal(size=(50, 3)) * 2
    out, region = closest_on_triangles(x, a, b, c)
    u, v = np.meshgrid(np.linspace(0, 1, 201), np.linspace(0, 1, 201))
    keep = (u + v) <= 1
    uv = np.stack([u[keep], v[keep]], axis=1)
    for i in range(50):
        grid = a[i] + uv[:, :1] * (b[i] - a[i]) + uv[:, 1:] * (c[i] - a[i])
        brute = np.min(np.linalg.norm(grid - x[i], axis=1))
        ours = np.linalg.norm(out[i] - x[i])
        assert ours <= brute + 1e-12
        assert ours >= brute - 0.02  # the grid's spacing bounds how much closer ours can be
    assert set(np.unique(region)) <= set(range(7))


def test_degenerate_triangles_give_finite_points_without_warnings() -> None:
    # A triangle whose vertices are collinear up to rounding (c = a + 2.5 (b - a)), one that is a
    # point, and one with two equal vertices: the first made numpy warn ("invalid value").
    a = np.array([[0.54840545, -1.06512473, 1.82843024], [0.0, 0, 0], [0.0, 0, 0]])
    b = np.array([[2.56847882, -2.12989577, 2.20124536], [0.0, 0, 0], [0.0, 0, 0]])
    c = a + 2.5 * (b - a)
    c[1] = 0.0
    c[2] = [2.0, 0.0, 0.0]
    x = np.array([[-2.01990729, -0.07070981, -3.79691094], [0.5, 0.5, 0.5], [1.0, 1.0, 0.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out, _ = closest_on_triangles(x, a, b, c)
    assert np.isfinite(out).all()
    # Brute force: the closest point of the segment each degenerate triangle covers.
    for i, (p, q) in enumerate([(a[0], c[0]), (a[1], a[1]), (a[2], c[2])]):
        t = np.linspace(0.0, 1.0, 100_001)[:, None]
        brute = np.min(np.linalg.norm(p + t * (q - p) - x[i], axis=1))
        assert abs(np.linalg.norm(out[i] - x[i]) - brute) <= 1e-4
