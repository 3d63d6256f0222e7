"""The API reference, generated from the package's layout at every docs build.

One page per public module (``docs/api/<module>.rst``), in the order of the house's layers (the
core first, the packages built on it next, the command line last): the module's own docstring,
then a table of every name of its ``__all__``. Each object is documented once, on the page of
its *home*: the shallowest public module that exports it, which is the dotted path users import
it from (``symplane.Plane``, ``symplane.camera.Camera``). The other modules that re-export a
name list it with a link to that page. Nothing is listed by hand, so the reference
cannot drift from ``__all__``.
"""

from __future__ import annotations

import importlib
import pkgutil
from pathlib import Path
from types import ModuleType

#: Public modules by group, in reading order: the prefixes are matched against each module name.
GROUPS = (
    ("The package", ("symplane",)),
    (
        "Core: planes, reflections, fits, maps, cameras",
        (
            "symplane.plane",
            "symplane.reflection",
            "symplane.fitting",
            "symplane.sdf",
            "symplane.similarity",
            "symplane.camera",
            "symplane.visibility",
            "symplane.matching",
            "symplane.viz",
            "symplane.options",
            "symplane.errors",
        ),
    ),
    (
        "Built on the core",
        (
            "symplane.cluster",
            "symplane.mirror",
            "symplane.metrics",
            "symplane.augment",
            "symplane.dataset",
            "symplane.synthetic",
            "symplane.torch",
            "symplane.annotate",
        ),
    ),
    ("The command line", ("symplane.cli",)),
)


def public_modules(package: str = "symplane") -> list[str]:
    """Every importable public module of ``package`` (no ``_``-prefixed part), itself first."""
    pkg = importlib.import_module(package)
    names = [package]
    for info in pkgutil.walk_packages(pkg.__path__, package + "."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        try:
            importlib.import_module(info.name)
        except ImportError:  # an optional dependency is missing: its page is left out
            continue
        names.append(info.name)
    return names


def _group_of(name: str) -> int:
    if name == "symplane":
        return 0
    for i, (_, prefixes) in enumerate(GROUPS[1:], start=1):
        if any(name == p or name.startswith(p + ".") for p in prefixes):
            return i
    return len(GROUPS)


def _page(mod: ModuleType, homes: dict[str, str]) -> str:
    name = mod.__name__
    title = f"``{name}``"
    lines = [f".. _api-{name}:", "", title, "=" * len(title), ""]
    lines += [f".. automodule:: {name}", "   :no-members:", ""]
    exported = [n for n in getattr(mod, "__all__", []) if not n.startswith("__")]
    submodules = [n for n in exported if isinstance(getattr(mod, n, None), ModuleType)]
    values = [n for n in exported if n not in submodules and not _documentable(getattr(mod, n))]
    own = [
        n
        for n in exported
        if n not in submodules and n not in values and homes.get(n, {}).get(name) == name
    ]
    linked = [n for n in exported if n not in submodules and n not in values and n not in own]
    if own:
        lines += [
            f".. currentmodule:: {name}",
            "",
            ".. autosummary::",
            "   :toctree: ../gen_modules",
        ]
        lines += ["   :nosignatures:", ""] + [f"   {n}" for n in own] + [""]
    if linked:
        lines += [
            "Also exported here, documented at the shallower path users import them from:",
            "",
        ]
        lines += [f"- :obj:`{n} <{homes[n][name]}.{n}>`" for n in linked] + [""]
    if values:
        lines += ["Constants:", ""]
        for n in values:
            text = repr(getattr(mod, n))
            lines.append(f"- ``{n} = {text if len(text) < 90 else text[:86] + ' ...'}``")
        lines.append("")
    if submodules:
        lines += ["Modules: " + ", ".join(f":mod:`{name}.{n}`" for n in submodules), ""]
    return "\n".join(lines)


def _documentable(obj: object) -> bool:
    """Classes and functions get pages; constants (tuples, numbers, strings) are listed."""
    return isinstance(obj, type) or callable(obj)


def write_api_pages(docs: Path) -> list[str]:
    """Write ``docs/api/*.rst`` and ``docs/api.rst``'s module list; return the modules."""
    names = public_modules()
    mods = {n: importlib.import_module(n) for n in names}
    # name -> {module exporting it: its home}; the home is the shallowest module exporting the
    # same object (modules are visited shallowest first)
    homes: dict[str, dict[str, str]] = {}
    first: dict[int, str] = {}
    for n in sorted(names, key=lambda m: (m.count("."), m)):
        for item in getattr(mods[n], "__all__", []):
            obj = getattr(mods[n], item, None)
            if obj is None or isinstance(obj, ModuleType):
                continue
            home = first.setdefault(id(obj), n)
            homes.setdefault(item, {})[n] = home
    out = docs / "api"
    out.mkdir(exist_ok=True)
    written = set()
    for n, mod in mods.items():
        path = out / f"{n}.rst"
        text = _page(mod, homes)
        if not path.exists() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")
        written.add(path.name)
    for stale in out.glob("*.rst"):
        if stale.name not in written:
            stale.unlink()
    toc = []
    for i, (title, _) in enumerate(GROUPS):
        members = [n for n in names if _group_of(n) == i]
        if members:
            toc += [title, "-" * len(title), "", ".. toctree::", "   :maxdepth: 1", ""]
            toc += [f"   api/{n}" for n in members] + [""]
    rest = [n for n in names if _group_of(n) == len(GROUPS)]
    if rest:
        toc += ["Other modules", "-------------", "", ".. toctree::", "   :maxdepth: 1", ""]
        toc += [f"   api/{n}" for n in rest] + [""]
    index = docs / "api_modules.inc"
    text = "\n".join(toc)
    if not index.exists() or index.read_text(encoding="utf-8") != text:
        index.write_text(text, encoding="utf-8")
    return names
