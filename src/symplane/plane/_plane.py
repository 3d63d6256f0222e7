"""The :class:`Plane` value type: a batch of oriented planes n·x + d = 0 with unit normals.

The whole class is here, in one body: construction, the geometry methods, orientation (sign
choice), batching and the numpy/torch conversions, and its text form. The module-level helpers
above the class check the arguments of its methods; they read metadata only (types, shapes,
dtypes, devices), so none of them synchronises a CUDA device.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Generic, cast

import numpy as np

from .._internal.angles import angle_deg
from .._internal.backend import (
    ArrayT,
    amax,
    argmax,
    astype,
    cat,
    expand_batch,
    follow,
    freeze,
    is_floating,
    is_torch,
    namespace,
    promote,
    result_dtype,
    take_along,
    to_host,
    to_like,
    xp_of,
)
from .._internal.backend import stack as stack_arrays
from .._internal.checks import (
    as_float,
    check_bool,
    check_broadcast,
    check_finite,
    check_int,
    check_normal_offset,
    check_point_normal,
    check_real,
    check_shape,
    check_transform,
    check_unit_length,
    full_range,
)
from .._internal.optional import require_torch
from ..errors import (
    ArgumentTypeError,
    DegenerateInputError,
    InvalidArgumentError,
    NonFiniteInputError,
    ShapeError,
)
from ..options import value_checks_enabled

if TYPE_CHECKING:
    import torch

__all__ = ["Plane"]


def _dot(a: Any, b: Any) -> Any:
    return (a * b).sum(axis=-1)


def _normalize(normal: Any, func: str, name: str = "normal") -> Any:
    """Divide by the norm; zero vectors raise :class:`DegenerateInputError`.

    The zero test reads the values (skipped while value checks are off: a zero normal then
    gives NaN).
    """
    xp = namespace(func, normal)
    scale = amax(xp.abs(normal), -1, keepdims=True)
    if value_checks_enabled() and bool((~(scale > 0)).any()):
        raise DegenerateInputError(
            f"{func}: `{name}` must be non-zero; got a vector whose largest component is 0"
        )
    # Scale first so that tiny or huge normals do not under/overflow in the squared norm.
    with np.errstate(divide="ignore", invalid="ignore"):  # only reached unchecked: NaN out
        unit = normal / scale
        norm = xp.sqrt(_dot(unit, unit))[..., None]
        return unit / norm, norm[..., 0] * scale[..., 0]


def _normalize_checked(n: Any, d: Any) -> tuple[Any, Any]:
    """Unit normals and offsets ``d / |n|``, with every value check of ``Plane`` in one read.

    Finite normals and offsets, non-zero normals and an offset that stays finite once a tiny
    normal is scaled to unit length are folded into one boolean, so that building a plane from
    CUDA tensors synchronises once; the checks run one by one, for their messages, only when
    that boolean is false.
    """
    xp = xp_of(n)
    scale = amax(xp.abs(n), -1, keepdims=True)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        unit = n / scale
        norm = xp.sqrt(_dot(unit, unit))[..., None]
        unit, norm = unit / norm, norm[..., 0] * scale[..., 0]
        off = d / norm
    ok = xp.isfinite(unit).all() & xp.isfinite(off).all()  # NaN/inf/zero n, NaN/inf/overflow d
    if bool(ok):
        return unit, off
    check_finite(n, "Plane", "normal")
    check_finite(d, "Plane", "offset")
    _normalize(n, "Plane")  # raises on a zero normal
    msg = "`offset` overflows once the tiny `normal` is scaled to unit length"
    raise NonFiniteInputError(f"Plane: {msg}; scale both, or use Plane.from_unit")


def _as_f64(x: Any) -> Any:
    return np.asarray(x, dtype=np.float64)


def _set(obj: Any, unit: Any, off: Any, batch: tuple[int, ...] | None) -> None:
    """Store normals and offsets: broadcast to ``batch``, read-only numpy or contiguous torch."""
    if batch is not None:
        xp = xp_of(unit)
        unit, off = xp.broadcast_to(unit, (*batch, 3)), xp.broadcast_to(off, batch)
    object.__setattr__(obj, "normal", freeze(unit))
    object.__setattr__(obj, "offset", freeze(off))


#: Largest number of normal components printed in full (8 planes of 3): more are summarised.
SUMMARY_THRESHOLD = 24


#: Planes shown at each end of a summarised axis.
EDGE_ITEMS = 3


def _values(x: Any, indent: int) -> str:
    # repr reads values by definition: a CUDA tensor is copied to the host here, never in checks
    a = to_host(x, widen_half=True)
    text = np.array2string(
        a, separator=" ", threshold=SUMMARY_THRESHOLD, edgeitems=EDGE_ITEMS, prefix=" " * indent
    )
    return text


def plane_repr(normal: Any, offset: Any) -> str:
    """``Plane(normal=..., offset=...)`` for one plane, or the batch form described above."""
    if len(offset.shape) == 0:
        return (
            f"Plane(normal={to_host(normal, widen_half=True)}, "
            f"offset={float(to_host(offset, widen_half=True))!r})"
        )
    shape = tuple(offset.shape)
    if is_torch(normal):
        meta = f"dtype={normal.dtype}, backend=torch, device={normal.device}"
        if normal.requires_grad or offset.requires_grad:
            meta += ", requires_grad=True"
    else:
        meta = f"dtype={normal.dtype}, backend=numpy"
    pad = " " * len("Plane(")
    n_txt = _values(normal, len(pad) + len("normal="))
    d_txt = _values(offset, len(pad) + len("offset="))
    return f"Plane(shape={shape}, {meta},\n{pad}normal={n_txt},\n{pad}offset={d_txt})"


def check_plane_dtype(p: Any, func: str, name: str) -> None:
    """A Plane's arrays must be real floating (complex planes exist only unchecked)."""
    if not is_floating(p.normal) or not is_floating(p.offset):
        raise ArgumentTypeError(
            f"{func}: `{name}` must hold real floating normals and offsets; got dtype "
            f"{p.normal.dtype}"
        )


def check_other(self: Any, other: Any, func: str, name: str = "other") -> tuple[int, ...]:
    """``other`` must be a Plane of ``self``'s backend whose batch broadcasts; the broadcast."""
    cls = type(self)
    if not isinstance(other, cls):
        raise ArgumentTypeError(
            f"{func}: `{name}` must be a Plane; got {type(other).__name__}. Build one with "
            "Plane(normal, offset) or Plane.from_equation(equation) to compare arrays"
        )
    check_plane_dtype(other, func, name)
    namespace(func, self.normal, other.normal, names=("self", name))
    if is_torch(self.normal) and self.normal.device != other.normal.device:
        raise ArgumentTypeError(
            f"{func}: `{name}` is on {other.normal.device} but the planes are on "
            f"{self.normal.device}"
        )
    return check_broadcast(func, self.shape, **{name: other.shape})


def parse_shape(shape: tuple[Any, ...], size: int, func: str) -> tuple[int, ...]:
    """The new batch shape of ``reshape(*shape)``: ints (one ``-1`` allowed) of product ``size``."""
    items: Any = shape
    if len(shape) == 1 and isinstance(shape[0], np.ndarray) and shape[0].ndim == 1:
        shape = (tuple(shape[0].tolist()),)  # reshape(np.array([2, 2])), as numpy takes it
    if len(shape) == 1 and not isinstance(shape[0], int | np.integer):
        if not isinstance(shape[0], Sequence) or isinstance(shape[0], str):
            raise ArgumentTypeError(
                f"{func}: `shape` must be integers or a sequence of integers; got "
                f"{type(shape[0]).__name__} {shape[0]!r}"
            )
        items = shape[0]
    sh = tuple(check_int(s, func, "shape", low=-1) for s in items)
    unknown = sh.count(-1)
    known = math.prod(s for s in sh if s != -1)
    fits = known == size if unknown == 0 else unknown == 1 and known > 0 and size % known == 0
    if not fits:
        raise ShapeError(
            f"{func}: `shape` {sh} does not hold the {size} plane(s) of the batch (at most one "
            "-1 is allowed)"
        )
    if unknown:
        sh = tuple(size // known if s == -1 else s for s in sh)
    return sh


def check_tolerance(value: Any, func: str, name: str) -> float:
    """A real number ``>= 0`` (``inf`` allowed: no limit); not a bool, not NaN."""
    if isinstance(value, bool | np.bool_) or not isinstance(
        value, int | float | np.integer | np.floating
    ):
        raise ArgumentTypeError(
            f"{func}: `{name}` must be a number >= 0; got {type(value).__name__} {value!r}"
        )
    x = float(value)
    if not x >= 0.0:  # NaN fails too
        raise InvalidArgumentError(f"{func}: `{name}` must be >= 0; got {value!r}")
    return x


def check_axis(axis: Any, ndim: int, func: str) -> int:
    """An axis index in ``[-ndim, ndim)``, made non-negative."""
    a = check_int(axis, func, "axis", low=-ndim, high=ndim - 1)
    return a + ndim if a < 0 else a


def check_planes_seq(planes: Any, func: str, cls: type) -> list[Any]:
    """A sequence (list, tuple) of Planes of one backend, device and real dtype."""
    if not isinstance(planes, Sequence) or isinstance(planes, str | bytes):
        raise ArgumentTypeError(
            f"{func}: `planes` must be a list or tuple of Planes; got {type(planes).__name__}"
        )
    for i, p in enumerate(planes):
        if not isinstance(p, cls):
            raise ArgumentTypeError(
                f"{func}: `planes` must hold only Planes; item {i} is {type(p).__name__}"
            )
        check_plane_dtype(p, func, "planes")
    items = list(planes)
    if items:
        names = [f"planes[{i}]" for i in range(len(items))]
        namespace(func, *(p.normal for p in items), names=names)
        if is_torch(items[0].normal) and len({p.normal.device for p in items}) > 1:
            devices = sorted({str(p.normal.device) for p in items})
            raise ArgumentTypeError(f"{func}: `planes` are on several devices: {devices}")
    return items


def numpy_float_dtype(dtype: Any, func: str) -> np.dtype[Any]:
    """``dtype`` as a numpy floating dtype (``np.float32``, ``"float64"``, ...)."""
    if isinstance(dtype, bool) or not isinstance(dtype, str | type | np.dtype):
        raise ArgumentTypeError(
            f"{func}: `dtype` must be a numpy floating dtype such as np.float32; got "
            f"{type(dtype).__name__} {dtype!r}"
        )
    try:
        dt = np.dtype(dtype)
    except TypeError:
        raise ArgumentTypeError(
            f"{func}: `dtype` must be a numpy floating dtype such as np.float32; got {dtype!r}"
        ) from None
    if not np.issubdtype(dt, np.floating):
        raise ArgumentTypeError(f"{func}: `dtype` must be a floating dtype; got {dt}")
    return dt


def torch_target(device: Any, dtype: Any, func: str, torch: Any) -> tuple[Any, Any]:
    """Checked ``(device, dtype)`` for torch (metadata only).

    ``device``: a string, an index or a ``torch.device`` (or None); ``dtype``: a floating
    ``torch.dtype`` (or None).
    """
    dev = None
    if device is not None:
        ok_kind = isinstance(device, str | torch.device) or (
            isinstance(device, int) and not isinstance(device, bool)
        )
        if not ok_kind:
            raise ArgumentTypeError(
                f"{func}: `device` must be a string such as 'cpu' or 'cuda:0', a device index or "
                f"a torch.device; got {type(device).__name__} {device!r}"
            )
        try:
            dev = torch.device(device)
        except (RuntimeError, ValueError, TypeError) as err:
            msg = f"{func}: `device` {device!r} is not a device: {err}"
            raise InvalidArgumentError(msg) from None
    if dtype is not None and not (isinstance(dtype, torch.dtype) and dtype.is_floating_point):
        raise ArgumentTypeError(
            f"{func}: `dtype` must be a floating torch.dtype such as torch.float32; got "
            f"{type(dtype).__name__} {dtype!r}"
        )
    return dev, dtype


def place(arrays: Sequence[Any], device: Any, dtype: Any, func: str, torch: Any) -> list[Any]:
    """``arrays`` (tensors or numpy) as tensors on ``device`` in ``dtype``.

    numpy arrays are copied into new tensors. A device that exists in name but not on this
    machine (``'cuda'`` without a GPU) is an :class:`InvalidArgumentError` naming ``device``.
    """
    try:
        return [
            a.to(device=device, dtype=dtype)
            if is_torch(a)
            else torch.tensor(a, device=device, dtype=dtype)
            for a in arrays
        ]
    except (RuntimeError, AssertionError) as err:  # torch: no such device here (CUDA absent)
        first = " ".join(str(err).split())[:200]
        raise InvalidArgumentError(f"{func}: cannot use `device` {device!r}: {first}") from None


def _check_to_batch(x: Any, batch: tuple[int, ...], func: str, name: str) -> None:
    """Vectors ``(..., 3)`` whose batch broadcasts *to* the planes' (it must not grow it)."""
    try:
        ok = tuple(np.broadcast_shapes(tuple(x.shape[:-1]), batch)) == batch
    except ValueError:
        ok = False
    if not ok:
        raise ShapeError(
            f"{func}: `{name}` of shape {tuple(x.shape)} does not broadcast to the batch shape "
            f"{batch} of the planes"
        )


def _canonical_by(self: Plane[Any], ref: Any, func: str, name: str) -> Plane[Any]:
    """:meth:`Plane.canonical` with a checked reference array (or None)."""
    n = self.normal
    xp = namespace(func, n)
    comp = take_along(n, argmax(xp.abs(n), -1)[..., None], -1)[..., 0]
    sign = astype(xp.where(comp < 0, -1.0, 1.0), n.dtype)
    if ref is not None:
        _check_to_batch(ref, self.shape, func, name=name)
        proj = _dot(n, astype(ref, n.dtype))
        sign = astype(xp.where(proj > 0, 1.0, xp.where(proj < 0, -1.0, sign)), n.dtype)
        sign = xp.broadcast_to(sign, self.shape) if sign.shape != self.shape else sign
    return self.from_unit(n * sign[..., None], self.offset * sign, validate=False)


@dataclass(frozen=True, eq=False, slots=True, init=False)
class Plane(Generic[ArrayT]):
    r"""A batch of planes :math:`\{x : n \cdot x + d = 0\}` with unit normals.

    **The offset is divided by |normal|.** ``Plane(n, d)`` reads ``n·x + d = 0`` for any
    non-zero ``n``: it stores ``n / |n|`` and ``d / |n|``, so the set of points is unchanged
    but the stored offset is ``d`` only when ``|n| = 1``. ``Plane([0, 0, 2], -2)`` is the plane
    ``z = 1`` with offset ``-1``. When ``n`` is already a unit vector and ``d`` a distance (for
    example in metres) that must be kept exactly, use :meth:`Plane.from_unit`.

    numpy arrays are copied and made read-only; torch tensors are kept as given (treat them as
    immutable). ``(n, d)`` and ``(-n, -d)`` describe the same set of points: every comparison in
    symplane is sign-invariant.

    **Comparing planes**: ``a == b`` (and ``!=``) between planes raises
    :class:`~symplane.errors.ArgumentTypeError` (a ``TypeError``), whose message points here: it
    never silently compares identities or values. Compare values with
    ``a.isclose(b, angle_tol_deg=..., offset_tol=...)`` (sign-invariant, element-wise) or
    compare ``a.normal`` and ``a.offset`` as arrays. Planes are not hashable.

    Parameters
    ----------
    normal : array_like or torch.Tensor
        Normal vectors, not necessarily unit length (the offset is divided by their length).
    offset : array_like or torch.Tensor
        Offsets ``d`` of ``n·x + d = 0``; broadcast against ``normal.shape[:-1]``.

    Attributes
    ----------
    normal : ndarray or Tensor
        Unit normals.
    offset : ndarray or Tensor
        Offsets: the signed distance of the origin to the plane is ``offset``.

    Shapes
    ------
    - ``normal``: ``(..., 3)``
    - ``offset``: ``(...)`` (broadcastable)
    - ``Plane.shape``: the broadcast batch shape ``(...)``

    Raises
    ------
    ShapeError
        If ``normal`` does not end in an axis of size 3, or the shapes do not broadcast.
    DegenerateInputError
        If a normal is zero.
    NonFiniteInputError
        If an entry is NaN or infinite.
    ArgumentTypeError
        If ``normal`` and ``offset`` mix numpy arrays and torch tensors, or are not real numbers
        (also a :class:`TypeError`).

    Notes
    -----
    The finiteness and zero-normal checks read the values (a device synchronisation on CUDA);
    :func:`symplane.options.value_checks` turns them off.

    Examples
    --------
    >>> import numpy as np
    >>> from symplane import Plane
    >>> p = Plane([0.0, 0.0, 2.0], -2.0)   # 2z - 2 = 0, i.e. z = 1
    >>> p.normal, p.offset
    (array([0., 0., 1.]), array(-1.))
    >>> p.signed_distance([[0.0, 0.0, 3.0]])
    array([2.])
    >>> planes = Plane(np.eye(3), [0.0, 1.0, 2.0])   # a batch of three planes
    >>> planes.shape
    (3,)
    >>> planes[1]
    Plane(normal=[0. 1. 0.], offset=1.0)
    """

    normal: ArrayT
    offset: ArrayT

    def __init__(self, normal: Any, offset: Any) -> None:
        n, d, batch = check_normal_offset(normal, offset, "Plane", finite=False)
        if not value_checks_enabled():
            unit, norm = _normalize(n, "Plane")
            with np.errstate(over="ignore", invalid="ignore"):
                off = d / norm
        else:
            unit, off = _normalize_checked(n, d)
        _set(self, unit, off, batch=batch)

    @classmethod
    def from_unit(cls, normal: Any, offset: Any, *, validate: bool = True) -> Plane[Any]:
        """Build planes whose normals already have unit length, keeping the offsets as given.

        ``Plane(n, d)`` divides ``d`` by ``|n|`` (it reads ``n·x + d = 0`` for any ``n``).
        When ``d`` is already a distance (metres) and ``n`` a unit vector, this constructor keeps
        ``d`` exactly: it only removes the rounding in ``|n|``.

        Parameters
        ----------
        normal : array_like or Tensor
            Unit normals.
        offset : array_like or Tensor
            Signed distances of the origin to the planes, used unchanged.
        validate : bool, default True
            Check shapes, finiteness and ``| |n| - 1 | <= 1e-6`` (``1e-3`` in float32). With
            ``False`` nothing is checked and nothing is copied to the host, so building planes
            from CUDA tensors never synchronises with the device; the caller promises unit,
            finite normals of shape ``(..., 3)`` and offsets of the batch shape.

        Returns
        -------
        Plane

        Shapes
        ------
        - ``normal``: ``(..., 3)``
        - ``offset``: ``(...)`` (broadcastable when validated, exactly ``(...)`` otherwise)

        Raises
        ------
        DegenerateInputError
            If ``validate`` and a normal is not of unit length.
        ShapeError, NonFiniteInputError
            As for `Plane`, when ``validate``.

        Examples
        --------
        >>> from symplane import Plane
        >>> Plane.from_unit([0.0, 0.0, 1.0], -2.0).offset
        array(-2.)
        >>> Plane([0.0, 0.0, 2.0], -2.0).offset   # the general constructor rescales
        array(-1.)
        """
        validate = check_bool(validate, "Plane.from_unit", "validate")
        obj = object.__new__(cls)
        if not validate:
            # Lists, tuples and Python numbers become arrays (the float64 default, or the
            # normals' kind, dtype and device for an offset); arrays and tensors keep theirs.
            n = normal if is_torch(normal) or isinstance(normal, np.ndarray) else _as_f64(normal)
            d = offset if is_torch(offset) or isinstance(offset, np.ndarray) else to_like(offset, n)
            _set(obj, n + 0.0, d + 0.0, batch=None)  # + 0.0: no negative zeros
            return obj
        n, d, batch = check_normal_offset(normal, offset, "Plane.from_unit")
        norm = check_unit_length(n, "Plane.from_unit")
        _set(obj, n / norm[..., None], d + 0.0, batch=batch)
        return obj

    # ----------------------------------------------------------------- constructors
    @classmethod
    def from_point_normal(cls, point: Any, normal: Any) -> Plane[Any]:
        """The plane through ``point`` with normal ``normal``.

        Parameters
        ----------
        point, normal : array_like or Tensor
            A point on the plane and a (not necessarily unit) normal.

        Shapes
        ------
        - ``point``, ``normal``: ``(..., 3)``, broadcast against each other.

        Examples
        --------
        >>> Plane.from_point_normal([1.0, 2.0, 3.0], [0.0, 0.0, 5.0])
        Plane(normal=[0. 0. 1.], offset=-3.0)
        """
        func = "Plane.from_point_normal"
        p, n = check_point_normal(point, normal, func)
        unit, _ = _normalize(n, func)
        return cls(unit, -_dot(unit, p))

    @classmethod
    def from_equation(cls, equation: Any) -> Plane[Any]:
        """The plane ``a x + b y + c z + e = 0`` from its coefficients ``(a, b, c, e)``.

        Shapes
        ------
        - ``equation``: ``(..., 4)``

        Examples
        --------
        >>> Plane.from_equation([0.0, 3.0, 4.0, 10.0])
        Plane(normal=[0.  0.6 0.8], offset=2.0)
        """
        func = "Plane.from_equation"
        eq = as_float(equation, func, "equation")
        check_shape(eq, func, "equation", spec="(..., 4)", trailing=(4,))
        return cls(eq[..., :3], eq[..., 3])

    # ----------------------------------------------------------------- properties
    @property
    def shape(self) -> tuple[int, ...]:
        """The batch shape ``(...)``."""
        return tuple(self.offset.shape)

    @property
    def ndim(self) -> int:
        """The number of batch dimensions."""
        return len(self.shape)

    @property
    def dtype(self) -> Any:
        """The floating dtype of the normals and offsets."""
        return self.normal.dtype

    @property
    def equation(self) -> ArrayT:
        """The coefficients ``(n_x, n_y, n_z, d)``, shape ``(..., 4)``.

        Examples
        --------
        >>> Plane([0.0, 0.0, 1.0], 2.0).equation
        array([0., 0., 1., 2.])
        """
        return cast(ArrayT, cat([self.normal, self.offset[..., None]], -1))

    @property
    def origin_point(self) -> ArrayT:
        """The point of the plane closest to the origin, ``-d n``, shape ``(..., 3)``.

        Examples
        --------
        >>> Plane([0.0, 0.0, 1.0], 2.0).origin_point
        array([-0., -0., -2.])
        """
        out: Any = -self.offset[..., None] * self.normal
        return cast(ArrayT, out)

    # ----------------------------------------------------------------- geometry
    def _coerce_points(self, points: Any, func: str, name: str = "points") -> Any:
        xp = namespace(func, self.normal, points, names=("self", name))
        p = as_float(points, func, name, xp=xp, like=self.normal)
        check_shape(p, func, name, spec="(..., 3)", trailing=(3,))
        if is_torch(p) and p.device != self.normal.device:
            raise ArgumentTypeError(
                f"{func}: `{name}` is on {p.device} but the planes are on {self.normal.device}"
            )
        return p

    def _batch_nd(self, points: Any, extra: int) -> tuple[Any, Any]:
        """Normals/offsets reshaped to broadcast against points with ``extra`` point axes."""
        n, d = follow(points, self.normal, self.offset)
        if self.ndim:
            n = expand_batch(n, extra, vector=True)
            d = expand_batch(d, extra, vector=False)
        return n, d

    def signed_distance(self, points: Any) -> Any:
        """Signed distance ``n·x + d`` of points to the planes (positive on the normal's side).

        Parameters
        ----------
        points : array_like or Tensor
            Points; the plane batch dims broadcast against the points' batch dims.

        Returns
        -------
        ndarray or Tensor
            The signed distances.

        Shapes
        ------
        - ``points``: ``(..., N, 3)``; a single (unbatched) plane also takes any ``(..., 3)``.
        - return: ``(..., N)``

        Examples
        --------
        >>> Plane([0.0, 0.0, 1.0], -1.0).signed_distance([[0, 0, 0], [0, 0, 3]])
        array([-1.,  2.])
        """
        p = self._coerce_points(points, "Plane.signed_distance")
        n, d = self._batch_nd(p, 1)
        return full_range(lambda x, c: _dot(x, n) + c, p, d, func="Plane.signed_distance")

    def project(self, points: Any) -> Any:
        """Orthogonal projection of points onto the planes, ``x - (n·x + d) n``.

        Shapes
        ------
        - ``points``: ``(..., N, 3)``; return: ``(..., N, 3)``

        Examples
        --------
        >>> Plane([0.0, 0.0, 1.0], -1.0).project([[2.0, 3.0, 5.0]])
        array([[2., 3., 1.]])
        """
        p = self._coerce_points(points, "Plane.project")
        n, d = self._batch_nd(p, 1)
        return full_range(
            lambda x, c: x - (_dot(x, n) + c)[..., None] * n, p, d, func="Plane.project"
        )

    def reflect(self, points: Any) -> Any:
        """Mirror points across the planes, ``x - 2 (n·x + d) n``.

        See :func:`symplane.reflect`.

        Shapes
        ------
        - ``points``: ``(..., N, 3)``; return: ``(..., N, 3)``

        Examples
        --------
        >>> Plane([1.0, 0.0, 0.0], 0.0).reflect([[2.0, 3.0, 5.0]])
        array([[-2.,  3.,  5.]])
        """
        p = self._coerce_points(points, "Plane.reflect")
        n, d = self._batch_nd(p, 1)
        # infinite points: inf - inf is NaN, not a warning (full_range evaluates under errstate)
        return full_range(
            lambda x, c: x - 2.0 * (_dot(x, n) + c)[..., None] * n, p, d, func="Plane.reflect"
        )

    # ----------------------------------------------------------------- sign handling
    def flipped(self) -> Plane[ArrayT]:
        """The same planes with the opposite orientation, ``(-n, -d)``.

        Examples
        --------
        >>> Plane([0.0, 0.0, 1.0], 2.0).flipped()
        Plane(normal=[ 0.  0. -1.], offset=-2.0)
        """
        return self.from_unit(-self.normal, -self.offset, validate=False)

    # ---------------------------------------------------------------- orientation
    def canonical(self, *, reference: Any = None) -> Plane[Any]:
        """The same planes, oriented by a deterministic sign rule.

        Without ``reference``, the largest-magnitude component of each normal is made positive
        (ties broken by the lowest index). With ``reference`` (a direction, ``(..., 3)``), each
        normal is oriented so that ``n·reference > 0``; normals orthogonal to the reference
        fall back to the component rule.

        Examples
        --------
        >>> from symplane import Plane
        >>> Plane([0.0, -1.0, 0.5], 3.0).canonical()
        Plane(normal=[ 0.         0.89442719 -0.4472136 ], offset=-2.6832815729997477)
        >>> Plane([0.0, -1.0, 0.5], 3.0).canonical(reference=[0, 0, 1])
        Plane(normal=[ 0.         -0.89442719  0.4472136 ], offset=2.6832815729997477)
        """
        func = "Plane.canonical"
        ref = None if reference is None else self._coerce_points(reference, func, "reference")
        return _canonical_by(self, ref, func, name="reference")

    def oriented_toward(
        self: Plane[Any], point: Any, *, atol: float = 0.0, tie_direction: Any = (1.0, 0.0, 0.0)
    ) -> Plane[Any]:
        """The same planes, each oriented so that ``point`` lies on its positive side.

        A plane and its flip ``(-n, -d)`` are the same set of points; a signed-distance map is
        defined only once a sign is chosen. This rule picks the sign a *viewer at* ``point``
        can determine: ``n·point + d > 0``. For SDF targets in a camera frame (``point`` the
        camera centre, the origin), the signed distance of every pixel then measures how far it
        is from the plane *towards the camera's side*, whatever sign the annotation stored.

        A plane that passes within ``atol`` of ``point`` (for example a facade's symmetry plane
        seen exactly head-on) has no viewer side; it is oriented by ``tie_direction`` instead:
        ``n·tie_direction > 0`` (default the camera's x axis, so the normal points to the
        image's right), with :meth:`canonical`'s largest-component rule when ``n`` is also
        orthogonal to ``tie_direction``.

        Parameters
        ----------
        point : array_like or Tensor
            The viewpoint; broadcasts against the plane batch.
        atol : float
            Distance below which ``point`` counts as on the plane (in the points' unit).
        tie_direction : array_like or Tensor
            Direction used for planes through ``point``.

        Returns
        -------
        Plane
            The same planes, signs chosen; ``signed_distance(point) >= -atol`` everywhere.

        Shapes
        ------
        - ``point``: ``(..., 3)`` broadcasting against the batch; ``tie_direction``: ``(3,)``
          or ``(..., 3)``; return: the batch shape

        Raises
        ------
        InvalidArgumentError
            If ``atol`` is negative or not finite.
        ShapeError
            If ``point`` or ``tie_direction`` is not ``(..., 3)`` or does not broadcast to the
            batch shape.

        Examples
        --------
        >>> from symplane import Plane
        >>> p = Plane([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]], [-2.0, 0.0])
        >>> p = p.oriented_toward([0.0, 0.0, 0.0])
        >>> p.normal.tolist(), p.offset.tolist()
        ([[-0.0, -0.0, -1.0], [1.0, 0.0, 0.0]], [2.0, 0.0])
        """
        func = "Plane.oriented_toward"
        atol = check_real(atol, func, "atol", low=0.0)
        n = self.normal
        xp = namespace(func, n, point, tie_direction, names=("self", "point", "tie_direction"))
        p = self._coerce_points(point, func, "point")
        tie_ref = self._coerce_points(tie_direction, func, "tie_direction")
        _check_to_batch(p, self.shape, func, name="point")
        sd = _dot(n, astype(p, n.dtype)) + self.offset
        tie = _canonical_by(self, tie_ref, func, name="tie_direction")
        on_plane = xp.abs(sd) <= atol
        tie_sign = (tie.normal * n).sum(-1)  # ±1: the tie rule's sign relative to n
        side = 1.0 - 2.0 * astype(sd < 0, n.dtype)
        sign = xp.where(on_plane, tie_sign, side)
        sign = xp.broadcast_to(sign, self.shape)
        return self.from_unit(n * sign[..., None], self.offset * sign, validate=False)

    # ----------------------------------------------------------------- transforms
    def transform(self, rotation: Any, translation: Any, scale: Any = 1.0) -> Plane[ArrayT]:
        """The planes moved by the similarity ``x' = s R x + t``.

        A point ``x`` on the plane maps to ``x'`` on the returned plane, whose normal is ``R n``
        and offset ``s d - (R n)·t``.

        Parameters
        ----------
        rotation : array_like or Tensor
            Orthogonal matrices ``R`` (a reflection, det = -1, is allowed).
        translation : array_like or Tensor
            Translations ``t``.
        scale : float or array_like, optional
            Positive scale factors ``s``.

        Shapes
        ------
        - ``rotation``: ``(..., 3, 3)``; ``translation``: ``(..., 3)``; ``scale``: ``(...)``
        - batch dims broadcast against ``Plane.shape``.

        Raises
        ------
        ShapeError
            On wrong shapes.
        DegenerateInputError
            If ``rotation`` is not orthogonal or ``scale`` is not positive.

        Examples
        --------
        >>> import numpy as np
        >>> rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])   # 90° about z
        >>> Plane([1.0, 0.0, 0.0], -1.0).transform(rot, [0.0, 0.0, 0.0], 2.0)     # x = 1 -> y = 2
        Plane(normal=[0. 1. 0.], offset=-2.0)
        """
        func = "Plane.transform"
        r, t, s = check_transform(rotation, translation, scale, func=func, like=self.normal)
        xp = namespace(func, r)
        # numpy promotes the scale too (a Python scale is float64); torch casts it to the others'.
        operands = (self.normal, r, t, s) if xp is np else (self.normal, r, t)
        dtype = result_dtype(*operands)
        r, t, s, n, d = (astype(a, dtype) for a in (r, t, s, self.normal, self.offset))
        n_new = (r @ n[..., None])[..., 0]
        d_new = s * d - _dot(n_new, t)
        # Renormalise to remove the rounding of R (keeps |n| = 1 to the last bit).
        n_new = n_new / xp.sqrt(_dot(n_new, n_new))[..., None]
        shape: tuple[int, ...] = tuple(
            xp.broadcast_shapes(tuple(n_new.shape[:-1]), tuple(d_new.shape))
        )
        return self.from_unit(
            xp.broadcast_to(n_new, (*shape, 3)), xp.broadcast_to(d_new, shape), validate=False
        )

    # ----------------------------------------------------------------- comparisons
    def angle_to(self, other: Plane[Any]) -> Any:
        """Angle between the planes' normals in degrees, sign-invariant, in ``[0, 90]``.

        Computed as ``atan2(|n1 × n2|, |n1·n2|)``, which keeps full precision for small angles
        (unlike ``arccos``).

        Parameters
        ----------
        other : Plane
            Planes of the same backend whose batch shape broadcasts against this one.

        Raises
        ------
        ArgumentTypeError
            If ``other`` is not a Plane (an array of normals or equations is refused: build a
            Plane from it), or mixes numpy and torch with ``self``.
        ShapeError
            If the batch shapes do not broadcast.

        Shapes
        ------
        - return: the broadcast of both batch shapes.

        Examples
        --------
        >>> a = Plane([1.0, 0.0, 0.0], 0.0)
        >>> float(a.angle_to(Plane([-1.0, 1.0, 0.0], 5.0)))
        45.0
        >>> float(a.angle_to(a.flipped()))
        0.0
        """
        check_other(self, other, "Plane.angle_to")
        return angle_deg(*promote(self.normal, other.normal))

    def offset_difference(self, other: Plane[Any]) -> Any:
        """Absolute difference of offsets after aligning the normals' signs.

        Parameters
        ----------
        other : Plane
            As for :meth:`angle_to`.

        Raises
        ------
        ArgumentTypeError, ShapeError
            As for :meth:`angle_to`.

        Shapes
        ------
        - return: the broadcast of both batch shapes.

        Examples
        --------
        >>> float(Plane([0, 0, 1.0], 1.0).offset_difference(Plane([0, 0, -1.0], -1.5)))
        0.5
        """
        check_other(self, other, "Plane.offset_difference")
        # in the common dtype: a sign built from a torch bool is float32, and a 0-d float64
        # offset times a float32 batch would be rounded to float32
        n1, n2, d1, d2 = promote(self.normal, other.normal, self.offset, other.offset)
        aligned = xp_of(n1).where(_dot(n1, n2) >= 0, d2, -d2)
        return abs(d1 - aligned)

    def isclose(
        self,
        other: Plane[Any],
        *,
        angle_tol_deg: float = 1e-6,
        offset_tol: float = 1e-9,
        **unknown: Any,
    ) -> Any:
        """Element-wise, sign-invariant closeness test.

        Two planes are close if their normals are within ``angle_tol_deg`` degrees (up to sign)
        and, after aligning the signs, their offsets differ by at most ``offset_tol``. This is
        the way to compare planes (``==`` between planes raises a ``TypeError`` pointing here).

        Parameters
        ----------
        other : Plane
            As for :meth:`angle_to`.
        angle_tol_deg : float
            Largest angle between the normals, in degrees, ``>= 0``.
        offset_tol : float
            Largest difference of the (sign-aligned) offsets, in the offsets' unit, ``>= 0``.
        **unknown
            Refused with an error that names the accepted keywords: numpy's ``atol`` and
            ``rtol`` have no meaning for planes (an angle and a distance are compared).

        Raises
        ------
        ArgumentTypeError
            If ``other`` is not a Plane, a tolerance is not a number, or another keyword (such
            as ``atol``) is given.
        InvalidArgumentError
            If a tolerance is negative or NaN.
        ShapeError
            If the batch shapes do not broadcast.

        Shapes
        ------
        - return: a boolean array of the broadcast of both batch shapes.

        Examples
        --------
        >>> a = Plane([0.0, 0.0, 1.0], 1.0)
        >>> bool(a.isclose(a.flipped()))
        True
        >>> bool(a.isclose(Plane([0.0, 0.01, 1.0], 1.0), angle_tol_deg=1.0, offset_tol=1e-3))
        True
        """
        func = "Plane.isclose"
        if unknown:
            raise ArgumentTypeError(
                f"{func}: isclose() takes angle_tol_deg= and offset_tol=; got "
                f"{', '.join(sorted(unknown))}"
            )
        angle_tol_deg = check_tolerance(angle_tol_deg, func, "angle_tol_deg")
        offset_tol = check_tolerance(offset_tol, func, "offset_tol")
        check_other(self, other, func)
        return (self.angle_to(other) <= angle_tol_deg) & (
            self.offset_difference(other) <= offset_tol
        )

    def __eq__(self, other: object) -> bool:
        """``plane == plane`` raises :class:`~symplane.errors.ArgumentTypeError` (a ``TypeError``).

        Planes compare by tolerance, not bit for bit, and a batch has no single truth value, so
        there is no meaningful ``==``: use :meth:`isclose` (sign-invariant, element-wise), or
        compare ``normal`` and ``offset`` directly. Comparing with anything that is not a
        ``Plane`` (``plane == None``) is ``False``; ``x in [plane]`` still finds the same object.
        """
        if isinstance(other, Plane):
            raise ArgumentTypeError(
                "Plane == Plane is not defined (planes compare by tolerance): use "
                "a.isclose(b, angle_tol_deg=..., offset_tol=...), or compare .normal and .offset"
            )
        return NotImplemented

    def __ne__(self, other: object) -> bool:
        """``plane != plane`` raises like ``==`` (see :meth:`__eq__`)."""
        if isinstance(other, Plane):
            self.__eq__(other)
        return NotImplemented

    # No hash: ``set(planes)`` would look like a deduplication, which it is not.
    __hash__ = None  # type: ignore[assignment]

    # ----------------------------------------------------------------- containers
    def __getitem__(self, index: Any) -> Plane[ArrayT]:
        if not self.ndim:
            raise IndexError("Plane: a single (unbatched) plane cannot be indexed")
        d = self.offset[index]
        xp = xp_of(self.normal)
        # Index the batch axes only: move the component axis out of the way and back.
        idx: tuple[Any, ...] = index if isinstance(index, tuple) else (index,)
        n = xp.moveaxis(xp.moveaxis(self.normal, -1, 0)[(slice(None), *idx)], 0, -1)
        return self.from_unit(n, d, validate=False)

    def __len__(self) -> int:
        if not self.ndim:
            raise ArgumentTypeError("Plane: len() of a single (unbatched) plane")
        return int(self.shape[0])

    def __iter__(self) -> Any:
        for i in range(len(self)):
            yield self[i]

    # ------------------------------------------------------- batching and backends
    def reshape(self, *shape: int | Sequence[int]) -> Plane[Any]:
        """The same planes with a new batch shape (integers or one sequence; one may be ``-1``).

        Raises
        ------
        ArgumentTypeError
            If a size is not an integer.
        ShapeError
            If the new shape does not hold exactly the planes of the batch.

        Examples
        --------
        >>> import numpy as np
        >>> from symplane import Plane
        >>> Plane(np.eye(3)[[0, 1, 2, 0]], np.zeros(4)).reshape(2, 2).shape
        (2, 2)
        """
        sh = parse_shape(shape, math.prod(self.shape), "Plane.reshape")
        return self.from_unit(self.normal.reshape(*sh, 3), self.offset.reshape(sh), validate=False)

    @classmethod
    def stack(cls, planes: Sequence[Plane[Any]], axis: int = 0) -> Plane[Any]:
        """Stack planes of equal batch shape along a new batch axis.

        An empty sequence gives an empty numpy batch of shape ``(0,)``.

        Raises
        ------
        ArgumentTypeError
            If ``planes`` is not a list or tuple of Planes of one backend and device, or
            ``axis`` is not an integer.
        ShapeError
            If the batch shapes differ.
        InvalidArgumentError
            If ``axis`` is out of range.

        Examples
        --------
        >>> from symplane import Plane
        >>> Plane.stack([Plane([1.0, 0, 0], 0.0), Plane([0, 1.0, 0], 2.0)]).shape
        (2,)
        """
        func = "Plane.stack"
        items = check_planes_seq(planes, func, cls)
        if not items:
            check_axis(axis, 1, func)
            return cls.from_unit(np.zeros((0, 3)), np.zeros((0,)), validate=False)
        shapes = {p.shape for p in items}
        if len(shapes) > 1:
            raise ShapeError(f"{func}: `planes` must have one batch shape; got {sorted(shapes)}")
        ax = check_axis(axis, items[0].ndim + 1, func)
        n = stack_arrays([p.normal for p in items], ax)
        d = stack_arrays([p.offset for p in items], ax)
        return cls.from_unit(n, d, validate=False)

    @classmethod
    def concatenate(cls, planes: Sequence[Plane[Any]], axis: int = 0) -> Plane[Any]:
        """Join batches of planes along an existing batch axis (like :func:`numpy.concatenate`).

        Parameters
        ----------
        planes : list or tuple of Plane
            Batched planes (``ndim >= 1``) of one backend (and device), whose batch shapes agree
            except along ``axis``. dtypes are promoted.
        axis : int
            The batch axis to join along (negative counts from the end of the batch shape).

        Returns
        -------
        Plane
            The joined batch.

        Raises
        ------
        ArgumentTypeError
            If ``planes`` is not a list or tuple of Planes, mixes numpy and torch or devices,
            or ``axis`` is not an integer.
        InvalidArgumentError
            If ``planes`` is empty (there is no batch shape to give the result), or ``axis`` is
            out of range.
        ShapeError
            If a plane is unbatched (shape ``()``), or the batch shapes differ off ``axis``.

        Shapes
        ------
        - ``planes``: ``(..., M_i, ...)`` each, ``M_i`` at ``axis``; return:
          ``(..., sum M_i, ...)``

        Examples
        --------
        >>> import numpy as np
        >>> from symplane import Plane
        >>> a = Plane(np.eye(3)[:2], [0.0, 1.0])
        >>> b = Plane([[0.0, 0.0, 1.0]], [2.0])
        >>> both = Plane.concatenate([a, b])
        >>> both.shape, both.offset
        ((3,), array([0., 1., 2.]))
        """
        func = "Plane.concatenate"
        items = check_planes_seq(planes, func, cls)
        if not items:
            raise InvalidArgumentError(
                f"{func}: `planes` is empty; pass at least one batch (Plane.stack([]) makes an "
                "empty one)"
            )
        ndims = {p.ndim for p in items}
        if 0 in ndims or len(ndims) > 1:
            raise ShapeError(
                f"{func}: `planes` must be batches with one number of batch dims (>= 1); got "
                f"shapes {[p.shape for p in items]}"
            )
        ndim = items[0].ndim
        ax = check_axis(axis, ndim, func)
        if len({p.shape[:ax] + p.shape[ax + 1 :] for p in items}) > 1:
            raise ShapeError(
                f"{func}: `planes` must have the same batch shape off axis {ax}; got shapes "
                f"{[p.shape for p in items]}"
            )
        normals = promote(*(p.normal for p in items))
        offsets = promote(*(p.offset for p in items))
        return cls.from_unit(cat(normals, ax), cat(offsets, ax), validate=False)

    def to(self, device: Any = None, dtype: Any = None) -> Plane[Any]:
        """Move torch planes to a device and/or cast to a dtype (numpy: cast only).

        Raises
        ------
        ArgumentTypeError
            If ``dtype`` is not a floating dtype of the planes' backend, or ``device`` is given
            for numpy planes (use :meth:`as_torch`).
        InvalidArgumentError
            If ``device`` names no device of this machine.

        Examples
        --------
        >>> import numpy as np
        >>> from symplane import Plane
        >>> Plane([0.0, 0.0, 1.0], 1.0).to(dtype=np.float32).dtype
        dtype('float32')
        """
        n: Any = self.normal
        d: Any = self.offset
        if is_torch(n):  # only tensors have a device
            torch = xp_of(n)
            dev, dt = torch_target(device, dtype, "Plane.to", torch=torch)
            return self.from_unit(
                *place((n, d), dev, dt, func="Plane.to", torch=torch), validate=False
            )
        if device is not None and device != "cpu":
            raise ArgumentTypeError("Plane.to: numpy planes have no device; use as_torch(device)")
        if dtype is None:
            return self
        dt_np = numpy_float_dtype(dtype, "Plane.to")
        return self.from_unit(n.astype(dt_np), d.astype(dt_np), validate=False)

    def as_numpy(self) -> Plane[Any]:
        """The planes as numpy arrays (torch tensors are detached and moved to the CPU).

        Examples
        --------
        >>> from symplane import Plane
        >>> Plane([0.0, 0.0, 1.0], 1.0).as_numpy().offset
        array(1.)
        """
        if not is_torch(self.normal):  # numpy planes are returned as they are, not copied
            return self
        return self.from_unit(to_host(self.normal), to_host(self.offset), validate=False)

    def as_torch(self, device: Any = None, dtype: Any = None) -> Plane[torch.Tensor]:
        """The planes as torch tensors on ``device`` (torch must be installed).

        Raises
        ------
        ArgumentTypeError
            If ``device`` is not a device string, index or ``torch.device``, or ``dtype`` is
            not a floating ``torch.dtype``.
        InvalidArgumentError
            If ``device`` names no device of this machine (``'cuda'`` without a GPU).

        Examples
        --------
        >>> from symplane import Plane
        >>> Plane([0.0, 0.0, 1.0], 1.0).as_torch().offset  # doctest: +SKIP
        tensor(1., dtype=torch.float64)
        """
        func = "Plane.as_torch"
        torch = require_torch(func)
        dev, dt = torch_target(device, dtype, func, torch=torch)
        # tensors are moved; numpy arrays are copied into new tensors
        n, d = place((self.normal, self.offset), dev, dt, func=func, torch=torch)
        return self.from_unit(n, d, validate=False)

    def __repr__(self) -> str:
        """The values of a single plane or a small batch; big batches are summarised.

        Examples
        --------
        >>> Plane(np.eye(3)[:2], [0.0, 1.0])
        Plane(shape=(2,), dtype=float64, backend=numpy,
              normal=[[1. 0. 0.]
                      [0. 1. 0.]],
              offset=[0. 1.])
        """
        return plane_repr(self.normal, self.offset)
