"""File input/output shared by the whole library: atomic writes, checked reads, PNG files.

The savers and exporters (scene folders, PNG files, annotation JSON, overlays, GLB/PLY) write
through :func:`atomic_open` or its shortcuts :func:`write_bytes_atomic` and
:func:`write_text_atomic`: the data goes to a temporary file in the destination's folder, is
flushed and fsynced, and then replaces the destination with :func:`os.replace`. A failure at any
point, an interrupt included, removes the temporary file and leaves the destination as it was,
so a reader sees the previous file or the new one, never part of one.

PNG files are read and written with the standard library (zlib) only; the public names are
:func:`symplane.synthetic.read_png` and :func:`symplane.synthetic.write_png`.
"""

from __future__ import annotations

import math
import os
import secrets
import struct
import zlib
from collections.abc import Iterator
from contextlib import AbstractContextManager, contextmanager
from pathlib import Path
from typing import IO, Any, BinaryIO, Literal, NoReturn, TextIO, overload

import numpy as np
import numpy.typing as npt

from .. import errors
from ..errors import ArgumentTypeError, FileFormatError, InvalidArgumentError, ShapeError
from .checks import describe
from .jsondoc import ANY, is_plain_name, load_json

__all__ = [
    "Fields",
    "atomic_open",
    "check_image_size",
    "check_path",
    "inside",
    "is_plain_name",
    "jpeg_size",
    "load_npy",
    "new_staging_folder",
    "npy_header",
    "optional_path",
    "png_header",
    "png_size",
    "read_json",
    "read_npy_header",
    "read_png",
    "require_file",
    "within",
    "write_bytes_atomic",
    "write_png",
    "write_text_atomic",
]

# Names that are already taken are retried; a hundred collisions in a row mean something else
# is wrong (a folder full of our own leftovers), and mkstemp gives up at the same count.
_TEMP_ATTEMPTS = 100
# Created like an ordinary file: the process umask decides the final permissions.
_FILE_MODE = 0o666


def _create_temp(dest: Path) -> tuple[int, Path]:
    """Create ``.<name>.<random>.tmp`` beside ``dest`` exclusively; return its descriptor."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    flags |= getattr(os, "O_BINARY", 0)  # Windows: no newline translation at the OS level
    for _ in range(_TEMP_ATTEMPTS):
        tmp = dest.with_name(f".{dest.name}.{secrets.token_hex(4)}.tmp")
        try:
            return os.open(tmp, flags, _FILE_MODE), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"atomic_open: no free temporary name beside {str(dest)!r}")


def new_staging_folder(base: Path, label: str) -> Path:
    """Create a new hidden folder ``.symplane-<label>-<8 hex>.tmp`` inside ``base``; return it.

    The staging folders of :mod:`symplane.annotate` and :mod:`symplane.dataset` are named so,
    and their clean-up recognises the name. Made with :func:`os.mkdir`'s default mode (what an
    ordinary ``mkdir`` gives); a name already taken is drawn again.
    """
    while True:
        staging = base / f".symplane-{label}-{secrets.token_hex(4)}.tmp"
        try:
            staging.mkdir()
        except FileExistsError:
            continue
        return staging


@contextmanager
def _atomic(dest: Path, mode: Literal["w", "wb"]) -> Iterator[IO[Any]]:
    fd, tmp = _create_temp(dest)
    try:
        with os.fdopen(fd, mode, encoding=None if "b" in mode else "utf-8") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, dest)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


@overload
def atomic_open(path: str | Path, mode: Literal["w"] = "w") -> AbstractContextManager[TextIO]: ...


@overload
def atomic_open(path: str | Path, mode: Literal["wb"]) -> AbstractContextManager[BinaryIO]: ...


def atomic_open(
    path: str | Path, mode: Literal["w", "wb"] = "w"
) -> AbstractContextManager[IO[Any]]:
    """Open a temporary file that replaces ``path`` when the ``with`` block succeeds.

    Text mode (``"w"``) writes UTF-8; ``"wb"`` writes bytes. The parent folder must exist. On
    any exception (``KeyboardInterrupt`` included) the temporary file is removed, ``path`` is
    left untouched and the exception propagates.

    Examples
    --------
    >>> import tempfile
    >>> p = Path(tempfile.mkdtemp()) / "a.txt"
    >>> with atomic_open(p) as fh:
    ...     _ = fh.write("hello")
    >>> p.read_text(), [q.name for q in p.parent.iterdir()]
    ('hello', ['a.txt'])
    """
    return _atomic(Path(path), mode)


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    """Replace ``path`` by ``data`` atomically (see :func:`atomic_open`); return it as a Path.

    Examples
    --------
    >>> import tempfile
    >>> write_bytes_atomic(Path(tempfile.mkdtemp()) / "b.bin", b"ab").read_bytes()
    b'ab'
    """
    with atomic_open(path, "wb") as fh:
        fh.write(data)
    return Path(path)


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Replace ``path`` by ``text`` (UTF-8) atomically; return it as a Path.

    Examples
    --------
    >>> import tempfile
    >>> write_text_atomic(Path(tempfile.mkdtemp()) / "t.txt", "ok").read_text()
    'ok'
    """
    with atomic_open(path, "w") as fh:
        fh.write(text)
    return Path(path)


def check_path(
    path: Any, func: str, name: str = "path", *, file: bool = True, empty: bool = False
) -> Path:
    """``path`` as a Path if it is a ``str`` or ``os.PathLike``, else an ArgumentTypeError.

    Numbers are refused rather than passed on: ``open(0)`` would silently use file descriptor 0
    (stdin). The empty path, which Path turns into the current folder, is an
    :class:`InvalidArgumentError` naming the argument unless ``empty`` allows it; ``file`` says
    whether the path names a file (to read or write) or a folder, for that message. A NUL
    character, which no file system allows, is an :class:`InvalidArgumentError` too.

    Examples
    --------
    >>> check_path("a/b.json", "writer")
    PosixPath('a/b.json')
    >>> check_path(3, "writer")
    Traceback (most recent call last):
    ...
    symplane.errors.ArgumentTypeError: writer: `path` must be a str or os.PathLike; got int 3
    >>> check_path("", "reader")
    Traceback (most recent call last):
    ...
    symplane.errors.InvalidArgumentError: reader: `path` must be a non-empty file path; got ''
    """
    if not isinstance(path, str | os.PathLike):
        raise ArgumentTypeError(
            f"{func}: `{name}` must be a str or os.PathLike; got {describe(path)}"
        )
    try:
        fspath = os.fspath(path)
    except TypeError as err:  # a PathLike whose __fspath__ returns something odd
        raise ArgumentTypeError(f"{func}: `{name}` is not a usable path ({err})") from None
    if not isinstance(fspath, str):  # a PathLike of bytes
        raise ArgumentTypeError(f"{func}: `{name}` must be a text path; got {fspath!r}")
    if fspath == "" and not empty:
        if file:
            raise InvalidArgumentError(f"{func}: `{name}` must be a non-empty file path; got ''")
        raise InvalidArgumentError(
            f"{func}: `{name}` is an empty path; pass '.' for the current folder"
        )
    if "\0" in fspath:
        raise InvalidArgumentError(f"{func}: `{name}` contains a NUL character: {fspath!r}")
    return Path(fspath)


def optional_path(value: Any, func: str, name: str, *, file: bool = True) -> Path | None:
    """None, or ``value`` checked by :func:`check_path`."""
    return None if value is None else check_path(value, func, name, file=file)


def require_file(path: str | Path, func: str, error: type[Exception] = FileNotFoundError) -> Path:
    """``path`` as a Path if it is an existing file, else raise ``error`` naming ``func``.

    Examples
    --------
    >>> require_file("/no/such/file", "reader")
    Traceback (most recent call last):
    ...
    FileNotFoundError: reader: '/no/such/file' does not exist or is not a file
    """
    p = Path(path)
    if not p.is_file():
        raise error(f"{func}: {str(p)!r} does not exist or is not a file")
    return p


# --------------------------------------------------------------------------- PNG
_PNG_SIG = b"\x89PNG\r\n\x1a\n"


def _chunk(tag: bytes, data: bytes) -> bytes:
    crc = zlib.crc32(tag + data) & 0xFFFFFFFF
    return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", crc)


def write_png(path: str | Path, image: npt.ArrayLike) -> None:
    """Write an 8-bit grayscale or RGB image as a PNG file (no filtering, zlib level 6).

    The file is replaced atomically: an interrupted write leaves the previous file, if any.

    Parameters
    ----------
    path : str or Path
        Output file (its folder must exist).
    image : array_like of uint8
        Grayscale ``(H, W)`` or RGB ``(H, W, 3)``.

    Returns
    -------
    None

    Shapes
    ------
    - ``image``: ``(H, W)`` or ``(H, W, 3)``

    Raises
    ------
    ShapeError
        If ``image`` has another shape.
    TypeError
        If ``image`` is not uint8.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from symplane.synthetic import read_png, write_png
    >>> img = np.arange(24, dtype=np.uint8).reshape(2, 4, 3)
    >>> path = os.path.join(tempfile.mkdtemp(), "a.png")
    >>> write_png(path, img)
    >>> bool((read_png(path) == img).all())
    True
    """
    dest = check_path(path, "write_png")
    try:
        a = np.asarray(image)
    except (TypeError, ValueError):  # ragged nested lists
        raise ShapeError("write_png: `image` must be a rectangular uint8 array") from None
    if a.dtype != np.uint8:
        raise ArgumentTypeError(f"write_png: `image` must be uint8; got {a.dtype}")
    if a.ndim == 2:
        colour = 0
        a3 = a[:, :, None]
    elif a.ndim == 3 and a.shape[2] == 3:
        colour = 2
        a3 = a
    else:
        raise ShapeError(f"write_png: `image` must be (H, W) or (H, W, 3); got {a.shape}")
    h, w, c = a3.shape
    if h == 0 or w == 0:
        raise ShapeError(f"write_png: `image` must be non-empty; got {a.shape}")
    rows = np.concatenate([np.zeros((h, 1), np.uint8), a3.reshape(h, w * c)], axis=1)
    header = struct.pack(">IIBBBBB", w, h, 8, colour, 0, 0, 0)
    data = _PNG_SIG + _chunk(b"IHDR", header)
    data += _chunk(b"IDAT", zlib.compress(np.ascontiguousarray(rows).tobytes(), 6))
    data += _chunk(b"IEND", b"")
    write_bytes_atomic(dest, data)


def _paeth(a: int, b: int, c: int) -> int:
    p = a + b - c
    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
    if pa <= pb and pa <= pc:
        return a
    return b if pb <= pc else c


def _unfilter(
    buf: npt.NDArray[np.uint8], width: int, channels: int, path: str
) -> npt.NDArray[np.uint8]:
    """Undo the per-row PNG filters of ``buf`` ``(H, stride + 1)``; returns ``(H, stride)``."""
    height, stride = buf.shape[0], width * channels
    out = np.zeros((height, stride), dtype=np.uint8)
    prev = np.zeros(stride, dtype=np.uint8)
    for r in range(height):
        kind, line = int(buf[r, 0]), buf[r, 1:]
        if kind == 0:
            cur = line.copy()
        elif kind == 1:  # Sub: cumulative sum per channel, modulo 256
            cur = (np.cumsum(line.reshape(width, channels), axis=0) % 256).astype(np.uint8)
            cur = cur.reshape(stride)
        elif kind == 2:  # Up
            cur = (line.astype(np.uint16) + prev).astype(np.uint8)
        elif kind in (3, 4):  # Average, Paeth: sequential
            vals = line.tolist()
            up = prev.tolist()
            res = [0] * stride
            for i in range(stride):
                left = res[i - channels] if i >= channels else 0
                if kind == 3:
                    pred = (left + up[i]) // 2
                else:
                    pred = _paeth(left, up[i], up[i - channels] if i >= channels else 0)
                res[i] = (vals[i] + pred) & 255
            cur = np.array(res, dtype=np.uint8)
        else:
            raise InvalidArgumentError(f"read_png: {path!r} uses unknown row filter {kind}")
        out[r] = cur
        prev = cur
    return out


def read_png(path: str | Path, *, size: tuple[int, int] | None = None) -> npt.NDArray[np.uint8]:
    """Read an 8-bit, non-interlaced grayscale, RGB or RGBA PNG (alpha is dropped).

    All five PNG row filters are supported, so files re-saved by other tools load too.

    Parameters
    ----------
    path : str or Path
        A PNG file, e.g. one written by :func:`write_png`.
    size : (int, int), optional
        The expected ``(height, width)``. A file whose header declares another size is
        rejected before its pixels are decompressed.

    Returns
    -------
    ndarray of uint8
        ``(H, W)`` for grayscale, ``(H, W, 3)`` for RGB or RGBA.

    Shapes
    ------
    - return: ``(H, W)`` or ``(H, W, 3)``

    Raises
    ------
    FileNotFoundError
        If ``path`` is not an existing file.
    FileFormatError
        If the file is not a PNG of a supported kind (bit depth 8, colour type 0, 2 or 6,
        no interlacing), is truncated or corrupt (chunk lengths, CRCs, zlib stream), declares
        another size than ``size``, or more than :data:`symplane.errors.MAX_IMAGE_PIXELS`
        pixels (a decompression bomb: nothing is allocated for it).

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from symplane.synthetic import read_png, write_png
    >>> path = os.path.join(tempfile.mkdtemp(), "m.png")
    >>> write_png(path, np.array([[0, 255]], dtype=np.uint8))
    >>> read_png(path)
    array([[  0, 255]], dtype=uint8)
    """
    raw = require_file(check_path(path, "read_png"), "read_png").read_bytes()
    where = f"read_png: {str(path)!r}"
    chunks, (width, height, depth, colour, interlace) = png_header(raw, where)
    if depth != 8 or colour not in (0, 2, 6) or interlace != 0:
        raise FileFormatError(
            f"{where} must be an 8-bit, non-interlaced gray/RGB/RGBA PNG; got bit depth "
            f"{depth}, colour type {colour}, interlace {interlace}"
        )
    check_image_size(height, width, where, size=size)
    channels = {0: 1, 2: 3, 6: 4}[colour]
    stride = width * channels
    expected = height * (stride + 1)
    idat = b"".join(body for tag, body in chunks if tag == b"IDAT")
    # Decompress at most one byte more than the header allows: a stream that inflates further
    # is rejected without ever holding more than the declared image in memory.
    inflate = zlib.decompressobj()
    try:
        data = inflate.decompress(idat, expected + 1)
    except zlib.error as err:
        raise FileFormatError(f"{where} has a corrupt image stream ({err})") from None
    if len(data) != expected or not inflate.eof:
        raise FileFormatError(
            f"{where} has {len(data)}{'+' if len(data) > expected else ''} image bytes in a "
            f"{'complete' if inflate.eof else 'truncated'} stream; its header declares "
            f"{height}x{width} pixels, {expected} bytes"
        )
    buf = np.frombuffer(data, dtype=np.uint8)
    try:
        out = _unfilter(buf.reshape(height, stride + 1), width, channels, path=str(path))
    except InvalidArgumentError as err:
        raise FileFormatError(str(err)) from None
    img = out.reshape(height, width, channels)
    if channels == 1:
        return img[:, :, 0].copy()
    return img[:, :, :3].copy()


def _png_chunks(raw: bytes, where: str) -> list[tuple[bytes, bytes]]:
    """The chunks up to IEND, each checked for a complete body and a matching CRC."""
    out: list[tuple[bytes, bytes]] = []
    pos = 8
    while True:
        if pos + 12 > len(raw):
            raise FileFormatError(f"{where} is truncated (no IEND chunk after {pos} bytes)")
        (length,) = struct.unpack(">I", raw[pos : pos + 4])
        tag = raw[pos + 4 : pos + 8]
        end = pos + 8 + length
        if end + 4 > len(raw):
            raise FileFormatError(
                f"{where} is truncated: chunk {tag!r} declares {length} bytes, "
                f"{max(len(raw) - pos - 12, 0)} remain"
            )
        body = raw[pos + 8 : end]
        (crc,) = struct.unpack(">I", raw[end : end + 4])
        if zlib.crc32(tag + body) & 0xFFFFFFFF != crc:
            raise FileFormatError(f"{where} is corrupt: chunk {tag!r} fails its CRC check")
        if tag == b"IEND":
            return out
        out.append((tag, body))
        pos = end + 4


def check_image_size(
    height: int, width: int, where: str, size: tuple[int, int] | None = None
) -> None:
    """Reject a declared image size that is empty, differs from ``size`` or exceeds the limit."""
    if height < 1 or width < 1:
        raise FileFormatError(f"{where} declares an empty image ({height}x{width} pixels)")
    if size is not None and (height, width) != tuple(size):
        raise FileFormatError(
            f"{where} declares {height}x{width} pixels; expected {size[0]}x{size[1]}"
        )
    if height * width > errors.MAX_IMAGE_PIXELS:
        raise FileFormatError(
            f"{where} declares {height}x{width} = {height * width} pixels, more than "
            f"symplane.errors.MAX_IMAGE_PIXELS = {errors.MAX_IMAGE_PIXELS} (a decompression "
            "bomb?); raise that limit to read it"
        )


# --------------------------------------------------------------------------- checked reads
def read_json(path: str | Path, func: str, error: type[Exception] = FileNotFoundError) -> Any:
    """Parse a JSON file strictly (:func:`.jsondoc.load_json` with the free-form schema).

    Every fault of :mod:`.jsondoc` (encoding, depth, repeated keys, NaN, huge integers) is a
    :class:`FileFormatError`; the readers of symplane's own files pass their schema instead.
    """
    return load_json(check_path(path, func), func, ANY, missing=error)


def within(folder: str | Path, path: str | Path, func: str) -> Path:
    """``path`` as a Path when, every symbolic link resolved, it lies inside ``folder``.

    The rule of every loader: nothing outside the folder it was given is read, whether named
    by a path or reached through a link. A link inside the folder to a file inside the folder
    is fine. Otherwise a :class:`FileFormatError` names the path and where it leads.

    Examples
    --------
    >>> import tempfile
    >>> root = Path(tempfile.mkdtemp())
    >>> (root / "a.png").symlink_to("/etc/hostname")
    >>> within(root, root / "a.png", "reader")
    Traceback (most recent call last):
    ...
    symplane.errors.FileFormatError: reader: '...a.png' leads outside ... (to '/etc/hostname')...
    """
    real = _escape(folder, path)
    if real is not None:
        raise FileFormatError(f"{func}: {str(path)!r} {_outside(folder, real)}")
    return Path(path)


def _escape(folder: str | Path, path: str | Path) -> str | None:
    """Where ``path`` really leads when that is outside ``folder``; None when inside."""
    real_root = os.path.realpath(folder)
    real = os.path.realpath(path)
    return None if real == real_root or Path(real).is_relative_to(real_root) else real


def _outside(folder: str | Path, real: str) -> str:
    return (
        f"leads outside {str(folder)!r} (to {real!r}); symplane reads nothing outside the "
        "folder it is given, by path or through a link"
    )


class Fields:
    """Typed access to one JSON object of a file, with errors naming the file and the field.

    ``where`` is the path of this object inside the document (``"views[3]."``), prefixed to
    field names in messages.
    """

    def __init__(self, doc: Any, path: str | Path, func: str, where: str = "") -> None:
        self.path, self.func, self.where = str(path), func, where
        if not isinstance(doc, dict):
            what = f"`{where[:-1]}`" if where else "the document"
            self.fail(f"{what} must be a JSON object; got {describe(doc)}")
        self.doc: dict[str, Any] = doc

    def fail(self, message: str) -> NoReturn:
        raise FileFormatError(f"{self.func}: {self.path!r}: {message}")

    def _get(self, key: str) -> Any:
        if key not in self.doc:
            self.fail(f"field `{self.where}{key}` is missing")
        return self.doc[key]

    def _bad(self, key: str, expected: str, value: Any) -> NoReturn:
        self.fail(f"field `{self.where}{key}` must be {expected}; got {describe(value)}")

    def format_version(self, fmt: str, latest: int) -> int:
        """Check the ``format`` field and return the ``version`` (at most ``latest``)."""
        if self.doc.get("format") != fmt:
            self.fail(f"has format {self.doc.get('format')!r}; expected {fmt!r}")
        version = self.int_("version", minimum=1)
        if version > latest:
            self.fail(f"has version {version}; this symplane reads versions <= {latest}")
        return version

    def has(self, key: str) -> bool:
        """Whether the field is present."""
        return key in self.doc

    def str_(self, key: str) -> str:
        """A string field."""
        value = self._get(key)
        if not isinstance(value, str):
            self._bad(key, "a string", value)
        return value

    def int_(self, key: str, *, minimum: int | None = None) -> int:
        """An integer field (``true``/``false`` and ``1.0`` are not integers), ``>= minimum``."""
        value = self._get(key)
        if isinstance(value, bool) or not isinstance(value, int):
            self._bad(key, "an integer", value)
        if minimum is not None and value < minimum:
            self._bad(key, f"an integer >= {minimum}", value)
        return value

    def number(self, key: str) -> float:
        """A finite number field."""
        value = self._get(key)
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
        ):
            self._bad(key, "a finite number", value)
        return float(value)

    def list_(self, key: str) -> list[Any]:
        """A list field."""
        value = self._get(key)
        if not isinstance(value, list):
            self._bad(key, "a list", value)
        return value

    def object(self, key: str) -> Fields:
        """A nested object field."""
        return Fields(self._get(key), self.path, self.func, f"{self.where}{key}.")

    def item(self, key: str, index: int) -> Fields:
        """Element ``index`` of a list field, which must be an object."""
        return Fields(self.list_(key)[index], self.path, self.func, f"{self.where}{key}[{index}].")

    def array(
        self, key: str, shape: tuple[int | None, ...], *, kind: Literal["float", "bool"] = "float"
    ) -> npt.NDArray[Any]:
        """A finite float (or boolean) array field of the given shape (``None``: any size)."""
        value = self._get(key)
        spec = "(" + ", ".join("N" if n is None else str(n) for n in shape) + ")"
        expected = f"a {'finite numeric' if kind == 'float' else 'boolean'} array of shape {spec}"
        try:
            arr = np.array(value, dtype=object if kind == "bool" else np.float64)
        except (TypeError, ValueError):
            self._bad(key, expected, value)
        if kind == "bool":
            if not all(isinstance(v, bool) for v in arr.reshape(-1)):
                self._bad(key, expected, value)
            arr = arr.astype(bool)
        elif _is_nested_bool(value) or not np.isfinite(arr).all():
            self._bad(key, expected, value)
        fits = arr.ndim == len(shape) and all(
            n is None or n == m for n, m in zip(shape, arr.shape, strict=True)
        )
        if not fits:
            if not (arr.size == 0 and len(shape) == 2 and shape[0] is None):  # [] for no rows
                self._bad(key, f"{expected} (got shape {arr.shape})", value)
            arr = arr.reshape(0, *(n or 0 for n in shape[1:]))
        return arr

    def file_name(self, key: str) -> str:
        """A name used as one file-name component under the file's folder.

        No separators, not ``.``/``..``, not empty: names read from a file never reach outside
        its folder.
        """
        value = self._get(key)
        if not isinstance(value, str) or not is_plain_name(value):
            self._bad(key, "a plain file name (no '/', '\\\\', '..', not empty)", value)
        return value


def _is_nested_bool(value: Any) -> bool:
    if isinstance(value, bool):
        return True
    return isinstance(value, list) and any(_is_nested_bool(v) for v in value)


def inside(folder: str | Path, name: str, func: str, source: str) -> Path:
    """``folder / name`` when the name stays inside ``folder``.

    An absolute name, one whose ``..`` parts climb above ``folder``, or one that reaches
    outside it through a symbolic link (:func:`within`) is a :class:`FileFormatError` naming
    ``source`` (the file the name was read from). Links inside the folder to files inside it
    are followed as usual.
    """
    if "\0" in name or Path(name).is_absolute() or Path(name).drive:
        raise FileFormatError(
            f"{func}: {source}: the name {name!r} is absolute; names must be relative to "
            f"{str(folder)!r}"
        )
    norm = os.path.normpath(name)
    if norm == ".." or norm.startswith(".." + os.sep) or (os.altsep and norm.startswith("..")):
        raise FileFormatError(
            f"{func}: {source}: the name {name!r} leads outside {str(folder)!r} (to {norm!r})"
        )
    real = _escape(folder, Path(folder) / name)
    if real is not None:
        raise FileFormatError(f"{func}: {source}: the name {name!r} {_outside(folder, real)}")
    return Path(folder) / name


def load_npy(
    path: str | Path, func: str, *, shape: tuple[int, ...], kinds: str
) -> npt.NDArray[Any]:
    """Load a ``.npy`` file after checking its header (no pickles).

    The declared shape must equal ``shape`` and the dtype kind be one of ``kinds`` (numpy kind
    codes, e.g. ``"f"`` or ``"iu"``), so a header declaring a huge array allocates nothing.
    """
    p = require_file(path, func)
    where = f"{func}: {str(p)!r}"
    try:
        with open(p, "rb") as fh:
            got, fortran, dtype = read_npy_header(fh, where, kinds)
            if tuple(got) != tuple(shape):
                raise FileFormatError(
                    f"{where} declares shape {tuple(got)}; expected {tuple(shape)}"
                )
            count = math.prod(shape)
            data = np.fromfile(fh, dtype=dtype, count=count)
    except FileFormatError:
        raise
    except (ValueError, OSError, EOFError) as err:
        raise FileFormatError(f"{where} is not a valid .npy file ({err})") from None
    if data.size != count:
        raise FileFormatError(f"{where} is truncated: {data.size} of {count} values")
    return data.reshape(shape, order="F" if fortran else "C")


def read_npy_header(
    fh: IO[bytes], where: str, kinds: str
) -> tuple[tuple[int, ...], bool, np.dtype[Any]]:
    """``(shape, fortran_order, dtype)`` from an open ``.npy`` file's header (no data read).

    ``where`` starts the messages (the function and the file, or the archive member).
    """
    version = np.lib.format.read_magic(fh)
    if version == (1, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh)
    elif version == (2, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh)
    else:
        raise FileFormatError(f"{where} has .npy version {version}; expected 1.0 or 2.0")
    if dtype.hasobject or dtype.kind not in kinds:
        raise FileFormatError(f"{where} holds dtype {dtype}; expected kind {kinds!r}")
    return tuple(int(n) for n in shape), bool(fortran), dtype


def npy_header(path: str | Path, func: str, *, kinds: str) -> tuple[int, ...]:
    """The shape a ``.npy`` file declares, its dtype kind checked against ``kinds``.

    Only the header is read, so a caller can check the shape (then read the file with
    :func:`load_npy`) before anything is allocated. A malformed header, another version than
    1.0 or 2.0, an object dtype (a pickle) or another kind is a :class:`FileFormatError`.

    Examples
    --------
    >>> import tempfile
    >>> p = Path(tempfile.mkdtemp()) / "a.npy"
    >>> np.save(p, np.zeros((2, 3), np.float32))
    >>> npy_header(p, "reader", kinds="f")
    (2, 3)
    """
    p = require_file(path, func)
    where = f"{func}: {str(p)!r}"
    try:
        with open(p, "rb") as fh:
            return read_npy_header(fh, where, kinds)[0]
    except FileFormatError:
        raise
    except (ValueError, OSError, EOFError) as err:
        raise FileFormatError(f"{where} is not a valid .npy file ({err})") from None


def png_header(raw: bytes, where: str) -> tuple[list[tuple[bytes, bytes]], tuple[int, ...]]:
    """The checked chunks and the IHDR fields (width, height, depth, colour, interlace)."""
    if raw[:8] != _PNG_SIG:
        raise FileFormatError(f"{where} is not a PNG file (bad signature)")
    chunks = _png_chunks(raw, where)
    if not chunks or chunks[0][0] != b"IHDR" or len(chunks[0][1]) != 13:
        raise FileFormatError(f"{where} does not start with a 13-byte IHDR chunk")
    width, height, depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", chunks[0][1])
    return chunks, (width, height, depth, colour, interlace)


def png_size(raw: bytes, where: str) -> tuple[tuple[int, int], bool]:
    """``((height, width), supported)`` of a PNG, from its checked chunks.

    ``supported`` says whether :func:`read_png` decodes it (8-bit, non-interlaced gray/RGB/RGBA).
    """
    _, (width, height, depth, colour, interlace) = png_header(raw, where)
    return (height, width), depth == 8 and colour in (0, 2, 6) and interlace == 0


# JPEG markers that carry no length field (RSTn, SOI, EOI, TEM).
_JPEG_STANDALONE = {*range(0xD0, 0xDA), 0x01}
# Start-of-frame markers (baseline, progressive, lossless, arithmetic), i.e. not DHT/JPG/DAC.
_JPEG_SOF = {*range(0xC0, 0xD0)} - {0xC4, 0xC8, 0xCC}


def jpeg_size(raw: bytes, where: str) -> tuple[int, int]:
    """``(height, width)`` of a JPEG from its frame header, checking that the file is complete.

    The segments are walked from SOI (skipping APPn, so an EXIF thumbnail is never mistaken for
    the image) to the first start of scan; the entropy-coded data after it must end in an EOI
    marker, which a truncated download or copy lacks.
    """
    if raw[:2] != b"\xff\xd8":
        raise FileFormatError(f"{where} is not a JPEG file (no SOI marker)")
    pos, size = 2, None
    while True:
        while pos < len(raw) and raw[pos] == 0xFF and pos + 1 < len(raw) and raw[pos + 1] == 0xFF:
            pos += 1  # fill bytes
        if pos + 4 > len(raw) or raw[pos] != 0xFF:
            raise FileFormatError(f"{where} is truncated or corrupt (bad segment at byte {pos})")
        marker = raw[pos + 1]
        if marker in _JPEG_STANDALONE:
            pos += 2
            continue
        (length,) = struct.unpack(">H", raw[pos + 2 : pos + 4])
        if length < 2 or pos + 2 + length > len(raw):
            raise FileFormatError(f"{where} is truncated (segment at byte {pos})")
        if marker in _JPEG_SOF and length >= 7:
            height, width = struct.unpack(">HH", raw[pos + 5 : pos + 9])
            size = (int(height), int(width))
        if marker == 0xDA:  # start of scan: the compressed data follows
            break
        pos += 2 + length
    if size is None:
        raise FileFormatError(f"{where} has no frame header (SOF) before its image data")
    if raw.rfind(b"\xff\xd9", pos) < 0:
        raise FileFormatError(f"{where} is truncated: its image data has no end (EOI) marker")
    return size
