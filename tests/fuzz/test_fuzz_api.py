"""Fuzz every public callable with one faulted argument at a time.

For each registry entry (``registry.py``: a cheap valid call of a public function or method),
each of its arguments and each fault that applies to that argument (``faults.py``), the
argument is replaced by its faulted value while every other argument stays valid, and the call
is judged by the oracle below. Test ids are ``<function>-<argument>-<fault>``, so
``pytest tests/fuzz -k "fit_plane-"`` fuzzes one function and ``-k "fit_plane-weights-"`` one
argument.

The oracle
----------
A call passes when its outcome is one of:

1. **A result**, with no NaN or infinity anywhere in its float parts when every input was
   finite. Results are walked through arrays, tensors, ``Plane`` (``normal``, ``offset``),
   dataclasses, named tuples, tuples, lists, dicts and symplane objects' attributes. An entry may
   exempt documented NaN fields (``Entry.nan_ok``: e.g. a metric's DistanceRecord without ground
   truth, the rms of a rejected candidate pair). Faults that inject NaN/inf (and NaN/inf options)
   may give NaN results.
2. **A** :class:`symplane.errors.SymplaneError` **whose message names the faulted argument**: the
   argument's name (or, for ``outputs.sdf``, ``outputs`` or ``sdf``) as a whole word, with or
   without backticks; names of one or two characters (``a``, ``K``) only in backticks.
3. For *value* faults only (NaN, ±inf, the 1e300/1e-300 scalings, degenerate geometry, and the
   NaN/inf/1e300 option values): a :class:`~symplane.errors.NonFiniteInputError` or
   :class:`~symplane.errors.DegenerateInputError` that names the argument **or the function**
   (the problem may only show after a reduction, e.g. an overflowing sum or a rank-deficient
   scatter, when the failing argument is no longer known).
4. For path options only: an :class:`OSError` (a missing file is the operating system's
   answer; the standard library's error says which path), or a SymplaneError that quotes the
   faulted path (the path identifies the argument).
5. Casts that change the values (int64, bool) are judged like value faults (rule 3): rounding
   can make the data degenerate, e.g. a symmetric point set is no longer symmetric.

Anything else fails: any other exception type (TypeError, AttributeError, KeyError, IndexError,
a bare ValueError, numpy/scipy/torch/OpenCV errors, a RuntimeWarning turned into an error by the
project's ``filterwarnings``), a SymplaneError that does not name the argument, NaN/inf in the
result of finite input, or a **hang**: the call is interrupted by ``signal.setitimer`` after
``Entry.timeout`` seconds (5 by default) on the main thread.

Every call runs in a scratch working directory (faulted paths are relative), with the standard
file descriptors restored afterwards (see :func:`sandbox`).

Failing cases are not marked xfail: the suite shows what src still has to fix. Each failing case
fails with a one-line message (function, argument, fault, outcome). ``SYMPLANE_FUZZ_REPORT=path``
writes the per-category counts and every failing combination to ``path`` (see conftest.py).

Running a part: ``-k "fit_plane-"`` (one function; ``-k fit_plane`` also matches
``fit_plane_to_sdf``), ``-k "fit_plane-weights-"`` (one argument), ``-k "nan]"`` (one fault),
``-k test_valid_call`` (only the registry's valid calls).

Examples per case: ``SYMPLANE_FUZZ_EXAMPLES`` (default 2), or ``--fuzz-examples N`` when
``tests/fuzz`` is on the command line. Only faults that draw something (a NaN's position, a
missing key) use more than one example; Hypothesis stops deterministic ones after one.
"""

from __future__ import annotations

import copy
import dataclasses
import fnmatch
import functools
import importlib.util
import math
import os
import re
import signal
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from symplane import Plane, Similarity
from symplane.errors import DegenerateInputError, NonFiniteInputError, SymplaneError

from . import registry
from .faults import Fault, faults_for, is_tensor, unique_names
from .registry import Arg, Entry

EXAMPLES = int(os.environ.get("SYMPLANE_FUZZ_EXAMPLES", "2"))
HAVE_TORCH = importlib.util.find_spec("torch") is not None

FUZZ_SETTINGS = settings(
    max_examples=EXAMPLES,
    deadline=None,
    # derandomized under the ``ci`` profile (CI=true), random locally: see tests/conftest.py
    derandomize=settings.default.derandomize,
    database=None,
    suppress_health_check=list(HealthCheck),
    report_multiple_bugs=False,
    print_blob=False,  # the one-line failure message says what failed; no replay blobs
)

pytestmark = pytest.mark.filterwarnings(
    # only RuntimeWarnings are errors (pyproject); other warnings of faulted calls are noise here
    "ignore::UserWarning",
    "ignore::DeprecationWarning",
    "ignore::FutureWarning",
)

OPTION_KINDS = {
    "int",
    "float",
    "bool",
    "str",
    "seed",
    "size",
    "tuple",
    "path",
    "dtype",
    "device",
    "callable",
}


class FuzzHang(BaseException):
    """Raised by the alarm in a call that runs past its timeout (not an ``Exception``, so that
    the code under test cannot swallow it)."""


@contextmanager
def alarm(seconds: float) -> Iterator[None]:
    """Interrupt the block after ``seconds`` with :class:`FuzzHang` (main thread only)."""

    def handler(signum: int, frame: Any) -> None:
        raise FuzzHang

    previous = signal.signal(signal.SIGALRM, handler)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@functools.cache
def _scratch() -> str:
    return str(registry.tmp_dir())


@contextmanager
def sandbox(fresh: bool = False) -> Iterator[None]:
    """Run a call in a scratch working directory, with file descriptors 0-2 restored after.

    Faulted paths are relative ('x', '') or numbers (0 and True are the file descriptors of
    stdin and stdout to ``open``): the files a call writes land in the scratch folder, and a
    call that closes a standard stream cannot break the test run. ``fresh`` gives the call an
    empty folder of its own (for path faults, so that no earlier call's files are seen).
    """
    saved = [os.dup(fd) for fd in (0, 1, 2)]
    cwd = os.getcwd()
    os.chdir(str(registry.tmp_dir()) if fresh else _scratch())
    try:
        yield
    finally:
        os.chdir(cwd)
        for fd, dup in zip((0, 1, 2), saved, strict=True):
            os.dup2(dup, fd)
            os.close(dup)


# ------------------------------------------------------------------------------ argument paths


def get_path(args: dict[str, Any], name: str) -> Any:
    """The value at a dotted argument path (``outputs.sdf``, ``targets.0.sdf``)."""
    value: Any = args
    for part in name.split("."):
        value = value[int(part)] if part.isdigit() else value[part]
    return value


def set_path(args: dict[str, Any], name: str, new: Any) -> None:
    """Replace the value at a dotted path, copying the containers on the way."""
    parts = name.split(".")
    holder: Any = args
    for part in parts[:-1]:
        key: Any = int(part) if part.isdigit() else part
        child = copy.copy(holder[key])  # shallow: the caller's valid containers stay intact
        holder[key] = child
        holder = child
    last: Any = int(parts[-1]) if parts[-1].isdigit() else parts[-1]
    holder[last] = new


def to_torch(value: Any) -> Any:
    """``value`` with its numpy arrays and planes as (float64) torch tensors."""
    import torch

    if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
        return torch.as_tensor(np.ascontiguousarray(value))
    if isinstance(value, Plane) and not is_tensor(value.normal):
        return value.as_torch()
    if isinstance(value, Similarity) and not is_tensor(value.rotation):
        return Similarity(
            *(
                torch.as_tensor(np.asarray(v))
                for v in (value.scale, value.rotation, value.translation)
            )
        )
    if isinstance(value, dict):
        return {k: to_torch(v) for k, v in value.items()}
    if isinstance(value, list):
        return [to_torch(v) for v in value]
    return value


def torch_args(entry: Entry, args: dict[str, Any]) -> dict[str, Any]:
    """The arguments of a torch-mode call: every array argument (and ``self``) as torch."""
    options = {a.name for a in entry.args if a.kind in OPTION_KINDS}
    return {k: v if k in options else to_torch(v) for k, v in args.items()}


# ------------------------------------------------------------------------------------ oracle


def nonfinite_paths(value: Any, path: str = "result", depth: int = 0) -> Iterator[str]:
    """Yield the ``/``-joined paths of float parts of ``value`` that hold NaN or inf."""
    if depth > 8:
        return
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "fc" and not np.isfinite(value).all():
            yield path
        elif value.dtype == object:
            for i, v in enumerate(value.reshape(-1)[:1000]):
                yield from nonfinite_paths(v, f"{path}/{i}", depth + 1)
        return
    if isinstance(value, (float, complex, np.floating, np.complexfloating)):
        if not np.isfinite(value):
            yield path
        return
    if is_tensor(value):
        import torch

        if (value.is_floating_point() or value.is_complex()) and not bool(
            torch.isfinite(value.detach()).all()
        ):
            yield path
        return
    if isinstance(value, (str, bytes, int, type(None), os.PathLike)):
        return
    if isinstance(value, Plane):
        yield from nonfinite_paths(value.normal, f"{path}/normal", depth + 1)
        yield from nonfinite_paths(value.offset, f"{path}/offset", depth + 1)
        return
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            yield from nonfinite_paths(getattr(value, f.name), f"{path}/{f.name}", depth + 1)
        return
    if isinstance(value, tuple) and hasattr(value, "_fields"):
        for name in value._fields:
            yield from nonfinite_paths(getattr(value, name), f"{path}/{name}", depth + 1)
        return
    if isinstance(value, dict):
        for k, v in value.items():
            yield from nonfinite_paths(v, f"{path}/{k}", depth + 1)
        return
    if isinstance(value, (list, tuple)):
        for i, v in enumerate(value[:1000]):
            yield from nonfinite_paths(v, f"{path}/{i}", depth + 1)
        if type(value).__module__.startswith("symplane") and hasattr(value, "__dict__"):
            for k, v in vars(value).items():  # a list subclass with extra attributes
                yield from nonfinite_paths(v, f"{path}/{k}", depth + 1)
        return
    if type(value).__module__.startswith("symplane") and hasattr(value, "__dict__"):
        for k, v in vars(value).items():
            if not k.startswith("_"):
                yield from nonfinite_paths(v, f"{path}/{k}", depth + 1)


def _names(message: str, names: set[str]) -> bool:
    """True if ``message`` names one of ``names``: as a whole word, or in backticks for names of
    one or two characters (``a``, ``K``), which would otherwise match ordinary words."""
    for n in names:
        if len(n) <= 2:
            if f"`{n}`" in message:
                return True
        elif re.search(rf"(?<![A-Za-z0-9_]){re.escape(n)}(?![A-Za-z0-9_])", message):
            return True
    return False


def describe(err: BaseException) -> str:
    """``Type: first 120 characters of the message`` (one line); third-party types carry their
    package (``cv2.error``, ``numpy.LinAlgError``)."""
    message = " ".join(str(err).split())
    package = type(err).__module__.split(".")[0]
    name = type(err).__name__
    if package not in ("builtins", "symplane"):
        name = f"{package}.{name}"
    return f"{name}: {message[:120]}"


def judge_error(
    entry: Entry, arg: Arg, fault: Fault, err: Exception, bad: Any = None
) -> str | None:
    """None if ``err`` is an acceptable refusal of the fault, else the failure's description."""
    message = str(err)
    if isinstance(err, SymplaneError):
        if _names(message, arg.names):
            return None
        quoted = isinstance(bad, (str, os.PathLike)) and str(bad) and str(bad) in message
        if arg.kind == "path" and quoted:  # a file-system error quoting the faulted path
            return None
        relaxed = (NonFiniteInputError, DegenerateInputError)
        if fault.value_like and isinstance(err, relaxed) and _names(message, entry.function_names):
            return None
        return f"{describe(err)} [does not name `{arg.name}`]"
    if arg.kind == "path" and isinstance(err, OSError):
        return None
    return describe(err)


def judge_result(entry: Entry, fault: Fault, result: Any) -> str | None:
    """None if the result is acceptable, else ``NaN in result (path)``."""
    if not fault.finite:
        return None
    for path in nonfinite_paths(result):
        if not any(fnmatch.fnmatchcase(path, pattern) for pattern in entry.nan_ok):
            return f"NaN in result ({path})"
    return None


@dataclass(frozen=True)
class Case:
    """One (entry, argument, fault) combination."""

    entry: Entry
    arg: Arg
    fault: Fault

    @property
    def id(self) -> str:
        return f"{self.entry.name}-{self.arg.name}-{self.fault.name}"


def run_case(case: Case, draw: Callable[[st.SearchStrategy[Any]], Any]) -> str | None:
    """Build the valid call, spoil one argument, call, judge. None means handled cleanly."""
    entry, arg, fault = case.entry, case.arg, case.fault
    args = entry.build()
    if fault.torch_mode:
        args = torch_args(entry, args)
    bad = fault.apply(get_path(args, arg.name), draw)
    set_path(args, arg.name, bad)
    try:
        with sandbox(fresh=arg.kind == "path"), alarm(entry.timeout):
            result = entry.invoke(args)
    except FuzzHang:
        return f"hang (no answer within {entry.timeout:g} s)"
    except Exception as err:
        return judge_error(entry, arg, fault, err, bad)
    return judge_result(entry, fault, result)


# ------------------------------------------------------------------------------------- cases


def _build_cases() -> tuple[list[Any], list[Any]]:
    """(fault cases, valid-call cases) as pytest params; entries without a dependency skip."""
    cases: list[Any] = []
    valid: list[Any] = []
    for entry in registry.ENTRIES:
        missing = entry.missing()
        if missing:
            mark = pytest.mark.skip(reason=f"{entry.name} needs {', '.join(missing)}")
            cases.append(pytest.param(None, id=f"{entry.name}-skipped", marks=mark))
            valid.append(pytest.param(entry, False, id=entry.name, marks=mark))
            continue
        valid.append(pytest.param(entry, False, id=entry.name))
        # the torch faults of numpy functions need torch itself (an optional dependency)
        torch_ok = entry.torch and HAVE_TORCH
        if torch_ok:
            valid.append(pytest.param(entry, True, id=f"{entry.name}-torch"))
        try:
            args = entry.build()
        except Exception:  # reported by test_valid_call
            continue
        for arg in entry.args:
            value = get_path(args, arg.name)
            for fault in faults_for(arg.kind, torch_ok=torch_ok, element=arg.element):
                if fault.applies(value):
                    case = Case(entry, arg, fault)
                    cases.append(pytest.param(case, id=case.id))
    return cases, valid


CASES, VALID = _build_cases()


@pytest.mark.parametrize(("entry", "torch_mode"), VALID)
def test_valid_call(entry: Entry, torch_mode: bool) -> None:
    """The registry's valid call works and gives a finite result (else the fuzzing is moot)."""
    args = entry.build()
    if torch_mode:
        args = torch_args(entry, args)
    with sandbox(), alarm(max(entry.timeout, 10.0)):
        result = entry.invoke(args)
    bad = [
        p
        for p in nonfinite_paths(result)
        if not any(fnmatch.fnmatchcase(p, pat) for pat in entry.nan_ok)
    ]
    assert not bad, f"{entry.name}: the valid call gives NaN/inf at {bad}"


@pytest.mark.parametrize("case", CASES)
def test_fault(case: Case) -> None:
    """One faulted argument: a result, or a SymplaneError naming it (see the module docstring)."""

    # @given on an inner function, not on the parametrized test: Hypothesis's pytest plugin
    # re-wraps the settings of a parametrized @given test once per parameter, and with
    # thousands of parameters the chain overflows the recursion limit.
    @FUZZ_SETTINGS
    @given(data=st.data())
    def examples(data: st.DataObject) -> None:
        failure = run_case(case, data.draw)
        registry.record(case.id, case.entry.name, case.arg.name, case.fault, failure)
        if failure is not None:
            pytest.fail(
                f"{case.entry.name} | {case.arg.name} | {case.fault.name} | {failure}",
                pytrace=False,
            )

    examples()


def test_registry_names_are_unique() -> None:
    registry.by_name()
    ids = [c.values[0].id for c in CASES if c.values[0] is not None]
    assert len(set(ids)) == len(ids)
    for kind in (*OPTION_KINDS, "array", "tensor", "plane", "mapping", "object"):
        assert unique_names(faults_for(kind, torch_ok=True)), kind


def _spin() -> None:
    while True:
        math.sqrt(2.0)


def test_alarm_interrupts_a_hang() -> None:
    with pytest.raises(FuzzHang), alarm(0.05):
        _spin()


assert sys.platform != "win32", "the fuzz suite's timeout needs SIGALRM"
