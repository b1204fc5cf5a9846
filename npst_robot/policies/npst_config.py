"""NPST's settings: :class:`NPSTConfig` (``[npst]`` of a preset, with its per-scenario, per-style and
per-architecture overrides) and :class:`NPSTError`. The algorithm is :mod:`npst_robot.policies.npst`."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from npst_robot.policies.presets import Preset, as_preset, build_config, check, section_values
from npst_robot.policies.style_step import STYLE_OBJECTIVES, STYLE_SOLVERS
from npst_robot.vocab import ARCHS, SCENARIOS, STYLES

OPTIMIZERS = ("adam", "sgd")
CONTENT_LOSSES = ("q", "advantage")
RATIO_REFERENCES = ("batch", "content_path")
RATIO_SCHEDULES = ("constant", "linear", "quadratic")


class NPSTError(ValueError):
    """NPST cannot run on these inputs, or the transfer diverged (NaN/inf)."""


@dataclass(frozen=True)
class NPSTConfig:
    """NPST hyperparameters ([npst] in a preset; [npst.<scenario>] overrides).

    The field defaults are the paper's text taken literally (the paper-literal
    preset); the project default is the fast preset's [npst].
    """

    optimizer: str = "adam"
    """Content-step optimizer: adam or sgd (the paper: Adam)."""
    lr: float = 0.01
    """Content-step learning rate (the paper: 0.01)."""
    persistent_optimizer: bool = True
    """Keep the optimizer's state across steps (a compiled Keras model does); false = a fresh
    optimizer every step."""
    batch_size: int = 100
    """Most recent visited states in the content batch (the paper: 100)."""
    style_objective: str = "norm"
    """norm (the paper: one L-BFGS-B iteration of ||w_G - w_S||), squared, interpolate, ratio or agreement."""
    eta: float = 1.0
    """Style strength for interpolate: w_G <- w_G + eta (w_S - w_G), in [0, 1]."""
    content_loss: str = "q"
    """What the content step matches: q (the paper: MSE of the Q-values) or advantage (MSE of the
    Q-values minus their mean over actions at each state: the action preferences greedy acting
    follows, without the value offset between the two nets' rewards)."""
    content_anchor: bool = False
    """Add the content net's own greedy episode (same start) to every content batch, so G also learns
    C's values on the path the task takes, not only where G has been."""
    content_ratio: float = 0.05
    """ratio: the style step goes toward w_S as far as keeps the content loss on the batch at or
    below this fraction of the style net's own content loss there (style_step.ratio_step)."""
    ratio_reference: str = "batch"
    """ratio: where the style net's own content loss (the goal's scale) is measured. batch: on the
    content batch, i.e. the states G has visited, so the goal moves with G; content_path: once, on
    the content net's own greedy episode from the same start, so the goal is one number for the
    pair and G's own path does not feed back into how much style it is allowed (docs/npst.md)."""
    ratio_schedule: str = "constant"
    """ratio: how the goal's share changes over the episode. constant: content_ratio at every step;
    linear: content_ratio x (1 - t / H) at step t of an episode of at most H steps (the env's
    ``horizon``), so G may carry the most style early and returns toward C's preferences as the
    episode runs out; quadratic: content_ratio x (1 - (t / H) ** 2), which keeps more of the share
    through the middle of the episode (its mean over the episode is 2/3 of content_ratio, linear's
    1/2) and still reaches 0 at H."""
    content_recency: float = 0.0
    """Half-life in steps of the content batch's state weights: the state visited k steps before
    the newest one weighs 0.5 ** (k / content_recency) in the content step's loss and in both
    losses the ratio goal compares; 0: every state in the batch weighs the same (the paper)."""
    content_agreement: float = 0.8
    """agreement: the share of the content batch's states on which G must keep C's greedy action
    after the style step (style_step.ratio_step with the disagreement as the loss)."""
    style_solver: str = "torch"
    """torch (the exact fast equivalent) or scipy (the reference L-BFGS-B on a float64 vector)."""

    def __post_init__(self) -> None:
        check(self.optimizer in OPTIMIZERS, "npst.optimizer",
              f"must be one of {', '.join(OPTIMIZERS)}, got {self.optimizer!r}")
        check(isinstance(self.lr, (int, float)) and self.lr > 0, "npst.lr", f"must be a positive number, got {self.lr!r}")
        check(isinstance(self.persistent_optimizer, bool), "npst.persistent_optimizer",
              f"must be true or false, got {self.persistent_optimizer!r}")
        check(isinstance(self.batch_size, int) and self.batch_size >= 1, "npst.batch_size",
              f"must be an integer >= 1, got {self.batch_size!r}")
        check(self.style_objective in STYLE_OBJECTIVES, "npst.style_objective",
              f"must be one of {', '.join(STYLE_OBJECTIVES)}, got {self.style_objective!r}")
        check(isinstance(self.eta, (int, float)) and 0.0 <= self.eta <= 1.0, "npst.eta",
              f"must be in [0, 1], got {self.eta!r}")
        check(self.content_loss in CONTENT_LOSSES, "npst.content_loss",
              f"must be one of {', '.join(CONTENT_LOSSES)}, got {self.content_loss!r}")
        check(isinstance(self.content_anchor, bool), "npst.content_anchor",
              f"must be true or false, got {self.content_anchor!r}")
        check(isinstance(self.content_ratio, (int, float)) and 0.0 < self.content_ratio <= 1.0,
              "npst.content_ratio", f"must be in (0, 1], got {self.content_ratio!r}")
        check(self.ratio_reference in RATIO_REFERENCES, "npst.ratio_reference",
              f"must be one of {', '.join(RATIO_REFERENCES)}, got {self.ratio_reference!r}")
        check(self.ratio_schedule in RATIO_SCHEDULES, "npst.ratio_schedule",
              f"must be one of {', '.join(RATIO_SCHEDULES)}, got {self.ratio_schedule!r}")
        check(isinstance(self.content_recency, (int, float)) and not isinstance(self.content_recency, bool)
              and 0.0 <= self.content_recency < float("inf"), "npst.content_recency",
              f"must be a number >= 0 (a half-life in steps; 0: uniform), got {self.content_recency!r}")
        check(not (self.content_recency > 0 and self.content_anchor), "npst.content_recency",
              "cannot be used with content_anchor = true (the anchor's states have no age)")
        check(isinstance(self.content_agreement, (int, float)) and 0.0 <= self.content_agreement <= 1.0,
              "npst.content_agreement", f"must be in [0, 1], got {self.content_agreement!r}")
        check(self.style_solver in STYLE_SOLVERS, "npst.style_solver",
              f"must be one of {', '.join(STYLE_SOLVERS)}, got {self.style_solver!r}")

    @classmethod
    def from_preset(cls, preset: Preset | dict | str = "fast", scenario: str | None = None,
                    style: str | None = None, arch: str | None = None, **overrides) -> "NPSTConfig":
        """[npst], then [npst.<scenario>], [npst.<scenario>.<style>], [npst.<scenario>.<style>.<arch>],
        then ``overrides``.

        A per-style table (e.g. ``[npst.grid.fall]`` with ``eta``) sets a knob for one
        style's transfers only: the styles' nets lie at different distances from the
        content net, so the style strength that balances the two differs between them.
        A per-architecture table under it (``[npst.grid.fall.drqn]``) sets a knob for
        one (style, architecture) pair (docs/npst.md says which and why).
        """
        p = as_preset(preset)
        keys: tuple[str, ...] = ("npst",)
        values = section_values(cls, p, *keys, subtables=SCENARIOS)
        for key, below in ((scenario, STYLES), (style, ARCHS), (arch, ())):
            if key is None or not isinstance(p.table(*keys).get(key), dict):
                break
            keys += (key,)
            values.update(section_values(cls, p, *keys, subtables=below))
        return build_config(cls, values, overrides, source=p.where)

    def to_dict(self) -> dict:
        return asdict(self)


__all__ = ["CONTENT_LOSSES", "NPSTConfig", "NPSTError", "OPTIMIZERS", "RATIO_REFERENCES", "RATIO_SCHEDULES"]
