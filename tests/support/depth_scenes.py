"""Textured planes rendered exactly (the depth of every pixel in closed form), for the tests of
symplane.annotate.depth and symplane.annotate.depth_io."""

from __future__ import annotations

import numpy as np

from symplane.annotate import (
    DepthSettings,
    Frame,
    SceneImages,
    SparseGeometry,
)
from symplane.annotate._distortion import distort, pixel_rays
from symplane.camera import intrinsics_matrix

try:  # the tests that render skip without OpenCV; importing this module must not
    import cv2
except ImportError:  # pragma: no cover
    cv2 = None


# --------------------------------------------------------------------------- rendered planes
def _look(center: np.ndarray, target: np.ndarray) -> np.ndarray:
    """OpenCV pose of a camera at ``center`` looking at ``target``, upright (world z up)."""
    z = target - center
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    r = np.stack([x, y, z])
    pose = np.eye(4)
    pose[:3, :3] = r
    pose[:3, 3] = -r @ center
    return pose


def _texture(seed: int = 0, n: int = 512) -> np.ndarray:
    rng = np.random.default_rng(seed)
    tex = np.zeros((n, n), np.float32)
    for sigma, weight in ((1.0, 0.5), (3.0, 1.0), (9.0, 1.0)):
        noise = rng.standard_normal((n, n)).astype(np.float32)
        tex += weight * cv2.GaussianBlur(noise, (0, 0), sigma) * sigma
    tex -= tex.min()
    return tex / tex.max()


def _render(
    pose: np.ndarray,
    k: np.ndarray,
    size: tuple[int, int],
    plane: tuple[np.ndarray, float],
    tex: np.ndarray,
    dist: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Image and exact z-depth of the textured plane ``n . X + d = 0`` (texture over x, y)."""
    h, w = size
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    rays, _ = pixel_rays(np.stack([u, v], -1), k, dist)
    r, t = pose[:3, :3], pose[:3, 3]
    centre = -r.T @ t
    dirs = rays @ r  # world directions (R^T ray, row-wise)
    n, d = plane
    s = -(n @ centre + d) / (dirs @ n)
    pts = centre + s[..., None] * dirs
    z = s  # the ray (x, y, 1) scaled by s: its camera z is s
    # The texture lies on the plane's own coordinates (two axes orthogonal to n).
    a = np.cross(n, [0.0, 1.0, 0.0] if abs(n[1]) < 0.9 else [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    m = tex.shape[0]
    tu = ((pts @ a) / 24.0 + 0.5) * (m - 1)
    tv = ((pts @ b) / 24.0 + 0.5) * (m - 1)
    img = cv2.remap(tex, tu.astype(np.float32), tv.astype(np.float32), cv2.INTER_LINEAR)
    gray = np.clip(img * 255, 0, 255).astype(np.uint8)
    return np.stack([gray] * 3, -1), z


def _plane_scene(
    plane: tuple[np.ndarray, float],
    centres: list[np.ndarray],
    target: np.ndarray,
    size: tuple[int, int] = (120, 160),
    dist: np.ndarray | None = None,
    n_points: int = 400,
) -> tuple[SceneImages, list[np.ndarray]]:
    """Frames (images, cameras, SfM-like points, no depth) of a textured plane, exact depths."""
    h, w = size
    k = intrinsics_matrix(0.9 * w, 0.9 * w, (w - 1) / 2, (h - 1) / 2)
    tex = _texture()
    n, d = plane
    rng = np.random.default_rng(1)
    a = np.cross(n, [0.0, 1.0, 0.0] if abs(n[1]) < 0.9 else [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    foot = -d * n
    world = foot + rng.uniform(-12, 12, (n_points, 1)) * a + rng.uniform(-12, 12, (n_points, 1)) * b
    frames, depths = [], []
    for i, c in enumerate(centres):
        pose = _look(np.asarray(c, float), target)
        img, z = _render(pose, k, size, plane, tex, dist)
        xc = world @ pose[:3, :3].T + pose[:3, 3]
        xy = xc[:, :2] / xc[:, 2:3]
        if dist is not None:
            xy = distort(xy, dist)
        uv = xy @ k[:2, :2].T + k[:2, 2]
        seen = (xc[:, 2] > 0) & (uv[:, 0] >= 0) & (uv[:, 0] <= w - 1)
        seen &= (uv[:, 1] >= 0) & (uv[:, 1] <= h - 1)
        ids = np.flatnonzero(seen)
        g = SparseGeometry(uv[seen], world[seen], ids.astype(np.int64))
        frames.append(Frame(f"v{i}.png", k, pose, w, h, image=img, sparse=g, distortion=dist))
        depths.append(z)
    return SceneImages(frames, world, source="arrays"), depths


FRONT = (np.array([0.0, 1.0, 0.0]), -10.0)  # the wall y = 10, seen from y < 0
CENTRES = [np.array([x, 0.0, 0.0]) for x in (-1.0, 0.0, 1.0)]
TARGET = np.array([0.0, 10.0, 0.0])
SMALL = DepthSettings(window=7)


def _relative_errors(maps: list[np.ndarray], depths: list[np.ndarray]) -> np.ndarray:
    out = []
    for m, z in zip(maps, depths, strict=True):
        ok = m > 0
        out.append(np.abs(m[ok] - z[ok]) / z[ok])
    return np.concatenate(out)
