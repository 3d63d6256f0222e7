"""Input checks and conversions shared by the public functions, in one place.

Every check raises a class from :mod:`symplane.errors` whose message starts with the public
function's name and names the argument. Checks call the backend shim (:mod:`.backend`)
and the switch of :mod:`symplane.options`, and nothing else in symplane, so a call goes public
function -> checks -> backend, one way.

Checks that read array *values* (finiteness, signs, unit length, orthogonality) synchronise a
CUDA device; they are skipped while :func:`symplane.options.value_checks` is off. Checks of
types, shapes and dtypes read metadata only and always run.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from ..errors import (
    ArgumentTypeError,
    DegenerateInputError,
    InvalidArgumentError,
    MissingKeyError,
    NonFiniteInputError,
    ShapeError,
    SymplaneError,
)
from ..options import value_checks_enabled
from .backend import (
    all_finite,
    count_nonfinite,
    eye_like,
    is_float32,
    is_torch,
    namespace,
    promote,
    to_host,
    xp_of,
)
from .types import FloatArray, ImageArray

__all__ = [
    "as_float",
    "as_generator",
    "check_amount",
    "check_bool",
    "check_broadcast",
    "check_callable",
    "check_finite",
    "check_fraction",
    "check_image",
    "check_instance",
    "check_int",
    "check_items",
    "check_iterable",
    "check_mapping",
    "check_normal_offset",
    "check_pairs",
    "check_point_normal",
    "check_points",
    "check_real",
    "check_shape",
    "check_size",
    "check_transform",
    "check_unit_length",
    "check_weights",
    "describe",
    "optional_int",
    "optional_real",
    "quote",
    "raise_nonfinite",
    "real_array",
    "values_finite",
]

#: Largest value of an 8-bit pixel.
_U8_MAX = 255


# ------------------------------------------------------------------------ arrays: conversion
def _float_dtype_np(dtype: np.dtype[Any], func: str, name: str) -> np.dtype[Any]:
    if np.issubdtype(dtype, np.complexfloating):
        raise ArgumentTypeError(f"{func}: `{name}` must be real; got dtype {dtype}")
    if dtype in (np.float32, np.float64):
        return dtype
    if np.issubdtype(dtype, np.floating):  # float16, longdouble: compute in float64
        return np.dtype(np.float64) if dtype.itemsize > 8 else np.dtype(np.float32)
    if np.issubdtype(dtype, np.integer) or dtype == np.bool_:
        return np.dtype(np.float64)
    raise ArgumentTypeError(f"{func}: `{name}` must be a real numeric array; got dtype {dtype}")


def _host_array(x: Any, func: str, name: str) -> np.ndarray[Any, Any]:
    """``np.asarray(x)``; ragged nested sequences are a :class:`ShapeError` naming ``name``."""
    try:
        return np.asarray(x)
    except (ValueError, TypeError):  # "inhomogeneous shape", or an object numpy cannot hold
        raise ShapeError(
            f"{func}: `{name}` must be a rectangular numeric array; got a ragged {type(x).__name__}"
        ) from None


def as_float(x: Any, func: str, name: str, xp: Any = None, like: Any = None) -> Any:
    """Convert ``x`` to a floating array of backend ``xp``.

    Floating dtypes are kept (float16/bfloat16 computed in float32), integers and booleans become
    float64 (numpy) or torch's default dtype, complex input raises :class:`TypeError`. ``like``
    gives the device and the dtype to use for plain Python input when the backend is torch.
    """
    if xp is None:
        xp = namespace(func, x)
    if xp is np:
        if is_torch(x):
            raise ArgumentTypeError(
                f"{func}: `{name}` is a torch tensor but other arguments are numpy"
            )
        arr = _host_array(x, func, name)
        return arr.astype(_float_dtype_np(arr.dtype, func, name), copy=False)
    torch = xp
    if not isinstance(x, torch.Tensor):
        device = like.device if isinstance(like, torch.Tensor) else None
        dtype = like.dtype if isinstance(like, torch.Tensor) and like.is_floating_point() else None
        arr_np = _host_array(x, func, name)
        _float_dtype_np(arr_np.dtype, func, name)  # complex, strings, objects: typed errors
        return torch.as_tensor(arr_np, dtype=dtype or torch.get_default_dtype(), device=device)
    if x.is_complex():
        raise ArgumentTypeError(f"{func}: `{name}` must be real; got dtype {x.dtype}")
    if x.dtype in (torch.float16, torch.bfloat16):
        return x.to(torch.float32)
    if not x.is_floating_point():
        return x.to(torch.get_default_dtype())
    return x


# ---------------------------------------------------------------------------- arrays: checks
def check_shape(x: Any, func: str, name: str, spec: str, *, trailing: Sequence[int | None]) -> None:
    """Check that ``x`` has at least ``len(trailing)`` axes with the given trailing sizes.

    ``None`` in ``trailing`` accepts any size. ``spec`` is the human-readable expected shape, e.g.
    ``"(..., N, 3)"``.
    """
    shape = tuple(x.shape)
    if len(shape) < len(trailing):
        raise ShapeError(f"{func}: `{name}` must have shape {spec}; got shape {shape}")
    for got, want in zip(shape[len(shape) - len(trailing) :], trailing, strict=True):
        if want is not None and got != want:
            raise ShapeError(f"{func}: `{name}` must have shape {spec}; got shape {shape}")


def check_broadcast(func: str, base: tuple[int, ...], **shapes: tuple[int, ...]) -> tuple[int, ...]:
    """The broadcast of ``base`` and ``shapes`` (argument name -> batch shape), in order.

    The first argument whose shape does not broadcast against the ones before it is named in
    the :class:`ShapeError`. Metadata only.
    """
    out = tuple(base)
    for name, shape in shapes.items():
        try:
            out = tuple(np.broadcast_shapes(out, tuple(shape)))
        except ValueError:
            raise ShapeError(
                f"{func}: `{name}` has batch shape {tuple(shape)}, which does not broadcast "
                f"against {out}"
            ) from None
    return out


def check_finite(x: Any, func: str, name: str, *, always: bool = False) -> None:
    """Raise :class:`NonFiniteInputError` if ``x`` contains NaN or inf.

    Skipped (nothing read, no device synchronisation) while value checks are off
    (:func:`symplane.options.value_checks`), unless ``always``.
    """
    if not (always or value_checks_enabled()):
        return
    if not all_finite(x):
        raise NonFiniteInputError(
            f"{func}: `{name}` must be finite; got {count_nonfinite(x)} NaN or infinite value(s)"
        )


def values_finite(*arrays: Any) -> bool:
    """True if every array is finite, or if value checks are off (then nothing is read).

    For the post-hoc checks of reductions (``if not values_finite(mom.scatter): raise ...``),
    so that :func:`symplane.options.value_checks` also skips them.
    """
    if not value_checks_enabled():
        return True
    return all(all_finite(a) for a in arrays)


def full_range(
    kernel: Callable[[Any, Any], Any], points: Any, offset: Any, func: str, name: str = "points"
) -> Any:
    """``kernel(points, offset)`` over the whole floating range, for a kernel of degree 1.

    Signed distances ``n·x + d``, projections and reflections ``x - 2 (n·x + d) n`` are
    homogeneous of degree 1 in ``(points, offset)``: ``f(c x, c d) = c f(x, d)``. On finite
    input near the float maximum the direct evaluation can overflow in an intermediate
    (``2 (n·x + d)``, a partial sum of ``n·x``) although the answer is representable; there the
    whole evaluation is redone on ``(x, d) / 2**k``, exact powers of two that bring the largest
    value to ``[0.5, 1)``, and scaled back. A result beyond the range is a
    :class:`NonFiniteInputError`; NaN or infinite input propagates as before (nothing is
    redone). The one check of the result is a sum (no temporary array): finite iff every entry
    is, but for sums of finite values that overflow, which the rescaled evaluation then serves
    too. Skipped with :func:`symplane.options.value_checks` off.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        out = kernel(points, offset)
        if not value_checks_enabled() or bool(xp_of(out).isfinite(out.sum())):
            return out
    if not (all_finite(points) and all_finite(offset)):
        return out
    xp = xp_of(points)
    top = max(float(xp.abs(points).max()), float(xp.abs(offset).max()), 1.0)
    scale = math.ldexp(1.0, -math.frexp(top)[1])
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        out = kernel(points * scale, offset * scale) / scale
    if not all_finite(out):
        raise NonFiniteInputError(
            f"{func}: the result overflows {out.dtype}: `{name}` or the plane offsets hold values "
            "too large for it"
        )
    return out


def raise_nonfinite(func: str, **arrays: Any) -> None:
    """Raise a :class:`NonFiniteInputError` naming the first argument with NaN/inf values.

    Called after a reduction came out non-finite; scanning the inputs only on that path keeps the
    common path at one pass over the data. The scans run whatever the value-check switch says:
    this path is only reached once a check has already failed.
    """
    for name, arr in arrays.items():
        if arr is not None:
            check_finite(arr, func, name, always=True)
    raise NonFiniteInputError(f"{func}: the data overflowed float64 (values too large)")


def check_points(x: Any, func: str, name: str, xp: Any, like: Any = None) -> Any:
    """Float array ``(..., N, 3)`` with at least one point."""
    arr = as_float(x, func, name, xp=xp, like=like)
    check_shape(arr, func, name, spec="(..., N, 3)", trailing=(None, 3))
    if arr.shape[-2] == 0:
        raise DegenerateInputError(
            f"{func}: `{name}` is empty (N = 0); at least one point is needed"
        )
    return arr


def check_pairs(src: Any, dst: Any, weights: Any, func: str) -> tuple[Any, Any, Any, Any]:
    """Validate corresponding points ``(..., N, 3)`` and their weights ``(..., N)``.

    Returns the backend and the float ``src``, ``dst`` and ``weights`` (None stays None).
    """
    xp = namespace(func, src, dst, weights)
    s = check_points(src, func, "src", xp=xp)
    t = check_points(dst, func, "dst", xp=xp, like=s)
    if s.shape[-2] != t.shape[-2]:
        raise ShapeError(
            f"{func}: `src` and `dst` must hold the same number of points N; got shapes "
            f"{tuple(s.shape)} and {tuple(t.shape)}"
        )
    w = check_weights(weights, int(s.shape[-2]), func, xp=xp, like=s)
    return xp, s, t, w


def check_weights(weights: Any, n: int, func: str, xp: Any, like: Any) -> Any:
    """Validate ``(..., N)`` weights: finite and non-negative (the sum is checked later)."""
    if weights is None:
        return None
    w = as_float(weights, func, "weights", xp=xp, like=like)
    if w.ndim == 0 or w.shape[-1] != n:
        raise ShapeError(
            f"{func}: `weights` must have shape (..., N) with N = {n}; got shape {tuple(w.shape)}"
        )
    if not value_checks_enabled():  # the two checks below read the weights
        return w
    if not all_finite(w):
        raise NonFiniteInputError(f"{func}: `weights` must be finite; got NaN or infinite values")
    if bool((w < 0).any()):
        raise DegenerateInputError(
            f"{func}: `weights` must be non-negative; got a minimum of {float(w.min()):g}"
        )
    return w


# ------------------------------------------------------------------------------------ planes
def check_normal_offset(
    normal: Any, offset: Any, func: str, *, finite: bool = True
) -> tuple[Any, Any, tuple[int, ...]]:
    """Convert, promote, and check shape and finiteness of a normal/offset pair.

    Returns the float normals ``(..., 3)`` and offsets of one dtype, and their broadcast batch
    shape. The finiteness checks are value checks (skipped while value checks are off, or with
    ``finite=False`` when the caller folds them into one check of its own).
    """
    xp = namespace(func, normal, offset, names=("normal", "offset"))
    n = as_float(normal, func, "normal", xp=xp)
    d = as_float(offset, func, "offset", xp=xp, like=n)
    n, d = promote(n, d)  # tensors: the offset follows the normal's device
    check_shape(n, func, "normal", spec="(..., 3)", trailing=(3,))
    try:
        batch = tuple(xp.broadcast_shapes(tuple(n.shape[:-1]), tuple(d.shape)))
    except (ValueError, RuntimeError):
        raise ShapeError(
            f"{func}: `offset` of shape {tuple(d.shape)} does not broadcast against the batch "
            f"shape {tuple(n.shape[:-1])} of `normal` (shape {tuple(n.shape)})"
        ) from None
    if finite:
        check_finite(n, func, "normal")
        check_finite(d, func, "offset")
    return n, d, batch


def _check_device(func: str, first: Any, other: Any, name: str) -> None:
    """Tensors of one call must share a device (metadata only).

    A 0-d tensor may stay on the CPU: torch combines CPU scalars with tensors on any device.
    """
    if is_torch(first) and is_torch(other) and other.ndim and first.device != other.device:
        raise ArgumentTypeError(
            f"{func}: `{name}` is on {other.device} but the other tensors are on {first.device}"
        )


def check_point_normal(point: Any, normal: Any, func: str) -> tuple[Any, Any]:
    """Float, finite ``point`` and ``normal``, both ``(..., 3)``, batch shapes broadcasting."""
    xp = namespace(func, point, normal, names=("point", "normal"))
    n = as_float(normal, func, "normal", xp=xp)
    p = as_float(point, func, "point", xp=xp, like=n)
    _check_device(func, n, p, name="point")
    check_shape(p, func, "point", spec="(..., 3)", trailing=(3,))
    check_shape(n, func, "normal", spec="(..., 3)", trailing=(3,))
    try:
        np.broadcast_shapes(tuple(p.shape), tuple(n.shape))
    except ValueError:
        raise ShapeError(
            f"{func}: `point` of shape {tuple(p.shape)} and `normal` of shape "
            f"{tuple(n.shape)} do not broadcast"
        ) from None
    check_finite(p, func, "point")
    check_finite(n, func, "normal")
    return p, n


def check_unit_length(n: Any, func: str) -> Any:
    """The norms of normals that must already be unit vectors (``| |n| - 1 |`` small).

    The length check reads the values: it is skipped while value checks are off.
    """
    xp = namespace(func, n)
    with np.errstate(over="ignore", invalid="ignore"):  # a huge normal: reported just below
        norm = xp.sqrt((n * n).sum(-1))
    if not value_checks_enabled():
        return norm
    # Tolerate the rounding of normals computed or stored in the dtype's precision (float32 far
    # coarser); a normal that was never normalised is off by much more.
    tol = 1e-3 if is_float32(n) else 1e-6
    worst = float(xp.abs(norm - 1.0).max()) if math.prod(norm.shape) else 0.0
    if not worst <= tol:  # NaN (from an overflowed square) fails too
        raise DegenerateInputError(
            f"{func}: `normal` must have unit length (| |n| - 1 | <= {tol:g}); the largest "
            f"deviation is {worst:.3g}. Use Plane(normal, offset) to normalise n and scale d"
        )
    return norm


def check_transform(
    rotation: Any, translation: Any, scale: Any, func: str, like: Any
) -> tuple[Any, Any, Any]:
    """Float ``R (..., 3, 3)`` orthogonal, ``t (..., 3)`` and ``s > 0``, all finite.

    The batch shapes must broadcast against ``like.shape[:-1]`` (the planes' batch). Finiteness,
    the sign of ``s`` and the orthogonality of ``R`` are value checks (skipped while value checks
    are off).
    """
    names = ("self", "rotation", "translation", "scale")
    xp = namespace(func, like, rotation, translation, scale, names=names)
    r = as_float(rotation, func, "rotation", xp=xp, like=like)
    t = as_float(translation, func, "translation", xp=xp, like=like)
    s = as_float(scale, func, "scale", xp=xp, like=like)
    for arr, name in ((r, "rotation"), (t, "translation"), (s, "scale")):
        _check_device(func, like, arr, name=name)
    check_shape(r, func, "rotation", spec="(..., 3, 3)", trailing=(3, 3))
    check_shape(t, func, "translation", spec="(..., 3)", trailing=(3,))
    check_broadcast(
        func,
        tuple(like.shape[:-1]),
        rotation=tuple(r.shape[:-2]),
        translation=tuple(t.shape[:-1]),
        scale=tuple(s.shape),
    )
    for arr, name in ((r, "rotation"), (t, "translation"), (s, "scale")):
        check_finite(arr, func, name)
    if not value_checks_enabled():
        return r, t, s
    if bool((s <= 0).any()):
        raise DegenerateInputError(f"{func}: `scale` must be positive; got {s}")
    with np.errstate(over="ignore", invalid="ignore"):  # a huge matrix: reported as not orthogonal
        err = float(xp.abs(r.swapaxes(-1, -2) @ r - eye_like(3, r)).max())
    # Loose enough for rotations composed or read back in the dtype's precision, tight enough to
    # reject scaled or sheared matrices.
    tol = 1e-6 if is_float32(r) else 1e-9
    if not err <= tol:  # NaN (an overflowed product) fails too
        raise DegenerateInputError(
            f"{func}: `rotation` must be orthogonal; got max |R^T R - I| = {err:.3g} > {tol:g}"
        )
    return r, t, s


# ------------------------------------------------------------------------------- options
def as_generator(rng: Any, func: str, *, allow_none: bool = True) -> np.random.Generator:
    """A numpy Generator from ``rng``: a Generator, an int seed ``>= 0`` or None (fresh).

    Anything else (a float, a bool, a string, a negative seed; None unless ``allow_none``) is
    rejected by name.
    """
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None and allow_none:
        return np.random.default_rng()
    if isinstance(rng, bool | np.bool_) or not isinstance(rng, int | np.integer):
        extra = ", a numpy Generator or None" if allow_none else " or a numpy Generator"
        raise ArgumentTypeError(
            f"{func}: `rng` must be an int seed{extra}; got {type(rng).__name__} {rng!r}"
        )
    return np.random.default_rng(check_int(rng, func, "rng", low=0))


def check_real(
    value: Any,
    func: str,
    name: str,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    allow_inf: bool = False,
) -> float:
    """A real number (Python or numpy scalar, not a bool) within the given bounds.

    A non-number is an :class:`ArgumentTypeError`; NaN, an infinity (unless ``allow_inf``) or a
    value out of bounds is an :class:`InvalidArgumentError` whose message gives the interval.
    """
    lo_b = "(" if low_open or low is None else "["
    hi_b = ")" if high_open or high is None else "]"
    interval = f"{lo_b}{'-inf' if low is None else f'{low:g}'}, "
    interval += f"{'inf' if high is None else f'{high:g}'}{hi_b}"
    if isinstance(value, bool | np.bool_) or not isinstance(
        value, int | float | np.integer | np.floating
    ):
        raise ArgumentTypeError(
            f"{func}: `{name}` must be a real number in {interval}; got {type(value).__name__} "
            f"{value!r}"
        )
    x = float(value)
    ok = not math.isnan(x) and (allow_inf or math.isfinite(x))
    if low is not None:
        ok = ok and (x > low if low_open else x >= low)
    if high is not None:
        ok = ok and (x < high if high_open else x <= high)
    if not ok:
        finite = "" if allow_inf else "finite and "
        raise InvalidArgumentError(f"{func}: `{name}` must be {finite}in {interval}; got {value!r}")
    return x


def check_positive(value: float, func: str, name: str, *, allow_inf: bool = False) -> float:
    """``value`` as a float, or an :class:`InvalidArgumentError` unless it is positive."""
    return check_real(value, func, name, low=0.0, low_open=True, allow_inf=allow_inf)


def check_int(
    value: Any, func: str, name: str, *, low: int | None = None, high: int | None = None
) -> int:
    """An integer (Python or numpy, not a bool, not ``2.0``) within ``[low, high]``."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise ArgumentTypeError(
            f"{func}: `{name}` must be an integer; got {type(value).__name__} {value!r}"
        )
    n = int(value)
    if (low is not None and n < low) or (high is not None and n > high):
        bounds = (
            f">= {low}"
            if high is None
            else f"in [{low}, {high}]"
            if low is not None
            else f"<= {high}"
        )
        raise InvalidArgumentError(f"{func}: `{name}` must be an integer {bounds}; got {n}")
    return n


def check_bool(value: Any, func: str, name: str) -> bool:
    """A Python or numpy bool; ``0``/``1``, strings and other truthy values are refused."""
    if not isinstance(value, bool | np.bool_):
        raise ArgumentTypeError(
            f"{func}: `{name}` must be a bool; got {type(value).__name__} {value!r}"
        )
    return bool(value)


def check_instance(value: Any, cls: type, func: str, name: str) -> Any:
    """``value`` itself if it is a ``cls``, else an :class:`ArgumentTypeError` naming it."""
    if not isinstance(value, cls):
        raise ArgumentTypeError(
            f"{func}: `{name}` must be a {cls.__name__}; got {type(value).__name__}"
        )
    return value


def check_iterable(
    value: Any, func: str, name: str, expected: str, *, show: bool = True
) -> list[Any]:
    """The items of ``value`` as a list, if it is an iterable other than a string or a mapping.

    Else an :class:`ArgumentTypeError` "``{func}: `{name}` must be {expected}; got`` the type"
    (and, with ``show``, the value's repr): a string would iterate over its characters and a
    mapping over its keys, neither of which a caller of a sequence argument means.
    """
    if isinstance(value, str | bytes | Mapping) or not isinstance(value, Iterable):
        got = f"{type(value).__name__} {value!r}" if show else type(value).__name__
        raise ArgumentTypeError(f"{func}: `{name}` must be {expected}; got {got}")
    return list(value)


def check_fraction(value: Any, func: str, name: str) -> float:
    """A number in ``(0, 1]``."""
    return check_real(value, func, name, low=0.0, high=1.0, low_open=True)


def check_size(
    size: Any,
    func: str,
    *,
    low: int = 1,
    high: int | None = None,
    error: type[SymplaneError] = InvalidArgumentError,
) -> tuple[int, int]:
    """An image size ``(height, width)`` from one int or a pair of ints in ``[low, high]``.

    Bools and non-integers are refused. ``error`` is the class raised (the synthetic renderer's
    sizes are a :class:`ShapeError`, as documented there).
    """
    pair = size if isinstance(size, (tuple, list)) else (size, size)
    ints = len(pair) == 2 and all(
        isinstance(s, (int, np.integer)) and not isinstance(s, bool) for s in pair
    )
    if not ints:
        raise error(
            f"{func}: `size` must be an int or a (height, width) pair of ints; got {size!r}"
        )
    hw = (int(pair[0]), int(pair[1]))
    if min(hw) < low or (high is not None and max(hw) > high):
        bound = f">= {low}" if high is None else f"between {low} and {high}"
        raise error(f"{func}: `size` must be {bound} pixels per side; got (height, width) = {hw}")
    return hw


def check_amount(value: Any, func: str, name: str) -> float:
    """A finite number ``>= 0``."""
    return check_real(value, func, name, low=0.0)


# ------------------------------------------------------------ float64 host arrays
def host_f64(x: Any, func: str, name: str) -> FloatArray:
    """``x`` as a float64 numpy array (tensors are detached and moved to the host).

    Complex, non-numeric (strings, objects) and ragged input are typed errors: a complex array
    would otherwise lose its imaginary part without a word. NaN and inf are kept.
    """
    try:
        a = to_host(x, widen_half=True)
    except (TypeError, ValueError):  # ragged nested lists
        raise ShapeError(f"{func}: `{name}` must be a rectangular numeric array") from None
    if a.dtype.kind == "c":
        raise ArgumentTypeError(f"{func}: `{name}` must be real; got dtype {a.dtype}")
    if a.dtype.kind not in "biuf":
        raise ArgumentTypeError(
            f"{func}: `{name}` must be a real numeric array; got dtype {a.dtype}"
        )
    return a.astype(np.float64, copy=False)


def as_f64(x: Any, func: str, name: str) -> FloatArray:
    """:func:`host_f64`, which must be finite."""
    a = host_f64(x, func, name)
    if not np.isfinite(a).all():
        raise NonFiniteInputError(f"{func}: `{name}` must be finite")
    return a


def host_points(x: Any, func: str, name: str, width: int) -> FloatArray:
    """A finite float64 host array whose last axis has size ``width`` (:func:`as_f64`)."""
    a = as_f64(x, func, name)
    if a.ndim < 1 or a.shape[-1] != width:
        raise ShapeError(f"{func}: `{name}` must have shape (..., {width}); got {a.shape}")
    return a


# ------------------------------------------------------------------ containers, callables, images
def describe(value: Any) -> str:
    """``type value`` for a message, the value's repr cut short (an array can be long)."""
    text = repr(value)
    return f"{type(value).__name__} {text if len(text) <= 60 else text[:57] + '...'}"


def quote(name: str) -> str:
    """An argument name for a message, in backticks unless it is an entry of a mapping.

    A path such as ``outputs['sdf']`` is self-delimiting, and the form the messages always used.
    """
    return name if "['" in name else f"`{name}`"


def check_callable(value: Any, func: str, name: str) -> Any:
    """``value`` itself if it can be called."""
    if not callable(value):
        raise ArgumentTypeError(f"{func}: `{name}` must be callable; got {describe(value)}")
    return value


def check_mapping(value: Any, func: str, name: str, keys: Sequence[str] = ()) -> Mapping[Any, Any]:
    """``value`` itself if it is a mapping (a dict) holding every key of ``keys``.

    Examples
    --------
    >>> check_mapping({"a": 1}, "f", "opts", ["a", "b"])
    Traceback (most recent call last):
    ...
    symplane.errors.MissingKeyError: f: `opts` must contain 'b'; got the keys ['a']
    """
    if not isinstance(value, Mapping):
        what = f"with keys {', '.join(map(repr, keys))}" if keys else "(dict)"
        raise ArgumentTypeError(
            f"{func}: {quote(name)} must be a mapping {what}; got {describe(value)}"
        )
    for key in keys:
        if key not in value:
            raise MissingKeyError(
                f"{func}: {quote(name)} must contain {key!r}; got the keys "
                f"{sorted(map(str, value))}"
            )
    return value


def check_items(value: Any, func: str, name: str) -> list[Any]:
    """The items of a sequence argument as a list; a str, bytes or mapping is no sequence."""
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Sequence):
        raise ArgumentTypeError(
            f"{func}: `{name}` must be a sequence (list or tuple); got {describe(value)}"
        )
    return list(value)


def optional_int(value: Any, func: str, name: str, *, low: int | None = None) -> int | None:
    """None, or an integer ``>= low``."""
    return None if value is None else check_int(value, func, name, low=low)


def optional_real(
    value: Any, func: str, name: str, *, low: float | None = None, low_open: bool = False
) -> float | None:
    """None, or a finite real number above ``low``."""
    return None if value is None else check_real(value, func, name, low=low, low_open=low_open)


def _numeric(x: Any, func: str, name: str) -> np.ndarray[Any, Any]:
    """``x`` as a numpy array of real numbers (bool, int or float), or a typed error."""
    if is_torch(x):
        raise ArgumentTypeError(
            f"{func}: `{name}` must be a numpy array (or nested lists); got a torch tensor "
            "(convert it with .detach().cpu().numpy())"
        )
    try:
        arr = np.asarray(x)
    except (ValueError, TypeError) as err:  # ragged nested lists, objects numpy refuses
        raise ShapeError(
            f"{func}: `{name}` must be a rectangular array of numbers; got {describe(x)} "
            f"({' '.join(str(err).split())[:80]})"
        ) from None
    if arr.dtype.kind == "c":
        raise ArgumentTypeError(f"{func}: `{name}` must be real; got dtype {arr.dtype}")
    if arr.dtype.kind not in "biuf":
        raise ArgumentTypeError(
            f"{func}: `{name}` must be an array of real numbers; got {describe(x)} "
            f"(dtype {arr.dtype})"
        )
    return arr


def real_array(x: Any, func: str, name: str) -> FloatArray:
    """``x`` as a float64 numpy array: rectangular, real (complex refused), not a tensor."""
    arr: FloatArray = as_float(_numeric(x, func, name), func, name, xp=np).astype(
        np.float64, copy=False
    )
    return arr


def check_image(image: Any, func: str, name: str = "image") -> ImageArray:
    """An 8-bit image ``(H, W)`` or ``(H, W, 3)``, non-empty, as a contiguous uint8 array.

    Other real dtypes are cast when every value is a finite pixel value in ``[0, 255]``;
    anything else (NaN, 1e300, -5, an int 300) would wrap or saturate silently in the cast, so
    it is an error naming the argument. The result may share memory with ``image``: copy it
    before drawing on it.
    """
    arr = _numeric(image, func, name)
    if not (arr.ndim == 2 or (arr.ndim == 3 and arr.shape[2] == 3)):
        raise ShapeError(f"{func}: `{name}` must have shape (H, W) or (H, W, 3); got {arr.shape}")
    if arr.size == 0:
        raise ShapeError(f"{func}: `{name}` is empty (shape {arr.shape}); an image has pixels")
    if arr.dtype != np.uint8:
        if arr.dtype.kind == "f":
            check_finite(arr, func, name)
        lo, hi = float(arr.min()), float(arr.max())
        if lo < 0 or hi > _U8_MAX:
            raise InvalidArgumentError(
                f"{func}: `{name}` must hold 8-bit pixel values in [0, 255]; got values in "
                f"[{lo:g}, {hi:g}] (dtype {arr.dtype})"
            )
    out: ImageArray = np.ascontiguousarray(arr, dtype=np.uint8)
    return out
