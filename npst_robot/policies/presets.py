"""Hyperparameter presets (``config/presets/<name>.toml``)."""

from __future__ import annotations

import tomllib
from pathlib import Path

from npst_robot.paths import config_dir

PRESETS = ("fast", "paper", "paper-literal")
DEFAULT_PRESET = "fast"


def preset_path(name: str) -> Path:
    return config_dir() / "presets" / f"{name}.toml"


def load_preset(name_or_path: str | Path = DEFAULT_PRESET) -> dict:
    """The preset as a dict; a name from PRESETS or a path to a TOML file."""
    p = Path(name_or_path)
    if p.suffix != ".toml":
        if str(name_or_path) not in PRESETS:
            raise ValueError(f"unknown preset {name_or_path!r}; valid: {', '.join(PRESETS)} or a .toml path")
        p = preset_path(str(name_or_path))
    try:
        with open(p, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise ValueError(f"preset file {p} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"preset file {p} is not valid TOML: {exc}") from None
    name = data.get("name", p.stem)
    base = data.pop("extends", None)
    if base is not None:
        if str(base) == p.stem or str(base) == str(name_or_path):
            raise ValueError(f"preset file {p} extends itself")
        data = _merge(load_preset(base), data)
    data["name"] = name
    data["_path"] = str(p)
    return data


def _merge(base: dict, over: dict) -> dict:
    """``over`` on top of ``base``, merging tables key by key (``extends = "<preset>"``)."""
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def section(preset: dict, *keys: str) -> dict:
    """A nested section, with a clear error naming the preset file and key."""
    node = preset
    for i, key in enumerate(keys):
        if not isinstance(node, dict) or key not in node:
            dotted = ".".join(keys[: i + 1])
            raise ValueError(f"preset {preset.get('_path', preset.get('name'))}: missing [{dotted}]")
        node = node[key]
    return node
