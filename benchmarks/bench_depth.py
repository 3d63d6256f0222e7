"""Dense depth for annotation: accuracy, coverage and time of the stereo, and what it buys.

Run: ``python benchmarks/bench_depth.py [--data ../shared/data] [--threads 2] [--size 1024]``.

For the Berlin photos (structure from motion at 1024 px) and a generated facade (12 views
rendered at 768 x 1024, exact depth; its "SfM points" are corners of each view, lifted with the
exact depth and tracked into every view that sees them), the script

1. holds out half of the SfM points (seeded), computes the depth maps from the other half with
   :func:`symplane.annotate.stereo_depth`, and prints per image the **coverage** (fraction of
   the full pixel grid with a depth), the **median relative error** ``|z - z_sfm| / z_sfm`` at
   the held-out points (and, for the generated scene, over every pixel against the exact
   depth) and the **time** per image (OpenCV on ``--threads`` threads), wall-clock and CPU
   (the CPU time is what a loaded machine does not inflate);
2. measures the baseline the issue names, OpenCV's ``stereoRectify`` + semi-global matching
   (SGBM, fused over the same neighbours with the same agreement test), where rectification is
   possible: a pair whose epipole lies inside the image (forward motion) cannot be rectified;
3. annotates the scene twice, with all the SfM points alone (``depth="sparse"``) and with the
   dense maps of step 1 (so the dense run has only half the points for its depth ranges), and
   prints the **lifted 3D pairs per image pair** of both and their ratio, and
   the planes found (for Berlin: the angle between the two runs' normals and each normal's
   angle to the vertical and to the facade, as ``tests/test_annotate.py`` checks them).

The goals of issue 21: median relative error <= 1 %, median coverage >= 50 %, <= 10 s per image
at 1024 px on 2 cores. Timings depend on the load: the 1-minute load average is printed with
them.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from _timing import load_average, machine
from scipy.spatial import cKDTree

from symplane import fit_plane, reflect
from symplane.annotate import (
    DepthMaps,
    DepthSettings,
    SceneAnnotation,
    SceneImages,
    SiftMatcher,
    SparseGeometry,
    annotate_scene,
    stereo_depth,
)
from symplane.annotate.depth import working_size
from symplane.camera import invert_pose, scale_intrinsics

GOALS = {"error": 0.01, "coverage": 0.50, "seconds": 10.0}


# --------------------------------------------------------------------------- the protocol
def hold_out(scene: SceneImages, seed: int = 0) -> tuple[SceneImages, np.ndarray]:
    """The scene with half of its SfM points removed, and the ids of the removed half."""
    ids = np.unique(np.concatenate([f.sparse.point_ids for f in scene.frames if f.sparse]))
    rng = np.random.default_rng(seed)
    held = np.sort(rng.choice(ids, len(ids) // 2, replace=False))
    frames = []
    for f in scene.frames:
        assert f.sparse is not None
        keep = ~np.isin(f.sparse.point_ids, held)
        g = SparseGeometry(f.sparse.uv[keep], f.sparse.xyz[keep], f.sparse.point_ids[keep])
        frames.append(replace(f, sparse=g, depth=None, valid=None))
    kept = np.isin(np.arange(len(scene.points)), held, invert=True)
    return replace(scene, frames=frames, points=scene.points[kept]), held


def held_out_errors(scene: SceneImages, maps: list[np.ndarray], held: np.ndarray) -> list[Any]:
    """Per frame: the relative depth errors at the held-out points its map covers, and how many."""
    out = []
    for f, m in zip(scene.frames, maps, strict=True):
        assert f.sparse is not None
        h, w = m.shape
        sel = np.isin(f.sparse.point_ids, held)
        uv = (f.sparse.uv[sel] + 0.5) * np.array([w / f.width, h / f.height]) - 0.5
        z = f.sparse.xyz[sel] @ f.cam_from_world[2, :3] + f.cam_from_world[2, 3]
        r = np.rint(uv).astype(int)
        ok = (r[:, 0] >= 0) & (r[:, 0] < w) & (r[:, 1] >= 0) & (r[:, 1] < h)
        zm = m[r[ok, 1], r[ok, 0]]
        good = zm > 0
        out.append((np.abs(zm[good] - z[ok][good]) / z[ok][good], int(ok.sum())))
    return out


def stereo(scene: SceneImages, settings: DepthSettings) -> tuple[DepthMaps, float, float]:
    """The maps, and the wall-clock and CPU seconds per image."""
    t0, c0 = time.perf_counter(), time.process_time()
    d = stereo_depth(scene, settings=settings)
    m = len(scene.frames)
    return d, (time.perf_counter() - t0) / m, (time.process_time() - c0) / m


# --------------------------------------------------------------------------- SGBM baseline
def _rectified_pair(fi: Any, fj: Any, size: tuple[int, int]) -> dict[str, Any] | None:
    """OpenCV rectification of frame ``fi`` against ``fj`` at the working size, or None."""
    h, w = size
    ki = scale_intrinsics(fi.K, (w / fi.width, h / fi.height))
    kj = scale_intrinsics(fj.K, (w / fj.width, h / fj.height))
    di = np.zeros(5) if fi.distortion is None else fi.distortion
    dj = np.zeros(5) if fj.distortion is None else fj.distortion
    r = fj.cam_from_world[:3, :3] @ fi.cam_from_world[:3, :3].T
    t = fj.cam_from_world[:3, 3] - r @ fi.cam_from_world[:3, 3]
    # The epipole (camera j's centre seen from i): inside the image, nothing can rectify.
    e = ki @ (fi.cam_from_world[:3, :3] @ fj.center + fi.cam_from_world[:3, 3])
    epi = e[:2] / e[2] if abs(e[2]) > 1e-12 else np.array([np.inf, np.inf])
    inside = bool(0 <= epi[0] < w and 0 <= epi[1] < h)
    if inside:
        return {"epipole": epi, "inside": True}
    r1, r2, p1, p2, *_ = cv2.stereoRectify(ki, di, kj, dj, (w, h), r, t.reshape(3, 1), alpha=1)
    return {
        "epipole": epi,
        "inside": False,
        "K": ki,
        "D": di,
        "Kj": kj,
        "Dj": dj,
        "R1": r1,
        "R2": r2,
        "P1": p1,
        "P2": p2,
    }


def sgbm_pair(fi: Any, fj: Any, size: tuple[int, int], block: int = 5) -> tuple[Any, str]:
    """Depth of ``fi`` on its working grid from SGBM against ``fj`` (NaN: none), and a note."""
    h, w = size
    rect = _rectified_pair(fi, fj, size)
    assert rect is not None
    if rect["inside"]:
        return (
            None,
            f"epipole inside the image at ({rect['epipole'][0]:.0f}, {rect['epipole'][1]:.0f})",
        )
    p1, p2 = rect["P1"], rect["P2"]
    vertical = abs(p2[1, 3]) > abs(p2[0, 3])
    ax = 1 if vertical else 0
    # Disparities of the frame's SfM points bound the search.
    xc = fi.sparse.xyz @ fi.cam_from_world[:3, :3].T + fi.cam_from_world[:3, 3]
    xr = xc @ rect["R1"].T
    u1 = (xr @ p1[:, :3].T)[:, ax] / xr[:, 2]
    h2 = np.c_[xr, np.ones(len(xr))] @ p2.T
    disp = u1 - h2[:, ax] / h2[:, 2]
    flip = np.median(disp) < 0
    disp = -disp if flip else disp
    lo, hi = np.percentile(disp, [1, 99])
    span = hi - lo
    mind = math.floor(lo - 0.15 * span - 4)
    num = math.ceil((1.3 * span + 8) / 16) * 16
    across = h if vertical else w  # the image width SGBM searches along
    if num > across // 2 or abs(mind) > across:
        return None, f"disparity range {lo:.0f}..{hi:.0f} px at {across} px: not searchable"
    imgs = []
    for f, k, d, rr, pp in (
        (fi, rect["K"], rect["D"], rect["R1"], p1),
        (fj, rect["Kj"], rect["Dj"], rect["R2"], p2),
    ):
        img = cv2.resize(f.load_image(), (w, h), interpolation=cv2.INTER_AREA)
        mx, my = cv2.initUndistortRectifyMap(k, d, rr, pp, (w, h), cv2.CV_32FC1)
        g = cv2.cvtColor(cv2.remap(img, mx, my, cv2.INTER_LINEAR), cv2.COLOR_RGB2GRAY)
        g = g.T.copy() if vertical else g
        imgs.append(g[:, ::-1].copy() if flip else g)
    sgbm = cv2.StereoSGBM_create(
        minDisparity=mind,
        numDisparities=num,
        blockSize=block,
        P1=8 * 3 * block**2,
        P2=32 * 3 * block**2,
        disp12MaxDiff=1,
        uniquenessRatio=10,
        speckleWindowSize=100,
        speckleRange=2,
        mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    )
    dmap = sgbm.compute(imgs[0], imgs[1]).astype(np.float32) / 16.0
    valid = dmap > mind - 0.5
    if flip:
        dmap, valid = -dmap[:, ::-1], valid[:, ::-1]
    if vertical:
        dmap, valid = dmap.T, valid.T
    dmap = np.where(valid, dmap, np.nan).astype(np.float32)
    # Each pixel of the (distorted) working image: its rectified position, its disparity.
    uu, vv = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    pts = np.stack([uu, vv], -1).reshape(-1, 1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-6)
    rp = cv2.undistortPoints(pts, rect["K"], rect["D"], None, rect["R1"], p1, crit)
    rp = rp.reshape(h, w, 2)
    dd = cv2.remap(dmap, rp[..., 0], rp[..., 1], cv2.INTER_NEAREST, borderValue=np.nan)
    c1, c2 = (p1[1, 2], p2[1, 2]) if vertical else (p1[0, 2], p2[0, 2])
    tx = p2[1, 3] if vertical else p2[0, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        zr = -tx / (dd - (c1 - c2))
        xr3 = np.stack(
            [(rp[..., 0] - p1[0, 2]) / p1[0, 0] * zr, (rp[..., 1] - p1[1, 2]) / p1[1, 1] * zr, zr],
            -1,
        )
    z = (xr3 @ rect["R1"])[..., 2]  # R1^T X, its z
    z[~(zr > 0)] = np.nan
    return z.astype(np.float32), f"{num} disparities"


def sgbm_maps(
    scene: SceneImages, depth: DepthMaps, tol: float
) -> tuple[list[Any], list[str], float]:
    """SGBM maps fused over the stereo's own neighbours (majority agreement), and notes."""
    maps, notes = [], []
    t0 = time.perf_counter()
    names = scene.names
    for f, rec in zip(scene.frames, depth.records, strict=True):
        size = working_size(f.width, f.height, DepthSettings().max_size)
        est, why = [], []
        for nb in rec.neighbors:
            z, note = sgbm_pair(f, scene.frames[names.index(nb)], size)
            why.append(f"{nb}: {note}")
            if z is not None:
                est.append(z)
        if not est:
            maps.append(np.zeros(size, np.float32))
        elif len(est) == 1:
            maps.append(np.nan_to_num(est[0]))
        else:
            zs = np.stack(est)
            med = np.nanmedian(zs, 0)
            agree = np.abs(zs - med) <= tol * med
            n = agree.sum(0)
            maps.append(
                np.where(
                    2 * n > np.isfinite(zs).sum(0), np.nanmean(np.where(agree, zs, np.nan), 0), 0.0
                ).astype(np.float32)
            )
        notes.append("; ".join(why))
    return maps, notes, (time.perf_counter() - t0) / len(scene.frames)


# --------------------------------------------------------------------------- lifted pairs
def lifted(scene_sparse: SceneImages, depth: DepthMaps, matcher: Any) -> dict[str, Any]:
    a_sparse = annotate_scene(scene_sparse, matcher=matcher, executor="serial", depth="sparse")
    a_dense = annotate_scene(depth.apply(scene_sparse), matcher=matcher, executor="serial")
    ns = np.array([c.n_lifted for c in a_sparse.candidates], dtype=np.float64)
    nd = np.array([c.n_lifted for c in a_dense.candidates], dtype=np.float64)
    return {"sparse": a_sparse, "dense": a_dense, "n_sparse": ns, "n_dense": nd}


def angle(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.acos(min(1.0, abs(float(a @ b)))))


def describe(ann: SceneAnnotation) -> str:
    if not ann.annotations:
        why = ann.diagnosis.message if ann.diagnosis is not None else "?"
        return f"no plane ({why})"
    top = ann.annotations[0]
    return (
        f"{len(ann.annotations)} plane(s); top: {top.n_pairs} pairs, support "
        f"{top.support:.0f}, spread {top.angle_spread_deg:.2f}°"
    )


def print_table(
    name: str,
    scene: SceneImages,
    depth: DepthMaps,
    errs: list[Any],
    seconds: tuple[float, float],
    exact: list[Any] | None = None,
) -> dict[str, float]:
    wall, cpu = seconds
    print(
        f"\n{name}: plane sweep, {len(scene.frames)} images at "
        f"{depth.maps[0].shape[1]}x{depth.maps[0].shape[0]}, {wall:.1f} s per image, {cpu:.1f} "
        f"s of CPU per image (load {load_average()})"
    )
    print(
        "| image | neighbours | coverage | held-out points | median rel. error | p90 |"
        + (" exact-depth median |" if exact else "")
    )
    meds = []
    for k, (rec, (e, n)) in enumerate(zip(depth.records, errs, strict=True)):
        med = float(np.median(e)) if len(e) else float("nan")
        meds.append(med)
        extra = f" {np.median(exact[k]):.4f} |" if exact else ""
        print(
            f"| {rec.name} | {', '.join(rec.neighbors)} | {rec.coverage:.3f} | {len(e)}/{n} | "
            f"{med:.4f} | {np.percentile(e, 90) if len(e) else float('nan'):.4f} |{extra}"
        )
    allerr = np.concatenate([e for e, _ in errs])
    summary = {
        "error": float(np.median(allerr)),
        "coverage": depth.median_coverage,
        "seconds": wall,
        "cpu": cpu,
    }
    print(
        f"median relative error {summary['error']:.4f} (goal <= {GOALS['error']}), median "
        f"coverage {summary['coverage']:.3f} (goal >= {GOALS['coverage']}), {wall:.1f} s "
        f"per image (goal <= {GOALS['seconds']}; {cpu:.1f} s of CPU)"
    )
    return summary


def print_sgbm(
    scene: SceneImages,
    maps: list[Any],
    notes: list[str],
    seconds: float,
    held: np.ndarray,
    exact: list[np.ndarray] | None = None,
) -> None:
    errs = held_out_errors(scene, maps, held)
    cov = [float((m > 0).mean()) for m in maps]
    all_e = np.concatenate([e for e, _ in errs]) if errs else np.zeros(0)
    line = (
        f"baseline stereoRectify + SGBM: median coverage {np.median(cov):.3f}, median "
        f"relative error {np.median(all_e) if len(all_e) else float('nan'):.4f}, "
        f"{seconds:.1f} s per image"
    )
    if exact is not None:
        ex = []
        for m, z in zip(maps, exact, strict=True):
            ok = (m > 0) & (z > 0)
            ex.append(np.abs(m[ok] - z[ok]) / z[ok])
        e = np.concatenate(ex)
        line += (
            f"; against the exact depth: median {np.median(e):.4f}, within 1 %: "
            f"{np.mean(e <= 0.01):.3f}, beyond 5 %: {np.mean(e > 0.05):.3f}"
        )
    print(line)
    for f, n in zip(scene.frames, notes, strict=True):
        print(f"  {f.name}: {n}")


def print_lifted(r: dict[str, Any]) -> None:
    ns, nd = r["n_sparse"], r["n_dense"]
    ratio = nd / np.maximum(ns, 1)
    print(
        f"lifted 3D pairs per image pair: sparse median {np.median(ns):.0f}, dense median "
        f"{np.median(nd):.0f}; dense/sparse per pair: median {np.median(ratio):.2f} "
        f"(min {ratio.min():.2f}, max {ratio.max():.2f}) over {len(ns)} pairs"
    )
    print(f"  sparse: {describe(r['sparse'])}")
    print(f"  dense:  {describe(r['dense'])}")


# --------------------------------------------------------------------------- Berlin
def berlin(data: Path, settings: DepthSettings) -> dict[str, float]:
    from symplane.annotate.colmap import run_sfm

    scene = run_sfm(data / "berlin", max_image_size=1024)
    part, held = hold_out(scene)
    depth, wall, cpu = stereo(part, settings)
    errs = held_out_errors(scene, depth.maps, held)
    summary = print_table("Berlin", scene, depth, errs, (wall, cpu))
    maps, notes, sgbm_sec = sgbm_maps(part, depth, settings.tolerance)
    print_sgbm(scene, maps, notes, sgbm_sec, held)
    # The same maps lift the matches (made from half the SfM points; the sparse run has all).
    r = lifted(scene, depth, SiftMatcher(max_size=1024, n_features=8000))
    print_lifted(r)
    up = np.mean([-invert_pose(f.cam_from_world)[:3, 1] for f in scene.frames], axis=0)
    up /= np.linalg.norm(up)
    facade = np.asarray(fit_plane(scene.points).normal)
    tops = {k: r[k].annotations[0].plane for k in ("sparse", "dense") if r[k].annotations}
    for k, p in tops.items():
        n = np.asarray(p.normal)
        print(
            f"  {k} normal {np.round(n, 4).tolist()}: {90 - angle(n, up):.2f}° from vertical, "
            f"{90 - angle(n, facade):.2f}° from perpendicular to the facade"
        )
    if len(tops) == 2:
        print(
            f"  angle between the sparse and dense normals: "
            f"{angle(np.asarray(tops['sparse'].normal), np.asarray(tops['dense'].normal)):.3f}°"
        )
    tree = cKDTree(scene.points)
    spacing = float(np.median(tree.query(scene.points, k=2)[0][:, 1]))
    for k, p in tops.items():
        err = float(np.median(tree.query(np.asarray(reflect(scene.points, p)))[0])) / spacing
        print(
            f"  {k}: reflected SfM points land {err:.3f} point spacings from the nearest "
            "point (median; lower is a better mirror)"
        )
    return summary


# --------------------------------------------------------------------------- generated scene
def tracked_points(views: list[Any], per_view: int = 1500) -> list[SparseGeometry]:
    """Structure-from-motion-like points: corners of each view, seen wherever they are visible."""
    obs: list[list[tuple[np.ndarray, np.ndarray, int]]] = [[] for _ in views]
    pid = 0
    for v in views:
        gray = cv2.cvtColor(v.rgb, cv2.COLOR_RGB2GRAY)
        corners = cv2.goodFeaturesToTrack(gray, per_view, 0.01, 5, mask=v.valid.astype(np.uint8))
        if corners is None:
            continue
        uv = corners.reshape(-1, 2).astype(np.float64)
        r = np.rint(uv).astype(int)
        z = v.depth[r[:, 1], r[:, 0]]
        ok = z > 0
        wfc = v.world_from_cam
        kinv = np.linalg.inv(v.K)
        rays = np.c_[uv, np.ones(len(uv))] @ kinv.T
        xyz = (rays * z[:, None]) @ wfc[:3, :3].T + wfc[:3, 3]
        for x in xyz[ok]:
            for k, u in enumerate(views):
                xc = u.cam_from_world[:3, :3] @ x + u.cam_from_world[:3, 3]
                if xc[2] <= 0:
                    continue
                q = (u.K @ xc)[:2] / xc[2]
                qi = np.rint(q).astype(int)
                if not (0 <= qi[0] < u.width and 0 <= qi[1] < u.height):
                    continue
                if abs(u.depth[qi[1], qi[0]] - xc[2]) <= 0.005 * xc[2]:
                    obs[k].append((q, x, pid))
            pid += 1
    out = []
    for o in obs:
        out.append(
            SparseGeometry(
                np.array([a for a, _, _ in o]).reshape(-1, 2),
                np.array([b for _, b, _ in o]).reshape(-1, 3),
                np.array([c for _, _, c in o], dtype=np.int64),
            )
        )
    return out


def generated(settings: DepthSettings, size: tuple[int, int], n_views: int) -> dict[str, float]:
    from symplane.annotate import scene_from_views
    from symplane.synthetic import make_scene, render_views

    sc = make_scene("facade", seed=0)
    views = render_views(sc, n_views, size=size, seed=0)
    base = scene_from_views(views)
    sparse = tracked_points(views)
    frames = [
        replace(f, depth=None, valid=None, sparse=g)
        for f, g in zip(base.frames, sparse, strict=True)
    ]
    pts = np.concatenate([g.xyz for g in sparse])
    scene = replace(base, frames=frames, points=pts, source="arrays")
    part, held = hold_out(scene)
    depth, wall, cpu = stereo(part, settings)
    exact = []
    for v, m in zip(views, depth.maps, strict=True):
        g = cv2.resize(v.depth, (m.shape[1], m.shape[0]), interpolation=cv2.INTER_NEAREST)
        ok = (m > 0) & (g > 0)
        exact.append(np.abs(m[ok] - g[ok]) / g[ok])
    summary = print_table(
        f"generated facade ({n_views} views)",
        scene,
        depth,
        held_out_errors(scene, depth.maps, held),
        (wall, cpu),
        exact,
    )
    valid_cov = np.median(
        [
            float((m > 0).sum() / max(1, v.valid.sum()))
            for v, m in zip(views, depth.maps, strict=True)
        ]
    )
    allex = np.concatenate(exact)
    print(
        f"coverage of the pixels that see the scene (no sky): median {valid_cov:.3f}; "
        f"depths within 1 % of the exact depth: {np.mean(allex <= 0.01):.3f}, beyond 5 %: "
        f"{np.mean(allex > 0.05):.3f}"
    )
    maps, notes, sgbm_sec = sgbm_maps(part, depth, settings.tolerance)
    truth = [
        cv2.resize(v.depth, (m.shape[1], m.shape[0]), interpolation=cv2.INTER_NEAREST)
        for v, m in zip(views, maps, strict=True)
    ]
    print_sgbm(scene, maps, notes, sgbm_sec, held, truth)
    r = lifted(scene, depth, SiftMatcher())
    print_lifted(r)
    for k in ("sparse", "dense"):
        ann = r[k]
        if ann.annotations:
            n = np.asarray(ann.annotations[0].plane.normal)
            print(
                f"  {k}: top plane {angle(n, np.asarray(sc.planes[0].normal)):.3f}° from the "
                "true plane"
            )
    return summary


def main(argv: Any = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--data", default=str(Path(__file__).resolve().parents[1].parent / "shared" / "data")
    )
    ap.add_argument("--threads", type=int, default=2, help="OpenCV threads (default 2)")
    ap.add_argument("--size", type=int, default=1024, help="working size (longest side)")
    ap.add_argument("--views", type=int, default=12, help="views of the generated scene")
    ap.add_argument("--sets", default="berlin,generated", help="which sets to measure")
    args = ap.parse_args(argv)
    cv2.setNumThreads(args.threads)
    print(machine(), f"| OpenCV {cv2.__version__} on {args.threads} threads")
    settings = DepthSettings(max_size=args.size)
    data = Path(args.data)
    results = {}
    sets = args.sets.split(",")
    if "berlin" in sets and (data / "berlin").is_dir():
        results["Berlin"] = berlin(data, settings)
    elif "berlin" in sets:
        print(f"berlin: {data / 'berlin'} is absent, skipped")
    if "generated" in sets:
        h = round(args.size * 3 / 4)
        results["generated"] = generated(settings, (h, args.size), args.views)
    print("\n| set | median rel. error | median coverage | s per image | CPU s per image |")
    print("|---|---:|---:|---:|---:|")
    for k, v in results.items():
        print(
            f"| {k} | {v['error']:.4f} | {v['coverage']:.3f} | {v['seconds']:.1f} | "
            f"{v['cpu']:.1f} |"
        )
    print(f"load average {load_average()}")


if __name__ == "__main__":
    main()
