"""numpy/torch parity, dtype and device preservation, and gradients."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch")

import symplane as sp  # noqa: E402
from symplane import Plane  # noqa: E402


def t64(x):
    return torch.as_tensor(np.asarray(x), dtype=torch.float64)


@pytest.fixture
def data():
    rng = np.random.default_rng(0)
    plane = Plane([0.2, -0.5, 0.8], 0.4)
    dst = rng.normal(size=(64, 3))
    src = plane.reflect(dst) + 0.01 * rng.normal(size=dst.shape)
    w = rng.uniform(0.2, 1.0, 64)
    sdf = plane.signed_distance(dst) + 0.01 * rng.normal(size=64)
    return plane, src, dst, w, sdf


def _same_plane(a, b, atol=1e-12):
    np.testing.assert_allclose(a.normal.detach().numpy(), b.normal, atol=atol)
    np.testing.assert_allclose(a.offset.detach().numpy(), b.offset, atol=atol)


def test_plane_methods_parity(data):
    plane, src, *_ = data
    tp = plane.as_torch()
    pts = t64(src)
    for name in ("signed_distance", "project", "reflect"):
        np.testing.assert_allclose(
            getattr(tp, name)(pts).numpy(), getattr(plane, name)(src), atol=1e-14
        )
    _same_plane(tp.canonical(), plane.canonical())
    _same_plane(tp.flipped(), plane.flipped())
    rot = t64(np.linalg.qr(np.random.default_rng(1).normal(size=(3, 3)))[0])
    _same_plane(
        tp.transform(rot, t64([1.0, 2, 3]), 2.0), plane.transform(rot.numpy(), [1, 2, 3], 2.0)
    )
    assert float(tp.angle_to(tp.flipped())) == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(sp.reflection_matrix(tp).numpy(), sp.reflection_matrix(plane))
    _same_plane(sp.plane_from_reflection(sp.reflection_matrix(tp)), plane.canonical(), 1e-12)
    batch = sp.random_planes((2, 3), rng=0)
    tb = batch.as_torch()
    _same_plane(tb[1, 1:], batch[1, 1:])
    assert tb.equation.shape == (2, 3, 4)
    assert isinstance(sp.random_planes(3, device="cpu").normal, torch.Tensor)


def test_fits_parity(data):
    _, src, dst, w, sdf = data
    a = sp.fit_reflection(t64(src), t64(dst), weights=t64(w))
    b = sp.fit_reflection(src, dst, weights=w)
    _same_plane(a.plane, b.plane)
    assert float(a.rms) == pytest.approx(float(b.rms), rel=1e-9)
    _same_plane(sp.fit_plane(t64(dst)), sp.fit_plane(dst))
    _same_plane(
        sp.fit_plane_to_sdf(t64(dst), t64(sdf), weights=t64(w)),
        sp.fit_plane_to_sdf(dst, sdf, weights=w),
    )
    sim_t = sp.align_similarity(t64(src), t64(dst))
    sim_n = sp.align_similarity(src, dst)
    np.testing.assert_allclose(sim_t.rotation.numpy(), sim_n.rotation, atol=1e-12)
    r = sp.fit_reflection_ransac(t64(src), t64(dst), threshold=0.1, rng=0)
    assert isinstance(r.inliers, torch.Tensor)
    _same_plane(r.plane, sp.fit_reflection_ransac(src, dst, threshold=0.1, rng=0).plane)


def test_chunked_numpy_equals_dense_torch():
    rng = np.random.default_rng(3)
    plane = Plane([1.0, 2.0, 3.0], -1.0)
    dst = rng.normal(size=(40_000, 3)) + 100.0
    src = plane.reflect(dst) + 0.05 * rng.normal(size=dst.shape)
    sdf = plane.signed_distance(dst) + 0.05 * rng.normal(size=len(dst))
    _same_plane(
        sp.fit_reflection(t64(src), t64(dst)).plane, sp.fit_reflection(src, dst).plane, 1e-10
    )
    _same_plane(sp.fit_plane_to_sdf(t64(dst), t64(sdf)), sp.fit_plane_to_sdf(dst, sdf), 1e-9)
    _same_plane(sp.fit_plane(t64(dst)), sp.fit_plane(dst), 1e-10)


def test_float32_in_float32_out_and_small_solves_in_float64(data):
    _, src, dst, _w, _sdf = data
    s32, d32 = torch.as_tensor(src, dtype=torch.float32), torch.as_tensor(dst, dtype=torch.float32)
    fit = sp.fit_reflection(s32, d32)
    assert fit.plane.normal.dtype == torch.float32
    assert fit.rms.dtype == torch.float32
    ref = sp.fit_reflection(src.astype(np.float32), dst.astype(np.float32))
    np.testing.assert_allclose(fit.plane.normal.numpy(), ref.plane.normal, atol=1e-6)
    assert sp.sdf_map(s32.reshape(8, 8, 3), fit.plane).dtype == torch.float32
    half = sp.fit_plane(d32.half())
    assert half.normal.dtype == torch.float32


def test_gradcheck_fit_plane_to_sdf():
    rng = np.random.default_rng(0)
    pts = t64(rng.normal(size=(12, 3)) * [1, 2, 3]).requires_grad_()
    sdf = t64(rng.normal(size=12)).requires_grad_()
    w = t64(rng.uniform(0.5, 1.5, 12)).requires_grad_()

    def f(p, s, ww):
        plane = sp.fit_plane_to_sdf(p, s, weights=ww)
        return plane.normal, plane.offset

    assert torch.autograd.gradcheck(f, (pts, sdf, w), eps=1e-6, atol=1e-6)


def test_gradcheck_fit_reflection_and_similarity():
    rng = np.random.default_rng(1)
    dst = rng.normal(size=(10, 3))
    src = Plane([1.0, 0.5, 0.2], 0.3).reflect(dst) + 0.05 * rng.normal(size=(10, 3))
    s, d = t64(src).requires_grad_(), t64(dst).requires_grad_()

    def f(a, b):
        fit = sp.fit_reflection(a, b)
        return fit.plane.normal, fit.plane.offset, fit.rms

    assert torch.autograd.gradcheck(f, (s, d), eps=1e-6, atol=1e-6)

    def g(a, b):
        sim = sp.align_similarity(a, b)
        return sim.rotation, sim.scale, sim.translation

    assert torch.autograd.gradcheck(g, (s, d), eps=1e-6, atol=1e-6)


def test_batched_sdf_fit_gradients_flow_to_every_input():
    rng = np.random.default_rng(2)
    pm = t64(rng.normal(size=(6, 7, 3))).requires_grad_()
    sdf = t64(rng.normal(size=(4, 6, 7))).requires_grad_()
    plane = sp.fit_plane_to_sdf(pm.reshape(-1, 3), sdf.reshape(4, -1))
    (plane.normal.sum() + plane.offset.sum()).backward()
    assert pm.grad is not None
    assert torch.isfinite(pm.grad).all()
    assert pm.grad.abs().sum() > 0
    assert sdf.grad is not None
    assert sdf.grad.abs().sum() > 0


def test_import_does_not_import_torch():
    code = "import sys, symplane; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_zero_weights_give_finite_gradients():
    rng = np.random.default_rng(4)
    dst = t64(rng.normal(size=(20, 3))).requires_grad_()
    src = t64(Plane([0.3, 1.0, -0.2], 0.1).reflect(dst.detach().numpy()) + 0.01).requires_grad_()
    w = t64(np.r_[np.zeros(5), np.ones(15)]).requires_grad_()
    fit = sp.fit_reflection(src, dst, weights=w)
    (fit.plane.normal.sum() + fit.plane.offset + fit.rms).backward()
    sdf = sp.fit_plane_to_sdf(dst, src[:, 0], weights=w)
    (sdf.normal.sum() + sdf.offset).backward()
    for g in (src.grad, dst.grad, w.grad):
        assert g is not None
        assert bool(torch.isfinite(g).all())
