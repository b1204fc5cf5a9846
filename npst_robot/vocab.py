"""The project's vocabulary, defined once: scenarios, behaviours, styles, architectures.

Styles are data (:mod:`npst_robot.styles`, the registry): :data:`STYLES` names the paper's
two, the defaults of ``reproduce`` and the paper's tables; :func:`check_style` and
:func:`check_behaviour` accept every registered style.

Every CLI ``choices``, TUI select and validation reads these; a second literal
copy elsewhere in the package fails ``tests/test_vocab.py``. Arm backend names
are not here: they are the keys of :data:`npst_robot.drivers.registry.BACKENDS`.

The enums are :class:`enum.StrEnum`, so a member equals its string
(``Arch.DQN == "dqn"``); the tuples hold the plain strings in the order the
paper's tables use.
"""

from __future__ import annotations

from enum import StrEnum


class Scenario(StrEnum):
    CATCH = "catch"
    GRID = "grid"


class Behaviour(StrEnum):
    CONTENT = "content"
    NERVOUS = "nervous"
    FALL = "fall"


class Style(StrEnum):
    """The paper's styles (shipped in data/styles/ with the project's own; every registered style transfers)."""

    NERVOUS = "nervous"
    FALL = "fall"


class Arch(StrEnum):
    DQN = "dqn"
    SQN = "sqn"
    DRQN = "drqn"


SCENARIOS: tuple[str, ...] = tuple(s.value for s in Scenario)
BEHAVIOURS: tuple[str, ...] = tuple(b.value for b in Behaviour)
STYLES: tuple[str, ...] = tuple(s.value for s in Style)
ARCHS: tuple[str, ...] = tuple(a.value for a in Arch)


def behaviours_with(styles) -> tuple[str, ...]:
    """The behaviours a run of ``styles`` trains: content and those styles, in BEHAVIOURS order."""
    return tuple(b for b in BEHAVIOURS if b == Behaviour.CONTENT or b in styles)


def _check(kind: str, value: str, valid: tuple[str, ...]) -> str:
    if value not in valid:
        raise ValueError(f"unknown {kind} {value!r}; valid: {', '.join(valid)}")
    return str(value)


def check_scenario(value: str) -> str:
    return _check("scenario", value, SCENARIOS)


def check_behaviour(value: str) -> str:
    """content or a registered style (npst_robot.styles); ValueError otherwise."""
    from npst_robot.styles import check_behaviour as registered_behaviour

    return registered_behaviour(value)


def check_style(value: str) -> str:
    """A registered style (npst_robot.styles); ValueError naming the registered ones otherwise."""
    from npst_robot.styles import check_style as registered_style

    return registered_style(value)


def check_arch(value: str) -> str:
    return _check("architecture", value, ARCHS)
