"""The structure of ``src/symplane`` against the house rules, read from the code (nothing runs).

Run from the repository root::

    python tools/architecture.py              # rooms, arrows, cycles, rule breaks
    python tools/architecture.py --walks      # and the three walks the regroup is judged by
    python tools/architecture.py --walk symplane.mirror:find_mirror_planes:points
    python tools/architecture.py --check      # exit 1 when a rule is broken (CI runs this)

*Rooms* are the top-level modules and packages of ``symplane`` (``symplane.fitting``,
``symplane.annotate``, ``symplane._internal``, ...). Each has a *layer* (``LAYERS``, from the
house rules in ``docs/contributing.rst``): arrows, that is imports, must point to a room of a
lower layer, or to one of the same layer without closing a cycle. The report counts:

- import cycles between files, and *upward arrows* (an import of a higher layer);
- function-local imports of symplane's own modules (the lazy imports of optional dependencies
  such as torch or cv2 are not counted: they are not symplane's modules);
- ``__module__`` / ``__qualname__`` rewrites;
- generic checks (``def check_*``) defined in more than one module;
- calls of symplane's own functions with more than three positional arguments (the house rule:
  pass them by keyword);
- the root package's modules, and the private ones among them.

A *walk* follows one parameter of one function through the calls that pass it on (or pass a
value computed from it), into the callee's parameter, depth first in the order the code is
written; a function already walked is not walked again. It reports each call that crosses from
one room into another: a room is *entered* once per call edge that arrives from another room,
and a *climb* is a call into a room of a higher layer. The rule of the house is that data
walks downhill and enters each room once: along every call path of the walk (the rooms it
enters, in order), no room is entered twice, and there is no climb. The total entries per
room are printed too; they count how many calls cross into it (a room of checks that every
package calls is entered once per caller). Calls the reader cannot resolve (methods of
objects, numpy) end the walk there, so the figures are a lower bound on what runs.
"""

from __future__ import annotations

import argparse
import ast
import sys
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
PACKAGE = "symplane"
#: The layer of each room: an import must go to a lower layer, or sideways without a cycle.
LAYERS = {
    "errors": 0,
    "options": 0,
    "_internal": 1,
    "plane": 2,
    "camera": 3,
    "reflection": 3,
    "fitting": 3,
    "sdf": 3,
    "similarity": 4,
    "visibility": 4,
    "matching": 4,
    "viz": 4,
    "cluster": 5,
    "metrics": 5,
    "mirror": 5,
    "augment": 5,
    "synthetic": 5,
    "torch": 6,
    "annotate": 6,
    "dataset": 6,
    "cli": 7,
    # The root package: its re-exports and ``__version__``, which ``symplane --version`` reads.
    "__init__": 7,
}
#: The walks of issue 20: (function, parameter).
WALKS = (
    "symplane.mirror:find_mirror_planes:points",
    "symplane.annotate:load_scene_images:folder",
    "symplane.annotate:annotate_scene:scene",
)


@dataclass
class Module:
    """One module of the package: its tree, imported names and functions."""

    name: str
    path: Path
    tree: ast.Module
    is_pkg: bool
    #: local name -> (module, attribute or None for a module alias)
    symbols: dict[str, tuple[str, str | None]] = field(default_factory=dict)
    functions: dict[str, ast.FunctionDef] = field(default_factory=dict)


def load() -> dict[str, Module]:
    """Every module under src/symplane, indexed."""
    mods = {}
    for path in sorted((SRC / PACKAGE).rglob("*.py")):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        if is_pkg:
            parts = parts[:-1]
        name = ".".join(parts)
        mods[name] = Module(name, path, ast.parse(path.read_text(encoding="utf-8")), is_pkg)
    for m in mods.values():
        _index(m, mods)
    return mods


def _resolve(m: Module, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = m.name.split(".") if m.is_pkg else m.name.split(".")[:-1]
    if node.level > 1:
        base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _index(m: Module, mods: dict[str, Module]) -> None:
    for node in m.tree.body:
        if isinstance(node, ast.ImportFrom):
            target = _resolve(m, node)
            for a in node.names:
                sub = f"{target}.{a.name}"
                if sub in mods:
                    m.symbols[a.asname or a.name] = (sub, None)
                else:
                    m.symbols[a.asname or a.name] = (target, a.name)
        elif isinstance(node, ast.Import):
            for a in node.names:
                m.symbols[a.asname or a.name.split(".")[0]] = (a.name, None)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            m.functions[node.name] = node  # type: ignore[assignment]
        elif isinstance(node, ast.ClassDef):
            for sub in node.body:
                if isinstance(sub, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    m.functions[f"{node.name}.{sub.name}"] = sub  # type: ignore[assignment]


def room(module: str) -> str:
    """The top-level module or package a module belongs to."""
    parts = module.split(".")
    return "__init__" if len(parts) == 1 else parts[1]


def layer(r: str) -> int:
    """The layer of a room (-1: not in LAYERS)."""
    return LAYERS.get(r, -1)


# ------------------------------------------------------------------------- imports
def import_edges(mods: dict[str, Module]) -> list[tuple[str, str, int, bool]]:
    """``(importer, imported module, line, inside a function)`` for imports of symplane."""
    edges = []
    for m in mods.values():
        local = set()
        for node in ast.walk(m.tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for sub in ast.walk(node):
                    if isinstance(sub, (ast.Import, ast.ImportFrom)):
                        local.add(id(sub))
        for node in ast.walk(m.tree):
            targets: list[str] = []
            if isinstance(node, ast.ImportFrom):
                base = _resolve(m, node)
                targets = [
                    f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names
                ]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            if _type_checking_only(m.tree, node):
                continue
            for t in targets:
                if t == PACKAGE or t.startswith(PACKAGE + "."):
                    t = t if t in mods else _owner(t, mods)
                    edges.append((m.name, t, node.lineno, id(node) in local))
    return sorted(set(edges))


def _type_checking_only(tree: ast.Module, node: ast.AST) -> bool:
    for block in tree.body:
        guarded = isinstance(block, ast.If) and "TYPE_CHECKING" in ast.unparse(block.test)
        if guarded and any(node is sub for sub in ast.walk(block)):
            return True
    return False


def _owner(name: str, mods: dict[str, Module]) -> str:
    while name and name not in mods:
        name = name.rsplit(".", 1)[0]
    return name


def cycles(edges: list[tuple[str, str, int, bool]]) -> list[list[str]]:
    """Strongly connected components of more than one file (function-local imports included)."""
    graph: dict[str, set[str]] = defaultdict(set)
    for a, b, _, _ in edges:
        if a != b and not _is_parent(b, a):
            graph[a].add(b)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10_000)
    for v in list(graph):
        if v not in index:
            visit(v)
    return out


def _is_parent(pkg: str, mod: str) -> bool:
    # a package's __init__ re-exporting its own modules is not an arrow between rooms
    return mod.startswith(pkg + ".")


def upward(edges: list[tuple[str, str, int, bool]]) -> list[tuple[str, str, int]]:
    """Imports of a room of a higher layer."""
    return [
        (a, b, line)
        for a, b, line, _ in edges
        if room(a) != room(b) and layer(room(b)) > layer(room(a))
    ]


def rewrites(mods: dict[str, Module]) -> list[tuple[str, int]]:
    """Assignments to ``__module__`` or ``__qualname__``."""
    found = []
    for m in mods.values():
        for node in ast.walk(m.tree):
            if isinstance(node, ast.Assign | ast.AugAssign):
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                for t in targets:
                    for sub in ast.walk(t):
                        if isinstance(sub, ast.Attribute) and sub.attr in (
                            "__module__",
                            "__qualname__",
                        ):
                            found.append((m.name, node.lineno))
    return sorted(set(found))


def checks_defined_twice(mods: dict[str, Module]) -> dict[str, list[str]]:
    """``check_*`` functions defined at the top of more than one module."""
    where: dict[str, list[str]] = defaultdict(list)
    for m in mods.values():
        for node in m.tree.body:
            if isinstance(node, ast.FunctionDef) and node.name.lstrip("_").startswith("check_"):
                where[node.name.lstrip("_")].append(m.name)
    return {k: v for k, v in sorted(where.items()) if len(v) > 1}


def positional_calls(mods: dict[str, Module], limit: int = 3) -> list[tuple[str, int, str]]:
    """Calls of symplane's own functions with more than ``limit`` positional arguments."""
    found = []
    for m in mods.values():
        scopes: list[tuple[ast.AST, str | None]] = [(m.tree, None)]
        scopes += [(n, n.name) for n in m.tree.body if isinstance(n, ast.ClassDef)]
        for scope, cls in scopes:
            for node in ast.walk(scope):
                if not isinstance(node, ast.Call):
                    continue
                positional = [a for a in node.args if not isinstance(a, ast.Starred)]
                if len(positional) <= limit:
                    continue
                target = _callee(m, node.func, cls, mods)
                if target is None or target[0].functions[target[1]].args.vararg is not None:
                    continue  # not resolved, or variadic: positional by design (namespace(*a))
                found.append((m.name, node.lineno, f"{target[0].name}.{target[1]}"))
    return sorted(set(found))


# ---------------------------------------------------------------------------- walks
@dataclass
class Walk:
    """The functions a walk passed (depth, module, function, parameter) and its room edges."""

    steps: list[tuple[int, str, str, str]] = field(default_factory=list)
    edges: list[tuple[str, str]] = field(default_factory=list)  # caller room, callee room
    seen: set[tuple[str, str]] = field(default_factory=set)
    # Along one call path (the rooms it enters, in order): the most entries of one room, and
    # the first path that reached it.
    path_worst: int = 0
    worst_path: tuple[str, ...] = ()


def _names(expr: ast.AST) -> set[str]:
    return {n.id for n in ast.walk(expr) if isinstance(n, ast.Name)}


def _callee(
    m: Module, func: ast.expr, cls: str | None, mods: dict[str, Module]
) -> tuple[Module, str] | None:
    """The (module, qualified name) a call goes to, where the reader can tell."""
    if isinstance(func, ast.Name):
        if func.id in m.functions:
            return m, func.id
        if func.id in m.symbols:
            target, attr = m.symbols[func.id]
            return _follow(target, attr, mods)
        return None
    if isinstance(func, ast.Attribute) and isinstance(func.value, ast.Name):
        base = func.value.id
        if base in ("self", "cls") and cls is not None and f"{cls}.{func.attr}" in m.functions:
            return m, f"{cls}.{func.attr}"
        if f"{base}.{func.attr}" in m.functions:
            return m, f"{base}.{func.attr}"
        if base in m.symbols:
            target, attr = m.symbols[base]
            if attr is None:  # a module alias
                return _follow(target, func.attr, mods)
            found = _follow(target, attr, mods)
            if found is not None:  # an imported class: Class.method
                return _follow(found[0].name, f"{attr}.{func.attr}", mods)
    return None


def _follow(module: str, attr: str | None, mods: dict[str, Module]) -> tuple[Module, str] | None:
    """Through re-exports to the module that defines ``attr``."""
    for _ in range(10):
        m = mods.get(module)
        if m is None or attr is None:
            return None
        if attr in m.functions:
            return m, attr
        head = attr.split(".")[0]
        if head in m.symbols:
            target, sub = m.symbols[head]
            rest = attr[len(head) :]
            if sub:
                module, attr = target, sub + rest
            else:
                module, attr = target, rest.lstrip(".") or None
            continue
        if f"{head}.__init__" in m.functions:  # a class: its constructor
            return m, f"{head}.__init__"
        return None
    return None


def _params(fn: ast.FunctionDef) -> list[str]:
    a = fn.args
    return [p.arg for p in [*a.posonlyargs, *a.args]]


def walk_function(
    m: Module,
    qual: str,
    param: str,
    mods: dict[str, Module],
    w: Walk,
    depth: int,
    path: tuple[str, ...] = (),
) -> None:
    """Walk ``param`` of ``m.qual`` and the calls that pass it on (depth first).

    ``path`` is the sequence of rooms the call path to here entered, in order.
    """
    if (m.name, qual) in w.seen:
        return
    w.seen.add((m.name, qual))
    path = path or (room(m.name),)
    here = path.count(path[-1])
    if here > w.path_worst:
        w.path_worst, w.worst_path = here, path
    w.steps.append((depth, m.name, qual, param))
    fn = m.functions[qual]
    cls = qual.split(".")[0] if "." in qual else None
    tracked = {param}
    for stmt in fn.body:
        for node in ast.walk(stmt):
            if isinstance(node, ast.Assign | ast.AnnAssign) and node.value is not None:
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                if _names(node.value) & tracked:
                    for t in targets:
                        tracked |= _names(t)
            if not isinstance(node, ast.Call):
                continue
            target = _callee(m, node.func, cls, mods)
            if target is None:
                continue
            cm, cq = target
            cfn = cm.functions[cq]
            names = _params(cfn)
            if cq.endswith("__init__") or (names and names[0] in ("self", "cls") and "." in cq):
                names = names[1:]
            passed = []
            for i, arg in enumerate(node.args):
                if isinstance(arg, ast.Starred):
                    break
                if _names(arg) & tracked and i < len(names):
                    passed.append(names[i])
            for kw in node.keywords:
                if kw.arg and _names(kw.value) & tracked:
                    passed.append(kw.arg)
            for p in passed:
                if (cm.name, cq) in w.seen:
                    continue
                inner = path
                if room(cm.name) != room(m.name):
                    w.edges.append((room(m.name), room(cm.name)))
                    inner = (*path, room(cm.name))
                walk_function(cm, cq, p, mods, w, depth + 1, inner)


def report_walk(spec: str, mods: dict[str, Module]) -> tuple[int, int]:
    """Print one walk; return the most entries of one room along one path, and the climbs."""
    module, func, param = spec.split(":")
    found = _follow(module, func, mods)
    if found is None:
        print(f"walk {spec}: the function is not found")
        return 0, 0
    w = Walk()
    walk_function(found[0], found[1], param, mods, w, 0)
    entries: dict[str, int] = defaultdict(int)
    entries[room(found[0].name)] = 1
    for _, b in w.edges:
        entries[b] += 1
    climbs = [(a, b) for a, b in w.edges if layer(b) > layer(a)]
    worst = max(entries.values())
    print(f"\n## walk of `{param}` from {module}.{func}")
    print(f"{len(w.steps)} functions, {len(entries)} rooms, {len(w.edges)} calls between rooms, "
          f"{len(climbs)} climbs; most entries of one room: {worst} in all, "
          f"{w.path_worst} along one call path")  # fmt: skip
    if w.path_worst > 1:
        print(f"  a path that enters a room again: {' -> '.join(w.worst_path)}")
    for r, n in sorted(entries.items(), key=lambda kv: -layer(kv[0])):
        print(f"  {r:<12} layer {layer(r)}  entered {n}×")
    for depth, mname, qual, p in w.steps:
        print(f"    {'  ' * depth}{mname}.{qual}({p})")
    return w.path_worst, len(climbs)


def main() -> None:
    """Print the report; with --check, exit 1 when a rule is broken."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--walk", action="append", default=[], help="MODULE:FUNCTION:PARAM")
    parser.add_argument("--walks", action="store_true", help="the three walks of issue 20")
    parser.add_argument("--check", action="store_true", help="exit 1 when a house rule is broken")
    parser.add_argument("--verbose", action="store_true", help="list every finding")
    args = parser.parse_args()
    mods = load()
    edges = import_edges(mods)
    root_modules = sorted(n for n in mods if n.count(".") == 1 and not mods[n].is_pkg)
    private_root = [n for n in root_modules if n.split(".")[1].startswith("_")]
    circ = cycles(edges)
    up = upward(edges)
    local = [(a, b, line) for a, b, line, inside in edges if inside]
    rew = rewrites(mods)
    twice = checks_defined_twice(mods)
    positional = positional_calls(mods)
    unknown = sorted({room(n) for n in mods if layer(room(n)) < 0})
    print("# symplane: the house against its rules\n")
    print(f"rooms: {len({room(n) for n in mods})}; root modules: {len(root_modules) + 1} "
          f"(__init__ included), private ones outside _internal: {len(private_root)}")  # fmt: skip
    print(f"import cycles: {len(circ)}")
    for c in circ:
        print("  " + " <-> ".join(c))
    print(f"upward arrows: {len(up)}")
    for a, b, line in up:
        print(f"  {a}:{line} -> {b}")
    print(f"function-local imports of symplane's modules: {len(local)}")
    for a, b, line in local:
        print(f"  {a}:{line} -> {b}")
    print(f"__module__/__qualname__ rewrites: {len(rew)}")
    for a, line in rew:
        print(f"  {a}:{line}")
    print(f"checks defined in more than one module: {len(twice)}")
    for name, where in twice.items():
        print(f"  {name}: {', '.join(where)}")
    print(f"calls of symplane's functions with more than 3 positional arguments: {len(positional)}")
    for a, line, target in positional[: None if args.verbose else 5]:
        print(f"  {a}:{line} -> {target}")
    if len(positional) > 5 and not args.verbose:
        print(f"  ... ({len(positional) - 5} more; --verbose lists them)")
    if unknown:
        print(f"rooms without a layer (add them to LAYERS): {', '.join(unknown)}")
    worst = climbs = 0
    for spec in [*args.walk, *(WALKS if args.walks or args.check else ())]:
        e, c = report_walk(spec, mods)
        worst, climbs = max(worst, e), climbs + c
    broken = bool(circ or up or len(local) > 3 or rew or twice or len(private_root) > 2 or unknown)
    broken |= bool(positional)
    broken |= len(root_modules) + 1 > 16
    broken |= worst > 1 or climbs > 0  # the walks: each room once along a path, downhill
    if args.check and broken:
        sys.exit("house rules broken (see above)")


if __name__ == "__main__":
    main()
