"""Tests of symplane.augment: every transform keeps image, geometry, planes and K consistent."""

from __future__ import annotations

import re
from typing import Any

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from support.strategies import planes, seeds, similarities

from symplane import Plane, sdf_map, sdf_targets, visible_planes
from symplane.augment import (
    DetectionSample,
    augment,
    center_crop,
    color_jitter,
    hflip,
    normalize_scale,
    random_center_crop,
    resize,
)
from symplane.camera import (
    flip_intrinsics,
    intrinsics_matrix,
    project_points,
    scale_intrinsics,
    unproject_depth,
)
from symplane.errors import DegenerateInputError, InvalidArgumentError, ShapeError, SymplaneError

EYE = np.eye(4)


def plane_batch(draw: st.DrawFn, n_max: int = 3) -> Plane:
    return Plane.stack(draw(st.lists(planes(), min_size=1, max_size=n_max)))


def depth_sample(
    h: int = 12,
    w: int = 15,
    *,
    seed: int = 0,
    pl: Plane | None = None,
    visible: bool = False,
    dtype: Any = np.uint8,
) -> DetectionSample:
    """A sample whose points are unprojected from a smooth random depth map with K."""
    rng = np.random.default_rng(seed)
    k = intrinsics_matrix(1.1 * w, 1.1 * w, (w - 1) / 2, (h - 1) / 2)
    uu, vv = np.meshgrid(np.arange(w), np.arange(h))
    depth = 3.0 + 0.05 * uu + 0.03 * vv + 0.1 * rng.random((h, w))
    depth[rng.random((h, w)) < 0.1] = 0.0  # some invalid pixels
    pm = unproject_depth(depth, k, EYE)
    if pl is None:
        pl = Plane([[1.0, 0.1, 0.0], [0.0, 1.0, 0.2]], [0.02, -0.01])
    img = rng.random((h, w, 3))
    image = (img * 255).astype(np.uint8) if dtype == np.uint8 else img.astype(dtype)
    vis = visible_planes(pl, point_map=pm.points, valid=pm.valid) if visible else None
    return DetectionSample(image, pm.points, pm.valid, pl, vis, k)


def random_sample(seed: int, pl: Plane, h: int = 5, w: int = 7) -> DetectionSample:
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(h, w, 3)) + np.array([0.0, 0.0, 4.0])
    cx = (w - 1) / 2 + rng.integers(-4, 5) / 8
    k = intrinsics_matrix(10.0, 11.0, cx, (h - 1) / 2, skew=0.25)
    return DetectionSample(
        rng.random((h, w, 3)), pts, rng.random((h, w)) > 0.2, pl, rng.random(len(pl)) > 0.5, k
    )


def assert_same(a: DetectionSample, b: DetectionSample) -> None:
    for name in ("image", "points", "valid", "visible", "K"):
        x, y = getattr(a, name), getattr(b, name)
        if x is None or y is None:
            assert x is None, name
            assert y is None, name
        else:
            assert np.asarray(x).dtype == np.asarray(y).dtype, name
            np.testing.assert_array_equal(np.asarray(x), np.asarray(y), err_msg=name)
    np.testing.assert_array_equal(a.planes.normal, b.planes.normal)
    np.testing.assert_array_equal(a.planes.offset, b.planes.offset)


def grid(h: int, w: int) -> np.ndarray:
    uu, vv = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    return np.stack([uu, vv], axis=-1)


# --------------------------------------------------------------------------- DetectionSample
def test_sample_validation_names_the_field() -> None:
    img, pts, val = np.zeros((4, 5, 3)), np.zeros((4, 5, 3)), np.ones((4, 5), bool)
    pl = Plane([[1.0, 0, 0]], [0.0])
    with pytest.raises(ShapeError, match="`image`"):
        DetectionSample(np.zeros((4, 5)), pts, val, pl)
    with pytest.raises(ShapeError, match="`points`"):
        DetectionSample(img, np.zeros((4, 6, 3)), val, pl)
    with pytest.raises(ShapeError, match="`valid`"):
        DetectionSample(img, pts, np.ones((5, 4), bool), pl)
    with pytest.raises(ShapeError, match="`planes`"):
        DetectionSample(img, pts, val, Plane([1.0, 0, 0], 0.0))
    with pytest.raises(ShapeError, match="`visible`"):
        DetectionSample(img, pts, val, pl, np.ones(2, bool))
    with pytest.raises(ShapeError, match="`K`"):
        DetectionSample(img, pts, val, pl, K=np.eye(4))
    with pytest.raises(TypeError, match="`valid`"):
        DetectionSample(img, pts, val.astype(int), pl)
    with pytest.raises(TypeError, match="`image`"):
        DetectionSample(img.astype(np.int16), pts, val, pl)
    with pytest.raises(ShapeError, match=r"^DetectionSample: `points` must have shape"):
        DetectionSample(img, pts[..., :2], val, pl)


# --------------------------------------------------------------------------- hflip
@st.composite
def sample_and_planes(draw: st.DrawFn) -> DetectionSample:
    return random_sample(draw(seeds()), plane_batch(draw))


@given(sample_and_planes())
def test_hflip_is_an_involution(s: DetectionSample) -> None:
    assert_same(hflip(hflip(s)), s)


@given(sample_and_planes())
def test_hflip_sdf_is_flipped_sdf(s: DetectionSample) -> None:
    f = hflip(s)
    np.testing.assert_allclose(
        sdf_map(f.points, f.planes), sdf_map(s.points, s.planes)[:, :, ::-1], rtol=1e-12, atol=1e-12
    )
    np.testing.assert_array_equal(f.visible, s.visible)
    np.testing.assert_array_equal(f.K, flip_intrinsics(s.K, 7))
    np.testing.assert_array_equal(f.planes.normal[:, 1:], s.planes.normal[:, 1:])
    np.testing.assert_array_equal(f.planes.normal[:, 0], -s.planes.normal[:, 0])
    np.testing.assert_array_equal(f.planes.offset, s.planes.offset)


@settings(max_examples=20)
@given(seeds(), similarities(), st.data())
def test_hflip_sdf_targets_commute(seed: int, sim: Any, data: st.DataObject) -> None:
    gt = random_sample(seed, plane_batch(data.draw), h=6, w=8)
    rot, t, scale = sim
    pred_pts = scale * gt.points @ rot.T + t
    pred = DetectionSample(gt.image, pred_pts, gt.valid, gt.planes)
    before = sdf_targets(pred.points, gt.points, gt.planes, valid=gt.valid)
    # A plane through the camera centre has no viewer side: a sign rule for it that looks at the
    # image (e.g. "normal towards the image's right") gives the flipped target up to sign only.
    assume(np.abs(before.planes.offset).min() > 1e-6)
    fg, fp = hflip(gt), hflip(pred)
    after = sdf_targets(fp.points, fg.points, fg.planes, valid=fg.valid)
    ref = before.sdf[..., ::-1]
    np.testing.assert_allclose(after.sdf, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


def test_hflip_projects_to_the_flipped_grid() -> None:
    s = depth_sample()
    f = hflip(s)
    h, w = 12, 15
    uv = project_points(f.points, f.K, EYE).uv
    np.testing.assert_allclose(uv[f.valid], grid(h, w)[f.valid], atol=1e-9)
    # the flipped photo's pixel u is the original pixel W - 1 - u
    np.testing.assert_array_equal(f.image, s.image[:, ::-1])
    np.testing.assert_array_equal(f.valid, s.valid[:, ::-1])


def test_hflip_keeps_alg1_visibility() -> None:
    pl = Plane([[1.0, 0.0, 0.0], [1.0, 0.0, 0.3], [0.0, 1.0, 0.0]], [0.05, -0.4, 0.3])
    s = depth_sample(60, 60, pl=pl, visible=True)
    f = hflip(s)
    again = visible_planes(f.planes, point_map=f.points, valid=f.valid)
    np.testing.assert_array_equal(again, s.visible)
    assert s.visible.any()


# --------------------------------------------------------------------------- crop
def test_center_crop_fraction_one_is_identity() -> None:
    s = depth_sample(visible=True)
    assert_same(center_crop(s, 1.0), s)
    assert_same(center_crop(s, (1.0, 1.0)), s)


@pytest.mark.parametrize("fraction", [0.8, (0.5, 0.9), 0.34])
def test_center_crop_shifts_k_and_keeps_geometry(fraction: Any) -> None:
    s = depth_sample()
    c = center_crop(s, fraction)
    fh, fw = fraction if isinstance(fraction, tuple) else (fraction, fraction)
    h, w = round(fh * 12 + 1e-9), round(fw * 15 + 1e-9)
    r0, c0 = (12 - h) // 2, (15 - w) // 2
    assert c.image.shape == (h, w, 3)
    want = s.K.copy()
    want[0, 2] -= c0
    want[1, 2] -= r0
    np.testing.assert_array_equal(c.K, want)
    np.testing.assert_array_equal(c.points, s.points[r0 : r0 + h, c0 : c0 + w])
    np.testing.assert_array_equal(c.image, s.image[r0 : r0 + h, c0 : c0 + w])
    # planes and points consistent: sdf of the crop = crop of the sdf
    np.testing.assert_array_equal(
        sdf_map(c.points, c.planes), sdf_map(s.points, s.planes)[:, r0 : r0 + h, c0 : c0 + w]
    )
    uv = project_points(c.points, c.K, EYE).uv
    np.testing.assert_allclose(uv[c.valid], grid(h, w)[c.valid], atol=1e-9)


def test_center_crop_recomputes_visibility_on_the_crop() -> None:
    # x = 2.1 cuts off > 5 % of the full image's 80 % crop region (its columns 50-53), but no
    # pixel of the cropped image's own 80 % crop (original columns 10-49)
    pl = Plane([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]], [0.0, -2.1])
    s = depth_sample(60, 60, pl=pl, visible=True)
    np.testing.assert_array_equal(s.visible, [True, True])
    c = center_crop(s, 0.8)
    np.testing.assert_array_equal(c.visible, [True, False])
    # the same as Alg. 1 on the cropped depth map with the cropped K
    z = np.where(c.valid, c.points[..., 2], 0.0)
    ref = visible_planes(c.planes, depth=z, intrinsics=c.K, cam_from_world=EYE)
    np.testing.assert_array_equal(c.visible, ref)
    assert center_crop(depth_sample(60, 60, pl=pl), 0.8).visible is None


def test_random_center_crop_range_and_determinism() -> None:
    s = depth_sample(40, 50)
    for seed in range(10):
        c = random_center_crop(s, seed, min_fraction=0.8)
        assert 32 <= c.image.shape[0] <= 40
        assert 40 <= c.image.shape[1] <= 50
        assert_same(c, random_center_crop(s, np.random.default_rng(seed)))


# --------------------------------------------------------------------------- resize
def test_resize_odd_downsampling_projects_exactly() -> None:
    s = depth_sample(12, 15)
    r = resize(s, (4, 5))
    np.testing.assert_array_equal(r.K, scale_intrinsics(s.K, 1 / 3))
    np.testing.assert_array_equal(r.points, s.points[1::3, 1::3])
    np.testing.assert_array_equal(r.valid, s.valid[1::3, 1::3])
    uv = project_points(r.points, r.K, EYE).uv
    np.testing.assert_allclose(uv[r.valid], grid(4, 5)[r.valid], atol=1e-9)
    np.testing.assert_array_equal(
        sdf_map(r.points, r.planes), sdf_map(s.points, s.planes)[:, 1::3, 1::3]
    )


@pytest.mark.parametrize("size", [(24, 30), (17, 11), 9])
def test_resize_nearest_geometry_within_half_a_source_pixel(size: Any) -> None:
    s = depth_sample(12, 15)
    r = resize(s, size)
    ho, wo = (size, size) if isinstance(size, int) else size
    assert r.image.shape == (ho, wo, 3)
    assert r.image.dtype == np.uint8
    uv = project_points(r.points, r.K, EYE).uv
    err = np.abs(uv - grid(ho, wo))[r.valid]
    assert (err[:, 0] <= 0.5 * wo / 15 + 1e-9).all()
    assert (err[:, 1] <= 0.5 * ho / 12 + 1e-9).all()
    # every resized point is an input point (never a blend)
    flat = s.points.reshape(-1, 3)
    assert all((flat == p).all(axis=1).any() for p in r.points.reshape(-1, 3))


def test_resize_image_bilinear() -> None:
    s = depth_sample(12, 15, dtype=np.float64)
    ramp = np.broadcast_to(np.arange(15.0)[None, :, None] / 14, (12, 15, 3))
    s = DetectionSample(np.array(ramp), s.points, s.valid, s.planes, K=s.K)
    r = resize(s, (6, 29))
    # output centre u' samples the input at (u' + 0.5) 15 / 29 - 0.5 (clamped at the edges)
    src = np.clip((np.arange(29) + 0.5) * 15 / 29 - 0.5, 0, 14)
    np.testing.assert_allclose(r.image[3, :, 0], src / 14, atol=1e-12)
    const = DetectionSample(np.full((12, 15, 3), 77, np.uint8), s.points, s.valid, s.planes)
    assert (resize(const, (5, 8)).image == 77).all()
    assert_same(resize(s, (12, 15)), s)


# --------------------------------------------------------------------------- colour jitter
@pytest.mark.parametrize("dtype", [np.uint8, np.float32, np.float64])
def test_color_jitter_dtype_range_geometry(dtype: Any) -> None:
    s = depth_sample(dtype=dtype, visible=True)
    top = 255 if dtype == np.uint8 else 1.0
    for seed in range(5):
        j = color_jitter(s, seed, brightness=0.8, contrast=0.8, saturation=0.8)
        assert j.image.dtype == dtype
        assert j.image.shape == s.image.shape
        assert j.image.min() >= 0
        assert j.image.max() <= top
        assert not np.array_equal(j.image, s.image)
        assert j.points is s.points
        assert j.valid is s.valid
        assert j.planes is s.planes
        assert j.K is s.K
        assert j.visible is s.visible
    assert_same(color_jitter(s, 0, brightness=0, contrast=0, saturation=0), s)


def test_color_jitter_factors() -> None:
    img = np.full((2, 2, 3), 0.5)
    s = DetectionSample(img, np.ones((2, 2, 3)), np.ones((2, 2), bool), Plane([[1.0, 0, 0]], [0]))
    j = color_jitter(s, 1, brightness=0.3, contrast=0, saturation=0)
    factor = np.random.default_rng(1).uniform(0.7, 1.3)
    np.testing.assert_allclose(j.image, 0.5 * factor)
    grey = color_jitter(s, 1, brightness=0, contrast=0.5, saturation=0.5)  # grey stays grey
    np.testing.assert_allclose(grey.image, img)


# --------------------------------------------------------------------------- normalize_scale
@given(sample_and_planes())
def test_normalize_scale(s: DetectionSample) -> None:
    out, scale = normalize_scale(s)
    norms = np.linalg.norm(out.points[out.valid], axis=-1)
    np.testing.assert_allclose(norms.mean(), 1.0, rtol=1e-12)
    np.testing.assert_allclose(scale, np.linalg.norm(s.points[s.valid], axis=-1).mean())
    np.testing.assert_allclose(
        sdf_map(out.points, out.planes), sdf_map(s.points, s.planes) / scale, rtol=1e-9, atol=1e-12
    )
    np.testing.assert_array_equal(out.planes.normal, s.planes.normal)
    assert out.image is s.image
    assert out.K is s.K


def test_normalize_scale_degenerate() -> None:
    s = depth_sample()
    empty = DetectionSample(s.image, s.points, np.zeros_like(s.valid), s.planes)
    with pytest.raises(DegenerateInputError, match=r"normalize_scale: `sample\.valid`"):
        normalize_scale(empty)


# --------------------------------------------------------------------------- augment
def test_augment_is_deterministic() -> None:
    s = depth_sample(40, 50, visible=True)
    a, b = augment(s, 7), augment(s, 7)
    assert_same(a, b)
    assert a.image.shape == s.image.shape
    outs = [augment(s, seed, size=(20, 24)) for seed in range(6)]
    assert all(o.image.shape == (20, 24, 3) and o.visible is not None for o in outs)
    assert len({o.K.tobytes() for o in outs}) > 1


def test_augment_degenerate_settings_equal_hflip() -> None:
    s = depth_sample(visible=True)
    for seed in range(3):
        a = augment(s, seed, flip_probability=1.0, crop_min_fraction=1.0, jitter=0.0)
        assert_same(a, hflip(s))
        b = augment(s, seed, flip_probability=0.0, crop_min_fraction=1.0, jitter=(0, 0, 0))
        assert_same(b, s)


def test_augment_keeps_geometry_consistent() -> None:
    s = depth_sample(30, 36)
    for seed in range(4):
        a = augment(s, seed, crop_min_fraction=0.7, flip_probability=0.5)
        uv = project_points(a.points, a.K, EYE).uv
        err = np.abs(uv - grid(30, 36))[a.valid]
        assert err.max() <= 0.5 / 0.7 + 1e-9


# --------------------------------------------------------------------------- bad input
def test_bad_arguments_raise_typed_errors() -> None:
    s = depth_sample()
    for bad in (0.0, -0.5, 1.5, float("nan"), (0.5, 0.0), (0.5, 0.5, 0.5)):
        with pytest.raises(InvalidArgumentError, match="center_crop: `fraction`"):
            center_crop(s, bad)
    with pytest.raises(InvalidArgumentError, match="random_center_crop: `min_fraction`"):
        random_center_crop(s, 0, min_fraction=0.0)
    for name in ("brightness", "contrast", "saturation"):
        with pytest.raises(InvalidArgumentError, match=f"color_jitter: `{name}`"):
            color_jitter(s, 0, **{name: -0.1})
    with pytest.raises(InvalidArgumentError, match="augment: `jitter`"):
        augment(s, 0, jitter=(0.1, -0.2, 0.1))
    with pytest.raises(InvalidArgumentError, match="augment: `jitter`"):
        augment(s, 0, jitter=(0.1, 0.2))
    with pytest.raises(InvalidArgumentError, match="augment: `flip_probability`"):
        augment(s, 0, flip_probability=1.5)
    with pytest.raises(InvalidArgumentError, match="augment: `crop_min_fraction`"):
        augment(s, 0, crop_min_fraction=1.2)
    for size in (0, (3, 0), (3, 4, 5), 2.5):
        with pytest.raises(InvalidArgumentError, match="resize: `size`"):
            resize(s, size)
    with pytest.raises(TypeError, match="augment: `rng`"):
        augment(s, "seed")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="hflip: `sample`"):
        hflip(s.image)  # type: ignore[arg-type]


# --------------------------------------------------------------------------- torch
def test_torch_in_torch_out() -> None:
    torch = pytest.importorskip("torch")
    s = depth_sample(20, 24, visible=True)
    t = DetectionSample(
        torch.as_tensor(s.image), torch.as_tensor(s.points), torch.as_tensor(s.valid), s.planes,
        s.visible, s.K,
    )  # fmt: skip
    ops = [
        hflip,
        lambda x: center_crop(x, 0.7),
        lambda x: resize(x, (9, 31)),
        lambda x: color_jitter(x, 3),
        lambda x: normalize_scale(x)[0],
        lambda x: augment(x, 5, flip_probability=1.0),
    ]
    for op in ops:
        got, want = op(t), op(s)
        for name in ("image", "points", "valid"):
            value = getattr(got, name)
            assert isinstance(value, torch.Tensor), name
            assert value.dtype == torch.as_tensor(getattr(want, name)).dtype, name
            np.testing.assert_array_equal(value.numpy(), getattr(want, name), err_msg=name)
        np.testing.assert_array_equal(got.visible, want.visible)
        np.testing.assert_array_equal(got.K, want.K)
        np.testing.assert_array_equal(got.planes.offset, want.planes.offset)
    assert_same(DetectionSample(*(_np(f) for f in _fields(hflip(hflip(t))))), s)
    with pytest.raises(TypeError, match="mix"):
        DetectionSample(torch.as_tensor(s.image), s.points, s.valid, s.planes)


def _fields(s: DetectionSample) -> tuple[Any, ...]:
    return (s.image, s.points, s.valid, s.planes, s.visible, s.K)


def _np(x: Any) -> Any:
    return x.numpy() if hasattr(x, "numpy") and not isinstance(x, np.ndarray) else x


N3 = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])


def _raises_naming(name: str, call: Any, cls: type[Exception] = SymplaneError) -> None:
    with pytest.raises(cls) as info:
        call()
    assert re.search(rf"`{re.escape(name)}`", str(info.value)), str(info.value)


def test_negative_seed_is_named() -> None:
    s = DetectionSample(
        np.zeros((8, 8, 3)), np.ones((8, 8, 3)), np.ones((8, 8), bool), Plane(N3[:1], [0.0])
    )
    _raises_naming("rng", lambda: augment(s, -1))
    _raises_naming("flip_probability", lambda: augment(s, 0, flip_probability="x"))  # type: ignore[arg-type]
