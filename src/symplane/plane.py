"""The :class:`Plane` value type: a batch of oriented planes n·x + d = 0 with unit normals."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Generic, cast

import numpy as np

from . import _plane_batch as _batch
from . import _plane_orient as _orient
from ._angles import angle_deg
from ._backend import (
    ArrayT,
    amax,
    astype,
    cat,
    expand_batch,
    follow,
    freeze,
    is_torch,
    namespace,
    promote,
    result_dtype,
    xp_of,
)
from ._checks import (
    as_float,
    check_bool,
    check_finite,
    check_normal_offset,
    check_point_normal,
    check_shape,
    check_transform,
    check_unit_length,
)
from ._plane_args import check_other, check_tolerance
from ._plane_repr import plane_repr
from .errors import (
    ArgumentTypeError,
    DegenerateInputError,
    NonFiniteInputError,
)
from .options import value_checks_enabled

if TYPE_CHECKING:
    pass

__all__ = ["Plane", "random_planes"]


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


def _set(obj: Any, unit: Any, off: Any, batch: tuple[int, ...] | None) -> None:
    """Store normals and offsets: broadcast to ``batch``, read-only numpy or contiguous torch."""
    if batch is not None:
        xp = xp_of(unit)
        unit, off = xp.broadcast_to(unit, (*batch, 3)), xp.broadcast_to(off, batch)
    object.__setattr__(obj, "normal", freeze(unit))
    object.__setattr__(obj, "offset", freeze(off))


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
        _set(self, unit, off, batch)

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
            _set(obj, normal + 0.0, offset + 0.0, None)  # + 0.0: no negative zeros
            return obj
        n, d, batch = check_normal_offset(normal, offset, "Plane.from_unit")
        norm = check_unit_length(n, "Plane.from_unit")
        _set(obj, n / norm[..., None], d + 0.0, batch)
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
        check_shape(eq, func, "equation", "(..., 4)", trailing=(4,))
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
        p = as_float(points, func, name, xp, like=self.normal)
        check_shape(p, func, name, "(..., 3)", trailing=(3,))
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
        return _dot(p, n) + d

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
        with np.errstate(invalid="ignore"):  # infinite points: inf - inf is NaN, not a warning
            return p - (_dot(p, n) + d)[..., None] * n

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
        with np.errstate(invalid="ignore"):  # infinite points: inf - inf is NaN, not a warning
            return p - 2.0 * (_dot(p, n) + d)[..., None] * n

    # ----------------------------------------------------------------- sign handling
    def flipped(self) -> Plane[ArrayT]:
        """The same planes with the opposite orientation, ``(-n, -d)``.

        Examples
        --------
        >>> Plane([0.0, 0.0, 1.0], 2.0).flipped()
        Plane(normal=[ 0.  0. -1.], offset=-2.0)
        """
        return self.from_unit(-self.normal, -self.offset, validate=False)

    # canonical, oriented_toward: defined in _plane_orient (module size), documented here
    canonical = _orient.canonical
    oriented_toward = _orient.oriented_toward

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
        r, t, s = check_transform(rotation, translation, scale, func, like=self.normal)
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

    # reshape, stack, concatenate, to, as_numpy, as_torch: defined in _plane_batch
    reshape = _batch.reshape
    stack = classmethod(_batch.stack)
    concatenate = classmethod(_batch.concatenate)
    to = _batch.to
    as_numpy = _batch.as_numpy
    as_torch = _batch.as_torch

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


# The methods defined in the _plane_* modules are documented as Plane's own.
for _name in ("canonical", "oriented_toward", "reshape", "stack", "concatenate", "to"):
    _f = Plane.__dict__[_name]
    _f = getattr(_f, "__func__", _f)  # a classmethod's function
    _f.__module__, _f.__qualname__ = __name__, f"Plane.{_name}"
for _name in ("as_numpy", "as_torch"):
    Plane.__dict__[_name].__module__ = __name__
    Plane.__dict__[_name].__qualname__ = f"Plane.{_name}"

from ._random_planes import random_planes  # noqa: E402  (needs Plane; documented here)

random_planes.__module__ = __name__
