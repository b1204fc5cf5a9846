"""Q-learning's settings: :class:`QLearningConfig` (``[qlearning.<scenario>]`` of a preset, with its
per-architecture tables) and the schedules read off it (epsilon per episode, the planned episodes, when
updates start and how often they run). The training loop is :mod:`npst_robot.policies.qlearning`."""

from __future__ import annotations

import numbers
from dataclasses import dataclass

from npst_robot.policies.presets import Preset, as_preset, build_config, check, section_values
from npst_robot.policies.qnets import check_arch
from npst_robot.policies.selection import SELECT_KEEP, has_bar
from npst_robot.vocab import ARCHS


STYLE_MDPS = ("shifted", "irl")


def _count(v) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


@dataclass(frozen=True)
class QLearningConfig:
    """Q-learning hyperparameters (one preset section, ``[qlearning.<scenario>]``)."""

    gamma: float = 0.99
    """Discount factor."""
    lr: float = 5e-4
    """Adam learning rate."""
    batch_size: int = 32
    """Transitions (or DRQN windows) per update."""
    replay_size: int = 50000
    """Replay buffer capacity in frames."""
    epsilon_start: float = 1.0
    """Epsilon at the first training episode."""
    epsilon_end: float = 0.05
    """Epsilon at the last training episode (linear in between)."""
    exploration_episodes: int = 20
    """Episodes of random actions before training starts."""
    training_episodes: int = 400
    """Episodes with updates."""
    train_every: int = 1
    """Env steps between updates."""
    target_update_every: int = 500
    """Env steps between target-network copies; 0 = no target network."""
    drqn_sequence: int = 8
    """DRQN: transitions per sampled window."""
    drqn_burn_in: int = 2
    """DRQN: leading steps of a mid-episode window used only to warm up the LSTM."""
    drqn_train_every: int = 0
    """DRQN: env steps between updates (0 = ``train_every``); a window update costs ~10 single ones."""
    select_every: int = 0
    """Training episodes between greedy checks against the behaviour bar (0 = off: the last net; policies/selection.py)."""
    select_episodes: int = 10
    """Greedy episodes per check (validation seeds, not the bar's: policies/selection.py)."""
    tail_episodes: int = 0
    """Runs with a behaviour bar only: episodes at epsilon_end after ``training_episodes``, trained whatever the
    checks say and checked like the others (policies/selection.py); runs without a bar end after training_episodes."""
    select_keep: str = "latest"
    """Which passing check's net a run keeps: "latest" (the one nearest the end) or "best" (the highest bar value;
    ties: the later)."""
    extra_episodes: int = 0
    """Episodes at epsilon_end trained on after the last one while no check has passed the bar."""
    restarts: int = 0
    """Fresh trainings (seed from :func:`restart_seed`) after a run none of whose checks passed the bar."""
    style_mdp: str = "shifted"
    """A style on the generic latent: "shifted" (as any style: reward in [0, 1], ``gamma``) or "irl" (the
    reward's own MDP: unshifted, the IRL's discount; :func:`training_mdp`)."""

    def __post_init__(self) -> None:
        check(isinstance(self.gamma, (int, float)) and 0 <= self.gamma <= 1, "qlearning.gamma",
              f"must be in [0, 1], got {self.gamma!r}")
        check(isinstance(self.lr, (int, float)) and self.lr > 0, "qlearning.lr", f"must be positive, got {self.lr!r}")
        for name in ("epsilon_start", "epsilon_end"):
            check(isinstance(getattr(self, name), (int, float)), f"qlearning.{name}",
                  f"must be a number, got {getattr(self, name)!r}")
        for name in ("batch_size", "replay_size", "train_every", "drqn_sequence", "select_episodes"):
            v = getattr(self, name)
            check(_count(v) and v >= 1, f"qlearning.{name}", f"must be an integer >= 1, got {v!r}")
        for name in ("exploration_episodes", "training_episodes", "target_update_every", "drqn_burn_in",
                     "drqn_train_every", "select_every", "tail_episodes", "extra_episodes", "restarts"):
            v = getattr(self, name)
            check(_count(v) and v >= 0, f"qlearning.{name}", f"must be an integer >= 0, got {v!r}")
        check(self.select_keep in SELECT_KEEP, "qlearning.select_keep",
              f"must be one of {', '.join(SELECT_KEEP)}, got {self.select_keep!r}")
        check(self.style_mdp in STYLE_MDPS, "qlearning.style_mdp",
              f"must be one of {', '.join(STYLE_MDPS)}, got {self.style_mdp!r}")

    @classmethod
    def from_preset(cls, preset: Preset | dict | str, scenario: str, arch: str | None = None,
                    **overrides) -> "QLearningConfig":
        """``[qlearning.<scenario>]`` of a preset (Preset, dict, name or path), then
        ``[qlearning.<scenario>.<arch>]`` where the preset has it, then ``overrides``.

        Keys the tables leave out keep the defaults above; overrides whose value is None are ignored.
        A per-architecture table sets a knob for one architecture's trainings only (the fast
        preset's ``[qlearning.catch.sqn]`` and ``[qlearning.catch.dqn]``; docs/learning.md says why).
        """
        p = as_preset(preset)
        values = section_values(cls, p, "qlearning", scenario, subtables=ARCHS)
        if arch is not None:
            check_arch(arch)
            if isinstance(p.table("qlearning", scenario).get(arch), dict):
                values.update(section_values(cls, p, "qlearning", scenario, arch))
        return build_config(cls, values, overrides, source=p.where)


# --------------------------------------------------------------------------- knobs


def epsilon_at(config: QLearningConfig, episode: int) -> float:
    """The episode's epsilon: 1 while exploring, then linear from epsilon_start to epsilon_end."""
    if episode < config.exploration_episodes:
        return 1.0
    k = episode - config.exploration_episodes
    n_train = max(config.training_episodes - 1, 1)
    return config.epsilon_start + (config.epsilon_end - config.epsilon_start) * k / n_train


def planned_episodes(config: QLearningConfig, scenario: str, behaviour: str) -> int:
    """Episodes of one training before any extra episode or restart: exploration, training, and the tail
    where the behaviour has a bar and checks are on (for progress bars)."""
    n = config.exploration_episodes + config.training_episodes
    if config.select_every and has_bar(scenario, behaviour):
        n += config.tail_episodes
    return n


def learning_starts(config: QLearningConfig) -> int:
    """Updates start once the replay buffer holds more than this many frames."""
    return config.batch_size * 2


def update_every(config: QLearningConfig, arch: str) -> int:
    """Env steps between updates (DRQN has its own knob)."""
    return config.drqn_train_every if arch == "drqn" and config.drqn_train_every else config.train_every


__all__ = ["QLearningConfig", "STYLE_MDPS", "epsilon_at", "learning_starts", "planned_episodes", "update_every"]
