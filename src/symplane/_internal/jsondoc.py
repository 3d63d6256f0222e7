"""One strict JSON loader for every file symplane reads, with a schema per file type.

:func:`load_json` reads a file written by symplane (``scene.json``, ``planes.json``,
``index.json``, and any later index) in two steps:

1. **Syntax, strictly.** The file must be a regular file of at most
   :data:`symplane.errors.MAX_JSON_BYTES` bytes, in UTF-8 without a byte-order mark (UTF-16
   and UTF-32 are recognised and named), and nest at most :data:`symplane.errors.MAX_JSON_DEPTH`
   arrays and objects (counted before parsing, so a ``[[[[...`` of any depth never reaches the
   recursive parser). Integers of more than :data:`MAX_INT_DIGITS` digits are never converted
   (Python refuses more than 4,300 digits with a bare ``ValueError``; nothing symplane writes
   needs more than 20); an object that repeats a key is remembered. Both are reported in step
   2, with the field's path.
2. **Meaning, by schema.** A :class:`Spec` tree (:class:`Obj`, :class:`Arr`, :class:`Str`,
   :class:`Int`, :class:`Num`, ...) checks structure, types, ranges and names; every value,
   free-form fields (:data:`ANY`) included, is visited, so ``NaN``, ``Infinity`` and numbers
   that overflow to infinity (``1e400``) are refused wherever they are. A cross-field check
   (``Obj(check=...)``) sees the object once its fields passed.

Every refusal is a :class:`~symplane.errors.FileFormatError` that names the function, the file
and the field, as ``read_index: 'out/index.json': field `scenes[3].n_planes` must be an
integer >= 0; got int -5``. A new file type needs only its schema::

    SCHEMA = Obj({"name": Str(), "size": Int(low=1)}, header=("my-format", 1))
    doc = load_json(path, "read_my_index", SCHEMA)

Why no validator library: the faults that matter most here are below any schema language
(depth, duplicate keys, huge integers, encodings), the semantic checks (a rigid pose, a name
that stays in its folder) are code in any case, and the messages must name the file and the
field in symplane's words; ``jsonschema`` or ``pydantic`` would add a core dependency and still
need all of that around it.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from .. import errors
from ..errors import FileFormatError

__all__ = [
    "ANY",
    "MAX_INT_DIGITS",
    "Arr",
    "At",
    "Bool",
    "Const",
    "Int",
    "Map",
    "Nullable",
    "Num",
    "Obj",
    "Spec",
    "Str",
    "describe",
    "is_plain_name",
    "is_relative_name",
    "load_json",
    "parse_json",
]

#: Most digits of an integer literal that is converted (more: refused, naming the field).
MAX_INT_DIGITS = 100

# A JSON string, escapes included: removed before the nesting depth is counted.
_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"', re.S)
_BRACKETS = np.zeros(256, np.int8)
_BRACKETS[list(b"[{")] = 1
_BRACKETS[list(b"]}")] = -1


class _BigInt:
    """An integer literal too long to convert; refused by the schema walk, naming the field."""

    def __init__(self, digits: int) -> None:
        self.digits = digits

    def __repr__(self) -> str:
        return f"an integer of {self.digits} digits"


class _Repeated(dict[str, Any]):
    """A JSON object that repeats a key (the last value kept, as :mod:`json` does)."""

    repeated: str


def _pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out and not isinstance(out, _Repeated):
            out = _Repeated(out)
            out.repeated = key
        out[key] = value
    return out


def _int(text: str) -> int | _BigInt:
    digits = len(text) - text.startswith("-")
    return int(text) if digits <= MAX_INT_DIGITS else _BigInt(digits)


def _encoding_problem(raw: bytes) -> str | None:
    """Why ``raw`` is not BOM-less UTF-8 JSON, from its first bytes; None when it may be."""
    if raw.startswith(b"\xef\xbb\xbf"):
        return "starts with a UTF-8 byte-order mark (JSON files must be UTF-8 without one)"
    if raw.startswith((b"\xff\xfe\x00\x00", b"\x00\x00\xfe\xff")):
        return "is UTF-32 (JSON files must be UTF-8)"
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")) or (len(raw) >= 2 and b"\x00" in raw[:2]):
        return "is UTF-16 (JSON files must be UTF-8)"
    return None


def _depth(raw: bytes) -> int:
    """The deepest nesting of arrays and objects in ``raw``, strings left out."""
    bare = _STRING.sub(b'""', raw)
    codes = np.frombuffer(bare, np.uint8)
    steps = _BRACKETS[codes]
    steps = steps[steps != 0]
    return int(np.cumsum(steps, dtype=np.int64).max()) if steps.size else 0


def parse_json(raw: bytes, where: str) -> Any:
    """Step 1 of :func:`load_json` on bytes: the value, with faults left for the schema walk.

    ``where`` (``"func: 'path'"``) starts every message. Raises :class:`FileFormatError` for
    an encoding other than UTF-8, a byte-order mark, nesting deeper than
    :data:`symplane.errors.MAX_JSON_DEPTH` and invalid JSON.
    """
    problem = _encoding_problem(raw)
    if problem is not None:
        raise FileFormatError(f"{where} {problem}")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise FileFormatError(f"{where} is not valid UTF-8 ({err})") from None
    depth = _depth(raw)
    if depth > errors.MAX_JSON_DEPTH:
        raise FileFormatError(
            f"{where} nests arrays and objects {depth} levels deep; at most "
            f"symplane.errors.MAX_JSON_DEPTH = {errors.MAX_JSON_DEPTH}"
        )
    try:
        return json.loads(text, object_pairs_hook=_pairs, parse_int=_int)
    except json.JSONDecodeError as err:
        raise FileFormatError(f"{where} is not valid JSON ({err})") from None
    except RecursionError:  # unreachable below the depth limit; kept as a last guard
        raise FileFormatError(f"{where} nests too deeply to parse") from None


def _read(path: Path, func: str, missing: type[Exception]) -> bytes:
    """The bytes of a regular file of at most ``MAX_JSON_BYTES`` (a FIFO is never opened)."""
    try:
        st = path.stat()
    except OSError:
        st = None
    if st is None or not path.is_file():
        raise missing(f"{func}: {str(path)!r} does not exist or is not a file")
    if st.st_size > errors.MAX_JSON_BYTES:
        raise FileFormatError(
            f"{func}: {str(path)!r} is {st.st_size} bytes, more than "
            f"symplane.errors.MAX_JSON_BYTES = {errors.MAX_JSON_BYTES}"
        )
    with open(path, "rb") as fh:
        raw = fh.read(errors.MAX_JSON_BYTES + 1)
    if len(raw) > errors.MAX_JSON_BYTES:  # it grew since stat()
        raise FileFormatError(f"{func}: {str(path)!r} is larger than MAX_JSON_BYTES")
    return raw


def load_json(
    path: str | Path,
    func: str,
    schema: Spec,
    *,
    missing: type[Exception] = FileNotFoundError,
) -> Any:
    """Read, parse and check a JSON file against ``schema``; the checked document.

    Parameters
    ----------
    path : str or Path
        The file (a regular file; a FIFO or a folder is ``missing``).
    func : str
        The public function, first in every message.
    schema : Spec
        What the document must be.
    missing : type of Exception
        Raised, naming the file, when it does not exist or is not a regular file.

    Returns
    -------
    object
        The document: plain ``dict``, ``list``, ``str``, ``int``, ``float``, ``bool`` and None.

    Raises
    ------
    FileFormatError
        For any fault of syntax or meaning (see the module docstring), naming the file and
        the field.
    """
    p = Path(path)
    raw = _read(p, func, missing)
    doc = parse_json(raw, f"{func}: {str(p)!r}")
    schema.check(doc, At(func, str(p)))
    return doc


# --------------------------------------------------------------------------- the schema
def describe(value: Any) -> str:
    """A short description of a JSON value for messages: its type and its start."""
    if isinstance(value, _BigInt):
        return repr(value)
    text = repr(value)
    kinds: dict[type, str] = {dict: "object", _Repeated: "object", list: "array", str: "string"}
    kind = kinds.get(type(value), type(value).__name__)
    return f"{kind} {text if len(text) <= 60 else text[:57] + '...'}"


class At:
    """Where a value sits: the function, the file and the field path (``planes[2].offset``)."""

    def __init__(self, func: str, path: str, field: str = "") -> None:
        self.func, self.path, self.field = func, path, field

    def key(self, key: str) -> At:
        """The field ``key`` of this object."""
        return At(self.func, self.path, f"{self.field}.{key}" if self.field else key)

    def index(self, i: int) -> At:
        """Element ``i`` of this array."""
        return At(self.func, self.path, f"{self.field}[{i}]")

    def fail(self, message: str) -> NoReturn:
        """Raise a :class:`FileFormatError` naming the function, the file and ``message``."""
        raise FileFormatError(f"{self.func}: {self.path!r}: {message}")

    def bad(self, expected: str, value: Any) -> NoReturn:
        """Raise "field `<field>` must be <expected>; got <value>"."""
        what = f"field `{self.field}`" if self.field else "the document"
        self.fail(f"{what} must be {expected}; got {describe(value)}")


class Spec:
    """What one JSON value must be; :meth:`check` raises naming the field, or returns."""

    def check(self, value: Any, at: At) -> None:
        raise NotImplementedError


class _Any(Spec):
    """Any JSON value: finite numbers, no repeated key, no over-long integer, at any depth."""

    def check(self, value: Any, at: At) -> None:
        if isinstance(value, dict):
            _no_repeats(value, at)
            for k, v in value.items():
                self.check(v, at.key(k))
        elif isinstance(value, list):
            for i, v in enumerate(value):
                self.check(v, at.index(i))
        elif isinstance(value, _BigInt):
            at.bad(f"an integer of at most {MAX_INT_DIGITS} digits", value)
        elif isinstance(value, float) and not math.isfinite(value):
            at.bad("a finite number (JSON has no NaN or Infinity)", value)


#: Any JSON value (free-form fields such as ``settings``), still walked for faults.
ANY: Spec = _Any()


def _no_repeats(value: dict[str, Any], at: At) -> None:
    if isinstance(value, _Repeated):
        what = f"field `{at.field}`" if at.field else "the document"
        at.fail(f"{what} repeats the key {value.repeated!r}")


class Obj(Spec):
    """A JSON object with ``fields`` (required) and ``optional`` fields.

    Other keys are allowed (a later version only adds fields) and walked as :data:`ANY`.
    ``header=(format, latest)`` checks the ``format`` and ``version`` fields first. ``check``
    is called with the object and its :class:`At` once every field passed.
    """

    def __init__(
        self,
        fields: Mapping[str, Spec],
        optional: Mapping[str, Spec] | None = None,
        *,
        header: tuple[str, int] | None = None,
        check: Callable[[dict[str, Any], At], None] | None = None,
    ) -> None:
        self.fields, self.optional = dict(fields), dict(optional or {})
        self.header, self.extra = header, check

    def check(self, value: Any, at: At) -> None:
        if not isinstance(value, dict):
            at.bad("a JSON object", value)
        _no_repeats(value, at)
        if self.header is not None:
            fmt, latest = self.header
            if value.get("format") != fmt:
                at.fail(f"has format {value.get('format')!r}; expected {fmt!r}")
            Int(low=1).check(value.get("version"), at.key("version"))
            if value["version"] > latest:
                at.fail(f"has version {value['version']}; this symplane reads versions <= {latest}")
        for key, spec in self.fields.items():
            if key not in value:
                at.fail(f"field `{at.key(key).field}` is missing")
            spec.check(value[key], at.key(key))
        for key, v in value.items():
            if key not in self.fields:
                self.optional.get(key, ANY).check(v, at.key(key))
        if self.extra is not None:
            self.extra(value, at)


class Map(Spec):
    """A JSON object whose every value is ``value`` (the keys are any strings)."""

    def __init__(self, value: Spec) -> None:
        self.value = value

    def check(self, value: Any, at: At) -> None:
        if not isinstance(value, dict):
            at.bad("a JSON object", value)
        _no_repeats(value, at)
        for k, v in value.items():
            self.value.check(v, at.key(k))


class Arr(Spec):
    """A JSON array of ``item``; ``length`` exact, or at least ``min_length`` elements."""

    def __init__(self, item: Spec, length: int | None = None, *, min_length: int = 0) -> None:
        self.item, self.length, self.min_length = item, length, min_length

    def check(self, value: Any, at: At) -> None:
        if not isinstance(value, list):
            at.bad(self._expected(), value)
        if (self.length is not None and len(value) != self.length) or len(value) < self.min_length:
            at.bad(f"{self._expected()} (got {len(value)} elements)", value)
        for i, v in enumerate(value):
            self.item.check(v, at.index(i))

    def _expected(self) -> str:
        if self.length is not None:
            return f"an array of {self.length} elements"
        return f"an array of at least {self.min_length} elements" if self.min_length else "an array"


class Str(Spec):
    """A string; ``choices`` limits its values, ``name`` what it may name.

    ``name="plain"``: one file-name component (:func:`is_plain_name`); ``"relative"``: a
    relative path of such components separated by ``/`` (:func:`is_relative_name`).
    """

    def __init__(
        self,
        choices: Sequence[str] | None = None,
        *,
        name: str | None = None,
        max_length: int | None = None,
    ) -> None:
        self.choices, self.name, self.max_length = choices, name, max_length

    def check(self, value: Any, at: At) -> None:
        if not isinstance(value, str):
            at.bad("a string", value)
        if self.choices is not None and value not in self.choices:
            at.bad(f"one of {', '.join(map(repr, self.choices))}", value)
        if self.max_length is not None and len(value) > self.max_length:
            at.bad(f"a string of at most {self.max_length} characters", value)
        if self.name == "plain" and not is_plain_name(value):
            at.bad("a plain file name (no '/', '\\\\', '..', control characters, not empty)", value)
        if self.name == "relative" and not is_relative_name(value):
            at.bad("a relative path inside its folder (no '..', no leading '/')", value)


class Const(Spec):
    """Exactly ``value``."""

    def __init__(self, value: Any) -> None:
        self.value = value

    def check(self, value: Any, at: At) -> None:
        if value != self.value or type(value) is not type(self.value):
            at.bad(repr(self.value), value)


class Bool(Spec):
    """``true`` or ``false``."""

    def check(self, value: Any, at: At) -> None:
        if not isinstance(value, bool):
            at.bad("true or false", value)


def _range(low: float | None, high: float | None, strict_low: bool) -> str:
    parts = []
    if low is not None:
        parts.append(f"{'>' if strict_low else '>='} {low:g}")
    if high is not None:
        parts.append(f"<= {high:g}")
    return " " + " and ".join(parts) if parts else ""


class Int(Spec):
    """An integer (``true`` and ``1.0`` are not integers) in ``[low, high]``."""

    def __init__(self, low: int | None = None, high: int | None = None) -> None:
        self.low, self.high = low, high

    def check(self, value: Any, at: At) -> None:
        ok = isinstance(value, int) and not isinstance(value, bool)
        if (
            not ok
            or (self.low is not None and value < self.low)
            or (self.high is not None and value > self.high)
        ):
            at.bad(f"an integer{_range(self.low, self.high, False)}", value)


class Num(Spec):
    """A finite number in ``[low, high]`` (``(low, high]`` with ``strict_low``)."""

    def __init__(
        self, low: float | None = None, high: float | None = None, *, strict_low: bool = False
    ) -> None:
        self.low, self.high, self.strict_low = low, high, strict_low

    def check(self, value: Any, at: At) -> None:
        ok = (
            isinstance(value, int | float)
            and not isinstance(value, bool)
            and math.isfinite(value)
            and (
                self.low is None or value > self.low or (value == self.low and not self.strict_low)
            )
            and (self.high is None or value <= self.high)
        )
        if not ok:
            at.bad(f"a finite number{_range(self.low, self.high, self.strict_low)}", value)


class Nullable(Spec):
    """``null`` or ``spec``."""

    def __init__(self, spec: Spec) -> None:
        self.spec = spec

    def check(self, value: Any, at: At) -> None:
        if value is not None:
            self.spec.check(value, at)


def is_plain_name(name: str) -> bool:
    r"""Whether ``name`` is one ordinary file-name component, safe to join to a folder.

    Not empty, not ``.`` or ``..``, no separator (``/``, ``\\``), no drive (``:``), and no
    control character (a NUL ends a C string; a newline splits a log line).
    """
    return (
        name not in ("", ".", "..")
        and not any(c in name for c in "/\\:")
        and not any(ord(c) < 32 or ord(c) == 127 for c in name)
        and not any(0xD800 <= ord(c) <= 0xDFFF for c in name)  # a lone surrogate: no file name
    )


def is_relative_name(name: str) -> bool:
    """Whether ``name`` is a relative path of plain components separated by ``/``."""
    return bool(name) and all(is_plain_name(part) for part in name.split("/"))
