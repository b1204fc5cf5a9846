"""The layering of DESIGN section 1, enforced on the source's imports."""

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parent.parent / "npst_robot"

FORBIDDEN = {
    "envs": ("npst_robot.drivers", "npst_robot.kinematics", "npst_robot.policies", "npst_robot.app",
             "textual", "torch"),
    "policies": ("npst_robot.drivers", "npst_robot.kinematics", "npst_robot.app", "textual"),
    "drivers": ("npst_robot.kinematics", "npst_robot.policies", "npst_robot.envs", "npst_robot.app",
                "textual", "torch"),
    "kinematics": ("npst_robot.policies", "npst_robot.envs", "npst_robot.app", "textual", "torch"),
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
