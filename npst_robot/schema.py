"""The validated config model: every TOML file the project reads, checked by one validator (pydantic).

    doc = load_toml(path, "robot config")           # ConfigError: missing, unreadable, not TOML
    robot = validate(RobotFile, doc, path)          # ConfigError naming the file, the table and the key
    check_config_file("canvas", path)               # the same for canvas.toml / motion.toml / robot TOML

Types are strict (no "1" for 1, no 2.5 for an integer, no true for a number), numbers
finite, ranges declared beside each field (probabilities in [0, 1], counts positive
integers, limits ordered), and unknown keys refused. :func:`validate_table` checks one
preset table against the fields of a config dataclass (policies/presets.py), so presets
and the robot's files share one set of types, one validator and one error format:

    config/robot/teo_right_arm.toml: [[joints]] #1 (joint SagittalRightShoulder): max_deg must be a number, got 'lots'

The backends' own tables (``[yarp]``, ``[can]``) are checked by the backends
(drivers/yarp/options.py, drivers/can/config.py), with the same file-and-key messages.
"""

from __future__ import annotations

import math
import tomllib
import typing
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, create_model, model_validator


class ConfigError(ValueError):
    """A config file (robot, canvas, motion TOML, or a preset) is missing, unreadable or invalid."""


STRICT = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False, frozen=True)

Finite = float
Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
Probability = Annotated[float, Field(ge=0, le=1)]
PositiveInt = Annotated[int, Field(ge=1)]
NonNegativeInt = Annotated[int, Field(ge=0)]
Name = Annotated[str, Field(min_length=1)]


class Strict(BaseModel):
    model_config = STRICT


# --------------------------------------------------------------------------- robot TOML


class Joint(Strict):
    name: Name
    can_id: Annotated[int, Field(ge=0, le=127)] = 0
    min_deg: Annotated[float, Field(ge=-360, le=360)]
    max_deg: Annotated[float, Field(ge=-360, le=360)]
    max_velocity_deg_s: Positive
    gear_ratio: Positive = 1.0
    encoder_pulses: PositiveInt = 4096
    reverse: bool = False

    @model_validator(mode="after")
    def _ordered(self):
        if not self.min_deg < self.max_deg:
            raise ValueError(f"min_deg {self.min_deg} is not below max_deg {self.max_deg}")
        return self


Matrix16 = Annotated[list[float], Field(min_length=16, max_length=16)]
DHRow = Annotated[list[float], Field(min_length=4, max_length=4)]


class Kinematics(Strict):
    H0: Matrix16
    HN: Matrix16
    dh: Annotated[list[DHRow], Field(min_length=1)]
    limit_margin_deg: Annotated[float, Field(ge=0, lt=90)] = 0.0


class RobotFile(Strict):
    name: Name = "arm"
    control_period_s: Annotated[float, Field(gt=0, le=1)] = 0.02
    joints: Annotated[list[Joint], Field(min_length=1)]
    kinematics: Kinematics | None = None
    yarp: dict[str, Any] = Field(default_factory=dict)
    """Checked by the yarp backend (drivers/yarp/options.py)."""
    can: dict[str, Any] = Field(default_factory=dict)
    """Checked by the can backend (drivers/can/config.py)."""
    mujoco: dict[str, Any] = Field(default_factory=dict)
    """Checked by the mujoco backend (drivers/mujoco/mjcf.py): the physics model's figures."""

    @model_validator(mode="after")
    def _consistent(self):
        names = [j.name for j in self.joints]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"duplicate joint names: {', '.join(dup)}")
        if self.kinematics is not None and len(self.kinematics.dh) != len(self.joints):
            raise ValueError(f"[kinematics] dh has {len(self.kinematics.dh)} DH rows for {len(self.joints)} joints "
                             "(one row per joint)")
        return self


# --------------------------------------------------------------------------- canvas.toml


Vector3 = Annotated[list[float], Field(min_length=3, max_length=3)]


class CanvasFile(Strict):
    rows: Annotated[int, Field(ge=1, le=256)] = 16
    cols: Annotated[int, Field(ge=1, le=256)] = 16
    cell_size_m: Annotated[float, Field(gt=0, le=1)]
    centre_m: Vector3
    row_direction: Vector3
    col_direction: Vector3
    on_canvas_tolerance_m: Positive = 0.01
    ready_seed_deg: list[Annotated[float, Field(ge=-360, le=360)]] | None = None

    @model_validator(mode="after")
    def _orthonormal(self):
        r, c = self.row_direction, self.col_direction
        norm = lambda v: math.sqrt(sum(x * x for x in v))  # noqa: E731
        if abs(norm(r) - 1) > 1e-6 or abs(norm(c) - 1) > 1e-6 or abs(sum(a * b for a, b in zip(r, c))) > 1e-6:
            raise ValueError(f"row_direction {r} and col_direction {c} must be orthonormal unit vectors")
        return self


# --------------------------------------------------------------------------- motion.toml


class CartesianTable(Strict):
    max_velocity_m_s: Positive = 0.10
    max_acceleration_m_s2: Positive = 0.50
    max_jerk_m_s3: Positive = 5.0
    workspace_margin_m: NonNegative = 0.05


class JointTable(Strict):
    velocity_fraction: Annotated[float, Field(gt=0, le=1)] = 0.3
    max_acceleration_rad_s2: Positive = 1.0
    max_jerk_rad_s3: Positive = 5.0


class SettleTable(Strict):
    max_ticks: NonNegativeInt = 25
    tolerance_rad: Positive = 0.002


class MotionFile(Strict):
    period_s: Annotated[float, Field(gt=0, le=1)] = 0.02
    realtime: bool = True
    cartesian: CartesianTable = Field(default_factory=CartesianTable)
    joint: JointTable = Field(default_factory=JointTable)
    settle: SettleTable = Field(default_factory=SettleTable)


FILE_MODELS = {"robot": RobotFile, "canvas": CanvasFile, "motion": MotionFile}


# --------------------------------------------------------------------------- loading and errors


def load_toml(path, what: str = "config") -> dict:
    """The parsed TOML document at ``path``; ConfigError (FileNotFoundError for a missing file) naming it."""
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise FileNotFoundError(f"{what} not found: {p}") from None
    except IsADirectoryError:
        raise ConfigError(f"{what} {p} is a folder, not a TOML file") from None
    except OSError as exc:
        raise ConfigError(f"{what} {p} cannot be read: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{what} {p} is not valid TOML: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{what} {p} is not valid TOML: {exc}") from None


def validate(model: type[BaseModel], doc, source) -> BaseModel:
    """``model`` validated from ``doc``; ConfigError naming ``source``, the table and the key of the first problem."""
    if not isinstance(doc, dict):
        raise ConfigError(f"{source}: expected a TOML table, got {type(doc).__name__}")
    try:
        return model.model_validate(doc)
    except ValidationError as exc:
        raise ConfigError(f"{source}: {describe_error(exc.errors()[0], doc, model)}") from None


def check_config_file(kind: str, path, what: str | None = None) -> BaseModel:
    """Load and validate a ``robot``, ``canvas`` or ``motion`` TOML file (see :data:`FILE_MODELS`)."""
    return validate(FILE_MODELS[kind], load_toml(path, what or f"{kind} config"), path)


_WORDS = {
    "int_type": "must be an integer", "int_from_float": "must be an integer", "float_type": "must be a number",
    "bool_type": "must be true or false", "string_type": "must be a string", "list_type": "must be a list",
    "tuple_type": "must be a list", "dict_type": "must be a table", "model_type": "must be a table",
    "model_attributes_type": "must be a table", "finite_number": "must be a finite number",
    "literal_error": "must be one of {expected}", "greater_than": "must be > {gt}",
    "greater_than_equal": "must be >= {ge}", "less_than": "must be < {lt}", "less_than_equal": "must be <= {le}",
    "too_short": "must have at least {min_length} entries", "too_long": "must have at most {max_length} entries",
    "string_too_short": "must not be empty",
}


def _words(err: dict) -> str:
    template = _WORDS.get(err["type"])
    if template is None:
        msg = err["msg"]
        return msg[len("Value error, "):] if msg.startswith("Value error, ") else msg
    try:
        return template.format(**err.get("ctx", {}))
    except (KeyError, IndexError):
        return template


def _field_model(model, name):
    """The BaseModel a field's annotation holds (directly, in a list, in an Optional), or None."""
    if model is None or name not in getattr(model, "model_fields", {}):
        return None
    stack = [model.model_fields[name].annotation]
    while stack:
        ann = stack.pop()
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            return ann
        stack.extend(a for a in typing.get_args(ann) if not isinstance(a, (int, str, float)))
    return None


def describe_error(err: dict, doc: dict, model=None) -> str:
    """One pydantic error as ``[table] key must be ..., got ...`` (tables and keys as the TOML file spells them)."""
    loc = list(err["loc"])
    table, node, i = [], doc, 0
    limit = len(loc) - 1 if err["type"] == "extra_forbidden" else len(loc)  # an unknown table is a key
    while i < limit and isinstance(loc[i], str) and isinstance(node, dict) and isinstance(node.get(loc[i]), (dict, list)):
        value = node[loc[i]]
        if isinstance(value, dict):
            table.append(loc[i])
            model = _field_model(model, loc[i])
            node, i = value, i + 1
        elif i + 1 < limit and isinstance(loc[i + 1], int) and loc[i + 1] < len(value) \
                and isinstance(value[loc[i + 1]], dict):
            entry = value[loc[i + 1]]
            label = f"[[{'.'.join(table + [loc[i]])}]] #{loc[i + 1]}"
            if isinstance(entry.get("name"), str):
                label += f" (joint {entry['name']})" if loc[i] == "joints" else f" ({entry['name']})"
            table = [label]
            model = _field_model(model, loc[i])
            node, i = entry, i + 2
        else:
            break
    where = table[0] if table and table[0].startswith("[[") else (f"[{'.'.join(table)}]" if table else "")
    rest = loc[i:]
    key = ""
    for part in rest:
        key += f"[{part}]" if isinstance(part, int) else (f".{part}" if key else str(part))
    words = _words(err)
    if err["type"] == "missing":
        text = f"lacks key '{key}'"
    elif err["type"] == "extra_forbidden":
        valid = ", ".join(model.model_fields) if model is not None else ""
        what = "table" if isinstance(err["input"], dict) else "key"
        text = f"unknown {what} '{key}'" + (f" (valid: {valid})" if valid else "")
    elif key:
        text = f"{key} {words}, got {err['input']!r}"
    else:
        text = words
    return f"{where} {text}" if where else text


# --------------------------------------------------------------------------- preset tables


def _plain(hint):
    """A dataclass field's type as strict pydantic validates TOML values: tuples become lists."""
    if typing.get_origin(hint) is tuple:
        args = typing.get_args(hint)
        return list[args[0]] if len(args) == 2 and args[1] is Ellipsis else list
    return hint


_TABLE_MODELS: dict = {}


def table_model(cls, ranges: dict | None = None) -> type[BaseModel]:
    """A strict pydantic model of the fields of dataclass ``cls`` (all optional), ``ranges`` narrowing their types."""
    key = (cls, id(ranges))  # ranges: a module-level table (presets.RANGES), alive as long as the cache
    if key in _TABLE_MODELS:
        return _TABLE_MODELS[key][0]
    import dataclasses

    hints = typing.get_type_hints(cls)
    fields = {f.name: ((ranges or {}).get(f.name, _plain(hints[f.name])) | None, None)
              for f in dataclasses.fields(cls)}
    model = create_model(f"{cls.__name__}Table", __config__=STRICT, **fields)
    _TABLE_MODELS[key] = (model, ranges)  # the ranges kept with it, so their id is never reused
    return model


def validate_table(cls, table: dict, source: str, label: str, ranges: dict | None = None) -> dict:
    """The values of a preset table ``[label]`` for dataclass ``cls``, checked; ConfigError naming
    ``source``, the table and the key."""
    model = table_model(cls, ranges)
    try:
        checked = model.model_validate(table)
    except ValidationError as exc:
        err = exc.errors()[0]
        key = "".join(f"[{p}]" if isinstance(p, int) else (f".{p}" if i else str(p)) for i, p in enumerate(err["loc"]))
        text = f"{label}.{key} {_words(err)}, got {err['input']!r}" if key else _words(err)
        raise ConfigError(f"preset {source}: {text}") from None
    return {k: getattr(checked, k) for k in table}

