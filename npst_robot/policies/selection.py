"""Which net a Q-learning run returns: greedy checks against the behaviour bar during training.

The last net of a run is one sample of a noisy process: on the grid, one training in
nine ended with a net that fails its behaviour bar although the same run had passed it
earlier (a content net winning in most late training episodes, greedy 0 %). So, when
``select_every`` is set, :func:`train_qnet <npst_robot.policies.qlearning.train_qnet>`
plays ``select_episodes`` greedy episodes every ``select_every`` training episodes (and
after the last one) and checks the net against its bar
(:func:`npst_robot.policies.eval.evaluate.bar_check`); the checks use their own env and
no random numbers, so training itself is unchanged by them.

The checks play validation episodes (:func:`validation_seeds`, seeds from
``VALIDATION_SEED`` on), not the episodes that judge the kept net: the bar of ``train``
and ``evaluate`` and the tables' repetitions play seeds 0..n-1. Picking a net on the
bar's own episodes makes passing the bar a fitted result (catch content SQN nets of
seeds 0-14 picked that way passed on episodes 0-9 in 14 of 15 cases, yet 12 of them won
less than 80 % of the 40 ball columns; docs/learning.md). A catch episode is fixed by the ball's start
column, so a catch check plays one seed per column, spread over the screen: with 40
episodes, every column once, i.e. the net's exact greedy win rate. A grid episode does
not depend on its seed at all, so for the grid nothing changes.

The rule, fixed before any result was looked at:

1. the last net, if it passes;
2. else the latest checked net that passed (the one closest to the end of training);
3. else train on at epsilon_end for up to ``extra_episodes`` more episodes, checking
   every ``select_every``, and stop at the first net that passes;
4. else the checked net closest to its bar (highest bar value among those whose
   grid-fall corner rule holds), reported as failing.

Two knobs change it where a preset sets them (the fast preset's catch SQN and DQN;
docs/learning.md, "A tail at epsilon_end for the catch SQN" and "... for the catch
DQN"): ``tail_episodes`` trains that many episodes at epsilon_end after the training
episodes, checked like the others, before the rule is applied (runs with a bar only);
``select_keep = "best"`` makes 1-2 "the passing check with the highest bar value (ties:
the later)".

One Selector holds one training. When its run fails at 4, ``train_qnet`` may start up
to ``restarts`` fresh trainings (qlearning.restart_seed), each with its own Selector,
and returns the first that passes, else the closest over all of them.

Where ``(scenario, behaviour)`` has no bar (catch's styles) the last net is returned.
Grid fall's corner rule is checked against 0 % here (no content net is at hand while
training); the bar job after training compares with the content net as usual.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

from torch import nn

VALIDATION_SEED = 100_000
"""The first episode seed of a greedy check: far from the evaluation episodes (seeds 0..n-1)."""


@dataclass
class Check:
    """One greedy check: the episode after which it ran, the bar, and the net's weights (CPU copy)."""

    episode: int
    bar: dict
    state: dict | None = None

    @property
    def passed(self) -> bool:
        return bool(self.bar["passed"])

    def closeness(self) -> tuple:
        """Order of "closest to the bar": corner rule first (grid fall), then the bar's value."""
        corner = self.bar.get("corner", {}).get("passed", True)
        value = self.bar["value"] if self.bar["op"] == ">=" else -self.bar["value"]
        return (bool(corner), float(value), self.episode)


@dataclass
class Selector:
    """Greedy checks of one run and the rule above; ``checks`` keeps every check's bar for the summary."""

    scenario: str
    behaviour: str
    arch: str
    episodes: int
    keep: str = "latest"
    """Which passing check :meth:`choose` returns: "latest" or "best" (highest bar value, ties: the later)."""
    checks: list[Check] = field(default_factory=list)
    _passing: Check | None = None
    _closest: Check | None = None

    @property
    def active(self) -> bool:
        return self.episodes > 0 and has_bar(self.scenario, self.behaviour)

    def check(self, net: nn.Module, episode: int) -> Check:
        """Play the greedy episodes with ``net`` (left in train mode afterwards) and keep what the rule needs."""
        from npst_robot.policies.eval.evaluate import bar_check, evaluate_net

        was_training = net.training
        net.eval()
        result = evaluate_net(net, self.arch, self.scenario, validation_seeds(self.scenario, self.episodes))
        net.train(was_training)
        bar = bar_check(self.scenario, self.behaviour, result)
        c = Check(episode, {k: bar[k] for k in ("metric", "op", "threshold", "value", "passed", "corner", "text")
                            if k in bar})
        self.checks.append(c)
        if c.passed:
            if self.keep == "latest" or self._passing is None or c.closeness() >= self._passing.closeness():
                self._passing = Check(episode, c.bar, _cpu_state(net))
        elif self._closest is None or c.closeness() > self._closest.closeness():
            self._closest = Check(episode, c.bar, _cpu_state(net))
        return c

    @property
    def passed(self) -> bool:
        return self._passing is not None

    def choose(self) -> Check | None:
        """The check whose net the run returns: the latest (or, keep="best", the best) passing one, else the
        closest (None: no check ran)."""
        return self._passing or self._closest

    def summary(self, last_episode: int, extra_episodes: int) -> dict:
        chosen = self.choose()
        rule = ("the latest passing check (the last net if it passes)" if self.keep == "latest"
                else "the passing check with the highest bar value (ties: the later)")
        return {"rule": f"{rule}, else the closest to the bar",
                "episodes_per_check": self.episodes, "checks": len(self.checks),
                "checks_passed": sum(c.passed for c in self.checks),
                "selected_episode": None if chosen is None else chosen.episode,
                "last_episode": last_episode, "extra_episodes": extra_episodes,
                "passes": None if chosen is None else chosen.passed,
                "bar": None if chosen is None else chosen.bar["text"]}


def has_bar(scenario: str, behaviour: str) -> bool:
    """Whether ``(scenario, behaviour)`` has a behaviour bar, so that its trainings are checked."""
    from npst_robot.policies.eval.evaluate import BARS

    return (scenario, behaviour) in BARS


#: The values of ``[qlearning] select_keep``: which passing check a run keeps.
SELECT_KEEP = ("latest", "best")

#: Catch checks take the ball columns in steps of 17 (coprime with 40): any n < 40 of them spread over the screen.
COLUMN_STRIDE = 17


def validation_seeds(scenario: str, n: int) -> list[int]:
    """The episode seeds of one greedy check of ``n`` episodes of ``scenario``.

    Catch: one seed per ball column, the columns in steps of :data:`COLUMN_STRIDE`
    (cycling when ``n`` exceeds the columns). Otherwise ``VALIDATION_SEED + i``.
    """
    if scenario != "catch":
        return list(range(VALIDATION_SEED, VALIDATION_SEED + n))
    by_column = _catch_column_seeds()
    cols = len(by_column)
    stride = COLUMN_STRIDE if math.gcd(COLUMN_STRIDE, cols) == 1 else 1
    return [by_column[(i * stride) % cols] for i in range(n)]


@functools.cache
def _catch_column_seeds() -> tuple[int, ...]:
    from npst_robot.envs import make_env

    return tuple(make_env("catch").unwrapped.column_seeds(VALIDATION_SEED))


def _cpu_state(net: nn.Module) -> dict:
    return {k: v.detach().to("cpu", copy=True) for k, v in net.state_dict().items()}


__all__ = ["COLUMN_STRIDE", "SELECT_KEEP", "VALIDATION_SEED", "Check", "Selector", "has_bar", "validation_seeds"]
