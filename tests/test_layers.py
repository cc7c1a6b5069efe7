"""Imports go one way, down the layers of docs/architecture.md, and never by bare names."""
import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# lower number = lower layer; a module may import its own layer and the ones below
LAYERS = {"services.dem": 0, "services.rve": 1, "db": 2, "services.worker": 3,
          "services.training": 3, "services.inference": 4, "clients": 5}
# leaves: importable by all, they import nothing of grainheat
LEAVES = {"services.cli_common", "services.toml_config", "services.executor",
          "services.stepping"}
TOPS = ("services", "clients", "db")


def _sources():
    for top in TOPS:
        yield from sorted((ROOT / top).rglob("*.py"))


def _module(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path):
    """(line, absolute module) of every import, at module level or inside functions."""
    mod = _module(path)
    package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                yield node.lineno, ".".join(base + ([node.module] if node.module else []))
            else:
                yield node.lineno, node.module


def _ours(name: str) -> str | None:
    """Our module path without the ``grainheat.`` prefix, or None for someone else's."""
    if name.startswith("grainheat."):
        return name.removeprefix("grainheat.")
    return None


def _layer(mod: str) -> int | None:
    for prefix, rank in LAYERS.items():
        if mod == prefix or mod.startswith(prefix + "."):
            return rank
    return None


def test_the_layer_table_covers_every_module():
    unplaced = [_module(p) for p in _sources()
                if _layer(_module(p)) is None and _module(p) not in LEAVES
                and _module(p) not in TOPS]
    assert not unplaced, f"add these modules to a layer: {unplaced}"


def test_no_module_imports_a_layer_above_its_own():
    wrong = []
    for path in _sources():
        mod = _module(path)
        own = _layer(mod)
        for line, name in _imports(path):
            target = _ours(name) or (name if name.split(".")[0] in TOPS else None)
            if target is None:
                continue
            if mod in LEAVES:
                wrong.append(f"{path.relative_to(ROOT)}:{line} (a leaf) imports {name}")
                continue
            rank = _layer(target)
            if own is not None and rank is not None and rank > own:
                wrong.append(f"{path.relative_to(ROOT)}:{line} imports {name}")
    assert not wrong, "imports that go up a layer:\n" + "\n".join(wrong)


@pytest.mark.parametrize("folder", ["services", "clients", "db", "tests", "benchmarks"])
def test_the_fixed_folders_are_imported_as_grainheat_only(folder):
    """``services``, ``clients`` and ``db`` are generic names: code imports them through the
    ``grainheat`` namespace (setup.py maps the folders onto it), never bare."""
    bare = []
    for path in sorted((ROOT / folder).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module] if isinstance(node, ast.ImportFrom) and not node.level
                     else [])
            bare += [f"{path.relative_to(ROOT)}:{node.lineno} {n}" for n in names
                     if n and n.split(".")[0] in TOPS]
    assert not bare, "bare imports:\n" + "\n".join(bare)
