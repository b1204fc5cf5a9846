"""The learned style score: how much of a style an episode shows, measured by what IRL learned.

No code per style. MaxEnt IRL models a demonstrator as the soft-optimal policy of the learned
reward, pi(a|z) = exp(Q(z, a) - V(z)) from soft value iteration on the style's latent MDP.
An episode's raw score is the mean, over its steps t = 0..T-1, of the probability that this
policy takes the step the episode took (z_t -> z_{t+1} in the style's latent): how often a
demonstrator of the mood would have moved as the episode did. It is placed on the scale
the demonstrations set:

    score = (raw - c) / (s - c)

where ``s`` is the raw score averaged over the style's own demonstrations and ``c`` over the
scenario's content demonstrations (both in the style's latent). So the style's demos score 1
on average and the content demos 0: a generated policy with score 0.6 is 60 % of the way
from the task's way of moving to the mood's.

Why the policy and not the reward itself: a style's demos often pass through the very states
the content's demos stay in (a sway still moves right most of the time), so the mean learned
reward along a content episode can be as high as along a style one. What tells them apart is
what the mood does *next* in those states, which the policy carries and a state reward alone
does not. (On a four-demo sway style the mean reward separated the sets by -0.12 episode
standard deviations, the policy's probability by 10.5.)

The references are computed when the reward is learned and stored in its ``irl.json``
(``score_reference``, with the ``method`` they were made by; a reference of another method is
recomputed from the demos on load), with the *separation*: the gap s - c in units of the
episodes' spread, ``(s - c) / sqrt((var_s + var_c) / 2)``. Below :data:`MIN_SEPARATION` the
style's demos are hard to tell from the content's with this reward: ``styles learn`` warns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MIN_SEPARATION = 1.0
"""Separation (in episode standard deviations) under which a style's demos are called indistinguishable."""
METHOD = "maxent_step_probability"
"""What a stored ``score_reference`` was computed by; one of another method is recomputed."""
DEFAULT_GAMMA = 0.9
"""The discount of a reward whose irl.json does not say (every preset's IRL gamma)."""


def maxent_policy(latent, reward: np.ndarray, gamma: float) -> np.ndarray:
    """The soft-optimal policy pi(a|z) of ``reward`` on ``latent`` (S, A), as IRL's own inner loop computes it."""
    from npst_robot.policies.mdp import soft_policy, soft_value_iteration

    q, v, _, _ = soft_value_iteration(np.asarray(reward, dtype=np.float64), latent.next_state, latent.terminal,
                                      float(gamma), 1e-8, 5000)
    return soft_policy(q, v)


def episode_step_probability(latent, policy: np.ndarray, states) -> float:
    """The mean over an episode's steps of pi(step taken | latent state); NaN for an episode of no steps.
    A step the latent cannot make (outside its model) counts as probability 0."""
    idx = latent.indices(np.asarray(states, dtype=np.int64))
    if len(idx) < 2:
        return float("nan")
    here, there = idx[:-1], idx[1:]
    took = np.asarray(latent.next_state)[here] == there[:, None]  # (T, A): the actions that make each step
    return float(np.mean(np.sum(np.asarray(policy)[here] * took, axis=1)))


def score_reference(latent, reward: np.ndarray, style_histories, content_histories,
                    gamma: float = DEFAULT_GAMMA) -> dict:
    """The references of the module's doc: {method, gamma, style_demos, content_demos, separation,
    style_episodes, content_episodes}."""
    policy = maxent_policy(latent, reward, gamma)
    s = np.array([episode_step_probability(latent, policy, h) for h in style_histories], dtype=np.float64)
    c = np.array([episode_step_probability(latent, policy, h) for h in content_histories], dtype=np.float64)
    s, c = s[np.isfinite(s)], c[np.isfinite(c)]
    if len(s) == 0 or len(c) == 0:
        raise ValueError("score_reference needs the style's demos and the content's (episodes of at least one step)")
    spread = float(np.sqrt((s.var() + c.var()) / 2.0))
    gap = float(s.mean() - c.mean())
    separation = gap / spread if spread > 1e-12 else (float("inf") if gap > 0 else 0.0)
    return {"method": METHOD, "gamma": float(gamma), "style_demos": float(s.mean()), "content_demos": float(c.mean()),
            "separation": separation if np.isfinite(separation) else 1e6,
            "style_episodes": int(len(s)), "content_episodes": int(len(c))}


def distinguishable(reference: dict) -> bool:
    return reference["style_demos"] > reference["content_demos"] and reference["separation"] >= MIN_SEPARATION


def _gamma_of(table) -> float:
    config = table.metadata.get("config")
    return float(config.get("gamma", DEFAULT_GAMMA)) if isinstance(config, dict) else DEFAULT_GAMMA


@dataclass
class StyleScorer:
    """Scores episodes with one style's learned reward (a RewardTable; its ``score_reference`` when current)."""

    latent: object
    policy: np.ndarray
    reference: dict

    @classmethod
    def from_reward(cls, table) -> "StyleScorer":
        """The scorer of a loaded reward; a reward saved without a current ``score_reference`` (older files,
        another method) gets its references from the style's registered demos and the shipped content demos now."""
        latent = table.latent()
        reward = np.asarray(table.reward, dtype=np.float64)
        ref = table.metadata.get("score_reference")
        if not isinstance(ref, dict) or ref.get("method") != METHOD:
            ref = _reference_from_demos(table, latent, reward)
        return cls(latent=latent, policy=maxent_policy(latent, reward, ref.get("gamma", _gamma_of(table))),
                   reference=ref)

    def raw(self, states) -> float:
        return episode_step_probability(self.latent, self.policy, states)

    def score(self, states) -> float:
        """The episode's score (module doc); 0 (the content's) for an episode of no steps."""
        s, c = self.reference["style_demos"], self.reference["content_demos"]
        raw = self.raw(states)
        gap = s - c
        if abs(gap) < 1e-12 or not np.isfinite(raw):
            return 0.0
        return (raw - c) / gap


def _reference_from_demos(table, latent, reward) -> dict:
    from npst_robot.envs.demos import DemoError, load_demo_set
    from npst_robot.styles import get

    try:
        style_root = get(table.behaviour).demos_dir(table.scenario).parent.parent
        style = load_demo_set(table.scenario, table.behaviour, root=style_root)
        content = load_demo_set(table.scenario, "content")
    except (DemoError, ValueError) as exc:
        raise ValueError(f"{table.directory or 'the reward'}: field 'score_reference': missing or made by another method, and the demos to "
                         f"compute it do not load ({exc}); learn the reward again (`npst-robot styles learn "
                         f"{table.behaviour} --scenario {table.scenario}`)") from None
    return score_reference(latent, reward, [ep.states for ep in style], [ep.states for ep in content],
                           gamma=_gamma_of(table))


def scorer_for(scenario: str, style: str):
    """The StyleScorer of ``style``'s learned reward for ``scenario`` (runs/irl/ first, then models/);
    ValueError with the ``styles learn`` command when it has none."""
    from npst_robot.policies.artifacts import find_reward
    from npst_robot.policies.reward_io import load_reward

    directory = find_reward(scenario, style)
    if directory is None:
        raise ValueError(f"style {style!r} has no learned {scenario} reward; learn it with "
                         f"`npst-robot styles learn {style} --scenario {scenario}`")
    return StyleScorer.from_reward(load_reward(directory))


__all__ = ["METHOD", "MIN_SEPARATION", "StyleScorer", "distinguishable", "episode_step_probability", "maxent_policy",
           "score_reference", "scorer_for"]
