"""The :class:`Plane` value type: a batch of oriented planes n·x + d = 0 with unit normals."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Generic, cast

import numpy as np

from ._angles import angle_deg
from ._backend import (
    ArrayT,
    all_finite,
    amax,
    argmax,
    astype,
    cat,
    expand_batch,
    follow,
    freeze,
    is_torch,
    namespace,
    promote,
    result_dtype,
    stack,
    take_along,
    to_host,
    xp_of,
)
from ._checks import (
    as_float,
    check_normal_offset,
    check_point_normal,
    check_shape,
    check_transform,
    check_unit_length,
)
from .errors import (
    ArgumentTypeError,
    DegenerateInputError,
    InvalidArgumentError,
    NonFiniteInputError,
)

if TYPE_CHECKING:
    import torch

__all__ = ["Plane", "random_planes"]


def _dot(a: Any, b: Any) -> Any:
    return (a * b).sum(axis=-1)


def _normalize(normal: Any, func: str, name: str = "normal") -> Any:
    """Divide by the norm; (near-)zero vectors raise :class:`DegenerateInputError`."""
    xp = namespace(func, normal)
    scale = amax(xp.abs(normal), -1, keepdims=True)
    bad = ~(scale > 0)
    if bool(bad.any()):
        raise DegenerateInputError(
            f"{func}: `{name}` must be non-zero; got a vector whose largest component is 0"
        )
    # Scale first so that tiny or huge normals do not under/overflow in the squared norm.
    unit = normal / scale
    norm = xp.sqrt(_dot(unit, unit))[..., None]
    return unit / norm, norm[..., 0] * scale[..., 0]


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

    The normal is normalised on construction (the offset is divided by the same norm, so the set
    of points is unchanged). numpy arrays are copied and made read-only; torch tensors are kept as
    given (treat them as immutable). ``(n, d)`` and ``(-n, -d)`` describe the same set of points:
    every comparison in symplane is sign-invariant.

    Parameters
    ----------
    normal : array_like or torch.Tensor
        Normal vectors, not necessarily unit length.
    offset : array_like or torch.Tensor
        Offsets ``d``; broadcast against ``normal.shape[:-1]``.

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
    TypeError
        If ``normal`` and ``offset`` mix numpy arrays and torch tensors.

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
        n, d, batch = check_normal_offset(normal, offset, "Plane")
        unit, norm = _normalize(n, "Plane")
        with np.errstate(over="ignore"):  # a subnormal normal: d / |n| overflows
            off = d / norm
        if not all_finite(off):
            msg = "`offset` overflows once the tiny `normal` is scaled to unit length"
            raise NonFiniteInputError(f"Plane: {msg}; scale both, or use Plane.from_unit")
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
        if not isinstance(validate, bool):
            raise InvalidArgumentError(
                f"Plane.from_unit: `validate` must be a bool; got {validate!r}"
            )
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
        xp = namespace(func, self.normal, points)
        p = as_float(points, func, name, xp, like=self.normal)
        check_shape(p, func, name, "(..., 3)", trailing=(3,))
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

    def canonical(self, *, reference: Any = None) -> Plane[ArrayT]:
        """The same planes, oriented by a deterministic sign rule.

        Without ``reference``, the largest-magnitude component of each normal is made positive
        (ties broken by the lowest index). With ``reference`` (a direction, ``(..., 3)``), each
        normal is oriented so that ``n·reference > 0``; normals orthogonal to the reference
        fall back to the component rule.

        Examples
        --------
        >>> Plane([0.0, -1.0, 0.5], 3.0).canonical()
        Plane(normal=[ 0.         0.89442719 -0.4472136 ], offset=-2.6832815729997477)
        >>> Plane([0.0, -1.0, 0.5], 3.0).canonical(reference=[0, 0, 1])
        Plane(normal=[ 0.         -0.89442719  0.4472136 ], offset=2.6832815729997477)
        """
        n = self.normal
        xp = namespace("Plane.canonical", n, reference)
        comp = take_along(n, argmax(xp.abs(n), -1)[..., None], -1)[..., 0]
        sign = astype(xp.where(comp < 0, -1.0, 1.0), n.dtype)
        if reference is not None:
            ref = self._coerce_points(reference, "Plane.canonical", "reference")
            proj = _dot(n, astype(ref, n.dtype))
            sign = astype(xp.where(proj > 0, 1.0, xp.where(proj < 0, -1.0, sign)), n.dtype)
            sign = xp.broadcast_to(sign, self.shape) if sign.shape != self.shape else sign
        return self.from_unit(n * sign[..., None], self.offset * sign, validate=False)

    def oriented_toward(
        self, point: Any, *, atol: float = 0.0, tie_direction: Any = (1.0, 0.0, 0.0)
    ) -> Plane[ArrayT]:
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

        Examples
        --------
        >>> p = Plane([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]], [-2.0, 0.0])
        >>> p = p.oriented_toward([0.0, 0.0, 0.0])
        >>> p.normal.tolist(), p.offset.tolist()
        ([[-0.0, -0.0, -1.0], [1.0, 0.0, 0.0]], [2.0, 0.0])
        """
        func = "Plane.oriented_toward"
        atol = float(atol)
        if not math.isfinite(atol) or atol < 0.0:
            raise InvalidArgumentError(f"{func}: `atol` must be finite and >= 0; got {atol}")
        n = self.normal
        xp = namespace(func, n, point)
        p = self._coerce_points(point, func, "point")
        sd = _dot(n, astype(p, n.dtype)) + self.offset
        tie = self.canonical(reference=tie_direction)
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
        namespace("Plane.angle_to", self.normal, other.normal)
        return angle_deg(*promote(self.normal, other.normal))

    def offset_difference(self, other: Plane[Any]) -> Any:
        """Absolute difference of offsets after aligning the normals' signs.

        Shapes
        ------
        - return: the broadcast of both batch shapes.

        Examples
        --------
        >>> float(Plane([0, 0, 1.0], 1.0).offset_difference(Plane([0, 0, -1.0], -1.5)))
        0.5
        """
        sign_dot = _dot(self.normal, other.normal)
        sign = (sign_dot >= 0) * 2.0 - 1.0
        return abs(self.offset - sign * other.offset)

    def isclose(
        self, other: Plane[Any], *, angle_tol_deg: float = 1e-6, offset_tol: float = 1e-9
    ) -> Any:
        """Element-wise, sign-invariant closeness test.

        Two planes are close if their normals are within ``angle_tol_deg`` degrees (up to sign)
        and, after aligning the signs, their offsets differ by at most ``offset_tol``.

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
        if angle_tol_deg < 0 or offset_tol < 0:
            raise InvalidArgumentError(
                "Plane.isclose: `angle_tol_deg` and `offset_tol` must be >= 0; "
                f"got {angle_tol_deg} and {offset_tol}"
            )
        return (self.angle_to(other) <= angle_tol_deg) & (
            self.offset_difference(other) <= offset_tol
        )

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

    def reshape(self, *shape: int | Sequence[int]) -> Plane[ArrayT]:
        """The same planes with a new batch shape.

        Examples
        --------
        >>> Plane(np.eye(3)[[0, 1, 2, 0]], np.zeros(4)).reshape(2, 2).shape
        (2, 2)
        """
        sh: tuple[int, ...]
        if len(shape) == 1 and not isinstance(shape[0], int):
            sh = tuple(shape[0])
        else:
            sh = tuple(int(s) for s in shape)  # type: ignore[arg-type]
        return self.from_unit(self.normal.reshape(*sh, 3), self.offset.reshape(sh), validate=False)

    @classmethod
    def stack(cls, planes: Sequence[Plane[Any]], axis: int = 0) -> Plane[Any]:
        """Stack planes of equal batch shape along a new batch axis.

        An empty sequence gives an empty numpy batch of shape ``(0,)``.

        Examples
        --------
        >>> Plane.stack([Plane([1.0, 0, 0], 0.0), Plane([0, 1.0, 0], 2.0)]).shape
        (2,)
        """
        if not planes:
            return cls.from_unit(np.zeros((0, 3)), np.zeros((0,)), validate=False)
        namespace("Plane.stack", *(p.normal for p in planes))  # mixed kinds: TypeError
        if axis < 0:
            axis += planes[0].ndim + 1
        n = stack([p.normal for p in planes], axis)
        d = stack([p.offset for p in planes], axis)
        return cls.from_unit(n, d, validate=False)

    def to(self, device: Any = None, dtype: Any = None) -> Plane[Any]:
        """Move torch planes to a device and/or cast to a dtype (numpy: cast only).

        Examples
        --------
        >>> Plane([0.0, 0.0, 1.0], 1.0).to(dtype=np.float32).dtype
        dtype('float32')
        """
        n: Any = self.normal
        d: Any = self.offset
        if is_torch(n):  # only tensors have a device
            return self.from_unit(
                n.to(device=device, dtype=dtype), d.to(device=device, dtype=dtype), validate=False
            )
        if device not in (None, "cpu"):
            raise ArgumentTypeError("Plane.to: numpy planes have no device; use as_torch(device)")
        if dtype is None:
            return self
        return self.from_unit(n.astype(dtype), d.astype(dtype), validate=False)

    def as_numpy(self) -> Plane[Any]:
        """The planes as numpy arrays (torch tensors are detached and moved to the CPU).

        Examples
        --------
        >>> Plane([0.0, 0.0, 1.0], 1.0).as_numpy().offset
        array(1.)
        """
        if not is_torch(self.normal):  # numpy planes are returned as they are, not copied
            return self
        return self.from_unit(to_host(self.normal), to_host(self.offset), validate=False)

    def as_torch(self, device: Any = None, dtype: Any = None) -> Plane[torch.Tensor]:
        """The planes as torch tensors on ``device`` (torch must be installed).

        Examples
        --------
        >>> Plane([0.0, 0.0, 1.0], 1.0).as_torch().offset  # doctest: +SKIP
        tensor(1., dtype=torch.float64)
        """
        from ._optional import require_torch

        torch = require_torch("Plane.as_torch")
        if is_torch(self.normal):  # a move; numpy arrays are copied into new tensors below
            return self.to(device=device, dtype=dtype)
        return self.from_unit(
            torch.tensor(self.normal, device=device, dtype=dtype),
            torch.tensor(self.offset, device=device, dtype=dtype),
            validate=False,
        )

    def __repr__(self) -> str:
        if self.ndim == 0:
            return f"Plane(normal={to_host(self.normal)}, offset={float(to_host(self.offset))!r})"
        kind = xp_of(self.normal).__name__
        return f"Plane(shape={self.shape}, dtype={self.dtype}, backend={kind})"


from ._random_planes import random_planes  # noqa: E402  (needs Plane; documented here)

random_planes.__module__ = __name__
