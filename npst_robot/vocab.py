"""The project's vocabulary, defined once: scenarios, behaviours, styles, architectures.

Styles are data (:mod:`npst_robot.styles`, the registry): :data:`STYLES` and :class:`Style` name
the paper's two, the defaults of ``reproduce`` and of the paper's tables, and the checks here
know only those; ``npst_robot.styles.check_style`` / ``check_behaviour`` accept every
registered style (the commands and the envs use those).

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
    """The paper's styles (every registered style transfers: npst_robot.styles)."""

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
    """The behaviours a run of ``styles`` trains: content and those styles, the paper's in BEHAVIOURS
    order, then any other (registered) style in the order given."""
    return (*(b for b in BEHAVIOURS if b == Behaviour.CONTENT or b in styles),
            *(s for s in dict.fromkeys(styles) if s not in BEHAVIOURS))


def paper_first(styles) -> list[str]:
    """``styles`` without repeats, the paper's in STYLES order first, then the rest sorted (tables, reports)."""
    names = set(styles)
    return [*(s for s in STYLES if s in names), *sorted(names - set(STYLES))]


def _check(kind: str, value: str, valid: tuple[str, ...]) -> str:
    if value not in valid:
        raise ValueError(f"unknown {kind} {value!r}; valid: {', '.join(valid)}")
    return str(value)


def check_scenario(value: str) -> str:
    return _check("scenario", value, SCENARIOS)


def check_behaviour(value: str) -> str:
    return _check("behaviour", value, BEHAVIOURS)


def check_style(value: str) -> str:
    return _check("style", value, STYLES)


def check_arch(value: str) -> str:
    return _check("architecture", value, ARCHS)
