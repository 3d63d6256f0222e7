"""Building and clutter geometry for :mod:`symplane.synthetic.scenes` (private module).

The mesh primitives (boxes, lofts between polygons, gable roofs, framed windows), the four
building builders and the background clutter, all as plain numpy triangle soups in a building's
local frame (z up, ground at z = 0, symmetry axis the z axis, main facade facing -y). Symmetric
parts are either invariant under the building's symmetry group or replicated over its orbit by
:meth:`Parts.add_orbit`, so the vertex set is symmetric by construction.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from .._internal.types import FloatArray, IntArray
from . import texture as tx

__all__ = ["BUILDERS", "Builder", "Parts", "add_clutter", "rotz"]


# --------------------------------------------------------------------------- mesh parts
@dataclass
class Parts:
    """Accumulates triangle soups with a material id per face."""

    vertices: list[FloatArray] = field(default_factory=list)
    faces: list[IntArray] = field(default_factory=list)
    materials: list[IntArray] = field(default_factory=list)
    count: int = 0

    def add(self, part: tuple[FloatArray, IntArray], material: int) -> None:
        v, f = part
        self.vertices.append(np.asarray(v, dtype=np.float64))
        self.faces.append(np.asarray(f, dtype=np.int64) + self.count)
        self.materials.append(np.full(len(f), material, dtype=np.int64))
        self.count += len(v)

    def add_orbit(
        self, part: tuple[FloatArray, IntArray], material: int, group: FloatArray
    ) -> None:
        """Add the images of ``part`` under every group element, skipping duplicate images."""
        v, f = part
        seen: list[FloatArray] = []
        for g in group:
            w = v @ g.T
            key = w[np.lexsort(np.round(w, 9).T[::-1])]
            if any(k.shape == key.shape and np.allclose(k, key, atol=1e-9) for k in seen):
                continue
            seen.append(key)
            self.add((w, f[:, ::-1] if np.linalg.det(g) < 0 else f), material)

    def arrays(self) -> tuple[FloatArray, IntArray, IntArray]:
        if not self.vertices:
            return np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, np.int64)
        return (
            np.concatenate(self.vertices),
            np.concatenate(self.faces),
            np.concatenate(self.materials),
        )


def box(lo: npt.ArrayLike, hi: npt.ArrayLike) -> tuple[FloatArray, IntArray]:
    """An axis-aligned box (8 vertices, 12 outward triangles)."""
    a, b = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    corners = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=float)
    v = a + corners * (b - a)
    f = np.array(
        [
            [0, 1, 3],
            [0, 3, 2],
            [4, 6, 7],
            [4, 7, 5],  # x = lo, x = hi
            [0, 4, 5],
            [0, 5, 1],
            [2, 3, 7],
            [2, 7, 6],  # y = lo, y = hi
            [0, 2, 6],
            [0, 6, 4],
            [1, 5, 7],
            [1, 7, 3],  # z = lo, z = hi
        ],
        dtype=np.int64,
    )
    return v, f


def loft(bottom: FloatArray, z0: float, top: FloatArray, z1: float) -> tuple[FloatArray, IntArray]:
    """Side walls and caps between two k-gons (xy, counter-clockwise) at heights z0 < z1.

    A ``top`` of one point gives a pyramid.
    """
    k = len(bottom)
    vb = np.column_stack([bottom, np.full(k, z0)])
    vt = np.column_stack([top, np.full(len(top), z1)])
    v = np.concatenate([vb, vt])
    i = np.arange(k)
    j = (i + 1) % k
    if len(top) == 1:
        sides = np.stack([i, j, np.full(k, k)], axis=-1)
        caps = np.stack([np.zeros(k - 2, np.int64), np.arange(2, k), np.arange(1, k - 1)], -1)
        return v, np.concatenate([sides, caps]).astype(np.int64)
    sides = np.concatenate([np.stack([i, j, j + k], -1), np.stack([i, j + k, i + k], -1)])
    fan = np.stack([np.zeros(k - 2, np.int64), np.arange(1, k - 1), np.arange(2, k)], -1)
    caps = np.concatenate([fan[:, ::-1], fan + k])
    return v, np.concatenate([sides, caps]).astype(np.int64)


def ngon(k: int, radius: float, phase: float = 0.0) -> FloatArray:
    # Typed float64 from the start: with an untyped `arange` and `stack`, numpy's stubs make the
    # product `Any` (mypy 2.5 reports the return).
    a = phase + (2.0 * np.pi / k) * np.arange(k, dtype=np.float64)
    pts = radius * np.stack([np.cos(a), np.sin(a)], axis=-1, dtype=np.float64)
    pts[np.abs(pts) < 1e-12 * radius] = 0.0
    return pts


def rect(x0: float, x1: float, y0: float, y1: float) -> FloatArray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)


def gable(
    x0: float, x1: float, y0: float, y1: float, z0: float, z1: float
) -> tuple[FloatArray, IntArray]:
    """A gable roof: a triangular prism with its ridge along x at y = (y0 + y1) / 2."""
    ym = 0.5 * (y0 + y1)
    tri = np.array([[y0, z0], [y1, z0], [ym, z1]])
    v = np.concatenate(
        [np.column_stack([np.full(3, x0), tri]), np.column_stack([np.full(3, x1), tri])]
    )
    f = np.array(
        [[0, 2, 1], [3, 4, 5], [0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4], [2, 0, 3], [2, 3, 5]],
        dtype=np.int64,
    )
    return v, f


def rotz_exact(quarter_turns: int) -> FloatArray:
    c, s = [(1, 0), (0, 1), (-1, 0), (0, -1)][quarter_turns % 4]
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], dtype=np.float64)


def rotz(angle: float) -> FloatArray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def apply(
    part: tuple[FloatArray, IntArray], rot: FloatArray, shift: npt.ArrayLike = (0, 0, 0)
) -> tuple[FloatArray, IntArray]:
    v, f = part
    return v @ rot.T + np.asarray(shift, dtype=np.float64), f


def window(
    xc: float, zb: float, w: float, h: float, y_wall: float, *, arched: bool = False
) -> list[tuple[tuple[FloatArray, IntArray], int]]:
    """A framed window on a wall ``y = y_wall`` facing -y, symmetric about ``x = xc``."""
    fr = 0.12 * min(w, h) + 0.05
    yo = y_wall
    parts: list[tuple[tuple[FloatArray, IntArray], int]] = [
        (box([xc - w / 2, yo - 0.05, zb], [xc + w / 2, yo, zb + h]), tx.WINDOW),
        (box([xc - w / 2 - fr, yo - 0.18, zb - fr], [xc - w / 2, yo, zb + h + fr]), tx.TRIM),
        (box([xc + w / 2, yo - 0.18, zb - fr], [xc + w / 2 + fr, yo, zb + h + fr]), tx.TRIM),
        (box([xc - w / 2, yo - 0.18, zb + h], [xc + w / 2, yo, zb + h + fr]), tx.TRIM),
        (
            box(
                [xc - w / 2 - 1.5 * fr, yo - 0.3, zb - 1.6 * fr],
                [xc + w / 2 + 1.5 * fr, yo, zb - fr],
            ),
            tx.TRIM,
        ),
        (box([xc - 0.04, yo - 0.1, zb], [xc + 0.04, yo - 0.05, zb + h]), tx.TRIM),
        (
            box(
                [xc - w / 2, yo - 0.1, zb + 0.62 * h], [xc + w / 2, yo - 0.05, zb + 0.62 * h + 0.08]
            ),
            tx.TRIM,
        ),
    ]
    if arched:  # a pediment above the window
        v, f = gable(-0.5, 0.5, -1.0, y1=1.0, z0=0.0, z1=1.0)
        v = v[:, [1, 0, 2]] * np.array([w / 2 + 1.5 * fr, 0.2, 0.45 * w]) + np.array(
            [xc, yo - 0.2, zb + h + fr]
        )
        parts.append(((v, f), tx.ACCENT))
    return parts


def window_grid(
    rng: np.random.Generator,
    xs: FloatArray,
    n_storeys: int,
    storey_h: float,
    y_wall: float,
    w: float,
    h: float,
    z0: float = 0.0,
    arched_row: int = -1,
) -> list[tuple[tuple[FloatArray, IntArray], int]]:
    parts: list[tuple[tuple[FloatArray, IntArray], int]] = []
    for s in range(n_storeys):
        zb = z0 + s * storey_h + 0.32 * storey_h
        for x in xs:
            parts += window(float(x), zb, w, h=h, y_wall=y_wall, arched=(s == arched_row))
    return parts


# --------------------------------------------------------------------------- buildings
Builder = Callable[[np.random.Generator, Parts, FloatArray], dict[str, Any]]


def build_facade(rng: np.random.Generator, p: Parts, group: FloatArray) -> dict[str, Any]:
    width = float(rng.uniform(14.0, 24.0))
    depth = float(rng.uniform(7.0, 11.0))
    n_st = int(rng.integers(2, 5))
    sh = float(rng.uniform(3.2, 4.2))
    height = n_st * sh
    risalit_w = float(rng.uniform(0.22, 0.34)) * width
    proj = float(rng.uniform(0.6, 1.4))
    roof_h = float(rng.uniform(2.5, 5.0))
    n_cols = int(rng.integers(2, 4))
    win_w = float(rng.uniform(1.0, 1.5))
    win_h = float(rng.uniform(0.45, 0.55)) * sh
    yf = -depth / 2
    p.add(box([-width / 2, yf, 0.0], [width / 2, depth / 2, height]), tx.WALL)
    p.add(
        box(
            [-width / 2 - 0.3, yf - 0.3, height - 0.45], [width / 2 + 0.3, depth / 2 + 0.3, height]
        ),
        tx.TRIM,
    )
    p.add(box([-width / 2 - 0.2, yf - 0.2, 0.0], [width / 2 + 0.2, depth / 2 + 0.2, 0.6]), tx.TRIM)
    p.add(
        gable(
            -width / 2 - 0.3,
            width / 2 + 0.3,
            yf - 0.3,
            y1=depth / 2 + 0.3,
            z0=height,
            z1=height + roof_h,
        ),
        tx.ROOF,
    )
    # Central projecting bay (risalit) with a pediment and the door.
    yr = yf - proj
    p.add(box([-risalit_w / 2, yr, 0.0], [risalit_w / 2, yf, height + 0.8]), tx.WALL)
    v, f = gable(-0.5, 0.5, -1.0, y1=1.0, z0=0.0, z1=1.0)
    ped = v[:, [1, 0, 2]] * np.array([risalit_w / 2 + 0.3, (proj + 0.6) / 2, roof_h * 0.8])
    ped += np.array([0.0, yr + (proj + 0.6) / 2 - 0.3, height + 0.8])
    p.add((ped, f), tx.ACCENT)
    door_w = min(0.5 * risalit_w, 2.4)
    p.add(box([-door_w / 2, yr - 0.06, 0.0], [door_w / 2, yr, 0.75 * sh]), tx.DOOR)
    p.add(box([-door_w / 2 - 0.8, yr - 1.2, 0.0], [door_w / 2 + 0.8, yr, 0.2]), tx.TRIM)
    p.add(box([-door_w / 2 - 0.5, yr - 0.8, 0.2], [door_w / 2 + 0.5, yr, 0.4]), tx.TRIM)
    for part, mat in window_grid(
        rng,
        np.zeros(1),
        n_st - 1,
        storey_h=sh,
        y_wall=yr,
        w=win_w,
        h=win_h,
        z0=sh,
        arched_row=n_st - 2,
    ):
        p.add(part, mat)
    # Wings: window columns on one side, mirrored by the orbit.
    half = width / 2
    xs = risalit_w / 2 + (np.arange(n_cols) + 0.5) * (half - risalit_w / 2) / n_cols
    for part, mat in window_grid(
        rng, xs, n_st, storey_h=sh, y_wall=yf, w=win_w, h=win_h, arched_row=1
    ):
        p.add_orbit(part, mat, group)
    # Corner pilasters and side windows (on the +x side, mirrored).
    p.add_orbit(box([half - 0.7, yf - 0.25, 0.0], [half + 0.15, yf + 0.7, height]), tx.TRIM, group)
    side = window_grid(
        rng, np.array([-depth / 4, depth / 4]), n_st, storey_h=sh, y_wall=-half, w=win_w, h=win_h
    )
    for part, mat in side:
        p.add_orbit(apply(part, rotz_exact(1)), mat, group)
    return {
        "width": width,
        "depth": depth,
        "storeys": n_st,
        "storey_height": sh,
        "roof_height": roof_h,
        "window_columns": n_cols,
    }


def build_hall(rng: np.random.Generator, p: Parts, group: FloatArray) -> dict[str, Any]:
    width = float(rng.uniform(18.0, 28.0))
    depth = float(rng.uniform(0.45, 0.7)) * width
    n_st = int(rng.integers(1, 4))
    sh = float(rng.uniform(4.0, 5.5))
    height = n_st * sh
    roof_h = float(rng.uniform(3.0, 6.0))
    n_cols = int(rng.integers(2, 5))
    win_w = float(rng.uniform(1.2, 1.8))
    win_h = float(rng.uniform(0.45, 0.6)) * sh
    hw, hd = width / 2, depth / 2
    p.add(box([-hw, -hd, 0.0], [hw, hd, height]), tx.WALL)
    p.add(box([-hw - 0.35, -hd - 0.35, height - 0.5], [hw + 0.35, hd + 0.35, height]), tx.TRIM)
    p.add(box([-hw - 0.2, -hd - 0.2, 0.0], [hw + 0.2, hd + 0.2, 0.7]), tx.TRIM)
    if rng.random() < 0.5:
        p.add(
            gable(-hw - 0.35, hw + 0.35, -hd - 0.35, y1=hd + 0.35, z0=height, z1=height + roof_h),
            tx.ROOF,
        )
        roof = "gable"
    else:
        ridge = max(hw - hd, 0.5)
        p.add(
            loft(
                rect(-hw - 0.35, hw + 0.35, -hd - 0.35, y1=hd + 0.35),
                height,
                rect(-ridge, ridge, -0.05, y1=0.05),
                z1=height + roof_h,
            ),
            tx.ROOF,
        )
        roof = "hip"
    lantern = float(rng.uniform(1.2, 2.2))
    p.add(
        box([-lantern, -lantern, height + 0.5 * roof_h], [lantern, lantern, height + roof_h + 2.0]),
        tx.TRIM,
    )
    p.add(
        loft(
            rect(-lantern - 0.3, lantern + 0.3, -lantern - 0.3, y1=lantern + 0.3),
            height + roof_h + 2.0,
            np.zeros((1, 2)),
            z1=height + roof_h + 4.0,
        ),
        tx.ROOF,
    )
    door_w = float(rng.uniform(2.0, 3.0))
    p.add_orbit(box([-door_w / 2, -hd - 0.06, 0.0], [door_w / 2, -hd, 0.8 * sh]), tx.DOOR, group)
    p.add_orbit(
        box([-door_w / 2 - 0.4, -hd - 0.3, 0.0], [-door_w / 2, -hd, 0.9 * sh]), tx.TRIM, group
    )
    xs = (np.arange(n_cols) + 0.5) * (hw - 1.0) / n_cols + 0.6
    xs = xs[xs > door_w / 2 + 1.2]
    for part, mat in window_grid(
        rng, xs, n_st, storey_h=sh, y_wall=-hd, w=win_w, h=win_h, arched_row=0
    ):
        p.add_orbit(part, mat, group)
    if n_st > 1:
        for part, mat in window_grid(
            rng, np.zeros(1), n_st - 1, storey_h=sh, y_wall=-hd, w=win_w, h=win_h, z0=sh
        ):
            p.add_orbit(part, mat, group)
    ys = np.array([0.0, hd * 0.55])
    for part, mat in window_grid(rng, ys, n_st, storey_h=sh, y_wall=-hw, w=win_w, h=win_h):
        p.add_orbit(apply(part, rotz_exact(1)), mat, group)
    p.add_orbit(box([hw - 0.6, -hd - 0.3, 0.0], [hw + 0.3, -hd + 0.6, height]), tx.TRIM, group)
    return {
        "width": width,
        "depth": depth,
        "storeys": n_st,
        "storey_height": sh,
        "roof": roof,
        "roof_height": roof_h,
        "window_columns": len(xs),
    }


def build_tower(rng: np.random.Generator, p: Parts, group: FloatArray) -> dict[str, Any]:
    side = float(rng.uniform(5.0, 8.0))
    n_st = int(rng.integers(3, 6))
    sh = float(rng.uniform(3.2, 4.0))
    shaft_h = n_st * sh
    a = side / 2
    p.add(box([-a - 0.5, -a - 0.5, 0.0], [a + 0.5, a + 0.5, 1.2]), tx.TRIM)
    p.add(box([-a, -a, 0.0], [a, a, shaft_h]), tx.WALL)
    win_w = float(rng.uniform(0.7, 1.1))
    win_h = 0.5 * sh
    two = rng.random() < 0.5
    xs = np.array([-a / 2.4, a / 2.4]) if two else np.zeros(1)
    for part, mat in window_grid(
        rng, xs, n_st, storey_h=sh, y_wall=-a, w=win_w, h=win_h, z0=0.0, arched_row=n_st - 1
    ):
        p.add_orbit(part, mat, group)
    p.add_orbit(box([a - 0.45, -a - 0.2, 0.0], [a + 0.2, -a + 0.45, shaft_h]), tx.TRIM, group)
    # Clock storey: a cornice, then the clock faces (16-gon discs) on the four sides.
    z = shaft_h
    p.add(box([-a - 0.4, -a - 0.4, z], [a + 0.4, a + 0.4, z + 0.4]), tx.TRIM)
    clock_h = float(rng.uniform(0.9, 1.2)) * side
    p.add(box([-a, -a, z + 0.4], [a, a, z + 0.4 + clock_h]), tx.WALL)
    rc = 0.36 * side
    disc = loft(ngon(16, rc), -0.15, ngon(16, rc), z1=0.0)
    v = disc[0][:, [0, 2, 1]] + np.array([0.0, -a, z + 0.4 + clock_h / 2])
    p.add_orbit((v, disc[1]), tx.ACCENT, group)
    hand = box(
        [-0.08, -a - 0.3, z + 0.4 + clock_h / 2 - 0.1],
        [0.08, -a - 0.15, z + 0.4 + clock_h / 2 + rc * 0.8],
    )
    p.add_orbit(hand, tx.DOOR, group)
    z += 0.4 + clock_h
    # Belfry: corner piers and a pyramid roof (vertices on the square's corners: D4-invariant).
    bel_h = float(rng.uniform(2.5, 3.5))
    p.add(box([-a - 0.3, -a - 0.3, z], [a + 0.3, a + 0.3, z + 0.3]), tx.TRIM)
    p.add_orbit(box([a - 1.0, a - 1.0, z + 0.3], [a, a, z + 0.3 + bel_h]), tx.TRIM, group)
    p.add(box([-a + 0.8, -a + 0.8, z + 0.3], [a - 0.8, a - 0.8, z + 0.3 + bel_h]), tx.WINDOW)
    z += 0.3 + bel_h
    p.add(box([-a - 0.4, -a - 0.4, z], [a + 0.4, a + 0.4, z + 0.4]), tx.TRIM)
    spire = float(rng.uniform(1.2, 2.2)) * side
    p.add(
        loft(
            rect(-a - 0.4, a + 0.4, -a - 0.4, y1=a + 0.4),
            z + 0.4,
            np.zeros((1, 2)),
            z1=z + 0.4 + spire,
        ),
        tx.ROOF,
    )
    return {
        "side": side,
        "storeys": n_st,
        "storey_height": sh,
        "clock_height": clock_h,
        "spire_height": spire,
        "window_columns": len(xs),
    }


def build_octagon(rng: np.random.Generator, p: Parts, group: FloatArray) -> dict[str, Any]:
    radius = float(rng.uniform(6.0, 9.0))
    phase = np.pi / 8.0  # vertices at pi/8 + k pi/4: edge midpoints on the axes
    apothem = radius * np.cos(np.pi / 8.0)
    edge = 2.0 * radius * np.sin(np.pi / 8.0)
    n_st = int(rng.integers(1, 3))
    sh = float(rng.uniform(4.0, 5.0))
    height = n_st * sh
    p.add(loft(ngon(8, radius + 0.6, phase), 0.0, ngon(8, radius + 0.6, phase), z1=0.8), tx.TRIM)
    p.add(loft(ngon(8, radius, phase), 0.0, ngon(8, radius, phase), z1=height), tx.WALL)
    p.add(
        loft(ngon(8, radius + 0.4, phase), height, ngon(8, radius + 0.4, phase), z1=height + 0.5),
        tx.TRIM,
    )
    win_w = float(rng.uniform(0.28, 0.36)) * edge
    win_h = 0.5 * sh
    for part, mat in window_grid(
        rng, np.zeros(1), n_st, storey_h=sh, y_wall=-apothem, w=win_w, h=win_h, arched_row=n_st - 1
    ):
        p.add_orbit(part, mat, group)
    door = box([-0.3 * edge, -apothem - 0.06, 0.0], [0.3 * edge, -apothem, 0.3 * sh])
    p.add_orbit(door, tx.DOOR, group)
    # Piers at the vertices (one built, the orbit makes eight).
    v0 = ngon(8, radius, phase)[0]
    pier = loft(ngon(4, 0.45, np.pi / 4) + v0, 0.0, ngon(4, 0.45, np.pi / 4) + v0, z1=height)
    p.add_orbit(pier, tx.TRIM, group)
    # Drum, dome (stepped octagonal frustums) and lantern.
    z = height + 0.5
    drum_r = float(rng.uniform(0.55, 0.7)) * radius
    drum_h = float(rng.uniform(2.0, 3.0))
    p.add(loft(ngon(8, radius + 0.4, phase), z, ngon(8, drum_r, phase), z1=z + 1.2), tx.ROOF)
    z += 1.2
    p.add(loft(ngon(8, drum_r, phase), z, ngon(8, drum_r, phase), z1=z + drum_h), tx.WALL)
    dwin = window_grid(
        rng,
        np.zeros(1),
        1,
        storey_h=drum_h,
        y_wall=-drum_r * np.cos(np.pi / 8),
        w=0.5,
        h=0.5 * drum_h,
        z0=z,
    )
    for part, mat in dwin:
        p.add_orbit(part, mat, group)
    z += drum_h
    dome_h = float(rng.uniform(0.6, 0.9)) * drum_r
    rings = [drum_r + 0.3, 0.92 * drum_r, 0.75 * drum_r, 0.45 * drum_r, 0.2 * drum_r]
    heights = [0.0, 0.35, 0.65, 0.9, 1.0]
    for r0, r1, h0, h1 in zip(rings[:-1], rings[1:], heights[:-1], heights[1:], strict=True):
        p.add(
            loft(ngon(8, r0, phase), z + h0 * dome_h, ngon(8, r1, phase), z1=z + h1 * dome_h),
            tx.ROOF,
        )
    z += dome_h
    p.add(loft(ngon(8, 0.2 * drum_r, phase), z, ngon(8, 0.2 * drum_r, phase), z1=z + 1.5), tx.TRIM)
    p.add(loft(ngon(8, 0.3 * drum_r, phase), z + 1.5, np.zeros((1, 2)), z1=z + 3.0), tx.ACCENT)
    return {
        "radius": radius,
        "storeys": n_st,
        "storey_height": sh,
        "drum_radius": drum_r,
        "dome_height": dome_h,
    }


BUILDERS: dict[str, Builder] = {
    "facade": build_facade,
    "hall": build_hall,
    "tower": build_tower,
    "octagon": build_octagon,
}


# --------------------------------------------------------------------------- clutter
def tree(
    rng: np.random.Generator, x: float, y: float
) -> list[tuple[tuple[FloatArray, IntArray], int]]:
    h = float(rng.uniform(3.0, 7.0))
    r = float(rng.uniform(0.8, 2.0))
    at = np.array([x, y])
    trunk = loft(ngon(6, 0.2, rng.uniform(0, 1)) + at, 0.0, ngon(6, 0.15) + at, z1=0.5 * h)
    off = rng.normal(0.0, 0.25, size=2)
    crown = loft(ngon(7, r, rng.uniform(0, 1)) + at, 0.35 * h, ngon(7, 0.1) + at + off, z1=h)
    return [(trunk, tx.TRUNK), (crown, tx.FOLIAGE)]


def prop(
    rng: np.random.Generator, x: float, y: float
) -> list[tuple[tuple[FloatArray, IntArray], int]]:
    kind = int(rng.integers(0, 3))
    rot = rotz(float(rng.uniform(0, 2 * np.pi)))
    if kind == 0:  # a crate / kiosk
        e = rng.uniform([0.8, 0.8, 0.8], [2.5, 2.0, 2.5])
        part = apply(box([-e[0] / 2, -e[1] / 2, 0.0], [e[0] / 2, e[1] / 2, e[2]]), rot, (x, y, 0))
        return [(part, tx.PROP)]
    if kind == 1:  # a car-like block with a cabin off-centre
        body = box([-2.0, -0.9, 0.2], [2.0, 0.9, 1.0])
        cabin = box([-1.4, -0.8, 1.0], [0.4, 0.8, 1.6])
        return [(apply(body, rot, (x, y, 0)), tx.PROP), (apply(cabin, rot, (x, y, 0)), tx.WINDOW)]
    # a lamp post with an arm to one side
    post = box([-0.08, -0.08, 0.0], [0.08, 0.08, 4.0])
    arm = box([0.0, -0.05, 3.8], [1.0, 0.05, 3.9])
    lamp = box([0.8, -0.15, 3.5], [1.1, 0.15, 3.8])
    return [(apply(b, rot, (x, y, 0)), tx.TRUNK) for b in (post, arm)] + [
        (apply(lamp, rot, (x, y, 0)), tx.ACCENT_OTHER)
    ]


def other_building(
    rng: np.random.Generator, x: float, y: float
) -> list[tuple[tuple[FloatArray, IntArray], int]]:
    w, d = rng.uniform(8.0, 18.0), rng.uniform(6.0, 12.0)
    h = float(rng.uniform(5.0, 14.0))
    rot = rotz(float(rng.uniform(0, 2 * np.pi)))
    body = box([-w / 2, -d / 2, 0.0], [w / 2, d / 2, h])
    roof = gable(
        -w / 2 - 0.2, w / 2 + 0.2, -d / 2 - 0.2, y1=d / 2 + 0.2, z0=h, z1=h + rng.uniform(1.5, 4)
    )
    annex_w = rng.uniform(2.0, 5.0)
    annex = box([w / 2, -d / 2, 0.0], [w / 2 + annex_w, d / 4, 0.5 * h])
    return [
        (apply(body, rot, (x, y, 0)), tx.OTHER_WALL),
        (apply(roof, rot, (x, y, 0)), tx.OTHER_ROOF),
        (apply(annex, rot, (x, y, 0)), tx.OTHER_WALL),
    ]


def add_clutter(
    rng: np.random.Generator, kind: str, p: Parts, footprint: float, sphere: float
) -> dict[str, Any]:
    """Ground, props near the building and other buildings in the background (local frame)."""
    g = 4.5 * sphere
    c = rng.uniform(-0.3, 0.3, size=2) * sphere
    ground_v = np.array(
        [
            [c[0] - g, c[1] - g, 0],
            [c[0] + g, c[1] - g, 0],
            [c[0] + g, c[1] + g, 0],
            [c[0] - g, c[1] + g, 0],
        ],
        dtype=np.float64,
    )
    p.add((ground_v, np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64)), tx.GROUND)
    n_props = int(rng.integers(3, 8))
    placed = 0
    attempts = 0
    while placed < n_props and attempts < 200:
        attempts += 1
        ang = float(rng.uniform(0.0, 2.0 * np.pi))
        rad = float(rng.uniform(footprint + 2.5, max(footprint + 3.0, 1.35 * sphere - 2.5)))
        x, y = rad * np.cos(ang), rad * np.sin(ang)
        items = tree(rng, x, y) if rng.random() < 0.5 else prop(rng, x, y)
        for part, mat in items:
            p.add(part, mat)
        placed += 1
    n_other = int(rng.integers(1, 4))
    for _ in range(n_other):
        if kind == "facade":  # behind or beside the building (cameras stay in front)
            ang = float(rng.uniform(0.0, np.pi))
        elif kind == "hall":
            ang = float(rng.choice([0.0, np.pi]) + rng.uniform(-0.5, 0.5))
        else:
            ang = float(rng.uniform(0.0, 2.0 * np.pi))
        rad = float(rng.uniform(2.9, 3.6)) * sphere + 10.0
        for part, mat in other_building(rng, rad * np.cos(ang), rad * np.sin(ang)):
            p.add(part, mat)
    return {"props": placed, "other_buildings": n_other, "ground_half_size": g}
