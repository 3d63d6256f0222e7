"""Benchmark find_mirror_planes on meshes: reference planes, SDE, partial shapes, time, PCA.

Run: ``python benchmarks/bench_mirror.py [FOLDER]`` (FOLDER: meshes in any format trimesh reads;
without it, generated CAD-like shapes: boxes, prisms, chairs and tables of boxes, cylinders,
cones, tori, a car, a lamp, a boat, an aeroplane, brackets). Options: ``--limit N`` shapes,
``--refs DIR`` caches the reference planes (default ``FOLDER/.references``, or none for the
generated shapes), ``--json FILE`` writes every row, ``--figure FILE`` draws the SDE and time
of every shape, ``--seeds 0,1,2`` checks that the planes do not depend on the seed.

For each shape, under a random similarity (rotation, translation, scale 0.2 to 5, seeded by the
shape's index):

- **Reference planes** come from an exhaustive search on the untransformed mesh: every plane of
  a complete shape passes through its centroid, so 6,000 normals (a Fibonacci hemisphere, about
  1.9° apart) through the centroid of 60,000 area samples are scored by the SDE against those
  samples; every local minimum under 4e-3 is refined by Nelder-Mead over the normal and the
  offset, and kept when its exact SDE (:func:`symplane.mirror_error`, 2,000 samples) is at most
  1e-4. Six or more kept planes through one line, at no lattice of multiples of 180°/k (k up
  to 12), make that line a continuous axis (a surface of revolution).
- **Found**: a reference plane is found when a returned plane is within 2° and 1 % of the
  diagonal of it (planes through a continuous axis: when the result reports that axis, order 0,
  within 1°).
- **SDE** of every returned plane (:func:`symplane.mirror_error`: 1,000 samples, exact distance
  to the mesh, in units of the diagonal of the shape's axis-aligned bounding box before the
  rotation, scaled) and whether every returned plane has SDE <= 1e-4.
- **PCA**: the best principal plane (of the three through the centroid of the samples, the
  least SDE), the baseline; the best returned plane is worse when its SDE exceeds the PCA
  plane's by more than 1e-6 (or when no plane is returned and the PCA plane's SDE is at most
  1e-4).
- **Partial**: 20,000 area samples (points only, normals estimated) with 15 % and 30 % of them
  cropped away along a random direction; the top plane is true when its SDE on the full mesh is
  at most 1e-4 (and, for a shape without reference planes, when no plane is returned).
- **Time** of ``find_mirror_planes(mesh)`` (default settings: 20,000 samples), one run after a
  warm-up; the load average is printed with it.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from _timing import machine
from scipy.optimize import minimize
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from symplane import Plane, find_mirror_planes, mirror_error
from symplane.mirror import sample_surface

TRUE_SDE = 1e-4
ANGLE_DEG = 2.0
OFFSET = 0.01


# ------------------------------------------------------------------------ generated shapes
def _box(ext: tuple[float, float, float], at: tuple[float, float, float]) -> trimesh.Trimesh:
    m = trimesh.creation.box(extents=ext)
    m.apply_translation(at)
    return m


def _prism(n: int, radius: float, height: float) -> trimesh.Trimesh:
    k = np.arange(n) * 2 * np.pi / n
    ring = np.c_[radius * np.cos(k), radius * np.sin(k)]
    verts = np.r_[np.c_[ring, np.zeros(n)], np.c_[ring, np.full(n, height)]]
    return trimesh.convex.convex_hull(verts)


def _cyl(r: float, h: float, at: Any, axis: Any = (0, 0, 1), sections: int = 48) -> Any:
    m = trimesh.creation.cylinder(radius=r, height=h, sections=sections)
    a = np.asarray(axis, float)
    if not np.allclose(a, [0, 0, 1]):
        m.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], a))
    m.apply_translation(at)
    return m


def cad_shapes() -> dict[str, trimesh.Trimesh]:
    """CAD-like test shapes built from primitives (known symmetries, exact by construction)."""
    cat = trimesh.util.concatenate
    legs = [_box((0.08, 0.08, 0.8), (x, y, 0.4)) for x in (-0.4, 0.4) for y in (-0.35, 0.35)]
    chair = cat(
        [_box((0.9, 0.8, 0.08), (0, 0, 0.84)), _box((0.9, 0.06, 0.9), (0, 0.37, 1.33)), *legs]
    )
    table = cat(
        [_box((1.6, 0.9, 0.06), (0, 0, 0.75))]
        + [_box((0.07, 0.07, 0.72), (x, y, 0.36)) for x in (-0.7, 0.7) for y in (-0.38, 0.38)]
    )
    wheels = [
        _cyl(0.3, 0.2, (x, y, 0.3), axis=(0, 1, 0)) for x in (-1.2, 1.3) for y in (-0.85, 0.85)
    ]
    car = cat([_box((3.8, 1.6, 0.6), (0, 0, 0.6)), _box((1.8, 1.4, 0.5), (-0.2, 0, 1.15)), *wheels])
    lamp = cat(
        [
            _cyl(0.4, 0.08, (0, 0, 0.04)),
            _cyl(0.03, 1.4, (0, 0, 0.78)),
            trimesh.creation.cone(radius=0.45, height=0.4, sections=48).apply_translation(
                (0, 0, 1.3)
            ),
        ]
    )
    xs = np.linspace(-1.5, 1.5, 13)
    hull_pts = [
        [x, s * 0.5 * (1 - (x / 1.6) ** 2), z] for x in xs for s in (-1, 1) for z in (0.0, 0.45)
    ]
    hull_pts += [[x, 0.0, -0.25 * (1 - (x / 1.6) ** 2)] for x in xs]
    boat = cat([trimesh.convex.convex_hull(hull_pts), _box((0.8, 0.5, 0.4), (-0.3, 0, 0.65))])
    plane = cat(
        [
            _cyl(0.25, 4.0, (0, 0, 0), axis=(1, 0, 0)),
            _box((1.0, 5.0, 0.06), (0.2, 0, 0)),
            _box((0.5, 1.6, 0.05), (-1.8, 0, 0.1)),
            _box((0.5, 0.05, 0.8), (-1.8, 0, 0.45)),
        ]
    )
    bracket = cat([_box((2.0, 1.0, 0.2), (0, 0, 0.1)), _box((0.2, 1.0, 1.2), (-0.9, 0, 0.7))])
    asym = cat(
        [
            _box((1.0, 0.7, 0.5), (0, 0, 0)),
            _box((0.3, 0.3, 0.9), (0.35, 0.2, 0.6)),
            _cyl(0.15, 0.6, (-0.3, -0.2, 0.4)),
        ]
    )
    return {
        "box": trimesh.creation.box(extents=(1.0, 1.6, 2.3)),
        "cube": trimesh.creation.box(extents=(1.0, 1.0, 1.0)),
        "square prism": trimesh.creation.box(extents=(1.0, 1.0, 2.5)),
        "hexagonal prism": _prism(6, 1.0, 1.2),
        "pentagonal prism": _prism(5, 1.0, 3.0),
        "cylinder": _cyl(0.5, 2.0, (0, 0, 0), sections=64),
        "cone": trimesh.creation.cone(radius=0.6, height=1.5, sections=64),
        "torus": trimesh.creation.torus(
            major_radius=1.0, minor_radius=0.3, major_sections=64, minor_sections=32
        ),
        "chair": chair,
        "table": table,
        "car": car,
        "lamp": lamp,
        "boat": boat,
        "aeroplane": plane,
        "bracket": bracket,
        "asymmetric blocks": asym,
    }


def load_folder(folder: Path) -> dict[str, trimesh.Trimesh]:
    out = {}
    for path in sorted(folder.iterdir()):
        if path.name.startswith((".", "LICENSE", "README", "SOURCES")) or path.is_dir():
            continue
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                m = trimesh.load(path)
        except Exception as err:
            print(f"(skipped {path.name}: {err})")
            continue
        if isinstance(m, trimesh.Scene):
            m = m.to_mesh() if hasattr(m, "to_mesh") else m.dump(concatenate=True)
        if not isinstance(m, trimesh.Trimesh) or len(m.faces) == 0 or m.area <= 0:
            print(f"(skipped {path.name}: not a triangle mesh)")
            continue
        if float(np.sort(m.extents)[0]) <= 1e-6 * float(m.extents.max()):
            print(f"(skipped {path.name}: flat)")
            continue
        out[path.name] = m
    return out


# ------------------------------------------------------------------------ reference planes
def _diag(mesh: trimesh.Trimesh) -> float:
    used = mesh.vertices[np.unique(mesh.faces)]
    return float(np.linalg.norm(used.max(0) - used.min(0)))


def fibonacci_hemisphere(count: int) -> np.ndarray:
    k = np.arange(count) + 0.5
    z = k / count
    phi = math.pi * (3.0 - math.sqrt(5.0)) * k
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def _line_groups(
    n: np.ndarray, d: np.ndarray, dtol: float
) -> list[tuple[np.ndarray, np.ndarray, list[int]]]:
    """Sets of planes through one line: (direction, point, members), largest first."""
    out, seen = [], set()
    for i in range(len(n)):
        for j in range(i + 1, len(n)):
            a = np.cross(n[i], n[j])
            if np.linalg.norm(a) < math.sin(math.radians(5.0)):
                continue
            a /= np.linalg.norm(a)
            p = np.linalg.lstsq(
                np.stack([n[i], n[j], a]), np.array([-d[i], -d[j], 0.0]), rcond=None
            )[0]
            on = np.nonzero(
                (np.abs(n @ a) <= math.sin(math.radians(1.0))) & (np.abs(n @ p + d) <= dtol)
            )[0]
            key = tuple(on.tolist())
            if key not in seen:
                seen.add(key)
                out.append((a, p, list(key)))
    out.sort(key=lambda g: -len(g[2]))
    return out


def _lattice_order(phi_deg: np.ndarray, tol: float = 1.0, max_order: int = 12) -> int | None:
    for k in range(1, max_order + 1):
        period = 180.0 / k
        base = (
            math.degrees(float(np.angle(np.exp(1j * np.radians(phi_deg) * 360.0 / period).mean())))
            * period
            / 360.0
        )
        res = (phi_deg - base + period / 2) % period - period / 2
        if np.abs(res).max() <= tol:
            return k
    return None


def reference_planes(mesh: trimesh.Trimesh) -> dict[str, Any]:
    """Exhaustive search for the planes with SDE <= 1e-4 (module docstring), untransformed."""
    diag = _diag(mesh)
    pts, _ = sample_surface(mesh, 60_000, rng=123)
    tree = cKDTree(pts)
    centre = pts.mean(axis=0)
    probe = pts[np.random.default_rng(5).permutation(len(pts))[:400]] - centre
    normals = fibonacci_hemisphere(6000)

    def sde(n: np.ndarray, d: float, x: np.ndarray) -> float:
        refl = x - 2.0 * (x @ n + d)[:, None] * n
        dist, _ = tree.query(refl + centre, k=1)
        return float(np.mean(dist**2)) / diag**2

    side = probe @ normals.T  # (400, 6000)
    scores = np.empty(len(normals))
    for lo in range(0, len(normals), 500):
        nn = normals[lo : lo + 500]
        refl = probe[None] - 2.0 * side[:, lo : lo + 500].T[:, :, None] * nn[:, None, :]
        dist, _ = tree.query(refl.reshape(-1, 3) + centre, k=1)
        scores[lo : lo + 500] = (dist.reshape(len(nn), -1) ** 2).mean(axis=1) / diag**2
    ntree = cKDTree(np.r_[normals, -normals])
    nb = ntree.query_ball_point(normals, 2 * math.sin(math.radians(3.0) / 2))
    minima = [
        i
        for i in range(len(normals))
        if scores[i] < 4e-3 and all(scores[i] <= scores[j % len(normals)] for j in nb[i])
    ]
    minima = sorted(minima, key=lambda i: scores[i])[:30]
    work = pts[np.random.default_rng(6).permutation(len(pts))[:1000]] - centre
    found_n, found_d = [], []
    for i in minima:
        n0 = normals[i]
        e1 = np.cross(n0, [1.0, 0, 0] if abs(n0[0]) < 0.9 else [0, 1.0, 0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(n0, e1)

        def unpack(
            p: np.ndarray, n0: np.ndarray = n0, e1: np.ndarray = e1, e2: np.ndarray = e2
        ) -> tuple[np.ndarray, float]:
            n = n0 + p[0] * e1 + p[1] * e2
            return n / np.linalg.norm(n), float(p[2]) * diag

        res = minimize(
            lambda p: sde(*unpack(p), work),
            np.zeros(3),
            method="Nelder-Mead",
            options={
                "xatol": 1e-7,
                "fatol": 1e-12,
                "maxiter": 300,
                "initial_simplex": np.array([[0, 0, 0], [0.02, 0, 0], [0, 0.02, 0], [0, 0, 0.005]]),
            },
        )
        n, d = unpack(res.x)
        found_n.append(n)
        found_d.append(d - float(n @ centre))
    if not found_n:
        return {"planes": [], "axes": [], "diag": diag}
    planes = Plane(np.array(found_n), np.array(found_d))
    err = mirror_error(mesh, planes, samples=2000, scale=diag, rng=7)
    keep = np.nonzero(err.sde <= TRUE_SDE)[0]
    order = keep[np.argsort(err.sde[keep])]
    kn, kd, ks = [], [], []
    for k in order:
        n, d = np.asarray(planes.normal[k]), float(planes.offset[k])
        if any(
            abs(n @ m) >= math.cos(math.radians(1.0))
            and abs(d - np.sign(n @ m) * e) <= OFFSET * diag
            for m, e in zip(kn, kd, strict=True)
        ):
            continue
        kn.append(n)
        kd.append(d)
        ks.append(float(err.sde[k]))
    n, d = np.array(kn), np.array(kd)
    axes, through = [], set()
    for a, p, members in _line_groups(n, d, OFFSET * diag):
        if len(members) < 6 or set(members) <= through:
            continue
        e1 = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(a, e1)
        phi = np.degrees(np.arctan2(n[members] @ e2, n[members] @ e1)) % 180.0
        if _lattice_order(phi) is None:
            axes.append({"direction": a.tolist(), "point": p.tolist()})
            through |= set(members)
    return {
        "planes": [
            {"normal": kn[i].tolist(), "offset": kd[i], "sde": ks[i], "through_axis": i in through}
            for i in range(len(kn))
        ],
        "axes": axes,
        "diag": diag,
    }


def cached_references(name: str, mesh: trimesh.Trimesh, folder: Path | None) -> dict[str, Any]:
    if folder is None:
        return reference_planes(mesh)
    digest = hashlib.sha1(mesh.vertices.tobytes() + mesh.faces.tobytes()).hexdigest()[:16]
    path = folder / f"{digest}.json"
    if path.is_file():
        return json.loads(path.read_text())
    ref = reference_planes(mesh)
    folder.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"name": name, **ref}, indent=1))
    return ref


# ------------------------------------------------------------------------------ evaluation
def similarity(seed: int) -> tuple[np.ndarray, np.ndarray, float]:
    rng = np.random.default_rng(1000 + seed)
    rot = Rotation.random(random_state=1000 + seed).as_matrix()
    return rot, rng.normal(size=3) * 5.0, float(rng.uniform(0.2, 5.0))


def _moved(mesh: trimesh.Trimesh, rot: np.ndarray, t: np.ndarray, s: float) -> trimesh.Trimesh:
    m = mesh.copy()
    m.apply_transform(np.r_[np.c_[s * rot, t], [[0, 0, 0, 1]]])
    return m


def _matches(planes: Plane, n: np.ndarray, d: float, diag: float, centre: np.ndarray) -> bool:
    """A plane of ``planes`` within 1° of ``(n, d)`` and 1 % of the diagonal of it at ``centre``.

    Offsets are compared where the shape is: at the world origin, far from a small shape, a
    tiny angle changes them a lot.
    """
    if len(planes) == 0:
        return False
    pn, pd = np.asarray(planes.normal).reshape(-1, 3), np.asarray(planes.offset).reshape(-1)
    dots = pn @ n
    near = np.abs(pn @ centre + pd - np.sign(dots) * (n @ centre + d)) <= OFFSET * diag
    ok = (np.abs(dots) >= math.cos(math.radians(ANGLE_DEG))) & near
    return bool(ok.any())


def _same_axis(
    a: np.ndarray, pa: np.ndarray, b: np.ndarray, pb: np.ndarray, centre: np.ndarray, diag: float
) -> bool:
    """Two lines within 2° and, next to the shape's centre, 1 % of the diagonal of each other."""
    if abs(float(a @ b)) < math.cos(math.radians(ANGLE_DEG)):
        return False
    on_a = pa + ((centre - pa) @ a) * a  # the point of line a nearest the centre
    return bool(np.linalg.norm(np.cross(on_a - pb, b)) <= OFFSET * diag)


def pca_planes(points: np.ndarray) -> Plane:
    c = points.mean(axis=0)
    _, vec = np.linalg.eigh(np.cov((points - c).T))
    return Plane(vec.T, -(vec.T @ c))


def crop(points: np.ndarray, fraction: float, seed: int) -> np.ndarray:
    v = np.random.default_rng(seed).normal(size=3)
    h = points @ (v / np.linalg.norm(v))
    return points[h < np.quantile(h, 1.0 - fraction)]


def evaluate(
    index: int, name: str, mesh: trimesh.Trimesh, ref: dict[str, Any], seeds: list[int]
) -> dict[str, Any]:
    rot, t, s = similarity(index)
    moved = _moved(mesh, rot, t, s)
    diag = ref["diag"] * s
    start, cpu = time.perf_counter(), time.process_time()
    res = find_mirror_planes(moved, rng=0)
    seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
    refs = [
        (
            rot @ np.array(p["normal"]),
            s * p["offset"] - float((rot @ np.array(p["normal"])) @ t),
            p["through_axis"],
        )
        for p in ref["planes"]
    ]
    axes = [
        (rot @ np.array(a["direction"]), s * rot @ np.array(a["point"]) + t) for a in ref["axes"]
    ]
    got_axes = [
        (np.asarray(res.axes.directions[i]), np.asarray(res.axes.points[i]))
        for i in range(len(res.axes))
        if res.axes.orders[i] == 0
    ]
    centre = moved.vertices[np.unique(moved.faces)].mean(axis=0)
    axis_found = [any(_same_axis(g, gp, a, p, centre, diag) for g, gp in got_axes) for a, p in axes]
    found = [
        (_matches(res.planes, n, d, diag, centre) or (through and all(axis_found)))
        for n, d, through in refs
    ]
    err = mirror_error(moved, res.planes, scale=diag, rng=1) if len(res.planes) else None
    sde = [] if err is None else err.sde.tolist()
    pts, _ = sample_surface(moved, 20_000, rng=2)
    pca = mirror_error(moved, pca_planes(pts), scale=diag, rng=1)
    best_pca = float(pca.sde.min())
    best = min(sde) if sde else math.inf
    row: dict[str, Any] = {
        "name": name,
        "faces": len(mesh.faces),
        "refs": len(refs),
        "ref_axes": len(axes),
        "found": int(sum(found)),
        "all_found": bool(all(found) and all(axis_found)),
        "returned": len(res.planes),
        "sde": sde,
        "all_true": bool(all(v <= TRUE_SDE for v in sde)),
        "best_sde": best,
        "pca_sde": best_pca,
        # worse: a larger SDE than the PCA plane's, when a plane is returned or PCA's is true
        "worse_than_pca": bool(
            best > best_pca + 1e-6 and (math.isfinite(best) or best_pca <= TRUE_SDE)
        ),
        "revolution": bool(res.revolution),
        "time": seconds,
        "cpu": cpu,
    }
    for frac in (0.15, 0.30):
        part = crop(pts, frac, seed=index)
        pr = find_mirror_planes(part, rng=0)
        if len(pr.planes) == 0:
            ok = not refs
        else:
            top = mirror_error(moved, pr.planes[0], scale=diag, rng=1).sde[0]
            ok = bool(top <= TRUE_SDE) and bool(refs)
        row[f"crop{int(frac * 100)}"] = ok
    stable = True
    for seed in seeds:
        other = find_mirror_planes(moved, rng=seed)
        stable = stable and _same_result(res, other, diag, centre)
    row["seed_stable"] = stable
    return row


def _discrete(res: Any) -> tuple[Plane, list[tuple[np.ndarray, np.ndarray]]]:
    """The planes not through a continuous axis, and the continuous axes, of a result."""
    axes = [
        (np.asarray(res.axes.directions[i]), np.asarray(res.axes.points[i]))
        for i in range(len(res.axes))
        if res.axes.orders[i] == 0
    ]
    n, d = np.asarray(res.planes.normal).reshape(-1, 3), np.asarray(res.planes.offset).reshape(-1)
    keep = [
        k
        for k in range(len(n))
        if not any(
            abs(float(n[k] @ a)) <= 0.02 and abs(float(n[k] @ p + d[k])) <= 1e-9 + 0.02 * res.scale
            for a, p in axes
        )
    ]
    return Plane(n[keep].reshape(-1, 3), d[keep]), axes


def _same_result(a: Any, b: Any, diag: float, centre: np.ndarray) -> bool:
    """The same planes (those through continuous axes aside) and the same continuous axes."""
    pa, xa = _discrete(a)
    pb, xb = _discrete(b)
    if len(pa) != len(pb) or len(xa) != len(xb):
        return False
    planes = all(
        _matches(pb, np.asarray(pa.normal[k]), float(pa.offset[k]), diag, centre)
        for k in range(len(pa))
    )
    axes = all(
        any(abs(float(u @ v)) >= math.cos(math.radians(ANGLE_DEG)) for v, _ in xb) for u, _ in xa
    )
    return planes and axes


def _fmt(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{x:.0e}"


_COLUMNS = (
    "shape",
    "faces",
    "ref planes (axes)",
    "found",
    "returned",
    "max SDE",
    "best SDE",
    "PCA SDE",
    "crop 15 %",
    "crop 30 %",
    "time (s)",
    "CPU (s)",
)


def _cells(r: dict[str, Any]) -> list[str]:
    mx = max(r["sde"]) if r["sde"] else math.nan
    return [
        r["name"],
        str(r["faces"]),
        f"{r['refs']} ({r['ref_axes']})",
        "yes" if r["all_found"] else "NO",
        str(r["returned"]),
        _fmt(mx),
        _fmt(r["best_sde"]),
        _fmt(r["pca_sde"]),
        "yes" if r["crop15"] else "no",
        "yes" if r["crop30"] else "no",
        f"{r['time']:.2f}",
        f"{r['cpu']:.2f}",
    ]


def print_table(rows: list[dict[str, Any]]) -> None:
    print("\n| " + " | ".join(_COLUMNS) + " |")
    print("|---|" + "---:|" * (len(_COLUMNS) - 1))
    for r in rows:
        print("| " + " | ".join(_cells(r)) + " |")


def summary(rows: list[dict[str, Any]]) -> dict[str, str]:
    sym = [r for r in rows if r["refs"]]
    asym = [r for r in rows if not r["refs"]]
    times = np.array([r["time"] for r in rows])
    cpu = np.array([r["cpu"] for r in rows])
    return {
        "shapes (with mirror planes)": f"{len(rows)} ({len(sym)})",
        "reference planes all found": f"{sum(r['all_found'] for r in rows)}/{len(rows)}",
        "every returned plane SDE <= 1e-4": f"{sum(r['all_true'] for r in rows)}/{len(rows)}",
        "best plane worse than PCA's": f"{sum(r['worse_than_pca'] for r in rows)}/{len(rows)}",
        "crop 15 %: top plane true": f"{sum(r['crop15'] for r in sym)}/{len(sym)}",
        "crop 30 %: top plane true": f"{sum(r['crop30'] for r in sym)}/{len(sym)}",
        "crop 15 %, 30 %: no plane on a shape without": (
            f"{sum(r['crop15'] for r in asym)}, {sum(r['crop30'] for r in asym)} of {len(asym)}"
        ),
        "same planes for every seed": f"{sum(r['seed_stable'] for r in rows)}/{len(rows)}",
        "time median / max (s)": f"{np.median(times):.3f} / {times.max():.3f}",
        "CPU median / max (s)": f"{np.median(cpu):.3f} / {cpu.max():.3f}",
    }


def write_rst(sets: list[tuple[str, list[dict[str, Any]]]], path: Path, load: str) -> None:
    """The summaries (one column per shape set) as a reStructuredText list table."""
    sums = [summary(rows) for _, rows in sets]
    lines = [
        ".. list-table::",
        "   :header-rows: 1",
        "",
        "   * - " + (load or "measure"),
        *[f"     - {name}" for name, _ in sets],
    ]
    for key in sums[0]:
        lines.append(f"   * - {key}")
        lines += [f"     - {s[key]}" for s in sums]
    path.write_text("\n".join(lines) + "\n")


def figure(rows: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    floor = 1e-14
    ours = np.array(
        [max(r["best_sde"], floor) if math.isfinite(r["best_sde"]) else 1.0 for r in rows]
    )
    pca = np.array([max(r["pca_sde"], floor) for r in rows])
    sym = np.array([r["refs"] > 0 for r in rows])
    ax1.scatter(pca[sym], ours[sym], s=14, c="C0", label="shapes with mirror planes")
    ax1.scatter(
        pca[~sym], ours[~sym], s=14, c="C3", marker="x", label="no plane (1 = none returned)"
    )
    ax1.plot([floor, 1], [floor, 1], "k:", lw=0.8)
    ax1.axhline(TRUE_SDE, color="C2", lw=0.8, ls="--")
    ax1.axvline(TRUE_SDE, color="C2", lw=0.8, ls="--")
    ax1.set(
        xscale="log",
        yscale="log",
        xlabel="SDE of the best principal plane (PCA)",
        ylabel="SDE of the best plane returned",
        title="Symmetry-distance error",
    )
    ax1.legend(fontsize=7, loc="lower right")
    times = np.sort([r["time"] for r in rows])
    ax2.plot(times, (np.arange(len(times)) + 1) / len(times), "C0-", drawstyle="steps-post")
    ax2.axvline(0.2, color="C2", lw=0.8, ls="--")
    ax2.set(
        xscale="log",
        xlabel="seconds per shape",
        ylabel="fraction of shapes",
        title="Time (2 cores)",
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "folder", nargs="?", type=Path, help="folder of meshes (default: generated shapes)"
    )
    parser.add_argument("--limit", type=int, default=0, help="at most this many shapes")
    parser.add_argument("--refs", type=Path, default=None, help="cache folder of reference planes")
    parser.add_argument("--json", type=Path, default=None, help="write the rows here")
    parser.add_argument("--figure", type=Path, default=None, help="draw the figure here")
    parser.add_argument("--seeds", default="1,2", help="other seeds that must give the same planes")
    parser.add_argument("--only", default="", help="comma-separated shape names")
    parser.add_argument("--rst", type=Path, default=None, help="write the summary table here")
    parser.add_argument("--label", default="", help="the column title of --rst")
    args = parser.parse_args()
    print(machine())
    print("load average (1, 5, 15 min): " + ", ".join(f"{x:.2f}" for x in os.getloadavg()))
    shapes = load_folder(args.folder) if args.folder else cad_shapes()
    index = {name: i for i, name in enumerate(shapes)}  # the similarity of a shape: its index
    if args.only:
        keep = set(args.only.split(","))
        shapes = {k: v for k, v in shapes.items() if k in keep}
    if args.limit:
        shapes = dict(list(shapes.items())[: args.limit])
    refs_dir = args.refs or (args.folder / ".references" if args.folder else None)
    seeds = [int(s) for s in args.seeds.split(",") if s]
    find_mirror_planes(trimesh.creation.box(), rng=0)  # warm-up (imports, caches)
    rows = []
    for name, mesh in shapes.items():
        ref = cached_references(name, mesh, refs_dir)
        row = evaluate(index[name], name, mesh, ref, seeds)
        rows.append(row)
        print(" | ".join(_cells(row)), flush=True)
    print_table(rows)
    print()
    for key, value in summary(rows).items():
        print(f"- {key}: {value}")
    print("load average (1, 5, 15 min): " + ", ".join(f"{x:.2f}" for x in os.getloadavg()))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    if args.figure:
        figure(rows, args.figure)
    if args.rst:
        label = args.label or (args.folder.name if args.folder else "generated shapes")
        write_rst([(label, rows)], args.rst, "")


if __name__ == "__main__":
    main()
