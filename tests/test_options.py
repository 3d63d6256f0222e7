"""``symplane.options``: the ``value_checks`` switch, and what the checks read when it is off."""

from __future__ import annotations

import sys
import threading
import warnings
from typing import Any

import numpy as np
import pytest

import symplane
from symplane import Plane, fit_plane, fit_reflection
from symplane.errors import ArgumentTypeError, NonFiniteInputError, ShapeError
from symplane.options import value_checks, value_checks_enabled

try:
    import torch
except ImportError:  # pragma: no cover - the core runs without torch
    torch = None

needs_torch = pytest.mark.skipif(torch is None, reason="needs torch")


# ------------------------------------------------------------------------------ value checks
def test_value_checks_switch_nests_and_restores():
    assert value_checks_enabled()
    with value_checks(False):
        assert not value_checks_enabled()
        with value_checks(True):
            assert value_checks_enabled()
        assert not value_checks_enabled()
    assert value_checks_enabled()
    with pytest.raises(RuntimeError), value_checks(False):
        raise RuntimeError("boom")
    assert value_checks_enabled()


def test_value_checks_is_per_thread():
    seen: list[bool] = []
    with value_checks(False):
        t = threading.Thread(target=lambda: seen.append(value_checks_enabled()))
        t.start()
        t.join()
    assert seen == [True]


def test_value_checks_decorates_functions():
    @value_checks(False)
    def inner() -> bool:
        return value_checks_enabled()

    assert inner() is False
    assert value_checks_enabled()


@pytest.mark.parametrize("bad", [None, 0, 1, "no", 1.0])
def test_value_checks_wants_a_bool(bad: Any):
    with pytest.raises(ArgumentTypeError, match="`enabled` must be a bool"):
        value_checks(bad)


def test_nan_in_nan_out_with_checks_off():
    with pytest.raises(NonFiniteInputError, match="`normal`"):
        Plane([0.0, np.nan, 1.0], 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with value_checks(False):
            p = Plane([0.0, np.nan, 1.0], 0.0)
            zero = Plane([0.0, 0.0, 0.0], 1.0)
            d = p.signed_distance([[0.0, 0.0, 1.0]])
    assert np.isnan(p.normal).all()
    assert np.isnan(d).all()
    assert np.isnan(zero.normal).all()


def test_shape_and_type_checks_still_run_with_value_checks_off():
    with value_checks(False):
        with pytest.raises(ShapeError, match="`normal`"):
            Plane([0.0, 1.0], 0.0)
        with pytest.raises(ArgumentTypeError, match="`normal`"):
            Plane(np.array([1j, 0, 0]), 0.0)
        with pytest.raises(ArgumentTypeError, match="`other`"):
            Plane([0.0, 0, 1], 0.0).angle_to(np.eye(3))


class _Counter:
    """Counts the calls of the backend's data-reading primitives, in every symplane module."""

    NAMES = ("all_finite", "count_nonfinite")

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        import symplane._internal.backend as backend

        self.calls: list[str] = []
        for name in self.NAMES:
            original = getattr(backend, name)

            def counted(*args: Any, _f: Any = original, _n: str = name, **kw: Any) -> Any:
                self.calls.append(_n)
                return _f(*args, **kw)

            for mod_name, mod in list(sys.modules.items()):
                if mod_name.startswith("symplane") and getattr(mod, name, None) is original:
                    monkeypatch.setattr(mod, name, counted)


def _points() -> np.ndarray:
    return np.random.default_rng(0).normal(size=(20, 3)) * [1.0, 2.0, 0.5]


def test_plane_construction_reads_no_values_with_checks_off(monkeypatch: pytest.MonkeyPatch):
    counter = _Counter(monkeypatch)
    Plane([0.0, 0.0, 2.0], -2.0)
    Plane.from_point_normal([0.0, 0.0, 1.0], [0.0, 0.0, 2.0])
    assert counter.calls  # the default checks read the values
    counter.calls.clear()
    with value_checks(False):
        p = Plane([0.0, 0.0, 2.0], -2.0)
        Plane.from_point_normal([0.0, 0.0, 1.0], [0.0, 0.0, 2.0])
        Plane.from_unit([0.0, 0.0, 1.0], -1.0)
        p.transform(np.eye(3), np.zeros(3), 2.0)
    assert counter.calls == []
    assert float(p.offset) == -1.0  # same numbers as with the checks


_FITTING_RAW = hasattr(symplane.fitting, "all_finite")


@pytest.mark.xfail(
    _FITTING_RAW,
    reason="fitting.py still calls _backend.all_finite directly for its post-hoc overflow "
    "checks; it should call _checks.values_finite",
    strict=False,
)
@pytest.mark.parametrize("which", ["fit_plane", "fit_reflection"])
def test_fits_read_no_values_for_checks_with_checks_off(
    monkeypatch: pytest.MonkeyPatch, which: str
):
    pts = _points()

    def run() -> Plane[Any]:
        if which == "fit_plane":
            return fit_plane(pts)
        mirror = Plane([1.0, 0.2, 0.0], -0.1)
        return fit_reflection(mirror.reflect(pts), pts).plane

    counter = _Counter(monkeypatch)
    checked = run()
    assert counter.calls
    counter.calls.clear()
    with value_checks(False):
        unchecked = run()
    assert counter.calls == []
    np.testing.assert_array_equal(checked.normal, unchecked.normal)
    np.testing.assert_array_equal(checked.offset, unchecked.offset)


@needs_torch
def test_plane_methods_read_no_values_with_checks_off():
    # meta tensors have shapes and dtypes but no data: any read (a device synchronisation on
    # CUDA) raises, so this is the no-GPU stand-in for "nothing synchronises"
    n, d = torch.empty(5, 3, device="meta"), torch.empty(5, device="meta")
    with pytest.raises(RuntimeError, match="meta"):
        Plane(n, d)  # the default checks read the values
    with value_checks(False):
        p = Plane(n, d)
        Plane.from_unit(n, d)
        Plane.from_point_normal(torch.empty(5, 3, device="meta"), n)
        moved = p.transform(torch.eye(3, device="meta"), torch.empty(3, device="meta"), 2.0)
        dist = p.signed_distance(torch.empty(7, 3, device="meta"))
        close = p.isclose(moved, angle_tol_deg=1.0, offset_tol=1e-3)
        oriented = p.oriented_toward(torch.empty(3, device="meta"))
        joined = Plane.concatenate([p, oriented])
    assert tuple(dist.shape) == (5, 7)
    assert tuple(close.shape) == (5,)
    assert joined.shape == (10,)
    with pytest.raises(ShapeError, match="`points`"), value_checks(False):
        p.signed_distance(torch.empty(7, 2, device="meta"))


def test_a_plane_from_tensors_reads_their_values_once(monkeypatch):
    """On CUDA every read of a tensor's values is a synchronisation: Plane(n, d) does one."""
    torch = pytest.importorskip("torch")
    from symplane.options import value_checks

    reads: list[str] = []
    for name in ("__bool__", "item", "__float__", "__int__", "tolist", "numpy", "cpu"):
        original = getattr(torch.Tensor, name)

        def spy(self, *args, _original=original, _name=name, **kwargs):
            reads.append(_name)
            return _original(self, *args, **kwargs)

        monkeypatch.setattr(torch.Tensor, name, spy)
    gen = torch.Generator().manual_seed(0)
    n = torch.randn(64, 3, dtype=torch.float64, generator=gen)
    d = torch.randn(64, dtype=torch.float64, generator=gen)
    p = Plane(n, d)
    assert reads == ["__bool__"]  # finite normals and offsets, non-zero normals: one read
    reads.clear()
    with value_checks(False):
        q = Plane(n, d)
    assert reads == []
    monkeypatch.undo()
    assert torch.equal(p.normal, q.normal)
    assert torch.equal(p.offset, q.offset)
    for bad, match in (
        ((torch.full((2, 3), float("nan")), torch.zeros(2)), "`normal` must be finite"),
        ((torch.ones(2, 3), torch.tensor([0.0, float("inf")])), "`offset` must be finite"),
        ((torch.zeros(2, 3), torch.zeros(2)), "non-zero"),
        ((torch.full((1, 3), 1e-320, dtype=torch.float64), torch.ones(1)), "overflows"),
    ):
        with pytest.raises(ValueError, match=match):
            Plane(*bad)
