"""Fault catalogue of the fuzz suite: how one valid argument is turned into a bad one.

A :class:`Fault` maps the *valid* value of one argument (taken from a registry entry, see
``registry.py``) to a faulted value. Faults that need randomness (the position of a NaN, the key
that goes missing) draw it through Hypothesis (``draw`` is ``data.draw`` of ``st.data()``), so
Hypothesis explores and shrinks it; the others are deterministic and run once.

Categories (the figure of the closing note is counted per category):

``shape``
    wrong trailing size (one column fewer / more), a missing or an extra axis, a 0-d value, a
    ragged nested list.
``value``
    NaN, +inf or -inf at a random position, the whole value scaled by 1e300 (huge but finite),
    by 1e-300 (tiny but finite), or to a quarter of its dtype's maximum (near the edge).
``geometry``
    degenerate geometry: all zeros, every row a copy of the first, collinear rows, coplanar
    points; for planes a zero or non-unit normal, identical or parallel planes.
``dtype``
    int64, float16, bool, complex128, object and string arrays; with torch, float16, bfloat16,
    complex128, int64 and bool tensors and float64 tensors with ``requires_grad``.
``container``
    list, tuple, None, dict, str, an empty array with 0 rows; a torch tensor among numpy
    arguments (and a numpy array where a tensor is expected); for mappings a missing key, for
    sequences an empty one or a bad element.
``option``
    scalar options: None, "x", -1, 0, 2.5 (where an int is expected), NaN, inf, True (where a
    number is expected), 1e300 and a complex number; paths that do not exist.

Torch faults run the call in *torch mode*: every array argument is first converted to a float64
tensor (planes with :meth:`Plane.as_torch`), so that only the faulted argument differs from a
valid torch call.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from hypothesis import strategies as st

from symplane import Plane

Draw = Callable[[st.SearchStrategy[Any]], Any]

CATEGORIES = ("shape", "value", "geometry", "dtype", "container", "option")

# The huge and tiny scalings: far outside any realistic data, yet finite in float64, so a result
# computed from them must either stay finite or be refused (the product of two huge values
# overflows; squaring a tiny one underflows to 0).
HUGE = 1e300
TINY = 1e-300


@dataclass(frozen=True)
class Fault:
    """One way to spoil an argument.

    ``apply(value, draw)`` returns the faulted value; ``applies(value)`` says whether the fault
    means anything for this valid value (e.g. no collinear rows for a 1-D array). ``finite`` is
    False when the faulted value holds NaN/inf (then NaN in the result is not a failure).
    ``value_like`` marks faults on the *values* (NaN, inf, overflow, degenerate geometry), for
    which a NonFiniteInputError/DegenerateInputError naming only the function is accepted.
    ``torch_mode`` runs the call with every array argument converted to torch.
    """

    category: str
    name: str
    apply: Callable[[Any, Draw], Any]
    applies: Callable[[Any], bool] = lambda value: True
    finite: bool = True
    value_like: bool = False
    torch_mode: bool = False


def _torch() -> Any:
    import torch

    return torch


def is_tensor(x: object) -> bool:
    """True for a torch tensor (torch is imported only if it already is)."""
    import sys

    torch = sys.modules.get("torch")
    return torch is not None and isinstance(x, torch.Tensor)


def to_numpy(x: Any) -> np.ndarray:
    """A numpy copy of an array or tensor (tensors detached, on the CPU, float kept)."""
    if is_tensor(x):
        t = x.detach().cpu()
        if t.dtype == _torch().bfloat16:
            t = t.float()
        return np.array(t.numpy())
    return np.array(x)


def like(x_np: np.ndarray, template: Any) -> Any:
    """``x_np`` as the kind of ``template``: a tensor (same device, and same dtype when both
    are floating) or a numpy array."""
    if is_tensor(template):
        torch = _torch()
        if x_np.dtype == object or x_np.dtype.kind in "US":
            return x_np  # no tensor of objects or strings: hand over the numpy array
        out = torch.as_tensor(np.ascontiguousarray(x_np), device=template.device)
        if template.is_floating_point() and out.is_floating_point():
            out = out.to(template.dtype)
        return out
    return x_np


def _is_numeric(x: Any) -> bool:
    if is_tensor(x):
        return True
    return isinstance(x, np.ndarray) and x.dtype.kind in "biufc"


def _is_floatish(x: Any) -> bool:
    if is_tensor(x):
        return bool(x.is_floating_point())
    return isinstance(x, np.ndarray) and x.dtype.kind == "f"


def _as_float64(x: Any) -> np.ndarray:
    return to_numpy(x).astype(np.float64)


# ----------------------------------------------------------------------------------- arrays


def _trailing_minus(x: Any, draw: Draw) -> Any:
    return like(to_numpy(x)[..., :-1], x)


def _trailing_plus(x: Any, draw: Draw) -> Any:
    a = to_numpy(x)
    return like(np.concatenate([a, a[..., :1]], axis=-1), x)


def _missing_axis(x: Any, draw: Draw) -> Any:
    return like(np.ascontiguousarray(to_numpy(x)[0]), x)


def _extra_axis(x: Any, draw: Draw) -> Any:
    return like(to_numpy(x)[None], x)


def _extra_trailing_axis(x: Any, draw: Draw) -> Any:
    return like(to_numpy(x)[..., None], x)


def _zero_d(x: Any, draw: Draw) -> Any:
    return like(np.asarray(to_numpy(x).reshape(-1)[0]), x)


def _ragged(x: Any, draw: Draw) -> Any:
    a = to_numpy(x)
    if a.ndim == 1:
        items = a.tolist()
        return [items[:2], items[2:3] or items[:1]]
    rows = a.tolist()
    last = rows[-1]
    rows[-1] = last[:-1] if len(last) > 1 else [*last, last[0]]
    if len(rows) == 1:
        rows.append(rows[0][:-1] if len(rows[0]) > 1 else [*rows[0], rows[0][0]])
    return rows


def _poke(value: float) -> Callable[[Any, Draw], Any]:
    def apply(x: Any, draw: Draw) -> Any:
        a = _as_float64(x)
        flat = a.reshape(-1)
        flat[draw(st.integers(0, flat.size - 1))] = value
        return like(a, x)

    return apply


def _extreme(x: Any, huge: bool) -> float:
    """The huge/tiny factor for the value's precision: 1e300/1e-300 in float64, 1e30/1e-30 in
    float32 (and bfloat16), 1e3/1e-3 in float16; integers and booleans count as float64.

    The factor stays finite in the value's own dtype, so the faulted input is finite."""
    name = str(getattr(x, "dtype", "float64"))
    if "float16" in name and "b" not in name:
        return 1e3 if huge else 1e-3
    if "float32" in name or "bfloat16" in name:
        return 1e30 if huge else 1e-30
    return HUGE if huge else TINY


def _scaled(huge: bool) -> Callable[[Any, Draw], Any]:
    def apply(x: Any, draw: Draw) -> Any:
        return like(_as_float64(x) * _extreme(x, huge), x)

    return apply


def _near_max(x: Any, draw: Draw) -> Any:
    """The value scaled so that its largest magnitude is a quarter of its dtype's maximum.

    Closer to the edge than the 1e300 scaling: a sum of five such values, or any square,
    overflows, so a function must either keep its arithmetic in range or refuse by name.
    """
    a = _as_float64(x)
    top = float(np.abs(a).max()) if a.size else 0.0
    if top == 0.0:
        return like(a, x)
    name = str(getattr(x, "dtype", "float64"))
    dtype = np.float32 if ("float32" in name or "bfloat16" in name) else np.float64
    if "float16" in name and "b" not in name:
        dtype = np.float16
    limit = 0.25 * float(np.finfo(dtype).max)
    return like(a * (limit / top), x)


def _zeros(x: Any, draw: Draw) -> Any:
    return like(np.zeros_like(to_numpy(x)), x)


def _duplicated(x: Any, draw: Draw) -> Any:
    a = to_numpy(x)
    if a.ndim == 1:
        return like(np.full_like(a, a[0]), x)
    return like(np.ascontiguousarray(np.broadcast_to(a[..., :1, :], a.shape)), x)


def _collinear(x: Any, draw: Draw) -> Any:
    a = _as_float64(x)
    t = np.linspace(-1.0, 1.0, a.shape[-2])[:, None]
    direction = np.arange(1.0, a.shape[-1] + 1.0)
    start = a[..., :1, :]
    return like(np.ascontiguousarray(start + t * direction), x)


def _coplanar(x: Any, draw: Draw) -> Any:
    a = _as_float64(x)
    a[..., 2] = 0.0
    return like(a, x)


def _np_dtype(dtype: Any) -> Callable[[Any, Draw], Any]:
    def apply(x: Any, draw: Draw) -> Any:
        a = to_numpy(x)
        if dtype is str:
            return a.astype(str)
        if dtype is object:
            return a.astype(object)
        return a.astype(dtype)

    return apply


def _torch_dtype(name: str) -> Callable[[Any, Draw], Any]:
    def apply(x: Any, draw: Draw) -> Any:
        torch = _torch()
        t = x if is_tensor(x) else torch.as_tensor(np.asarray(x))
        if name == "requires_grad":
            return t.detach().to(torch.float64).requires_grad_(True)
        return t.detach().to(getattr(torch, name))

    return apply


def _empty(x: Any, draw: Draw) -> Any:
    return like(np.ascontiguousarray(to_numpy(x)[:0]), x)


def _to_torch(x: Any, draw: Draw) -> Any:
    return _torch().as_tensor(np.asarray(x))


def _to_numpy(x: Any, draw: Draw) -> Any:
    return to_numpy(x)


def _const(value: Any) -> Callable[[Any, Draw], Any]:
    return lambda x, draw: value


def _has(pred: Callable[[Any], bool]) -> Callable[[Any], bool]:
    def applies(x: Any) -> bool:
        try:
            return bool(pred(x))
        except Exception:  # a value without shape or size: the fault does not apply
            return False

    return applies


def _shape(x: Any) -> tuple[int, ...]:
    return tuple(x.shape)


_NDIM1 = _has(lambda x: len(_shape(x)) >= 1 and _shape(x)[-1] >= 1)
_NDIM1_ANY = _has(lambda x: len(_shape(x)) >= 1)
_NONEMPTY = _has(lambda x: _is_numeric(x) and int(np.prod(_shape(x))) > 0)
_ROWS = _has(lambda x: len(_shape(x)) >= 2 and _shape(x)[-2] >= 2 and _is_floatish(x))
_VEC = _has(lambda x: len(_shape(x)) >= 1 and int(np.prod(_shape(x))) >= 2)
_XYZ = _has(lambda x: len(_shape(x)) >= 2 and _shape(x)[-1] == 3 and _is_floatish(x))
_NUMPY = _has(lambda x: isinstance(x, np.ndarray))
_TENSOR = _has(is_tensor)
_ARRAY = _has(lambda x: isinstance(x, np.ndarray) or is_tensor(x))
_ROWS_OR_VEC = _has(
    lambda x: int(np.prod(_shape(x))) >= 2 and (len(_shape(x)) == 1 or _shape(x)[-2] >= 2)
)


# Casts that change the values (rounding to integers, to 0/1): the data may become degenerate, so
# they are judged like value faults.
_ROUNDING = ("int64", "bool")


def array_faults(*, torch_ok: bool) -> list[Fault]:
    """Faults of one array argument; ``torch_ok`` adds the torch dtype and mixing faults."""
    faults = [
        Fault("shape", "trailing-1", _trailing_minus, _NDIM1),
        Fault("shape", "trailing+1", _trailing_plus, _NDIM1_ANY),
        Fault("shape", "missing_axis", _missing_axis, _has(lambda x: len(_shape(x)) >= 1)),
        Fault("shape", "extra_axis", _extra_axis),
        Fault("shape", "extra_trailing_axis", _extra_trailing_axis),
        Fault("shape", "0-d", _zero_d, _has(lambda x: len(_shape(x)) >= 1 and _NONEMPTY(x))),
        Fault("shape", "ragged", _ragged, _has(lambda x: int(np.prod(_shape(x))) >= 2)),
        Fault("value", "nan", _poke(math.nan), _NONEMPTY, finite=False, value_like=True),
        Fault("value", "+inf", _poke(math.inf), _NONEMPTY, finite=False, value_like=True),
        Fault("value", "-inf", _poke(-math.inf), _NONEMPTY, finite=False, value_like=True),
        Fault("value", "huge", _scaled(True), _NONEMPTY, value_like=True),
        Fault("value", "tiny", _scaled(False), _NONEMPTY, value_like=True),
        Fault("value", "near_max", _near_max, _NONEMPTY, value_like=True),
        Fault("geometry", "zeros", _zeros, _NONEMPTY, value_like=True),
        Fault("geometry", "duplicated", _duplicated, _ROWS_OR_VEC, value_like=True),
        Fault("geometry", "collinear", _collinear, _ROWS, value_like=True),
        Fault("geometry", "coplanar", _coplanar, _XYZ, value_like=True),
        Fault("container", "list", lambda x, d: to_numpy(x).tolist(), _ARRAY),
        Fault("container", "tuple", lambda x, d: _nested_tuple(to_numpy(x).tolist()), _ARRAY),
        Fault("container", "None", _const(None)),
        Fault("container", "dict", lambda x, d: {"value": x}),
        Fault("container", "str", _const("abc")),
        Fault("container", "empty", _empty, _has(lambda x: len(_shape(x)) >= 1)),
    ]
    numpy_dtypes = [
        ("int64", np.int64),
        ("float16", np.float16),
        ("bool", np.bool_),
        ("complex128", np.complex128),
        ("object", object),
        ("unicode", str),
    ]
    for name, dtype in numpy_dtypes:
        faults.append(Fault("dtype", name, _np_dtype(dtype), _NUMPY, value_like=name in _ROUNDING))
    torch_dtypes = ["float16", "bfloat16", "complex128", "int64", "bool", "requires_grad"]
    if torch_ok:
        for name in torch_dtypes:
            faults.append(
                Fault(
                    "dtype",
                    f"torch.{name}",
                    _torch_dtype(name),
                    _NONEMPTY,
                    value_like=name in _ROUNDING,
                    torch_mode=True,
                )
            )
        faults.append(Fault("container", "torch_mixed", _to_torch, _NUMPY))
    else:
        # a tensor-only argument (torch modules): torch dtypes and a numpy array instead
        for name in torch_dtypes:
            faults.append(
                Fault(
                    "dtype",
                    f"torch.{name}",
                    _torch_dtype(name),
                    _TENSOR,
                    value_like=name in _ROUNDING,
                )
            )
        faults.append(Fault("container", "numpy", _to_numpy, _TENSOR))
    return faults


def _nested_tuple(x: Any) -> Any:
    return tuple(_nested_tuple(v) for v in x) if isinstance(x, list) else x


# ----------------------------------------------------------------------------------- planes


def _plane_arrays(p: Plane[Any]) -> tuple[np.ndarray, np.ndarray]:
    return _as_float64(p.normal), _as_float64(p.offset)


def _plane_like(normal: np.ndarray, offset: np.ndarray, template: Plane[Any]) -> Plane[Any]:
    """An *unchecked* plane (``validate=False``), of the template's kind."""
    n = like(np.ascontiguousarray(normal), template.normal)
    d = like(np.ascontiguousarray(offset), template.offset)
    if is_tensor(n):
        dtype = template.normal.dtype
        n, d = n.to(dtype), d.to(dtype)
    return Plane.from_unit(n, d, validate=False)


def _plane_poke_normal(value: float) -> Callable[[Any, Draw], Any]:
    def apply(p: Plane[Any], draw: Draw) -> Any:
        n, d = _plane_arrays(p)
        n.reshape(-1)[draw(st.integers(0, n.size - 1))] = value
        return _plane_like(n, d, p)

    return apply


def _plane_poke_offset(value: float) -> Callable[[Any, Draw], Any]:
    def apply(p: Plane[Any], draw: Draw) -> Any:
        n, d = _plane_arrays(p)
        d.reshape(-1)[draw(st.integers(0, max(d.size - 1, 0)))] = value
        return _plane_like(n, d, p)

    return apply


def _plane_scale_offset(huge: bool) -> Callable[[Any, Draw], Any]:
    def apply(p: Plane[Any], draw: Draw) -> Any:
        n, d = _plane_arrays(p)
        return _plane_like(n, d * _extreme(p.offset, huge), p)

    return apply


def _plane_normal_times(factor: float) -> Callable[[Any, Draw], Any]:
    def apply(p: Plane[Any], draw: Draw) -> Any:
        n, d = _plane_arrays(p)
        return _plane_like(n * factor, d, p)

    return apply


def _plane_duplicated(p: Plane[Any], draw: Draw) -> Any:
    n, d = _plane_arrays(p)
    flat_n, flat_d = n.reshape(-1, 3), d.reshape(-1)
    return _plane_like(np.broadcast_to(flat_n[0], n.shape), np.full_like(d, flat_d[0]), p)


def _plane_parallel(p: Plane[Any], draw: Draw) -> Any:
    n, d = _plane_arrays(p)
    flat_n = n.reshape(-1, 3)
    offsets = np.arange(float(d.size)).reshape(d.shape)
    return _plane_like(np.broadcast_to(flat_n[0], n.shape), offsets, p)


def _plane_mismatch(p: Plane[Any], draw: Draw) -> Any:
    size = (p.shape[0] + 1,) if p.ndim else (2,)
    n = np.tile([0.0, 0.0, 1.0], (*size, 1))
    return _plane_like(n, np.zeros(size), p)


def _plane_dtype_np(dtype: Any) -> Callable[[Any, Draw], Any]:
    def apply(p: Plane[Any], draw: Draw) -> Any:
        n, d = _plane_arrays(p)
        return Plane.from_unit(n.astype(dtype), d.astype(dtype), validate=False)

    return apply


def _plane_dtype_torch(name: str) -> Callable[[Any, Draw], Any]:
    def apply(p: Plane[Any], draw: Draw) -> Any:
        torch = _torch()
        n, d = (torch.as_tensor(a) for a in _plane_arrays(p))
        if name == "requires_grad":
            return Plane.from_unit(n.requires_grad_(True), d, validate=False)
        dtype = getattr(torch, name)
        return Plane.from_unit(n.to(dtype), d.to(dtype), validate=False)

    return apply


_BATCHED = _has(lambda p: p.ndim >= 1 and p.shape[0] >= 2)
_PLANE_NP = _has(lambda p: not is_tensor(p.normal))


def plane_faults(*, torch_ok: bool) -> list[Fault]:
    """Faults of one argument that takes a :class:`~symplane.Plane`."""
    faults = [
        Fault("shape", "batch_extra_axis", lambda p, d: p.reshape(1, *p.shape)),
        Fault("shape", "batch_mismatch", _plane_mismatch),
        Fault("shape", "batch_dropped", lambda p, d: p[0], _has(lambda p: p.ndim >= 1)),
        Fault("value", "nan_normal", _plane_poke_normal(math.nan), finite=False, value_like=True),
        Fault("value", "inf_normal", _plane_poke_normal(math.inf), finite=False, value_like=True),
        Fault("value", "nan_offset", _plane_poke_offset(math.nan), finite=False, value_like=True),
        Fault("value", "inf_offset", _plane_poke_offset(math.inf), finite=False, value_like=True),
        Fault("value", "huge_offset", _plane_scale_offset(True), value_like=True),
        Fault("value", "tiny_offset", _plane_scale_offset(False), value_like=True),
        Fault("geometry", "zero_normal", _plane_normal_times(0.0), value_like=True),
        Fault("geometry", "non_unit_normal", _plane_normal_times(3.0), value_like=True),
        Fault("geometry", "duplicated", _plane_duplicated, _BATCHED, value_like=True),
        Fault("geometry", "parallel", _plane_parallel, _BATCHED, value_like=True),
        Fault("dtype", "float16", _plane_dtype_np(np.float16), _PLANE_NP),
        Fault("dtype", "int64", _plane_dtype_np(np.int64), _PLANE_NP, value_like=True),
        Fault("dtype", "complex128", _plane_dtype_np(np.complex128), _PLANE_NP),
        Fault("container", "normals_array", lambda p, d: p.normal),
        Fault("container", "equation_array", lambda p, d: p.equation),
        Fault("container", "list", lambda p, d: _as_float64(p.normal).tolist()),
        Fault("container", "None", _const(None)),
        Fault("container", "dict", lambda p, d: {"normal": p.normal, "offset": p.offset}),
        Fault("container", "str", _const("abc")),
        Fault("container", "empty", lambda p, d: Plane.stack([])),
        Fault("container", "planes_list", lambda p, d: list(p) if p.ndim else [p]),
    ]
    if torch_ok:
        for name in ["float16", "bfloat16", "complex128", "requires_grad"]:
            faults.append(
                Fault("dtype", f"torch.{name}", _plane_dtype_torch(name), torch_mode=True)
            )
        faults.append(Fault("container", "torch_mixed", lambda p, d: p.as_torch(), _PLANE_NP))
    return faults


# ------------------------------------------------------------------- mappings, sequences, objects


def _drop_key(m: Any, draw: Draw) -> Any:
    key = draw(st.sampled_from(sorted(m)))
    return {k: v for k, v in m.items() if k != key}


def mapping_faults() -> list[Fault]:
    """Faults of a mapping argument (e.g. a head's output dict) as a whole."""
    return [
        Fault("container", "missing_key", _drop_key, _has(lambda m: len(m) >= 1)),
        Fault("container", "empty", _const({})),
        Fault("container", "None", _const(None)),
        Fault("container", "list", lambda m, d: list(m.values())),
        Fault("container", "str", _const("abc")),
    ]


def sequence_faults(*, element: list[Fault]) -> list[Fault]:
    """Faults of a sequence argument, plus the ``element`` faults applied to its first item."""
    faults = [
        Fault("container", "empty", _const([])),
        Fault("container", "None", _const(None)),
        Fault("container", "dict", lambda s, d: {"items": s}),
        Fault("container", "str", _const("abc")),
        Fault("container", "None_element", lambda s, d: [None, *list(s)[1:]]),
        Fault("container", "drop_last", lambda s, d: list(s)[:-1], _has(lambda s: len(s) >= 2)),
    ]
    for f in element:
        faults.append(
            Fault(
                f.category,
                f"elem:{f.name}",
                _on_first(f.apply),
                _has(lambda s, f=f: len(s) >= 1 and f.applies(next(iter(s)))),
                finite=f.finite,
                value_like=f.value_like,
                torch_mode=f.torch_mode,
            )
        )
    return faults


def _on_first(apply: Callable[[Any, Draw], Any]) -> Callable[[Any, Draw], Any]:
    def wrapped(s: Any, draw: Draw) -> Any:
        items = list(s)
        items[0] = apply(items[0], draw)
        return items

    return wrapped


def object_faults() -> list[Fault]:
    """Faults of an argument that takes a library object (a scene, a frame, a sample, ...)."""
    return [
        Fault("container", "None", _const(None)),
        Fault("container", "dict", _const({"a": 1})),
        Fault("container", "str", _const("abc")),
        Fault("container", "int", _const(1)),
        Fault("container", "list", lambda x, d: [x]),
    ]


# ----------------------------------------------------------------------------------- options

#: The scalar option faults of the issue, applied to every option whatever its kind.
OPTION_VALUES: tuple[tuple[str, Any, bool], ...] = (
    # (name, value, finite)
    ("None", None, True),
    ("'x'", "x", True),
    ("-1", -1, True),
    ("0", 0, True),
    ("2.5", 2.5, True),
    ("nan", math.nan, False),
    ("inf", math.inf, False),
    ("True", True, True),
    ("1e300", 1e300, True),
    ("complex", 1 + 1j, True),
)


def option_faults(kind: str) -> list[Fault]:
    """Faults of one scalar option; ``kind`` adds kind-specific extras."""
    faults = [
        Fault(
            "option",
            name,
            _const(value),
            finite=finite,
            value_like=name in ("nan", "inf", "1e300"),
        )
        for name, value, finite in OPTION_VALUES
    ]
    if kind in ("tuple", "size"):
        seq = _has(lambda x: isinstance(x, (tuple, list)) and len(x) >= 1)
        faults += [
            Fault("option", "seq_too_long", lambda x, d: (*tuple(x), *tuple(x)), seq),
            Fault("option", "seq_too_short", lambda x, d: tuple(x)[:1], seq),
            Fault("option", "seq_negative", lambda x, d: (-1, *tuple(x)[1:]), seq),
            Fault("option", "seq_nan", lambda x, d: (math.nan, *tuple(x)[1:]), seq, finite=False),
        ]
    if kind == "path":
        faults += [
            # relative, so that it resolves (and anything created under it lands) in the
            # scratch working directory of the call, never elsewhere on the machine
            Fault("option", "missing_path", _const("missing/sub/x")),
            Fault("option", "empty_path", _const("")),
        ]
    return faults


def faults_for(kind: str, *, torch_ok: bool, element: str | None = None) -> list[Fault]:
    """Every fault of an argument of ``kind`` (see ``registry.Arg``)."""
    if kind == "array":
        return array_faults(torch_ok=torch_ok)
    if kind == "tensor":
        return array_faults(torch_ok=False)
    if kind == "plane":
        return plane_faults(torch_ok=torch_ok)
    if kind == "mapping":
        return mapping_faults()
    if kind == "seq":
        inner = faults_for(element, torch_ok=torch_ok) if element else []
        return sequence_faults(element=[f for f in inner if f.category != "container"])
    if kind == "object":
        return object_faults()
    return option_faults(kind)


def unique_names(faults: Sequence[Fault]) -> bool:
    """True if no two faults share a name (test ids must be unique)."""
    names = [f.name for f in faults]
    return len(names) == len(set(names))
