"""Mirror-symmetric procedural textures and symmetry-preserving lighting.

A building's colour at a surface point is a function of the point *folded into the fundamental
domain* of its symmetry group (:func:`fold_points`): every point of an orbit maps to the same
representative, so the pattern is exactly symmetric about every plane of the group, and it is
continuous across the planes because folding is. Clutter (ground, props, other buildings) is
textured on raw world coordinates, so it is not symmetric.

The default lighting is an ambient term plus a sun replicated over the group's orbit (one light
per group element, equal intensity), which keeps the shading of the building symmetric; a single
sun (``lighting="sun"``) is also available and breaks the symmetry of the shading the way real
light does.

Everything here is numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .._internal.checks import as_f64
from .._internal.types import FloatArray, IntArray
from ..errors import InvalidArgumentError, ShapeError

__all__ = [
    "MATERIALS",
    "Appearance",
    "fold_points",
    "make_appearance",
    "shade",
    "surface_albedo",
    "value_noise",
]


WALL, TRIM, ROOF, WINDOW, DOOR, ACCENT = 0, 1, 2, 3, 4, 5
GROUND, PROP, FOLIAGE, TRUNK, OTHER_WALL, OTHER_ROOF, ACCENT_OTHER = 6, 7, 8, 9, 10, 11, 12
#: Material names by id (the ``face_material`` values of a scene).
MATERIALS: tuple[str, ...] = (
    "wall",
    "trim",
    "roof",
    "window",
    "door",
    "accent",
    "ground",
    "prop",
    "foliage",
    "trunk",
    "other_wall",
    "other_roof",
    "accent_other",
)

# A direction strictly inside the fundamental chamber of every group used here (all mirror lines
# through the z axis lie at multiples of pi/8, so pi/32 is on none of them).
_CHAMBER = np.array([np.cos(np.pi / 32.0), np.sin(np.pi / 32.0), 0.0])

_WALL_COLOURS = np.array(
    [[0.82, 0.74, 0.62], [0.78, 0.66, 0.55], [0.72, 0.72, 0.70], [0.86, 0.80, 0.68],
     [0.70, 0.55, 0.45], [0.80, 0.76, 0.70]]
)  # fmt: skip
_ROOF_COLOURS = np.array([[0.55, 0.25, 0.18], [0.30, 0.33, 0.38], [0.35, 0.50, 0.42],
                          [0.45, 0.30, 0.25]])  # fmt: skip


@dataclass(frozen=True, eq=False)
class Appearance:
    """Texture tables, material colours and lighting of a scene.

    Attributes
    ----------
    perm : ndarray
        A random permutation of 0..255, repeated twice, for lattice hashing.
    values : ndarray
        Random lattice values in [0, 1).
    albedo : ndarray
        Base RGB colour in [0, 1] per material id (see :data:`MATERIALS`).
    block : float
        Masonry block length in metres (courses are half as high).
    sun : ndarray
        Unit direction towards the sun, in the building's local frame.
    ambient : float
        Ambient share of the light in [0, 1].

    Shapes
    ------
    - ``perm``: ``(512,)``; ``values``: ``(256,)``; ``albedo``: ``(len(MATERIALS), 3)``;
      ``sun``: ``(3,)``

    Examples
    --------
    >>> import numpy as np
    >>> from symplane.synthetic.texture import make_appearance
    >>> app = make_appearance(np.random.default_rng(0), "tower")
    >>> app.albedo.shape, round(float(np.linalg.norm(app.sun)), 6)
    ((13, 3), 1.0)
    """

    perm: IntArray
    values: FloatArray
    albedo: FloatArray
    block: float
    sun: FloatArray
    ambient: float


def make_appearance(rng: np.random.Generator, kind: str) -> Appearance:
    """Sample an appearance (palette, texture tables, sun direction) from ``rng``.

    Parameters
    ----------
    rng : numpy.random.Generator
        The random generator (consumed).
    kind : str
        The scene kind; for ``"facade"`` the sun lies in the mirror plane x = 0, in front.

    Returns
    -------
    Appearance
        The appearance.

    Shapes
    ------
    - see :class:`Appearance`.

    Examples
    --------
    >>> import numpy as np
    >>> from symplane.synthetic.texture import make_appearance
    >>> a = make_appearance(np.random.default_rng(1), "facade")
    >>> b = make_appearance(np.random.default_rng(1), "facade")
    >>> bool((a.perm == b.perm).all() and a.sun[0] == 0.0)
    True
    """
    perm = rng.permutation(256).astype(np.int64)
    values = rng.random(256)
    albedo = np.empty((len(MATERIALS), 3))
    albedo[WALL] = _WALL_COLOURS[rng.integers(len(_WALL_COLOURS))]
    albedo[TRIM] = np.clip(albedo[WALL] * 1.12 + 0.06, 0, 1)
    albedo[ROOF] = _ROOF_COLOURS[rng.integers(len(_ROOF_COLOURS))]
    albedo[WINDOW] = [0.16, 0.22, 0.30]
    albedo[DOOR] = [0.35, 0.22, 0.14]
    albedo[ACCENT] = rng.choice([[0.90, 0.88, 0.80], [0.75, 0.62, 0.30], [0.60, 0.20, 0.18]])
    albedo[GROUND] = [0.45, 0.46, 0.42]
    albedo[PROP] = rng.uniform(0.2, 0.8, size=3)
    albedo[FOLIAGE] = [0.22, 0.42, 0.18]
    albedo[TRUNK] = [0.30, 0.24, 0.20]
    albedo[OTHER_WALL] = rng.uniform(0.45, 0.8, size=3)
    albedo[OTHER_ROOF] = _ROOF_COLOURS[rng.integers(len(_ROOF_COLOURS))] * 0.8
    albedo[ACCENT_OTHER] = [0.95, 0.9, 0.6]
    elevation = float(rng.uniform(np.radians(30.0), np.radians(60.0)))
    azimuth = -np.pi / 2 if kind == "facade" else float(rng.uniform(0.0, 2.0 * np.pi))
    sun = np.array(
        [
            np.cos(elevation) * np.cos(azimuth),
            np.cos(elevation) * np.sin(azimuth),
            np.sin(elevation),
        ]
    )
    if kind == "facade":
        sun[0] = 0.0
    perm.flags.writeable = False
    values.flags.writeable = False
    albedo.flags.writeable = False
    sun.flags.writeable = False
    return Appearance(
        perm=np.concatenate([perm, perm]),
        values=values,
        albedo=albedo,
        block=float(rng.uniform(0.55, 0.9)),
        sun=sun,
        ambient=float(rng.uniform(0.35, 0.45)),
    )


def fold_points(points: npt.ArrayLike, group: npt.ArrayLike) -> tuple[FloatArray, IntArray]:
    """Map points to their orbit representative in the fundamental domain of a reflection group.

    The representative of ``x`` is the image ``g x`` closest to a fixed generic direction inside
    one chamber of the group (``(cos π/32, sin π/32, 0)``), so ``fold(g x) = fold(x)`` for every
    group element ``g`` and the fold is continuous.

    Parameters
    ----------
    points : array_like
        Points in the frame where the group acts linearly (its mirrors through the origin).
    group : array_like
        Orthogonal matrices closed under composition (e.g. from
        :func:`symplane.synthetic.symmetry_group`).

    Returns
    -------
    folded : ndarray
        The representatives.
    index : ndarray
        Index of the group element that maps each point to its representative.

    Raises
    ------
    ShapeError
        If ``points`` is not ``(N, 3)`` (or one point ``(3,)``) or ``group`` not ``(G, 3, 3)``
        with ``G >= 1``.
    NonFiniteInputError
        If either holds NaN or inf.

    Shapes
    ------
    - ``points``: ``(N, 3)``; ``group``: ``(G, 3, 3)``
    - ``folded``: ``(N, 3)``; ``index``: ``(N,)``

    Examples
    --------
    >>> import numpy as np
    >>> from symplane.synthetic import fold_points, symmetry_group
    >>> g = symmetry_group([[1.0, 0.0, 0.0]])          # the mirror x = 0
    >>> fold_points([[-2.0, 1.0, 3.0], [2.0, 1.0, 3.0]], g)[0]
    array([[2., 1., 3.],
           [2., 1., 3.]])
    """
    func = "fold_points"
    p = as_f64(points, func, "points")
    if p.ndim not in (1, 2) or p.shape[-1] != 3:
        raise ShapeError(f"{func}: `points` must have shape (N, 3) or (3,); got {p.shape}")
    p = p.reshape(-1, 3)
    g = as_f64(group, func, "group")
    if g.ndim not in (2, 3) or g.shape[-2:] != (3, 3) or g.size == 0:
        raise ShapeError(f"{func}: `group` must have shape (G, 3, 3), G >= 1; got {g.shape}")
    g = g.reshape(-1, 3, 3)
    images = np.einsum("gij,nj->gni", g, p)
    score = images @ _CHAMBER
    index = np.argmax(score, axis=0)
    folded = images[index, np.arange(len(p))]
    return folded, index.astype(np.int64)


def _hash3(perm: IntArray, ix: IntArray, iy: IntArray, iz: IntArray) -> IntArray:
    h: IntArray = perm[(perm[(perm[ix & 255] + iy) & 255] + iz) & 255]
    return h


def value_noise(points: npt.ArrayLike, perm: IntArray, values: FloatArray) -> FloatArray:
    """Smooth 3D value noise in [0, 1) on the integer lattice (trilinear, smoothstep weights).

    Parameters
    ----------
    points : array_like
        Evaluation points (in lattice units).
    perm : ndarray
        A permutation table of 0..255 (length 256 or more).
    values : ndarray
        The lattice values, length 256.

    Returns
    -------
    ndarray
        The noise values.

    Shapes
    ------
    - ``points``: ``(N, 3)``; return: ``(N,)``

    Examples
    --------
    >>> import numpy as np
    >>> from symplane.synthetic.texture import value_noise
    >>> rng = np.random.default_rng(0)
    >>> perm, values = rng.permutation(256), rng.random(256)
    >>> n = value_noise(rng.normal(size=(100, 3)) * 4, perm, values)
    >>> bool(n.min() >= 0.0 and n.max() < 1.0)
    True
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    base = np.floor(p)
    i = base.astype(np.int64)
    f = p - base
    w = f * f * (3.0 - 2.0 * f)
    out = np.zeros(len(p))
    for dx in (0, 1):
        wx = w[:, 0] if dx else 1.0 - w[:, 0]
        for dy in (0, 1):
            wy = w[:, 1] if dy else 1.0 - w[:, 1]
            for dz in (0, 1):
                wz = w[:, 2] if dz else 1.0 - w[:, 2]
                h = _hash3(perm, i[:, 0] + dx, i[:, 1] + dy, iz=i[:, 2] + dz)
                out += wx * wy * wz * values[h]
    return out


def _cell(perm: IntArray, values: FloatArray, a: FloatArray, b: FloatArray, m: int) -> FloatArray:
    """A random value per integer cell of the 2D coordinates (a, b), salted with ``m``."""
    ia, ib = np.floor(a).astype(np.int64), np.floor(b).astype(np.int64)
    out: FloatArray = values[_hash3(perm, ia, ib, iz=np.full_like(ia, m))]
    return out


def surface_albedo(
    points: npt.ArrayLike,
    normals: npt.ArrayLike,
    material: npt.ArrayLike,
    appearance: Appearance,
) -> FloatArray:
    """Procedural RGB albedo of surface points.

    The colour depends only on the point, its (outward) normal and its material, so evaluating
    it on folded coordinates (:func:`fold_points`, with the normals folded by the same group
    elements) gives a mirror-symmetric texture. Walls get ashlar masonry (random brightness per
    block, darker joints), roofs tile courses, windows mottled glass, the ground paving slabs;
    every material is modulated by two octaves of value noise.

    Parameters
    ----------
    points : array_like
        Surface points, metres.
    normals : array_like
        Unit normals at the points.
    material : array_like of int
        Material ids (:data:`MATERIALS`).
    appearance : Appearance
        Palette and noise tables.

    Returns
    -------
    ndarray
        RGB in [0, 1].

    Shapes
    ------
    - ``points``, ``normals``: ``(N, 3)``; ``material``: ``(N,)``; return: ``(N, 3)``

    Examples
    --------
    >>> import numpy as np
    >>> from symplane.synthetic.texture import make_appearance, surface_albedo, WALL
    >>> app = make_appearance(np.random.default_rng(0), "hall")
    >>> pts = np.array([[1.0, -3.0, 2.0], [-1.0, -3.0, 2.0]])
    >>> n = np.array([[0.0, -1.0, 0.0], [0.0, -1.0, 0.0]])
    >>> surface_albedo(pts, n, [WALL, WALL], app).shape
    (2, 3)
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    mat = np.asarray(material, dtype=np.int64).reshape(-1)
    perm, vals = appearance.perm, appearance.values
    horizontal = np.abs(n[:, 2]) > 0.9
    t = np.stack([-n[:, 1], n[:, 0], np.zeros(len(n))], axis=-1)
    tn = np.linalg.norm(t, axis=-1, keepdims=True)
    t = np.where(horizontal[:, None] | (tn < 1e-9), [[1.0, 0.0, 0.0]], t / np.maximum(tn, 1e-12))
    s = np.einsum("ij,ij->i", p, t)  # horizontal coordinate along the surface
    v = np.where(horizontal, p[:, 1], p[:, 2])  # vertical (or second horizontal) coordinate
    coarse = value_noise(p * 0.9, perm, vals)
    fine = value_noise(p * 4.3 + 17.0, perm, vals)
    stain = value_noise(p * 0.3 + 41.0, perm, vals)  # weathering: large, distinctive patches
    shade = (0.55 + 0.75 * stain) * (0.8 + 0.2 * coarse + 0.16 * (fine - 0.5))
    block = appearance.block
    course = 0.5 * block
    row = np.floor(v / course)
    s_off = s / block + 0.5 * (row % 2)
    joint = (np.abs(v / course - np.round(v / course)) < 0.06) | (
        np.abs(s_off - np.round(s_off)) < 0.04
    )
    stone = 0.72 + 0.5 * _cell(perm, vals, s_off, b=row, m=1)
    factor = shade.copy()
    is_wall = (mat == WALL) | (mat == OTHER_WALL)
    factor = np.where(is_wall, shade * np.where(joint, 0.62, stone), factor)
    tile_row = np.floor(v / 0.35)
    tile = 0.75 + 0.4 * _cell(perm, vals, s / 0.5 + 0.5 * (tile_row % 2), b=tile_row, m=2)
    is_roof = (mat == ROOF) | (mat == OTHER_ROOF)
    factor = np.where(is_roof, shade * tile, factor)
    # Glass: reflections and curtains, high-contrast blobs that break each window's own
    # left-right symmetry (otherwise every window matches itself in the flipped image).
    blob = value_noise(p * np.array([1.7, 1.7, 1.1]) + 5.0, perm, vals)
    glass = 0.35 + 1.6 * np.clip((blob - 0.35) * 3.0, 0.0, 1.0)
    factor = np.where(mat == WINDOW, glass, factor)
    planks = 0.8 + 0.35 * _cell(perm, vals, s / 0.18, b=np.zeros_like(s), m=3)
    factor = np.where(mat == DOOR, shade * planks, factor)
    slab = 0.8 + 0.35 * _cell(perm, vals, p[:, 0] / 1.2, b=p[:, 1] / 1.2, m=4)
    slab_joint = (np.abs(p[:, 0] / 1.2 - np.round(p[:, 0] / 1.2)) < 0.03) | (
        np.abs(p[:, 1] / 1.2 - np.round(p[:, 1] / 1.2)) < 0.03
    )
    factor = np.where(mat == GROUND, shade * np.where(slab_joint, 0.7, slab), factor)
    leaves = 0.6 + 0.8 * value_noise(p * 2.5, perm, vals)
    factor = np.where(mat == FOLIAGE, leaves, factor)
    # Slight darkening near the ground (depends on height only: symmetric).
    factor = factor * (0.85 + 0.15 * np.clip(p[:, 2] / 3.0, 0.0, 1.0))
    out: FloatArray = np.clip(appearance.albedo[mat] * factor[:, None], 0.0, 1.0)
    return out


def shade(
    normals: npt.ArrayLike,
    lights: npt.ArrayLike,
    ambient: float,
) -> FloatArray:
    """Lambertian shading: ``ambient + (1 - ambient) * mean_k max(0, n · l_k)``, scaled.

    The diffuse part is normalised so that a surface facing the mean light direction gets
    ``1``; with the lights of a whole orbit (``lighting="symmetric"``) the result is invariant
    under the symmetry group.

    Parameters
    ----------
    normals : array_like
        Unit surface normals (oriented towards the viewer).
    lights : array_like
        Unit directions towards the lights.
    ambient : float
        Ambient share in [0, 1].

    Returns
    -------
    ndarray
        Intensities in [0, 1].

    Shapes
    ------
    - ``normals``: ``(N, 3)``; ``lights``: ``(L, 3)``; return: ``(N,)``

    Examples
    --------
    >>> from symplane.synthetic.texture import shade
    >>> shade([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]], [[0.0, 0.0, 1.0]], 0.4)
    array([1. , 0.4])
    """
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    ls = np.asarray(lights, dtype=np.float64).reshape(-1, 3)
    if not 0.0 <= ambient <= 1.0:
        raise InvalidArgumentError(f"shade: `ambient` must be in [0, 1]; got {ambient}")
    diffuse = np.clip(n @ ls.T, 0.0, None).mean(axis=1)
    peak = float(np.linalg.norm(ls.mean(axis=0)))
    diffuse = diffuse / max(peak, 1e-6)
    out: FloatArray = np.clip(ambient + (1.0 - ambient) * diffuse, 0.0, 1.0)
    return out
