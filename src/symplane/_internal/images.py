"""The declared size of an image file, read from its header before any decoder runs.

:func:`image_header` recognises a file by its first bytes (never by its suffix) and reads the
size its header declares: PNG (IHDR, with every chunk's CRC checked), JPEG (the frame header,
the file checked for its end marker), TIFF and BigTIFF (the first image directory, the one a
decoder reads), BMP (the info header, RLE included) and WebP (``VP8``, ``VP8L`` and ``VP8X``).
A loader checks that size against :data:`symplane.errors.MAX_IMAGE_PIXELS` first, so a small
file that declares a huge image (a decompression bomb) allocates nothing. Any other content is
refused: a format whose size cannot be checked is not handed to a decoder.
"""

from __future__ import annotations

import struct

from ..errors import FileFormatError
from .io import jpeg_size, png_size

__all__ = ["FORMATS", "bmp_size", "image_header", "tiff_size", "webp_size"]

#: The formats :func:`image_header` reads.
FORMATS = ("PNG", "JPEG", "TIFF", "BMP", "WebP")

# TIFF tags of the image size, and the field types they may have (SHORT, LONG, LONG8).
_WIDTH, _LENGTH = 256, 257
_INT_TYPES = {3: "H", 4: "I", 16: "Q"}


def _unpack(fmt: str, raw: bytes, pos: int, where: str) -> tuple[int, ...]:
    size = struct.calcsize(fmt)
    if pos < 0 or pos + size > len(raw):
        raise FileFormatError(f"{where} is truncated (its header ends at byte {len(raw)})")
    return struct.unpack_from(fmt, raw, pos)


def tiff_size(raw: bytes, where: str) -> tuple[int, int]:
    """``(height, width)`` from the first image directory of a TIFF or BigTIFF file."""
    order = {b"II": "<", b"MM": ">"}[raw[:2]]
    (version,) = _unpack(order + "H", raw, 2, where=where)
    if version == 42:
        (ifd,) = _unpack(order + "I", raw, 4, where=where)
        (n,) = _unpack(order + "H", raw, ifd, where=where)
        entry, head, value = 12, 2, "I"
    elif version == 43:
        (ifd,) = _unpack(order + "Q", raw, 8, where=where)
        (n,) = _unpack(order + "Q", raw, ifd, where=where)
        entry, head, value = 20, 8, "Q"
    else:
        raise FileFormatError(f"{where} is not a TIFF file (version {version})")
    if ifd + head + n * entry > len(raw):
        raise FileFormatError(f"{where} is truncated: its first directory declares {n} entries")
    size: dict[int, int] = {}
    for k in range(n):
        pos = ifd + head + k * entry
        tag, kind = _unpack(order + "HH", raw, pos, where=where)
        if tag in (_WIDTH, _LENGTH) and kind in _INT_TYPES:
            offset = pos + 4 + struct.calcsize(value)
            (size[tag],) = _unpack(order + _INT_TYPES[kind], raw, offset, where=where)
    if _WIDTH not in size or _LENGTH not in size:
        raise FileFormatError(f"{where} declares no image width and length in its directory")
    return size[_LENGTH], size[_WIDTH]


def bmp_size(raw: bytes, where: str) -> tuple[int, int]:
    """``(height, width)`` from a BMP file's info header (core, OS/2 or Windows, any version)."""
    (header,) = _unpack("<I", raw, 14, where=where)
    if header == 12:  # BITMAPCOREHEADER: unsigned 16-bit sizes
        width, height = _unpack("<HH", raw, 18, where=where)
    elif header >= 16:  # OS/2 2.x and BITMAPINFOHEADER and later: signed 32-bit sizes
        width, height = _unpack("<ii", raw, 18, where=where)
    else:
        raise FileFormatError(f"{where} has an unknown BMP header of {header} bytes")
    return abs(height), width  # a negative height: rows stored top-down


def webp_size(raw: bytes, where: str) -> tuple[int, int]:
    """``(height, width)`` of a WebP file (lossy ``VP8``, lossless ``VP8L``, extended ``VP8X``)."""
    chunk = raw[12:16]
    if chunk == b"VP8 ":
        if raw[23:26] != b"\x9d\x01\x2a":
            raise FileFormatError(f"{where} has a corrupt VP8 frame header")
        width, height = _unpack("<HH", raw, 26, where=where)
        return height & 0x3FFF, width & 0x3FFF
    if chunk == b"VP8L":
        (sig,) = _unpack("<B", raw, 20, where=where)
        if sig != 0x2F:
            raise FileFormatError(f"{where} has a corrupt VP8L header")
        (bits,) = _unpack("<I", raw, 21, where=where)
        return ((bits >> 14) & 0x3FFF) + 1, (bits & 0x3FFF) + 1
    if chunk == b"VP8X":
        if len(raw) < 30:
            raise FileFormatError(f"{where} is truncated (its header ends at byte {len(raw)})")
        width = 1 + int.from_bytes(raw[24:27], "little")
        height = 1 + int.from_bytes(raw[27:30], "little")
        return height, width
    raise FileFormatError(f"{where} is a WebP file with the unknown first chunk {chunk!r}")


def image_header(raw: bytes, where: str) -> tuple[str, tuple[int, int]]:
    """``(format, (height, width))`` of an image file from its first bytes (see the module).

    ``format`` is one of :data:`FORMATS`, or ``"PNG-other"`` for a valid PNG that
    :func:`~symplane._internal.io.read_png` does not decode itself (16-bit, palette,
    interlaced). Raises :class:`FileFormatError` naming ``where`` for an empty file, an
    unknown format, or a truncated or corrupt header.
    """
    if not raw:
        raise FileFormatError(f"{where} is empty (0 bytes)")
    if raw[:8] == b"\x89PNG\r\n\x1a\n":
        size, supported = png_size(raw, where)
        return ("PNG" if supported else "PNG-other"), size
    if raw[:2] == b"\xff\xd8":
        return "JPEG", jpeg_size(raw, where)
    if raw[:4] in (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+"):
        return "TIFF", tiff_size(raw, where)
    if raw[:2] == b"BM":
        return "BMP", bmp_size(raw, where)
    if raw[:4] == b"RIFF" and raw[8:12] == b"WEBP":
        return "WebP", webp_size(raw, where)
    raise FileFormatError(
        f"{where} cannot decode the file: it is not a {', '.join(FORMATS[:-1])} or "
        f"{FORMATS[-1]} file (it starts with "
        f"{raw[:8]!r}); other formats are refused, as their size cannot be checked before "
        "decoding"
    )
