"""Backend settings a user gives on the command line, declared once: on the backend's options class.

A field of a backend's options dataclass becomes a command-line setting by its metadata::

    remote: str = field(default="/teo/rightArm", metadata=setting("--remote", "remote control board port"))

From those declarations come the ``--flag`` of every command that opens an arm
(``app/cli/options.add_backend_options``), the flag -> option routing of the rig
(``control/rig.flag_options``), ``RunConfig``'s backend flags, and the table in
docs/drivers.md (:func:`settings_markdown`; ``python -m npst_robot.drivers.settings`` prints it,
and the suite checks the page against it). So a new setting is one field and its test.

The options classes are found through :data:`npst_robot.drivers.registry.OPTIONS`; importing them
imports no backend software (YARP, python-can, MuJoCo).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, fields

METADATA_KEY = "npst_setting"
_KINDS = {"str": str, "bool": bool, "float": float, "int": int}


def setting(flag: str, help: str, exclusive: bool = False) -> dict:
    """The field metadata that makes an options field a command-line setting: ``flag`` (``--can-channel``),
    a one-line ``help`` (the backend's name is put in front), ``exclusive``: given with another backend it
    is refused, not ignored (it changes what runs)."""
    if not flag.startswith("--") or flag != flag.lower() or " " in flag:
        raise ValueError(f"a setting's flag is --lower-case-words, got {flag!r}")
    return {METADATA_KEY: {"flag": flag, "help": help, "exclusive": bool(exclusive)}}


@dataclass(frozen=True)
class Setting:
    backend: str
    option: str
    """The options field (the keyword ``make_arm(backend, **options)`` takes)."""
    flag: str
    help: str
    kind: type
    """str, bool (a switch), float or int: what the command line parses the value as."""
    exclusive: bool = False

    @property
    def dest(self) -> str:
        """The argparse name: ``--can-channel`` -> ``can_channel``."""
        return self.flag.removeprefix("--").replace("-", "_")


def options_class(target: str) -> type:
    module, _, name = target.partition(":")
    return getattr(importlib.import_module(module), name)


def _kind(annotation) -> type:
    text = annotation if isinstance(annotation, str) else getattr(annotation, "__name__", str(annotation))
    return _KINDS.get(text.split("|")[0].strip(), str)


def backend_settings(options: dict[str, str] | None = None) -> tuple[Setting, ...]:
    """Every backend's command-line settings, in :data:`~npst_robot.drivers.registry.OPTIONS` order, then
    the fields' order; a flag declared twice is an error naming both."""
    if options is None:
        from npst_robot.drivers.registry import OPTIONS

        options = OPTIONS
    out: list[Setting] = []
    seen: dict[str, str] = {}
    for backend, target in options.items():
        for f in fields(options_class(target)):
            meta = f.metadata.get(METADATA_KEY)
            if meta is None:
                continue
            s = Setting(backend, f.name, meta["flag"], meta["help"], _kind(f.type), meta["exclusive"])
            if s.flag in seen:
                raise ValueError(f"the flag {s.flag} is declared by {seen[s.flag]} and {backend}.{f.name}")
            seen[s.flag] = f"{backend}.{f.name}"
            out.append(s)
    return tuple(out)


def settings_markdown(settings: tuple[Setting, ...] | None = None) -> str:
    """The docs' table of the settings: flag, backend, option, help."""
    rows = ["| flag | backend | option | what it sets |", "|---|---|---|---|"]
    for s in backend_settings() if settings is None else settings:
        flag = s.flag if s.kind is bool else f"{s.flag} {s.option.upper()}"
        rows.append(f"| `{flag}` | {s.backend} | `{s.option}` | {s.help} |")
    return "\n".join(rows)


__all__ = ["METADATA_KEY", "Setting", "backend_settings", "options_class", "setting", "settings_markdown"]


if __name__ == "__main__":  # pragma: no cover - prints the docs/drivers.md table
    print(settings_markdown())
