"""Imports go one way, down the layers of docs/architecture.md, and never by bare names.

Every check reads the sources with ``ast`` (nothing is imported): imports at module level and
inside functions, relative imports resolved, and ``importlib.import_module("...")`` /
``__import__("...")`` calls with a constant string, which count as imports.
"""
import ast
from collections.abc import Iterator
from functools import cache
from pathlib import Path
from typing import NamedTuple

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOPS = ("services", "clients", "db")
SPANNING = ("services", "clients")  # namespace tops over several layers (db is one layer)
# rank of each layer (a dotted prefix of module names, without ``grainheat.``), lowest first;
# a module may import its own layer, a strictly lower rank, or a leaf; layers of equal rank
# (services.worker and services.training) are siblings and may not import each other
LAYERS = {"services.dem": (0,), "services.rve": (1,), "db": (2,), "services.worker": (3,),
          "services.training": (3,), "services.inference": (4,), "clients.api": (5, 0),
          "clients.fvm": (5, 1), "clients.scenes": (5, 2), "clients.studies": (5, 3),
          "clients.pipeline": (5, 3, 5), "clients.cli": (5, 4)}
# package inits placed on their own (exact module names, not prefixes): the ``clients``
# package is imported with each of its modules, so it sits below all of them
INITS = {"clients": (5,)}
# leaves: importable by all, they import nothing of grainheat but other leaves
LEAVES = {"services", "services.cli_common", "services.toml_config", "services.executor",
          "services.stepping", "services.hangups"}
LEAF_PACKAGES = ("services.contracts",)
# the one module that wires the ``cli`` modules of all layers together
DISPATCHER = "clients.cli"
# third-party packages (top-level names) a layer may not import ...
FORBIDDEN = {"services.dem": {"h5py", "sqlite3", "httpx", "fastapi", "uvicorn", "onnxruntime",
                              "torch", "matplotlib"},
             "clients.api": {"numba", "onnxruntime", "torch"}}
# ... and those only some layers may import
ONLY_IN = {"torch": ("services.training",), "onnxscript": ("services.training",),
           "fastapi": ("services.inference", "clients.api"),
           "fastapi_offline": ("services.inference", "clients.api"),
           "uvicorn": ("services.inference", "clients.api"),
           "starlette": ("services.inference", "clients.api")}


class Import(NamedTuple):
    line: int
    name: str  # absolute dotted name; relative imports resolved to ``grainheat.…``
    relative: bool


def _sources(*tops: str) -> list[Path]:
    return [p for top in tops or TOPS for p in sorted((ROOT / top).rglob("*.py"))]


def _module(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _where(path: Path, line: int) -> str:
    return f"{path.relative_to(ROOT)}:{line}"


@cache
def _known() -> frozenset[str]:
    """Every module of services/, clients/ and db/ (without ``grainheat.``)."""
    return frozenset(_module(p) for p in _sources())


def _under(mod: str, prefix: str) -> bool:
    return mod == prefix or mod.startswith(prefix + ".")


def _dynamic(node: ast.Call, importers: set[str], modules: set[str]) -> Iterator[str]:
    """Names imported by ``import_module("x")``, ``importlib.import_module("x")`` or
    ``__import__("x", fromlist=[...])`` with constant strings."""
    func = node.func
    dynamic = ((isinstance(func, ast.Name) and func.id in importers | {"__import__"})
               or (isinstance(func, ast.Attribute) and func.attr == "import_module"
                   and isinstance(func.value, ast.Name) and func.value.id in modules))
    if not dynamic or not node.args:
        return
    first = node.args[0]
    if not (isinstance(first, ast.Constant) and isinstance(first.value, str)):
        return
    yield first.value
    fromlist = [k.value for k in node.keywords if k.arg == "fromlist"]
    fromlist += node.args[3:4] if isinstance(func, ast.Name) and func.id == "__import__" else []
    for value in fromlist:
        if isinstance(value, ast.List | ast.Tuple):
            yield from (f"{first.value}.{e.value}" for e in value.elts
                        if isinstance(e, ast.Constant) and isinstance(e.value, str))


def _parse(text: str, package: str) -> tuple[Import, ...]:
    """Every import of a source whose package is ``package``, at module level or inside
    functions, static or dynamic.

    ``from pkg import name`` gives ``pkg.name`` where that is one of our modules, else ``pkg``.
    """
    tree = ast.parse(text)
    # the names under which this source binds importlib and importlib.import_module
    modules, importers = {"importlib"}, set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            modules |= {a.asname for a in node.names if a.name == "importlib" and a.asname}
        elif isinstance(node, ast.ImportFrom) and node.module == "importlib" and not node.level:
            importers |= {a.asname or a.name for a in node.names if a.name == "import_module"}
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [Import(node.lineno, a.name, False) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(["grainheat"] + parts[: len(parts) - node.level + 1]
                                + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                own = sub.startswith("grainheat.") and sub.removeprefix("grainheat.") in _known()
                found.append(Import(node.lineno, sub if own else base, bool(node.level)))
        elif isinstance(node, ast.Call):
            found += [Import(node.lineno, name, False)
                      for name in _dynamic(node, importers, modules)]
    return tuple(dict.fromkeys(found))


@cache
def _imports(path: Path) -> tuple[Import, ...]:
    mod = _module(path)
    return _parse(path.read_text(), mod if path.name == "__init__.py" else mod.rpartition(".")[0])


def test_the_parser_sees_relative_submodule_and_dynamic_imports():
    text = """
import importlib as il
from importlib import import_module as im
from . import classify
from ..dem.params import DemParams
def f():
    il.import_module("grainheat.clients.cli")
    im("torch")
    __import__("grainheat.services.rve", fromlist=["hull"])
    im(name)
"""
    assert [(i.line, i.name) for i in _parse(text, "services.rve")
            if i.name not in ("importlib", "importlib.import_module")] == [
        (4, "grainheat.services.rve.classify"), (5, "grainheat.services.dem.params"),
        (7, "grainheat.clients.cli"), (8, "torch"), (9, "grainheat.services.rve"),
        (9, "grainheat.services.rve.hull")]


def _ours(imp: Import) -> str | None:
    """The imported module without ``grainheat.`` (also for a bare ``services…``), or None
    for someone else's."""
    if imp.name.startswith("grainheat."):
        return imp.name.removeprefix("grainheat.")
    return imp.name if imp.name.split(".")[0] in TOPS else None


def _is_leaf(mod: str) -> bool:
    return mod in LEAVES or any(_under(mod, p) for p in LEAF_PACKAGES)


def _layer(mod: str) -> tuple[str, tuple[int, ...]] | None:
    """(layer, rank) of a module: its longest layer prefix, or its package init entry."""
    if mod in INITS:
        return mod, INITS[mod]
    prefixes = [p for p in LAYERS if _under(mod, p)]
    return (max(prefixes, key=len), LAYERS[max(prefixes, key=len)]) if prefixes else None


def _internal() -> Iterator[tuple[Path, str, Import, str]]:
    """(path, module, import, imported module) of each grainheat-internal import."""
    for path in _sources():
        for imp in _imports(path):
            target = _ours(imp)
            if target is not None:
                yield path, _module(path), imp, target


def test_the_layer_table_covers_every_module():
    unplaced = [m for m in sorted(_known()) if _layer(m) is None and not _is_leaf(m)
                and m not in TOPS]
    assert not unplaced, f"add these modules to a layer or the leaves: {unplaced}"


def test_no_module_imports_a_higher_or_sibling_layer():
    """A module imports its own layer, a strictly lower rank or a leaf; a leaf only leaves."""
    wrong = []
    for path, mod, imp, target in _internal():
        if _is_leaf(target) or target in SPANNING:
            continue
        if _is_leaf(mod):
            wrong.append(f"{_where(path, imp.line)}: the leaf {mod} imports {imp.name}, "
                         f"which is not a leaf")
            continue
        own, theirs = _layer(mod), _layer(target)
        if own is None or theirs is None or own[0] == theirs[0] or theirs[1] < own[1]:
            continue
        how = "a sibling layer" if theirs[1] == own[1] else "a higher layer"
        wrong.append(f"{_where(path, imp.line)}: {mod} (layer {own[0]}, rank {own[1]}) "
                     f"imports {imp.name}, {how} ({theirs[0]}, rank {theirs[1]})")
    assert not wrong, "imports against the layers:\n" + "\n".join(wrong)


def test_only_the_dispatcher_imports_cli_modules():
    """``clients/cli.py`` wires the layers' ``cli`` modules; nothing else imports one."""
    wrong = [f"{_where(path, imp.line)}: {mod} imports the cli module {imp.name}; only "
             f"{DISPATCHER} may" for path, mod, imp, target in _internal()
             if target.rsplit(".", 1)[-1] == "cli" and mod != DISPATCHER]
    assert not wrong, "cli modules imported outside the dispatcher:\n" + "\n".join(wrong)


def _graph() -> dict[str, dict[str, list[str]]]:
    """module -> imported module -> the places (file:line) that import it."""
    graph: dict[str, dict[str, list[str]]] = {m: {} for m in _known()}
    for path, mod, imp, target in _internal():
        while target and target not in _known():  # a name inside a module: that module
            target = target.rpartition(".")[0]
        if target and target != mod:
            graph[mod].setdefault(target, []).append(_where(path, imp.line))
    return graph


def _components(graph: dict[str, dict[str, list[str]]]) -> list[list[str]]:
    """Strongly connected components of ``graph`` (Tarjan's algorithm, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                components.append(sorted(component))
    return components


def test_the_tarjan_helper_finds_cycles():
    graph = {"a": {"b": []}, "b": {"c": []}, "c": {"a": []}, "d": {"a": []}, "e": {}}
    assert sorted(_components(graph)) == [["a", "b", "c"], ["d"], ["e"]]


def test_no_import_cycles():
    """No two modules of grainheat import each other, directly or through others."""
    graph = _graph()
    cycles = [c for c in _components(graph) if len(c) > 1]
    report = []
    for component in cycles:
        edges = [f"  {a} -> {b} ({', '.join(graph[a][b])})" for a in component
                 for b in sorted(graph[a]) if b in component]
        report.append(f"cycle of {len(component)} modules: {', '.join(component)}\n"
                      + "\n".join(edges))
    assert not cycles, "import cycles:\n" + "\n".join(report)


def test_third_party_imports_stay_in_their_layers():
    wrong = []
    for path in _sources():
        mod = _module(path)
        for imp in _imports(path):
            if imp.relative or _ours(imp) is not None:
                continue
            top = imp.name.split(".")[0]
            banned = [layer for layer, tops in FORBIDDEN.items()
                      if top in tops and _under(mod, layer)]
            wrong += [f"{_where(path, imp.line)}: {mod} imports {imp.name}, which {layer} "
                      f"may not import" for layer in banned]
            allowed = ONLY_IN.get(top)
            if allowed and not any(_under(mod, layer) for layer in allowed):
                wrong.append(f"{_where(path, imp.line)}: {mod} imports {imp.name}, which only "
                             f"{' and '.join(allowed)} may import")
    assert not wrong, "third-party imports out of their layers:\n" + "\n".join(wrong)


@pytest.mark.parametrize("folder", ["services", "clients", "db", "tests", "benchmarks"])
def test_the_fixed_folders_are_imported_as_grainheat_only(folder):
    """``services``, ``clients`` and ``db`` are generic names: code imports them through the
    ``grainheat`` namespace (setup.py maps the folders onto it), never bare."""
    bare = [f"{_where(path, imp.line)}: bare import of {imp.name}; "
            f"use grainheat.{imp.name}" for path in _sources(folder) for imp in _imports(path)
            if not imp.relative and imp.name.split(".")[0] in TOPS]
    assert not bare, "bare imports:\n" + "\n".join(bare)
