"""MaxEnt Deep IRL's settings: :class:`IRLConfig` (``[irl]`` of a preset, with the per-behaviour iteration
counts, ``<scenario>_style`` for every style without its own). The learning is :mod:`npst_robot.policies.irl`."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from npst_robot.policies.presets import Preset, as_preset, build_config, check, coerce, section_values

OPTIMIZERS = ("adam", "sgd")
STYLE_KEY = "style"
"""``[irl.iterations] <scenario>_style``: the entry of every style that has none of its own."""
VISITATIONS = ("undiscounted", "discounted")


@dataclass(frozen=True)
class IRLConfig:
    """Hyperparameters of one MaxEnt Deep IRL run (the preset's ``[irl]`` section)."""

    gamma: float = 0.9
    """Discount of the soft value iteration (paper: 0.9)."""
    lr: float = 0.01
    """Learning rate of the reward network's optimiser (paper: 0.01)."""
    optimizer: str = "adam"
    """'adam' or 'sgd' (ours: the paper does not name it)."""
    hidden: tuple[int, ...] = (32, 32)
    """Widths of the reward MLP's ReLU hidden layers (ours)."""
    vi_tolerance: float = 1e-6
    """Soft value iteration stops when max_s |V_new(s) - V(s)| is below this."""
    vi_max_iterations: int = 500
    """Upper bound on soft value iteration sweeps per IRL iteration."""
    iterations: int = 5
    """IRL iterations (gradient steps on theta). Paper: catch content 5, catch styles 2, grid 5."""
    use_description: bool = False
    """Concatenate the normalised description of s to phi(s) as the network input."""
    generic_moves: int = 2
    """The generic latent's k: the moves in s besides the position (envs/latent.py; ours, chosen on seeds 0-4)."""
    generic_columns: bool = False
    """The generic grid latent's phi holds the column one-hot too (ours: off, chosen on seeds 0-4)."""
    weight_decay: float = 0.0
    """L2 penalty on theta: the prior term L_w = log P(w) of the paper's MaxEnt likelihood
    (Gaussian prior); 0 means a flat prior, as the paper's experiments imply."""
    visitation: str = "undiscounted"
    """Which dL/dR the update uses. 'undiscounted': mu_D - E[D], visitation counts over the demos'
    horizon (Wulfmeier's algorithm; the likelihood's gradient only at gamma 1). 'discounted': the
    exact gradient of the demos' discounted log-likelihood under the soft-VI policy
    (:func:`npst_robot.policies.mdp.discounted_gradient`). docs/irl.md, "Which gradient"."""

    def __post_init__(self):
        check(isinstance(self.hidden, (list, tuple)), "irl.hidden",
              f"must be a list of positive integers, got {self.hidden!r}")
        object.__setattr__(self, "hidden", tuple(self.hidden))
        check(0.0 <= float(self.gamma) < 1.0, "irl.gamma", f"must be in [0, 1), got {self.gamma!r}")
        check(math.isfinite(float(self.lr)) and float(self.lr) > 0, "irl.lr",
              f"must be a positive number, got {self.lr!r}")
        check(self.optimizer in OPTIMIZERS, "irl.optimizer",
              f"must be one of {', '.join(OPTIMIZERS)}, got {self.optimizer!r}")
        check(all(isinstance(h, int) and h > 0 for h in self.hidden), "irl.hidden",
              f"must be a list of positive integers, got {list(self.hidden)!r}")
        check(float(self.vi_tolerance) > 0, "irl.vi_tolerance", f"must be positive, got {self.vi_tolerance!r}")
        check(isinstance(self.vi_max_iterations, int) and self.vi_max_iterations >= 1, "irl.vi_max_iterations",
              f"must be a positive integer, got {self.vi_max_iterations!r}")
        check(isinstance(self.iterations, int) and self.iterations >= 0, "irl.iterations",
              f"must be a non-negative integer, got {self.iterations!r}")
        check(isinstance(self.generic_columns, bool), "irl.generic_columns",
              f"must be true or false, got {self.generic_columns!r}")
        check(isinstance(self.use_description, bool), "irl.use_description",
              f"must be true or false, got {self.use_description!r}")
        check(self.visitation in VISITATIONS, "irl.visitation",
              f"must be one of {', '.join(VISITATIONS)}, got {self.visitation!r}")
        check(float(self.weight_decay) >= 0, "irl.weight_decay", f"must be >= 0, got {self.weight_decay!r}")
        check(isinstance(self.generic_moves, int) and not isinstance(self.generic_moves, bool)
              and 1 <= self.generic_moves <= 3, "irl.generic_moves", f"must be 1, 2 or 3, got {self.generic_moves!r}")

    @classmethod
    def from_preset(cls, preset: Preset | dict | str, scenario: str, behaviour: str, **overrides) -> "IRLConfig":
        """The config of ``<scenario>_<behaviour>`` in a preset (Preset, dict, name or path), then ``overrides``.

        ``[irl]`` gives the shared knobs; ``[irl.iterations]`` (required) and
        ``[irl.use_description]`` (default false) give one entry per demo set, where a style
        without its own entry takes ``<scenario>_style`` (every registered style learns with
        a preset that names none of them). Overrides whose value is None are ignored (so
        CLI options can be passed through).
        """
        p = as_preset(preset)
        key = f"{scenario}_{behaviour}"
        iterations = p.table("irl", "iterations")
        if key not in iterations and behaviour != "content" and f"{scenario}_{STYLE_KEY}" in iterations:
            key = f"{scenario}_{STYLE_KEY}"
        if key not in iterations:
            raise ValueError(f"preset {p.where}: missing [irl.iterations] {key}"
                             + ("" if behaviour == "content" else f" (or {scenario}_{STYLE_KEY}, for every style)"))
        values = section_values(cls, p, "irl", subtables=("iterations", "use_description"))
        values["iterations"] = coerce(iterations[key], int, p.where, f"irl.iterations.{key}")
        values["use_description"] = coerce(p.get_table("irl", "use_description").get(key, False), bool,
                                           p.where, f"irl.use_description.{key}")
        return build_config(cls, values, overrides, source=p.where)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["hidden"] = list(self.hidden)
        return d


__all__ = ["IRLConfig", "OPTIMIZERS", "STYLE_KEY", "VISITATIONS"]
