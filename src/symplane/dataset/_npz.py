"""``.npz`` archives written byte for byte the same on every run, and read after their headers.

:func:`numpy.savez` stamps each member with the current time, so the same arrays give other
bytes on every run; :func:`write_npz` writes a standard archive (``numpy.load`` reads it) with a
fixed timestamp. :func:`read_npz` reads the members a caller expects, each only after its
``.npy`` header declared the expected shape and dtype kind, and its stored size fits them: a
damaged or hostile archive is a :class:`~symplane.errors.FileFormatError` naming the file, and
allocates nothing first.
"""

from __future__ import annotations

import io
import math
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .._internal.io import atomic_open, read_npy_header
from ..errors import FileFormatError

__all__ = ["read_npz", "write_npz"]

# The DOS epoch, the earliest time a zip entry can carry.
_EPOCH = (1980, 1, 1, 0, 0, 0)
# The most bytes a .npy header takes beyond its data (numpy pads headers to 64 bytes; long
# shapes of version 2 need more), for the bound on a member's stored size.
_HEADER_SLACK = 4096


def write_npz(path: Path, arrays: Mapping[str, npt.NDArray[Any]]) -> None:
    """Write ``arrays`` to ``path`` as a deflated ``.npz``, atomically and deterministically."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, array in arrays.items():
            member = io.BytesIO()
            np.lib.format.write_array(member, np.ascontiguousarray(array), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_EPOCH)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, member.getvalue())
    with atomic_open(path, "wb") as fh:
        fh.write(buf.getvalue())


def _read_member(
    zf: zipfile.ZipFile, name: str, shape: tuple[int | None, ...], kinds: str, where: str
) -> npt.NDArray[Any]:
    member = f"{name}.npy"
    try:
        info = zf.getinfo(member)
    except KeyError:
        raise FileFormatError(f"{where} has no array {name!r}") from None
    with zf.open(info) as fh:
        got, fortran, dtype = read_npy_header(fh, f"{where}: {name!r}", kinds)
        ok = len(got) == len(shape) and all(
            e is None or g == e for g, e in zip(got, shape, strict=True)
        )
        if not ok:
            want = tuple("?" if e is None else e for e in shape)
            raise FileFormatError(f"{where}: {name!r} has shape {tuple(got)}; expected {want}")
        count = math.prod(got)
        nbytes = count * dtype.itemsize
        if info.file_size > nbytes + _HEADER_SLACK:
            raise FileFormatError(
                f"{where}: {name!r} stores {info.file_size} bytes for {nbytes} bytes of data"
            )
        raw = fh.read(nbytes + 1)
    if len(raw) != nbytes:
        raise FileFormatError(
            f"{where}: {name!r} holds {len(raw)} bytes of data; its header declares {nbytes}"
        )
    data = np.frombuffer(raw, dtype=dtype, count=count)
    return data.reshape(got, order="F" if fortran else "C").copy()


def read_npz(
    path: Path, func: str, members: Mapping[str, tuple[tuple[int | None, ...], str]]
) -> dict[str, npt.NDArray[Any]]:
    """The ``members`` of the archive ``path``: ``name -> (shape, dtype kinds)`` each.

    ``None`` in a shape accepts any length on that axis. Other members are ignored (a later
    version of a format only adds arrays).
    """
    where = f"{func}: {str(path)!r}"
    try:
        with zipfile.ZipFile(path) as zf:
            return {
                name: _read_member(zf, name, shape, kinds=kinds, where=where)
                for name, (shape, kinds) in members.items()
            }
    except FileFormatError:
        raise
    except FileNotFoundError:
        raise FileFormatError(f"{where} is missing") from None
    except (zipfile.BadZipFile, zipfile.LargeZipFile, ValueError, OSError, EOFError) as err:
        raise FileFormatError(f"{where} is not a valid .npz archive ({err})") from None
    except Exception as err:  # zlib.error and the like from a corrupt member
        raise FileFormatError(f"{where} is not a valid .npz archive ({err})") from None
