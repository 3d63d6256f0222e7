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
    "AnnotationInputError",
    "DegenerateInputError",
    "InvalidArgumentError",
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


class AnnotationInputError(SymplaneError, ValueError):
    """The input of the annotation pipeline is unusable.

    For example no images, an unreadable file, too few registered images or missing geometry.
    The message says which input and why. Also importable from :mod:`symplane.annotate`.
    """
