"""Hyperparameter presets (``config/presets/<name>.toml``) and the one loader of their sections.

:func:`load_preset` reads a preset (following ``extends``) into a :class:`Preset`;
:func:`load_section` builds a config dataclass from one of its tables, rejecting
unknown keys and wrong types with an error that names the preset file and the
dotted key. The configs (``IRLConfig``, ``QLearningConfig``, ``NPSTConfig``) are
frozen dataclasses whose ``__post_init__`` checks values with :func:`check`.
"""

from __future__ import annotations

import copy
import functools
import numbers
import typing
from dataclasses import dataclass, field, fields
from pathlib import Path

from pydantic import Field

from npst_robot.paths import config_dir
from npst_robot.vocab import SCENARIOS
from npst_robot.schema import ConfigError, load_toml, NonNegative, NonNegativeInt, Positive, PositiveInt, Probability, \
    validate_table

PRESETS = ("fast", "paper", "paper-literal")
DEFAULT_PRESET = "fast"

#: The tables a preset may hold at its top level, and the keys besides them.
TABLES = ("irl", "qlearning", "npst", "evaluation", "device", "strength")
TOP_KEYS = ("name", "description", "extends")

#: Ranges of the preset fields, by section (the first part of the table's name). A field not
#: named here is checked against its dataclass type only (strict: no "1" for 1, no 2.5 for an
#: integer, finite numbers); choices (optimizer, visitation, ...) are checked by the config classes.
RANGES = {
    "irl": {"gamma": typing.Annotated[float, Field(ge=0, lt=1)], "lr": Positive, "vi_tolerance": Positive,
            "vi_max_iterations": PositiveInt, "iterations": NonNegativeInt, "weight_decay": NonNegative,
            "hidden": typing.Annotated[list[PositiveInt], Field(min_length=1)]},
    "qlearning": {"gamma": Probability, "lr": Positive, "batch_size": PositiveInt, "replay_size": PositiveInt,
                  "epsilon_start": Probability, "epsilon_end": Probability, "exploration_episodes": NonNegativeInt,
                  "training_episodes": NonNegativeInt, "train_every": PositiveInt,
                  "target_update_every": NonNegativeInt, "drqn_sequence": PositiveInt,
                  "drqn_burn_in": NonNegativeInt, "drqn_train_every": NonNegativeInt},
    "npst": {"lr": Positive, "batch_size": PositiveInt, "eta": Probability},
    "evaluation": {"epsilon": Probability},
    "strength": {"keep_task": Probability, "epsilon": Probability, "episodes": PositiveInt},
}


@dataclass(frozen=True, eq=False)
class Preset:
    """A loaded preset: its ``name``, the ``path`` it was read from and its merged TOML ``data``.

    ``data`` holds the file's tables with ``extends`` resolved (the base preset's
    tables under the file's own); treat it as read-only.
    """

    name: str
    path: Path | None = None
    data: dict = field(default_factory=dict)

    @property
    def where(self) -> str:
        """How errors name the preset: its file, else its name."""
        return str(self.path) if self.path is not None else self.name

    def table(self, *keys: str) -> dict:
        """The nested table ``[keys...]``; ValueError naming the preset and the dotted key."""
        node = self.data
        for i, key in enumerate(keys):
            if not isinstance(node, dict) or key not in node:
                raise ConfigError(f"preset {self.where}: missing [{'.'.join(keys[: i + 1])}]")
            node = node[key]
        if not isinstance(node, dict):
            raise ConfigError(f"preset {self.where}: [{'.'.join(keys)}] must be a table, got {node!r}")
        return node

    def get_table(self, *keys: str) -> dict:
        """Like :meth:`table`, but an absent table is empty."""
        node = self.data
        for key in keys:
            if not isinstance(node, dict) or key not in node:
                return {}
            node = node[key]
        return self.table(*keys)


def preset_path(name: str) -> Path:
    return config_dir() / "presets" / f"{name}.toml"


def load_preset(name_or_path: str | Path = DEFAULT_PRESET) -> Preset:
    """The preset: a name from PRESETS or a path to a TOML file."""
    p = Path(name_or_path)
    if p.suffix != ".toml":
        if str(name_or_path) not in PRESETS:
            raise ConfigError(f"unknown preset {name_or_path!r}; valid: {', '.join(PRESETS)} or a .toml path")
        p = preset_path(str(name_or_path))
        try:  # a shipped preset is read once per version of its file
            stat = p.stat()
            cached = _named_preset(str(p), stat.st_mtime_ns, stat.st_size)
            return Preset(name=cached.name, path=cached.path, data=copy.deepcopy(cached.data))
        except OSError:
            pass
    return _read_preset(p, name_or_path)


@functools.lru_cache(maxsize=8)
def _named_preset(path: str, mtime_ns: int, size: int) -> Preset:
    return _read_preset(Path(path), Path(path).stem)


def _read_preset(p: Path, name_or_path) -> Preset:
    try:  # schema.load_toml's messages for a folder, an unreadable file, bad UTF-8 or bad TOML
        data = load_toml(p, "preset file")
    except FileNotFoundError:
        raise ConfigError(f"preset file {p} does not exist") from None
    name = data.get("name", p.stem)
    base = data.pop("extends", None)
    if base is not None:
        if str(base) == p.stem or str(base) == str(name_or_path):
            raise ConfigError(f"preset file {p} extends itself")
        if str(base) not in PRESETS and not str(base).endswith(".toml"):
            raise ConfigError(f"preset file {p}: extends = {base!r} is not a preset; valid: {', '.join(PRESETS)} "
                              "or a .toml path")
        if str(base).endswith(".toml") and not Path(base).is_absolute():
            base = p.parent / base
        data = _merge(load_preset(base).data, data)
    return Preset(name=str(name), path=p, data=data)


def check_structure(data: dict, where: str) -> None:
    """The top level of a project preset: only its tables and keys, [qlearning] only per-scenario tables."""
    unknown = sorted(k for k in data if k not in TABLES + TOP_KEYS)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)} at the top level "
                          f"(valid: tables {', '.join(TABLES)}; keys {', '.join(TOP_KEYS)})")
    for key in TOP_KEYS:
        if key in data and not isinstance(data[key], str):
            raise ConfigError(f"{where}: {key} must be a string, got {data[key]!r}")
    for key in TABLES:
        if key in data and not isinstance(data[key], dict):
            raise ConfigError(f"{where}: {key} must be a table ([{key}]), got {data[key]!r}")
    stray = sorted(k for k, v in data.get("qlearning", {}).items() if k not in SCENARIOS or not isinstance(v, dict))
    if stray:
        raise ConfigError(f"{where}: [qlearning] holds only the tables [qlearning.grid] and [qlearning.catch], "
                          f"not {', '.join(f'qlearning.{k}' for k in stray)}")


def as_preset(preset: Preset | dict | str | Path) -> Preset:
    """A Preset from a Preset, a name or path (:func:`load_preset`), or a bare dict of tables."""
    if isinstance(preset, Preset):
        return preset
    if isinstance(preset, dict):
        return Preset(name=str(preset.get("name")), path=None, data=preset)
    return load_preset(preset)


def _merge(base: dict, over: dict) -> dict:
    """``over`` on top of ``base``, merging tables key by key (``extends = "<preset>"``)."""
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def section(preset: Preset | dict, *keys: str) -> dict:
    """A nested table, with a clear error naming the preset file and key."""
    return as_preset(preset).table(*keys)


# --------------------------------------------------------------------------- section loader


def _is_int(v) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def coerce(value, kind, where: str, dotted: str):
    """``value`` as the field type ``kind`` (float, int, bool, str, tuple[int, ...]), or ValueError.

    Integers are accepted for float fields (and become floats); lists become tuples.
    """
    def bad(what):
        raise ConfigError(f"preset {where}: {dotted} must be {what}, got {value!r}")

    if kind is float:
        if not (_is_int(value) or isinstance(value, float)):
            bad("a number")
        return float(value)
    if kind is int:
        if not _is_int(value):
            bad("an integer")
        return int(value)
    if kind is bool or kind is str:
        if not isinstance(value, kind):
            bad("true or false" if kind is bool else "a string")
        return value
    if typing.get_origin(kind) is tuple:
        if not (isinstance(value, (list, tuple)) and all(_is_int(v) for v in value)):
            bad("a list of integers")
        return tuple(int(v) for v in value)
    return value


@functools.lru_cache(maxsize=64)
def _hints(cls) -> dict:
    return typing.get_type_hints(cls)


def section_values(cls, preset: Preset | dict, *keys: str, subtables=()) -> dict:
    """The fields of dataclass ``cls`` that the table ``[keys...]`` sets, type-checked.

    Sub-tables named in ``subtables`` are skipped (their callers read them);
    any other key that is not a field of ``cls`` is an error.
    """
    p = as_preset(preset)
    table = p.table(*keys)
    hints = _hints(cls)
    names = [f.name for f in fields(cls)]
    label = ".".join(keys)
    unknown = [k for k, v in table.items()
               if k not in names and not (isinstance(v, dict) and k in subtables)]
    if unknown:
        raise ConfigError(f"preset {p.where}: unknown keys in [{label}]: "
                         f"{', '.join(f'{label}.{k}' for k in unknown)} (valid: {', '.join(names)})")
    values = {k: v for k, v in table.items() if k in names and not (isinstance(v, dict) and k in subtables)}
    values = validate_table(cls, values, p.where, label, RANGES.get(keys[0]))
    return {k: tuple(v) if typing.get_origin(hints[k]) is tuple else v for k, v in values.items()}


def build_config(cls, values: dict, overrides: dict, source: str | None = None):
    """``cls(**values)`` with ``overrides`` on top (None values ignored; unknown names refused).

    An error of the config's own checks names ``source`` (the preset file) when given.
    """
    names = [f.name for f in fields(cls)]
    unknown = sorted(k for k in overrides if k not in names)
    if unknown:
        raise ValueError(f"{cls.__name__}: unknown field {unknown[0]!r}; valid: {', '.join(sorted(names))}")
    try:
        return cls(**{**values, **{k: v for k, v in overrides.items() if v is not None}})
    except ConfigError:
        raise
    except (TypeError, ValueError) as exc:  # a config's own check (choices, cross-field rules)
        raise ConfigError(f"preset {source}: {exc}" if source else str(exc)) from None


def load_scenario_section(cls, preset: Preset | dict | str | Path, table: str, scenario: str | None,
                          **overrides):
    """Build ``cls`` from the optional ``[table]``, then ``[table.<scenario>]``, then ``overrides``.

    Either table may be absent (its fields keep their defaults); errors name the
    preset file and the dotted key as :func:`load_section`'s do.
    """
    p = as_preset(preset)
    values = {}
    if p.get_table(table):
        values = section_values(cls, p, table, subtables=SCENARIOS)
        if scenario is not None and p.get_table(table, scenario):
            values.update(section_values(cls, p, table, scenario))
    return build_config(cls, values, overrides, source=p.where)


def load_section(cls, preset: Preset | dict | str | Path, *keys: str, subtables=(), **overrides):
    """Build dataclass ``cls`` from the preset table ``[keys...]``, then ``overrides``.

    Missing tables, unknown keys and wrong types raise ValueError naming the
    preset file and the dotted key; fields the table leaves out keep their
    defaults; overrides whose value is None are ignored.
    """
    p = as_preset(preset)
    return build_config(cls, section_values(cls, p, *keys, subtables=subtables), overrides, source=p.where)


def check(ok: bool, name: str, message: str) -> None:
    """A config's ``__post_init__`` check: ValueError ``"<name> <message>"`` unless ``ok``."""
    if not ok:
        raise ValueError(f"{name} {message}")
