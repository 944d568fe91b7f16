"""No two modules of the package import each other at module level (a lazy import inside a
function is how a module reaches one that imports it)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).parents[1]
PACKAGES = {"warpduel": ROOT / "warpduel", "warpduel.kernels": ROOT / "kernels", "warpduel.cli": ROOT / "cli"}


def _modules() -> dict[str, Path]:
    mods = {}
    for pkg, root in PACKAGES.items():
        for f in root.rglob("*.py"):
            parts = [p for p in f.relative_to(root).with_suffix("").parts if p != "__init__"]
            mods[".".join([pkg, *parts])] = f
    return mods


def _module_level_imports(path: Path, mods: dict[str, Path]) -> set[str]:
    out = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("warpduel"):
            out |= {f"{node.module}.{a.name}" for a in node.names} & set(mods)
            out |= {node.module} & set(mods)
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names} & set(mods)
    return out


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, found, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges[v]:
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
                found.append(sorted(comp))

    for v in edges:
        if v not in index:
            visit(v)
    return found


def test_no_module_level_import_cycle():
    mods = _modules()
    assert len(mods) > 100
    edges = {m: _module_level_imports(f, mods) - {m} for m, f in mods.items()}
    assert _cycles(edges) == []
    assert _cycles({"a": {"b"}, "b": {"a"}, "c": {"a"}}) == [["a", "b"]]  # the finder finds one
