"""``symplane.viz``: the plane quads and bases, and the checks of ``plot_planes_3d``."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from support.errors import raises_naming

from symplane import Plane
from symplane.errors import ArgumentTypeError, NonFiniteInputError, ShapeError, SymplaneError
from symplane.viz import plane_basis, plane_quad


# ----------------------------------------------------------------------------------- viz
def test_plane_quad_and_basis_bad_input() -> None:
    pl = Plane([[1.0, 0, 0], [0, 1.0, 0]], [0.0, 0.5])
    bad_normal = Plane.from_unit(np.array([math.inf, 0.0, 0.0]), np.array(0.0), validate=False)
    raises_naming(NonFiniteInputError, "`plane`", plane_basis, bad_normal)
    cplx = Plane.from_unit(pl.normal.astype(complex), pl.offset.astype(complex), validate=False)
    raises_naming(ArgumentTypeError, "`plane`", plane_basis, cplx)
    raises_naming(ArgumentTypeError, "`plane`", plane_quad, pl.normal, center=[0, 0, 0], size=1.0)
    for center, error in [([0.0, 0.0], ShapeError), (0.0, ShapeError), ("abc", ArgumentTypeError)]:
        raises_naming(error, "`center`", plane_quad, pl, center=center, size=1.0)
    raises_naming(ShapeError, "`center`", plane_quad, pl, center=np.zeros((3, 3)), size=1.0)
    raises_naming(
        NonFiniteInputError, "`center`", plane_quad, pl, center=[math.inf, 0, 0], size=1.0
    )
    for size in [None, "x", math.inf, -1.0, 1j, True]:
        raises_naming(SymplaneError, "`size`", plane_quad, pl, center=[0, 0, 0], size=size)
    raises_naming(ShapeError, "`size`", plane_quad, pl, center=[0, 0, 0], size=[1.0, 2.0, 3.0])


def test_plane_quad_torch_half_and_grad() -> None:
    torch = pytest.importorskip("torch")
    pl = Plane([[1.0, 0, 0], [0, 1.0, 0]], [0.0, 0.5])
    ref = plane_quad(pl, center=[0.0, 0.5, 1.0], size=2.0)
    half = Plane.from_unit(
        torch.as_tensor(np.array(pl.normal)).to(torch.bfloat16),
        torch.as_tensor(np.array(pl.offset)).to(torch.bfloat16),
        validate=False,
    )
    assert np.allclose(plane_quad(half, center=[0.0, 0.5, 1.0], size=2.0), ref)
    center = torch.tensor([0.0, 0.5, 1.0], dtype=torch.float64, requires_grad=True)
    assert np.array_equal(plane_quad(pl, center=center, size=2.0), ref)


@pytest.fixture
def axis() -> Any:
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    yield plt.figure().add_subplot(projection="3d")
    plt.close("all")


@pytest.mark.parametrize(
    ("option", "value", "name"),
    [
        ("colors", "x", "`colors`"),
        ("colors", 3, "`colors`"),
        ("colors", ("red",), "`planes`"),
        ("colors", (-1, "blue"), "`colors[0]`"),
        ("labels", "x", "`labels`"),
        ("labels", ("a",), "`planes`"),
        ("labels", (1.5, "b"), "`labels[0]`"),
        ("alpha", 2.5, "`alpha`"),
        ("alpha", "x", "`alpha`"),
        ("size", math.inf, "`size`"),
    ],
)
def test_plot_planes_3d_bad_options(axis: Any, option: str, value: Any, name: str) -> None:
    from symplane.viz import plot_planes_3d

    kwargs: dict[str, Any] = {"center": [0.0, 0.0, 0.0], "size": 2.0, option: value}
    pl = Plane([[1.0, 0, 0], [0, 1.0, 0]], [0.0, 0.5])
    raises_naming(SymplaneError, name, plot_planes_3d, axis, pl, **kwargs)
    assert not axis.collections  # nothing drawn before the refusal


def test_plot_planes_3d_bad_axis_and_planes(axis: Any) -> None:
    from symplane.viz import plot_planes_3d

    pl = Plane([[1.0, 0, 0], [0, 1.0, 0]], [0.0, 0.5])
    for ax in [None, {"a": 1}, "abc", [axis]]:
        raises_naming(ArgumentTypeError, "`ax`", plot_planes_3d, ax, pl, center=[0, 0, 0], size=1.0)
    for planes in [pl.normal, [pl], None]:
        raises_naming(
            ArgumentTypeError, "`planes`", plot_planes_3d, axis, planes, center=[0, 0, 0], size=1.0
        )
    assert (
        len(plot_planes_3d(axis, pl, center=[0, 0, 0], size=1.0, colors=[(1.0, 0, 0), "C1"])) == 2
    )
