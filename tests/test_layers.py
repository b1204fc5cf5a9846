"""The layering of docs/architecture.md ("Layers"), enforced on the source's imports."""

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parent.parent / "npst_robot"

FORBIDDEN = {
    "envs": ("npst_robot.drivers", "npst_robot.kinematics", "npst_robot.control", "npst_robot.policies",
             "npst_robot.app",
             "textual", "torch"),
    "policies": ("npst_robot.drivers", "npst_robot.kinematics", "npst_robot.control", "npst_robot.app",
                 "textual"),
    "drivers": ("npst_robot.kinematics", "npst_robot.control", "npst_robot.policies", "npst_robot.envs", "npst_robot.app",
                "textual", "torch"),
    "kinematics": ("npst_robot.control", "npst_robot.policies", "npst_robot.envs", "npst_robot.app",
                   "textual", "torch"),
    "control": ("npst_robot.policies", "npst_robot.envs", "npst_robot.app", "textual", "torch"),
    "app/pipeline": ("npst_robot.app.cli", "npst_robot.app.tui", "textual"),
    "app/reproduce": ("npst_robot.app.cli", "npst_robot.app.tui", "textual"),
}


def _imports(path: Path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_layer_dependencies_point_down(layer):
    bad = []
    for path in (PKG / layer).rglob("*.py"):
        for name in _imports(path):
            if any(name == f or name.startswith(f + ".") for f in FORBIDDEN[layer]):
                bad.append(f"{path.relative_to(PKG)} imports {name}")
    assert not bad, bad


def test_only_the_tui_imports_textual():
    bad = []
    for path in PKG.rglob("*.py"):
        rel = path.relative_to(PKG)
        if rel.parts[:2] == ("app", "tui"):
            continue
        if any(n == "textual" or n.startswith("textual.") for n in _imports(path)):
            bad.append(str(rel))
    assert not bad, bad


def _module_name(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def _all_imports(path: Path, modules: set[str]):
    """Project modules ``path`` imports anywhere, function bodies included."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        else:
            continue
        yield from (n for n in names if n in modules)


def import_graph() -> dict[str, set[str]]:
    paths = {_module_name(p): p for p in PKG.rglob("*.py")}
    modules = set(paths)
    return {m: set(_all_imports(p, modules)) - {m} for m, p in paths.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_cycle_finder_finds_a_circle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_circles():
    """No module imports itself back, not even from inside a function."""
    assert _cycles(import_graph()) == []
