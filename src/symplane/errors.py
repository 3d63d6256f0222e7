"""Exceptions raised by symplane.

Every error symplane raises on bad input is a subclass of :class:`SymplaneError` and of
:class:`ValueError`, so callers can catch either the specific class, the library-wide base, or the
built-in :class:`ValueError`. Messages name the function, the argument, what was expected and
what was received.

Examples
--------
>>> import numpy as np
>>> from symplane import Plane
>>> from symplane.errors import DegenerateInputError
>>> try:
...     Plane(np.zeros(3), 0.0)
... except DegenerateInputError as err:
...     print(err)
Plane: `normal` must be non-zero; got a vector whose largest component is 0
"""

from __future__ import annotations

__all__ = [
    "MAX_FILE_BYTES",
    "MAX_IMAGE_PIXELS",
    "MAX_JSON_BYTES",
    "MAX_JSON_DEPTH",
    "AnnotationInputError",
    "ArgumentTypeError",
    "DegenerateInputError",
    "FileFormatError",
    "InvalidArgumentError",
    "MissingKeyError",
    "NonFiniteInputError",
    "ShapeError",
    "SymplaneError",
]


class SymplaneError(Exception):
    """Base class of every exception raised by symplane."""


class ShapeError(SymplaneError, ValueError):
    """An argument has the wrong shape (number of dimensions or size of an axis)."""


class DegenerateInputError(SymplaneError, ValueError):
    """The input is well-formed but determines no unique answer.

    Examples: a zero normal, collinear points for a plane fit, correspondences whose source and
    destination coincide, zero total weight.
    """


class NonFiniteInputError(SymplaneError, ValueError):
    """An argument contains NaN or infinite values."""


class InvalidArgumentError(SymplaneError, ValueError):
    """An argument has a value outside its domain (a negative threshold, an unknown option)."""


class ArgumentTypeError(InvalidArgumentError, TypeError):
    """An argument has the wrong type (a string where a number is expected, a float count).

    Also a :class:`TypeError`, so ``except TypeError`` keeps working where Python code would
    expect one.
    """


class MissingKeyError(InvalidArgumentError, KeyError):
    """A mapping argument lacks a required key (also a :class:`KeyError`)."""

    def __str__(self) -> str:  # KeyError quotes its message; these messages are sentences
        return str(self.args[0]) if self.args else ""


class AnnotationInputError(SymplaneError, ValueError):
    """The input of the annotation pipeline is unusable.

    For example no images, an unreadable file, too few registered images or missing geometry.
    The message says which input and why. Also importable from :mod:`symplane.annotate`.
    """


class FileFormatError(SymplaneError, ValueError):
    """A file that symplane reads is malformed, truncated, too large, or unsafe.

    Raised by the loaders (scene folders, annotation JSON, images, COLMAP models) for a file that
    cannot be parsed, a field of the wrong type or value, an array or image whose declared size
    exceeds what the file's metadata or :data:`symplane.errors.MAX_IMAGE_PIXELS` allows, and a
    name that would resolve outside the folder it was read from. The message names the file and
    the field.
    """


#: Largest number of pixels (height x width) a loader decodes from one image or array file; a
#: header declaring more is rejected before anything is allocated (a decompression bomb). It
#: equals Pillow's default ``Image.MAX_IMAGE_PIXELS``; set it higher for very large panoramas.
MAX_IMAGE_PIXELS = 89_478_485

#: Largest image file (bytes) a loader reads into memory; a larger one is refused unread.
MAX_FILE_BYTES = 2**30

#: Largest JSON file (bytes) a loader reads (``scene.json``, ``planes.json``, ``index.json``).
MAX_JSON_BYTES = 2**28

#: Deepest nesting of arrays and objects a JSON loader accepts (symplane writes at most 6
#: levels); counted before parsing, so no document reaches Python's recursion limit.
MAX_JSON_DEPTH = 64
