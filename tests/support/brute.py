"""Brute-force optima over the sphere, independent of the closed forms under test.

The objective is evaluated directly from its definition, vectorised over candidate planes. For a
fixed normal it is quadratic in the offset, so the best offset comes from three evaluations; the
best normals of a dense Fibonacci grid are then polished by Nelder-Mead on the direct objective
over (normal, offset).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.optimize import minimize

# objective(normals (K, 3), offsets (K,)) -> values (K,)
Objective = Callable[[np.ndarray, np.ndarray], np.ndarray]


def fibonacci_sphere(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    theta = np.pi * (1 + 5**0.5) * i
    return np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], 1)


def best_offsets(obj: Objective, normals: np.ndarray) -> np.ndarray:
    k = len(normals)
    f0, f1, fm = obj(normals, np.zeros(k)), obj(normals, np.ones(k)), obj(normals, -np.ones(k))
    a = 0.5 * (f1 + fm) - f0
    b = 0.5 * (f1 - fm)
    return -b / (2 * a)


def minimise_over_sphere(obj: Objective, *, grid: int = 2000, polish: int = 2) -> float:
    normals = fibonacci_sphere(grid)
    offsets = best_offsets(obj, normals)
    values = obj(normals, offsets)

    def f(x: np.ndarray) -> float:
        v = x[:3] / np.linalg.norm(x[:3])
        return float(obj(v[None], x[3:4])[0])

    best = np.inf
    for k in np.argsort(values)[:polish]:
        x = np.r_[normals[k], offsets[k]]
        for _ in range(2):
            fatol = 1e-14 * abs(f(x))
            x = minimize(
                f,
                x,
                method="Nelder-Mead",
                options={"xatol": 1e-11, "fatol": fatol, "maxiter": 4000},
            ).x
        best = min(best, f(x))
    return best


def reflection_objective(src: np.ndarray, dst: np.ndarray, w: np.ndarray) -> Objective:
    def obj(normals: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        sd = dst @ normals.T + offsets  # (N, K)
        refl = dst[:, None, :] - 2 * sd[..., None] * normals[None]
        r = src[:, None, :] - refl
        return (w[:, None] * (r * r).sum(-1)).sum(0)

    return obj


def sdf_objective(points: np.ndarray, sdf: np.ndarray, w: np.ndarray) -> Objective:
    def obj(normals: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        r = points @ normals.T + offsets - sdf[:, None]
        return (w[:, None] * r * r).sum(0)

    return obj


def plane_objective(points: np.ndarray, w: np.ndarray) -> Objective:
    return sdf_objective(points, np.zeros(len(points)), w)
