"""Library-wide switches: turn off the input checks that read data (and so synchronise CUDA).

symplane validates every input. Most checks look only at metadata (type, shape, dtype, device)
and cost nothing. A few must *read the values*; on a CUDA tensor each such check copies a result
to the host and waits for the device (a synchronisation), which stalls an asynchronous training
loop. :func:`value_checks` turns these off for a block of code.

Checks that read values (skipped while value checks are off):

- finiteness (NaN/inf) of array inputs, e.g. the normals and offsets of :class:`~symplane.Plane`,
  points and weights of the fits, and the post-hoc overflow checks of reductions that go through
  the shared helpers;
- zero normals (:class:`~symplane.Plane`, :meth:`~symplane.Plane.from_point_normal`) and offsets
  that overflow when a tiny normal is scaled to unit length;
- unit length of the normals given to :meth:`~symplane.Plane.from_unit`;
- negative weights; the positive scale and the orthogonal rotation of
  :meth:`~symplane.Plane.transform`;
- in :mod:`symplane.torch`: the finiteness of the heads' outputs (one reduction per output of
  ``SymmetryHead``, ``DPTHead`` and ``DirectPlaneHead``; with checks on, a NaN or an overflow
  raises :class:`~symplane.errors.NonFiniteInputError` naming the input instead of reaching the
  loss), and the positivity of the confidence maps given to the matchers and criteria.

Checks that always run (metadata only, no synchronisation): argument types, scalar options,
shapes and broadcasting, dtypes (complex, non-numeric), backends (numpy mixed with torch).

With value checks off, bad *values* are not reported: a NaN or infinite input gives NaN or
infinite output, a zero normal gives NaN normals, and so on; the result for valid input is the
same bit for bit. Some algorithms still read values for their own work (an eigendecomposition on
the host, a degeneracy test of a fit's spectrum); the switch removes only the input checks.

The switch is a :mod:`contextvars` variable: it applies to the current thread (or asyncio task)
and what it calls, and a new thread starts with checks on. It is thread-safe.

Examples
--------
>>> import numpy as np
>>> from symplane import Plane
>>> from symplane.options import value_checks, value_checks_enabled
>>> value_checks_enabled()
True
>>> with value_checks(False):
...     p = Plane([0.0, 0.0, np.nan], 1.0)   # no finiteness check: NaN in, NaN out
...     value_checks_enabled()
False
>>> bool(np.isnan(p.normal).any()), value_checks_enabled()
(True, True)
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import AbstractContextManager, contextmanager
from contextvars import ContextVar

import numpy as np

from .errors import ArgumentTypeError

__all__ = ["value_checks", "value_checks_enabled"]

# A context variable, not a module global: each thread and asyncio task sees its own setting.
_VALUE_CHECKS: ContextVar[bool] = ContextVar("symplane_value_checks", default=True)


def value_checks_enabled() -> bool:
    """Whether the input checks that read array values (and synchronise CUDA) are on.

    Returns
    -------
    bool
        True (the default) unless inside ``with value_checks(False):``.

    Shapes
    ------
    - no array arguments

    Examples
    --------
    >>> from symplane.options import value_checks_enabled
    >>> value_checks_enabled()
    True
    """
    return _VALUE_CHECKS.get()


def value_checks(enabled: bool) -> AbstractContextManager[None]:
    """Turn the value-reading input checks on or off inside a ``with`` block.

    See the module docstring for the list of checks that read values. The previous setting is
    restored on leaving the block, also when it raises; blocks nest. It can also decorate a
    function (``@value_checks(False)``).

    Parameters
    ----------
    enabled : bool
        False skips the checks that read array values (finiteness, zero or non-unit normals,
        weights' signs, a transform's scale and orthogonality); True turns them back on.

    Returns
    -------
    contextlib.AbstractContextManager
        The context manager to enter with ``with``.

    Raises
    ------
    ArgumentTypeError
        If ``enabled`` is not a bool.

    Shapes
    ------
    - no array arguments

    Examples
    --------
    >>> import numpy as np
    >>> from symplane import Plane
    >>> from symplane.options import value_checks
    >>> with value_checks(False):
    ...     Plane([0.0, 0.0, 2.0], -2.0)
    Plane(normal=[0. 0. 1.], offset=-1.0)
    """
    # Checked here, at the call, rather than on entering the block: a bad value is reported
    # where it is written even if the context manager is never entered.
    if not isinstance(enabled, bool | np.bool_):
        raise ArgumentTypeError(
            f"value_checks: `enabled` must be a bool; got {type(enabled).__name__} {enabled!r}"
        )
    return _switch(bool(enabled))


@contextmanager
def _switch(enabled: bool) -> Iterator[None]:
    token = _VALUE_CHECKS.set(enabled)
    try:
        yield
    finally:
        _VALUE_CHECKS.reset(token)
