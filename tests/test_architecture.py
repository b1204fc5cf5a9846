"""docs/architecture.md stays true: its layer table is the rule tests/test_layers.py enforces, every
path it names exists, and each extension point's registries agree with the code."""

from __future__ import annotations

import ast
import importlib.util
import re
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "architecture.md"
PKG = ROOT / "npst_robot"


def _doc() -> str:
    return DOC.read_text()


def _layer_rules() -> dict[str, tuple[str, ...]]:
    spec = importlib.util.spec_from_file_location("layer_rules", ROOT / "tests" / "test_layers.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.FORBIDDEN


def _table_after(marker: str) -> list[list[str]]:
    lines = _doc().split(marker, 1)[1].strip().splitlines()
    rows = []
    for line in lines:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip("|").split("|")])
    return rows[2:]  # header and rule


def test_the_layer_table_is_the_enforced_rule():
    documented = {row[0].strip("`"): tuple(re.findall(r"`([^`]+)`", row[1])) for row in _table_after("<!-- layer-rules -->")}
    assert documented == _layer_rules()


def _named_paths() -> set[str]:
    names = set()
    for token in re.findall(r"`([^`\s]+)`", _doc()):
        token = token.rstrip("/")
        if "<" in token or "*" in token or not re.search(r"[/.]", token):
            continue
        if re.fullmatch(r"[\w./-]+\.(py|md|toml|tcss)|(npst_robot|config|data|models|scripts|tests|docs)(/[\w.-]+)*",
                        token):
            names.add(token)
    return names


def test_every_path_the_page_names_exists():
    names = _named_paths()
    assert "drivers/registry.py" in names and "config/presets/" not in names  # the scan sees the page's paths
    missing = [n for n in sorted(names) if not (ROOT / n).exists() and not (PKG / n).exists()]
    assert not missing, f"docs/architecture.md names paths that do not exist: {missing}"
    links = re.findall(r"\]\(([\w-]+\.md)[)#]", _doc())
    assert links and all((DOC.parent / link).is_file() for link in links), links


def _vocabulary_row(word: str) -> str:
    for row in _table_after("## Vocabulary"):
        if row[0] == word:
            return row[1]
    raise AssertionError(f"no vocabulary row {word!r}")


def test_the_backends_named_are_the_registry_and_each_implements_the_hooks():
    from npst_robot.drivers.registry import BACKENDS

    assert re.findall(r"`(\w+)`", _vocabulary_row("backend")) == list(BACKENDS)
    hooks = {"_connect", "_read", "_write_position", "_stop", "_close"}
    for name, target in BACKENDS.items():
        module, _, cls = target.partition(":")
        path = ROOT / (module.replace(".", "/") + ".py")
        assert path.parent == PKG / "drivers" / name, f"backend {name} lives outside drivers/{name}/"
        tree = ast.parse(path.read_text())
        classes = {n.name: n for n in tree.body if isinstance(n, ast.ClassDef)}
        methods = {f.name for f in classes[cls].body if isinstance(f, ast.FunctionDef)}
        assert hooks <= methods, f"{target} lacks {sorted(hooks - methods)}"
        assert any((path.parent / f).is_file() for f in ("options.py", "config.py")), f"{name}: no typed options"


def test_every_architecture_is_built_costed_and_framed():
    from npst_robot.app.reproduce.jobs import COST
    from npst_robot.envs import make_env
    from npst_robot.policies.qnets import build_qnet, default_frames
    from npst_robot.vocab import ARCHS, SCENARIOS

    assert re.findall(r"`(\w+)`", _vocabulary_row("arch")) == list(ARCHS)
    assert set(COST) == set(ARCHS)
    for arch in ARCHS:
        for scenario in SCENARIOS:
            env = make_env(scenario, frames=default_frames(arch))
            net = build_qnet(arch, env.observation_space.shape, env.action_space.n)
            assert sum(p.numel() for p in net.parameters()) > 0


def test_every_scenario_has_its_env_latent_demos_presets_and_paper_rows():
    from npst_robot.envs import _ENTRY_POINTS, ENV_IDS
    from npst_robot.envs.latent import latent_spec
    from npst_robot.policies.eval.paper_results import PAPER_TABLES
    from npst_robot.vocab import SCENARIOS

    assert re.findall(r"`(\w+)`", _vocabulary_row("scenario")) == list(SCENARIOS)
    assert set(ENV_IDS) == set(SCENARIOS) and set(_ENTRY_POINTS) == set(ENV_IDS.values())
    fast = tomllib.loads((ROOT / "config" / "presets" / "fast.toml").read_text())
    for scenario in SCENARIOS:
        latent_spec(scenario, "content")
        assert len(list((ROOT / "data" / "demos" / scenario / "content").glob("episode_*.json"))) >= 5
        assert scenario in fast["qlearning"] and scenario in fast["npst"] and scenario in fast["strength"]
        assert any(key[0] == scenario for key in PAPER_TABLES) or scenario in PAPER_TABLES


@pytest.mark.parametrize("name", sorted(p.name for p in (ROOT / "data" / "styles").iterdir() if p.is_dir()))
def test_every_shipped_style_is_ordered_and_has_its_demos(name):
    from npst_robot.styles import get

    order = (ROOT / "data" / "styles" / "ORDER").read_text().split()
    assert name in order, f"data/styles/{name} is not in data/styles/ORDER"
    entry = get(name)
    for scenario in entry.scenarios:
        demos = list((ROOT / "data" / "demos" / scenario / name).glob("episode_*.json"))
        assert len(demos) >= 5, f"{name} has {len(demos)} shipped {scenario} demos"


def test_the_evaluate_keys_named_are_the_rows_keys():
    from npst_robot.policies.eval.tables import ROW_KEYS

    line = re.search(r"`evaluate --json`: rows whose first keys are `([^`]+)`", " ".join(_doc().split()))
    assert line and tuple(k.strip() for k in line.group(1).split(",")) == ROW_KEYS


def test_no_module_of_the_package_is_over_400_lines():
    """Split where the code has seams before a module grows past this (docs/architecture.md)."""
    long = {str(p.relative_to(ROOT)): n for p in PKG.rglob("*.py") if (n := len(p.read_text().splitlines())) > 400}
    assert not long, long


def test_the_backend_settings_table_of_the_drivers_page_is_the_declared_one():
    from npst_robot.drivers.settings import settings_markdown

    page = (ROOT / "docs" / "drivers.md").read_text().split("<!-- backend-settings -->", 1)[1].strip()
    lines = page.splitlines()
    table = lines[:next((i for i, line in enumerate(lines) if not line.startswith("|")), len(lines))]
    assert "\n".join(table) == settings_markdown(), "docs/drivers.md: paste python -m npst_robot.drivers.settings"
