"""The vocabulary is defined once: no second literal list of its names in the package."""

import ast
from pathlib import Path

from npst_robot import vocab
from npst_robot.drivers.registry import BACKENDS

PKG = Path(__file__).resolve().parent.parent / "npst_robot"

#: Each list of names, and the one module allowed to spell it out.
VOCABULARIES = {
    "scenarios": (set(vocab.SCENARIOS), "vocab.py"),
    "behaviours": (set(vocab.BEHAVIOURS), "vocab.py"),
    "styles": (set(vocab.STYLES), "vocab.py"),
    "architectures": (set(vocab.ARCHS), "vocab.py"),
    "backends": (set(BACKENDS), "drivers/registry.py"),
}


def _literal_collections(tree):
    """Tuple, list and set literals. Dicts keyed by a vocabulary (per-scenario
    tables such as key maps) are data about each name, not a list of names."""
    for node in ast.walk(tree):
        if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
            yield node, node.elts


def _copies(source: str, rel: str):
    for node, elts in _literal_collections(ast.parse(source)):
        names = {e.value for e in elts if isinstance(e, ast.Constant) and isinstance(e.value, str)}
        for kind, (valid, home) in VOCABULARIES.items():
            if rel != home and valid <= names:
                yield f"{rel}:{node.lineno} spells out the {kind} {sorted(valid)}"


def test_no_second_literal_copy_of_a_vocabulary():
    bad = []
    for path in PKG.rglob("*.py"):
        rel = path.relative_to(PKG).as_posix()
        bad.extend(_copies(path.read_text(), rel))
    assert not bad, "use npst_robot.vocab / drivers.registry.BACKENDS instead:\n" + "\n".join(bad)


def test_the_check_catches_a_copy():
    assert list(_copies('ARCHS = ("dqn", "sqn", "drqn")\n', "app/x.py"))
    assert list(_copies('p.add_argument("--backend", choices=["none", "sim", "yarp", "can", "mujoco"])\n', "app/x.py"))
    assert not list(_copies('if behaviour in ("content", "fall"):\n    pass\n', "app/x.py"))
    assert not list(_copies('ARCHS = ("dqn", "sqn", "drqn")\n', "vocab.py"))


def test_vocab_values_and_checks():
    assert vocab.ARCHS == ("dqn", "sqn", "drqn") and vocab.STYLES == ("nervous", "fall")
    assert set(vocab.STYLES) < set(vocab.BEHAVIOURS)
    assert vocab.Arch.DQN == "dqn" and f"{vocab.Scenario.GRID}" == "grid"
    assert vocab.check_arch("sqn") == "sqn"
    try:
        vocab.check_style("wobbly")
    except ValueError as e:
        assert "wobbly" in str(e) and "nervous, fall" in str(e)
    else:
        raise AssertionError("check_style accepted 'wobbly'")
