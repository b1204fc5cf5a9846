"""Which net a Q-learning run returns: greedy checks against the behaviour bar during training.

The last net of a run is one sample of a noisy process: on the grid, one training in
nine ended with a net that fails its behaviour bar although the same run had passed it
earlier (a content net winning in most late training episodes, greedy 0 %). So, when
``select_every`` is set, :func:`train_qnet <npst_robot.policies.qlearning.train_qnet>`
plays ``select_episodes`` greedy episodes every ``select_every`` training episodes (and
after the last one) and checks the net against its bar
(:func:`npst_robot.policies.eval.evaluate.bar_check`); the checks use their own env and
no random numbers, so training itself is unchanged by them.

The rule, fixed before any result was looked at:

1. the last net, if it passes;
2. else the latest checked net that passed (the one closest to the end of training);
3. else train on at epsilon_end for up to ``extra_episodes`` more episodes, checking
   every ``select_every``, and stop at the first net that passes;
4. else the checked net closest to its bar (highest bar value among those whose
   grid-fall corner rule holds), reported as failing.

One Selector holds one training. When its run fails at 4, ``train_qnet`` may start up
to ``restarts`` fresh trainings (qlearning.restart_seed), each with its own Selector,
and returns the first that passes, else the closest over all of them.

Where ``(scenario, behaviour)`` has no bar (catch's styles) the last net is returned.
Grid fall's corner rule is checked against 0 % here (no content net is at hand while
training); the bar job after training compares with the content net as usual.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from torch import nn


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
    checks: list[Check] = field(default_factory=list)
    _passing: Check | None = None
    _closest: Check | None = None

    @property
    def active(self) -> bool:
        from npst_robot.policies.eval.evaluate import BARS

        return self.episodes > 0 and (self.scenario, self.behaviour) in BARS

    def check(self, net: nn.Module, episode: int) -> Check:
        """Play the greedy episodes with ``net`` (left in train mode afterwards) and keep what the rule needs."""
        from npst_robot.policies.eval.evaluate import bar_check, evaluate_net

        was_training = net.training
        net.eval()
        result = evaluate_net(net, self.arch, self.scenario, range(self.episodes))
        net.train(was_training)
        bar = bar_check(self.scenario, self.behaviour, result)
        c = Check(episode, {k: bar[k] for k in ("metric", "op", "threshold", "value", "passed", "corner", "text")
                            if k in bar})
        self.checks.append(c)
        if c.passed:
            self._passing = Check(episode, c.bar, _cpu_state(net))
        elif self._closest is None or c.closeness() > self._closest.closeness():
            self._closest = Check(episode, c.bar, _cpu_state(net))
        return c

    @property
    def passed(self) -> bool:
        return self._passing is not None

    def choose(self) -> Check | None:
        """The check whose net the run returns: the latest passing one, else the closest (None: no check ran)."""
        return self._passing or self._closest

    def summary(self, last_episode: int, extra_episodes: int) -> dict:
        chosen = self.choose()
        return {"rule": "last net if it passes, else the latest passing check, else the closest to the bar",
                "episodes_per_check": self.episodes, "checks": len(self.checks),
                "checks_passed": sum(c.passed for c in self.checks),
                "selected_episode": None if chosen is None else chosen.episode,
                "last_episode": last_episode, "extra_episodes": extra_episodes,
                "passes": None if chosen is None else chosen.passed,
                "bar": None if chosen is None else chosen.bar["text"]}


def _cpu_state(net: nn.Module) -> dict:
    return {k: v.detach().to("cpu", copy=True) for k, v in net.state_dict().items()}


__all__ = ["Check", "Selector"]
