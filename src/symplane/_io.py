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

import os
import secrets
import struct
import zlib
from collections.abc import Iterator
from contextlib import AbstractContextManager, contextmanager
from pathlib import Path
from typing import IO, Any, BinaryIO, Literal, TextIO, overload

import numpy as np
import numpy.typing as npt

from .errors import InvalidArgumentError, ShapeError

__all__ = [
    "atomic_open",
    "read_png",
    "require_file",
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
    a = np.asarray(image)
    if a.dtype != np.uint8:
        raise TypeError(f"write_png: `image` must be uint8; got {a.dtype}")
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
    write_bytes_atomic(path, data)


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


def read_png(path: str | Path) -> npt.NDArray[np.uint8]:
    """Read an 8-bit, non-interlaced grayscale, RGB or RGBA PNG (alpha is dropped).

    All five PNG row filters are supported, so files re-saved by other tools load too.

    Parameters
    ----------
    path : str or Path
        A PNG file, e.g. one written by :func:`write_png`.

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
    ValueError
        If the file is not a PNG of a supported kind (bit depth 8, colour type 0, 2 or 6,
        no interlacing).

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> from symplane.synthetic import read_png, write_png
    >>> path = os.path.join(tempfile.mkdtemp(), "m.png")
    >>> write_png(path, np.array([[0, 255]], dtype=np.uint8))
    >>> read_png(path)
    array([[  0, 255]], dtype=uint8)
    """
    raw = require_file(path, "read_png").read_bytes()
    if raw[:8] != _PNG_SIG:
        raise InvalidArgumentError(f"read_png: {str(path)!r} is not a PNG file (bad signature)")
    pos = 8
    idat = bytearray()
    width = height = colour = -1
    while pos < len(raw):
        (length,) = struct.unpack(">I", raw[pos : pos + 4])
        tag = raw[pos + 4 : pos + 8]
        body = raw[pos + 8 : pos + 8 + length]
        pos += 12 + length
        if tag == b"IHDR":
            width, height, depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", body)
            if depth != 8 or colour not in (0, 2, 6) or interlace != 0:
                raise InvalidArgumentError(
                    f"read_png: {str(path)!r} must be an 8-bit, non-interlaced gray/RGB/RGBA "
                    f"PNG; got bit depth {depth}, colour type {colour}, interlace {interlace}"
                )
        elif tag == b"IDAT":
            idat += body
        elif tag == b"IEND":
            break
    if width < 0:
        raise InvalidArgumentError(f"read_png: {str(path)!r} has no IHDR chunk")
    channels = {0: 1, 2: 3, 6: 4}[colour]
    stride = width * channels
    buf = np.frombuffer(zlib.decompress(bytes(idat)), dtype=np.uint8)
    if buf.size != height * (stride + 1):
        raise InvalidArgumentError(
            f"read_png: {str(path)!r} has {buf.size} image bytes; expected {height * (stride + 1)}"
        )
    out = _unfilter(buf.reshape(height, stride + 1), width, channels, str(path))
    img = out.reshape(height, width, channels)
    if channels == 1:
        return img[:, :, 0].copy()
    return img[:, :, :3].copy()
