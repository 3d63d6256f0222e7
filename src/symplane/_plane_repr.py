"""The text form of a :class:`~symplane.Plane` (kept out of ``plane.py`` for size).

A single plane prints its normal and offset. A batch prints its shape, dtype and backend (and
device for torch), then the values; batches of more than :data:`SUMMARY_THRESHOLD` numbers are
summarised the numpy way (the first and last :data:`EDGE_ITEMS` rows around ``...``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._internal.backend import is_torch, to_host

__all__ = ["EDGE_ITEMS", "SUMMARY_THRESHOLD", "plane_repr"]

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
