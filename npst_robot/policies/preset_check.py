"""Check a whole preset before any work: every table it holds, for every scenario, style and architecture.

    preset = check_preset("my.toml")     # ConfigError (a ValueError) naming the file, the table and the key

The section loaders (``IRLConfig.from_preset``, ``QLearningConfig.from_preset``, ...) check
the tables one command reads; this reads them all, so a typo in a table the command at
hand does not use (``[npst.grid.fal]``, ``[irl.iterations] grid_contnet``) is still
reported up front, and a command never trains for minutes on a preset that is wrong.
Tables the preset leaves out keep their defaults and are not required here.
"""

from __future__ import annotations

from npst_robot.policies.presets import Preset, as_preset, build_config, check_structure, coerce, section_values
from npst_robot.schema import ConfigError
from npst_robot.vocab import ARCHS, BEHAVIOURS, SCENARIOS, STYLES

DEMO_SETS = tuple(f"{s}_{b}" for s in SCENARIOS for b in BEHAVIOURS + ("style",))
"""The paper's demo sets, and ``<scenario>_style`` (every style without an entry of its own)."""


def demo_set_keys() -> tuple[str, ...]:
    """The keys [irl.iterations] and [irl.use_description] may hold: DEMO_SETS and every registered style's."""
    from npst_robot.styles import behaviour_names

    return DEMO_SETS + tuple(f"{s}_{b}" for s in SCENARIOS for b in behaviour_names(s)
                             if f"{s}_{b}" not in DEMO_SETS)


def check_preset(preset) -> Preset:
    """The loaded preset, every table it holds checked (types, ranges, unknown keys, the configs' own rules)."""
    from npst_robot.policies.compute import ComputeConfig
    from npst_robot.policies.eval.tables import EvaluationConfig
    from npst_robot.policies.irl import IRLConfig
    from npst_robot.policies.npst import NPSTConfig
    from npst_robot.policies.qlearning import QLearningConfig
    from npst_robot.policies.strength import StrengthConfig

    p = as_preset(preset)
    data = p.data
    check_structure(data, f"preset {p.where}")
    if "irl" in data:
        build_config(IRLConfig, section_values(IRLConfig, p, "irl", subtables=("iterations", "use_description")),
                     {}, source=p.where)
        for sub in ("iterations", "use_description"):
            table = p.get_table("irl", sub)
            valid = demo_set_keys()
            stray = sorted(k for k in table if k not in valid)
            if stray:
                raise ConfigError(f"preset {p.where}: unknown keys in [irl.{sub}]: "
                                  f"{', '.join(f'irl.{sub}.{k}' for k in stray)} (valid: {', '.join(valid)})")
            for k, v in table.items():
                coerce(v, int if sub == "iterations" else bool, p.where, f"irl.{sub}.{k}")
        iterations = p.get_table("irl", "iterations")
        for scenario in SCENARIOS:
            for behaviour in BEHAVIOURS:  # <scenario>_style is read through any style without its own key
                if f"{scenario}_{behaviour}" in iterations:
                    IRLConfig.from_preset(p, scenario, behaviour)
    npst = data.get("npst", {})
    NPSTConfig.from_preset(p)
    for scenario in SCENARIOS:
        if scenario in data.get("qlearning", {}):
            for arch in ARCHS:  # [qlearning.<scenario>.<arch>] where the preset has one
                QLearningConfig.from_preset(p, scenario, arch)
        EvaluationConfig.from_preset(p, scenario)
        StrengthConfig.from_preset(p, scenario)
        ComputeConfig.from_preset(p, scenario)
        # only the (style, arch) tables the preset holds: the others give the scenario's config again
        for style in STYLES if isinstance(npst.get(scenario), dict) else ():
            for arch in ARCHS if isinstance(npst[scenario].get(style), dict) else (None,):
                NPSTConfig.from_preset(p, scenario, style=style, arch=arch)
        if isinstance(npst.get(scenario), dict):
            NPSTConfig.from_preset(p, scenario)
    return p
