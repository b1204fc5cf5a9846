"""The strength rule's settings and its result: :class:`StrengthConfig` (``[strength]`` of a preset) and
:class:`StrengthChoice` (the strength used and why), with the knob each style objective is set by.
The search is :mod:`npst_robot.policies.strength`."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

import numpy as np

from npst_robot.policies.presets import Preset, check, load_scenario_section
from npst_robot.policies.strength_pick import CHOICES

#: The style objective -> the NPSTConfig field that sets its strength (larger: more style).
KNOBS = {"ratio": "content_ratio", "interpolate": "eta"}

#: Where a choice came from: the search, ``--strength`` by hand, or the preset (rule off or not applicable).
SOURCES = ("rule", "manual", "preset")


@dataclass(frozen=True)
class StrengthConfig:
    """How the strength is chosen ([strength], then [strength.<scenario>] in a preset)."""

    rule: bool = True
    """Search the strength per pair (false: the preset's [npst] value as it stands)."""
    keep_task: float = 0.8
    """The task rate a chosen strength must keep on the validation set (grid: share of partial
    wins; catch: share of the content net's own catch rate there)."""
    match_paper: bool = True
    """Raise the target to the paper's task rate for the generated row of the pair, where the
    paper has one (the claim's task side asks for that rate)."""
    candidates: list[float] = field(default_factory=lambda: [0.05, 0.1, 0.2, 0.3, 0.45])
    """The knob's values to try."""
    choice: str = "most_style"
    """How a value is picked from the candidates' validation rates (:data:`CHOICES`, :func:`pick`)."""
    episodes: int = 10
    """Validation episodes per candidate."""
    epsilon: float = 0.01
    """Epsilon-greedy acting in the validation episodes (generator seeded by each episode's seed)."""
    seed_base: int = 100_000
    """The validation episodes' seeds are seed_base, seed_base + 1, ... (the evaluation's are 0..N-1)."""
    evaluation_seeds: int = 10
    """Catch: the evaluation's seeds 0..N-1 whose ball columns the validation set leaves out."""

    def __post_init__(self) -> None:
        check(isinstance(self.rule, bool), "strength.rule", f"must be true or false, got {self.rule!r}")
        check(isinstance(self.match_paper, bool), "strength.match_paper",
              f"must be true or false, got {self.match_paper!r}")
        check(self.choice in CHOICES, "strength.choice",
              f"must be one of {', '.join(CHOICES)}, got {self.choice!r}")
        check(_number(self.keep_task) and 0.0 <= self.keep_task <= 1.0, "strength.keep_task",
              f"must be in [0, 1], got {self.keep_task!r}")
        check(isinstance(self.candidates, (list, tuple)) and len(self.candidates) >= 1
              and all(_number(v) and 0.0 < v <= 1.0 for v in self.candidates), "strength.candidates",
              f"must be a non-empty list of numbers in (0, 1], got {self.candidates!r}")
        check(isinstance(self.episodes, int) and not isinstance(self.episodes, bool) and 1 <= self.episodes <= 1000,
              "strength.episodes", f"must be an integer in [1, 1000], got {self.episodes!r}")
        check(_number(self.epsilon) and 0.0 <= self.epsilon <= 1.0, "strength.epsilon",
              f"must be in [0, 1], got {self.epsilon!r}")
        check(isinstance(self.seed_base, int) and not isinstance(self.seed_base, bool) and self.seed_base >= 1000,
              "strength.seed_base", f"must be an integer >= 1000 (clear of the evaluation's seeds), "
                                    f"got {self.seed_base!r}")
        check(isinstance(self.evaluation_seeds, int) and not isinstance(self.evaluation_seeds, bool)
              and 0 <= self.evaluation_seeds <= 1000, "strength.evaluation_seeds",
              f"must be an integer in [0, 1000], got {self.evaluation_seeds!r}")

    @classmethod
    def from_preset(cls, preset: Preset | dict | str = "fast", scenario: str | None = None,
                    **overrides) -> "StrengthConfig":
        """[strength], then [strength.<scenario>], then ``overrides`` (None ignored)."""
        return load_scenario_section(cls, preset, "strength", scenario, **overrides)

    def to_dict(self) -> dict:
        doc = asdict(self)
        doc["candidates"] = [float(v) for v in self.candidates]
        return doc


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)


def knob_of(npst_config) -> str | None:
    """The NPSTConfig field that sets the style strength of its objective (None: it has none)."""
    return KNOBS.get(npst_config.style_objective)


@dataclass
class StrengthChoice:
    """The strength NPST uses for one pair, and why."""

    knob: str | None
    """The NPSTConfig field (content_ratio, eta), or None where the objective has no strength."""
    value: float | None
    """The value used (None with knob None)."""
    source: str
    """rule (searched), manual (--strength) or preset (the rule off or not applicable)."""
    target: float | None = None
    """The task rate the rule asked for (0-1)."""
    task_rate: float | None = None
    """The chosen value's task rate on the validation set (0-1)."""
    style_score: float | None = None
    """The chosen value's mean style score on the validation set."""
    target_met: bool | None = None
    content_task_rate: float | None = None
    """The content net's own task rate on the validation set."""
    content_style_score: float | None = None
    frontier: list[dict] = field(default_factory=list)
    """Per candidate: value, task_rate, style_score (mean), meets_target."""
    validation: dict = field(default_factory=dict)
    """episodes, epsilon, seeds, starts, the task measured and the style score's meaning."""
    reason: str = ""
    """One sentence: which value and why."""
    key: str | None = None
    """The cache key it was chosen under (:func:`cache_key`)."""
    choice: str = "most_style"
    """The rule that picked the value from the frontier (:data:`CHOICES`)."""
    wall_s: float | None = None

    def apply(self, npst_config):
        """``npst_config`` with the chosen strength (unchanged where there is none)."""
        if self.knob is None or self.value is None:
            return npst_config
        return replace(npst_config, **{self.knob: float(self.value)})

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, doc: dict) -> "StrengthChoice":
        names = {f for f in cls.__dataclass_fields__}
        return cls(**{k: v for k, v in doc.items() if k in names})

    def summary(self) -> dict:
        """The short form a run's summary and ``--json`` carry: the knob, its value, where it came from and why."""
        return {"knob": self.knob, "value": self.value, "source": self.source, "target": self.target,
                "validation_task_rate": self.task_rate, "target_met": self.target_met, "reason": self.reason}


def preset_choice(npst_config, why: str) -> StrengthChoice:
    """The preset's own strength, used as it stands (``why``: the reason given)."""
    knob = knob_of(npst_config)
    value = None if knob is None else float(getattr(npst_config, knob))
    text = f"{knob} {value:g} from the preset ({why})" if knob else f"no strength knob ({why})"
    return StrengthChoice(knob=knob, value=value, source="preset", reason=text)


def manual_choice(npst_config, value: float) -> StrengthChoice:
    """``--strength VALUE``: the knob of the objective set by hand; ValueError where there is none."""
    knob = knob_of(npst_config)
    if knob is None:
        raise ValueError(f"--strength: style_objective {npst_config.style_objective!r} has no strength "
                         f"(the rule sets {' or '.join(sorted(set(KNOBS.values())))} of the "
                         f"{' and '.join(sorted(KNOBS))} objectives)")
    if not (_number(value) and 0.0 < value <= 1.0):
        raise ValueError(f"--strength must be in (0, 1], got {value!r}")
    replace(npst_config, **{knob: float(value)})  # the config's own checks
    return StrengthChoice(knob=knob, value=float(value), source="manual",
                          reason=f"{knob} {float(value):g} set by hand (--strength)")


__all__ = ["KNOBS", "SOURCES", "StrengthChoice", "StrengthConfig", "knob_of", "manual_choice", "preset_choice"]
