"""Every public callable has a fuzz entry (``registry.py``) or an explained exemption.

The public API is the ``__all__`` of :data:`PUBLIC_MODULES`: each function, each class's
constructor and each public method of a class (including methods inherited from symplane base
classes). Not counted, by rule: modules, constants (non-callables), type aliases and TypeVars,
Protocols, TypedDicts, exception classes, and callables without parameters (nothing to fuzz).
Everything else needs an entry, or a line in :data:`EXEMPT` saying why not.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import typing
from collections.abc import Iterator
from typing import Any

import pytest

from . import registry

#: The public modules whose ``__all__`` is the API (the issue's list plus the submodules that
#: ``symplane.__all__`` exports).
PUBLIC_MODULES = (
    "symplane",
    "symplane.augment",
    "symplane.camera",
    "symplane.dataset",
    "symplane.cluster",
    "symplane.errors",
    "symplane.matching",
    "symplane.metrics",
    "symplane.mirror",
    "symplane.options",
    "symplane.visibility",
    "symplane.viz",
    "symplane.synthetic",
    "symplane.annotate",
    "symplane.annotate.export",
    "symplane.annotate.colmap",
    "symplane.torch",
)

# Result containers: built by the library and handed back (their fields are checked where they
# are produced, and their constructors are not documented as a way to make them).
_RESULTS = [
    "symplane.MirrorError",
    "symplane.MirrorPlanes",
    "symplane.PlaneCluster",
    "symplane.PlaneClustering",
    "symplane.PlaneMatching",
    "symplane.RansacReflectionFit",
    "symplane.ReflectionFit",
    "symplane.RotationSymmetry",
    "symplane.SDFTargets",
    "symplane.camera.PointMap",
    "symplane.camera.Projection",
    "symplane.cluster.DihedralCompletion",
    "symplane.cluster.DihedralGroup",
    "symplane.cluster.RotationAxes",
    "symplane.metrics.DistanceRecord",
    "symplane.metrics.FScoreCounts",
    "symplane.metrics.ImageRecord",
    "symplane.metrics.SceneSummary",
    "symplane.metrics.Summary",
    "symplane.visibility.SideCounts",
    "symplane.synthetic.Appearance",
    "symplane.synthetic.SavedScene",
    "symplane.synthetic.Scene",
    "symplane.synthetic.View",
    "symplane.synthetic.ViewSample",
    "symplane.annotate.DepthMaps",
    "symplane.annotate.DepthRecord",
    "symplane.annotate.Diagnosis",
    "symplane.annotate.ImageLabels",
    "symplane.annotate.Lifted",
    "symplane.annotate.PairCandidate",
    "symplane.annotate.PlaneAnnotation",
    "symplane.annotate.SceneAnnotation",
    "symplane.annotate.SceneFolder",
    "symplane.torch.PlaneDetections",
    "symplane.torch.ImageDetections",
    "symplane.torch.PlaneBatch",
    "symplane.torch.StateDictDiff",
    "symplane.torch.Detector",
    "symplane.dataset.SampleRecord",
    "symplane.dataset.DatasetIndex",
    # a plain record of what to write: write_dataset (fuzzed) checks its fields, naming them
    "symplane.dataset.DatasetEntry",
    "symplane.torch.VGGTLoadReport",
]

# The DPT building blocks that DPTHead and SymmetryHead inherit from the private base class
# symplane.torch._layers.DPTBase: called by forward/forward_features/forward_pyramid (fuzzed)
# on checked inputs and not documented as API. Candidates for an underscore prefix.
_DPT_BLOCKS = [
    f"symplane.torch.{cls}.{name}"
    for cls in ("DPTHead", "SymmetryHead")
    for name in (
        "layer_grids",
        "check_tokens",
        "check_grids",
        "check_pyramid",
        "reassemble",
        "laterals",
        "fuse_blocks",
        "fuse",
        "output_features",
        "output_maps",
        "out_hw",
    )
]

#: Public callables without a fuzz entry, each with its reason (see the comments above).
EXEMPT: dict[str, str] = {
    **dict.fromkeys(_RESULTS, "result container built by the library"),
    **dict.fromkeys(_DPT_BLOCKS, "internal DPT building block inherited from DPTBase"),
}


def _import(module: str) -> Any:
    try:
        return importlib.import_module(module)
    except ImportError as err:  # an optional dependency (torch, ...) is missing
        pytest.skip(f"{module}: {err}")


def _importable(path: str) -> bool:
    """False if the symplane subpackage of ``path`` fails to import (a missing dependency)."""
    try:
        importlib.import_module(".".join(path.split(".")[:2]))
    except ImportError:
        return False
    return True


def _key(obj: Any) -> Any:
    """The underlying function or class of a public object (bound methods unwrapped)."""
    obj = getattr(obj, "__func__", obj)
    return inspect.unwrap(obj) if inspect.isfunction(obj) else obj


def _takes_arguments(func: Any, *, method: bool) -> bool:
    try:
        params = list(inspect.signature(func).parameters.values())
    except (TypeError, ValueError):
        return True
    if method and params and params[0].name in ("self", "cls"):
        params = params[1:]
    return bool(params)


def _is_alias_or_protocol(obj: Any) -> bool:
    if isinstance(obj, typing.TypeVar) or typing.get_origin(obj) is not None:
        return True  # Literal[...], X | Y, Callable[...] aliases
    if getattr(obj, "__module__", "") == "typing":
        return True
    if inspect.isclass(obj):
        return bool(
            getattr(obj, "_is_protocol", False)
            or typing.is_typeddict(obj)
            or issubclass(obj, BaseException)
        )
    return False


def _methods(cls: type) -> Iterator[tuple[str, Any]]:
    """Public methods of ``cls`` and of its symplane base classes (not object's, list's...)."""
    seen: set[str] = set()
    for klass in cls.__mro__:
        if not klass.__module__.startswith("symplane"):
            continue
        for name, value in vars(klass).items():
            if name.startswith("_") or name in seen:
                continue
            seen.add(name)
            func = value.__func__ if isinstance(value, (classmethod, staticmethod)) else value
            if inspect.isfunction(func):
                yield name, func


def public_callables(module_name: str) -> Iterator[tuple[str, Any]]:
    """``(public path, object)`` of everything in the module's ``__all__`` that needs an entry."""
    module = _import(module_name)
    for name in getattr(module, "__all__", []):
        obj = getattr(module, name)
        path = f"{module_name}.{name}"
        if inspect.ismodule(obj) or not callable(obj) or _is_alias_or_protocol(obj):
            continue
        if inspect.isclass(obj):
            if _takes_arguments(obj, method=False):
                yield path, obj
            for meth, func in _methods(obj):
                if _takes_arguments(func, method=True):
                    yield f"{path}.{meth}", func
        elif _takes_arguments(obj, method=False):
            yield path, obj


def _covered() -> set[Any]:
    keys = set()
    for e in registry.ENTRIES:
        try:
            keys.add(_key(e.resolve()))
        except (ImportError, AttributeError):  # optional dependency missing, or reported by
            continue  # test_every_entry_names_a_public_object
    return keys


def _exempt_keys() -> set[Any]:
    keys = set()
    for path in EXEMPT:
        try:
            keys.add(_key(registry.resolve(path)))
        except (ImportError, AttributeError):
            continue
    return keys


@pytest.mark.parametrize("module", PUBLIC_MODULES)
def test_every_public_callable_has_a_fuzz_entry(module: str) -> None:
    covered, exempt = _covered(), _exempt_keys()
    missing = sorted(
        path
        for path, obj in public_callables(module)
        if _key(obj) not in covered and _key(obj) not in exempt
    )
    assert not missing, (
        f"public callables of {module} without a fuzz entry in tests/fuzz/registry.py "
        f"(add one, or an explained line in EXEMPT): {missing}"
    )


def test_every_entry_names_a_public_object() -> None:
    broken = []
    for e in registry.ENTRIES:
        if e.missing():
            continue
        try:
            e.resolve()
        except (ImportError, AttributeError) as err:
            broken.append(f"{e.name} -> {e.target}: {err}")
    assert not broken, broken


def test_every_entry_argument_is_a_parameter() -> None:
    """The registry's argument names match the callable's signature (catches renames)."""
    wrong = []
    for e in registry.ENTRIES:
        if e.missing():
            continue
        obj = e.resolve()
        try:
            params = set(inspect.signature(obj).parameters)
        except (TypeError, ValueError):
            continue
        if any(p.kind is p.VAR_POSITIONAL for p in inspect.signature(obj).parameters.values()):
            continue
        config = getattr(obj, "config_class", None)  # keywords that are a config's fields
        if config is not None:
            params |= {f.name for f in dataclasses.fields(config)}
        for arg in e.args:
            top = arg.name.split(".")[0]
            if top not in params:
                wrong.append(f"{e.name}: {top}")
    assert not wrong, wrong


def test_exemptions_are_current() -> None:
    """Every exemption still names a public object (stale lines are removed)."""
    stale = []
    for path in EXEMPT:
        if not _importable(path):
            continue
        try:
            registry.resolve(path)
        except (ImportError, AttributeError):
            stale.append(path)
    assert not stale, stale
