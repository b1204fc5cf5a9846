"""The learned style score: how much of a style an episode shows, measured by what IRL learned.

No code per style. MaxEnt IRL models a demonstrator as the soft-optimal policy of the learned
reward, pi(a|z) = exp(Q(z, a) - V(z)) from soft value iteration on the reward's latent MDP.
Two such demonstrators are at hand for every style: the style's (its reward on its latent)
and the content's (the scenario's content reward on the content's latent). An episode's raw
score is the mean, over its steps t = 0..T-1, of the log-likelihood ratio

    log max(pi_style(step t), FLOOR) - log max(pi_content(step t), FLOOR)

where pi(step t) is the probability the policy gives the step the episode took (z_t -> z_{t+1}
in that policy's latent): positive where a demonstrator of the mood would rather have moved
so than the task's demonstrator, negative where the task's would. ``FLOOR`` bounds a step
neither would take (a push against the canvas's edge) to a finite, equal penalty on both
sides, so it counts as neither's. The raw score is placed on the scale the demonstrations set:

    score = (raw - c) / (s - c)

where ``s`` is the raw score averaged over the style's own demonstrations and ``c`` over the
scenario's content demonstrations. So the style's demos score 1 on average and the content
demos 0: a generated policy with score 0.6 is 60 % of the way from the task's way of moving
to the mood's.

Why a ratio of policies and not the style's reward, nor its policy alone: a style's demos
often pass through the very states the content's demos stay in (a sway still moves right
most of the time), so the mean learned reward along a content episode can be as high as
along a style one; and the style's policy alone finds the content's straight line likely
wherever the mood, too, moves right. The question is which demonstrator the step looks
like, and only the ratio asks it. Measured on the shipped demos (``styles show``): a
four-demo sway separated the sets by -0.12 episode standard deviations with the mean
reward; a three-demo dip by 1.46 with the style policy's probability and 6.7 with the ratio.

The references are computed when the reward is learned and stored in its ``irl.json``
(``score_reference``, with the ``method`` they were made by and the content reward's hash;
a reference of another method is recomputed from the demos on load), with the
*separation*: the gap s - c in units of the content demos' spread, ``(s - c) / sd_c`` (the
pooled spread where the content demos all score alike): how far outside the task's own
variety the mood's demos lie. Below :data:`MIN_SEPARATION` the style's demos are hard to
tell from the content's with this reward: ``styles learn`` warns. (A pooled spread let a
style of straight lines pass, because two of the five shipped content demos wiggle.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MIN_SEPARATION = 1.0
"""Separation (in episode standard deviations) under which a style's demos are called indistinguishable."""
METHOD = "maxent_log_likelihood_ratio"
"""What a stored ``score_reference`` was computed by; one of another method is recomputed."""
DEFAULT_GAMMA = 0.9
"""The discount of a reward whose irl.json does not say (every preset's IRL gamma)."""
FLOOR = 1e-3
"""The least probability a step counts with (module doc): a step's log ratio lies within +-6.9."""


def maxent_policy(latent, reward: np.ndarray, gamma: float) -> np.ndarray:
    """The soft-optimal policy pi(a|z) of ``reward`` on ``latent`` (S, A), as IRL's own inner loop computes it."""
    from npst_robot.policies.mdp import soft_policy, soft_value_iteration

    q, v, _, _ = soft_value_iteration(np.asarray(reward, dtype=np.float64), latent.next_state, latent.terminal,
                                      float(gamma), 1e-8, 5000)
    return soft_policy(q, v)


def episode_step_probability(latent, policy: np.ndarray, states) -> float:
    """The mean over an episode's steps of pi(step taken | latent state); NaN for an episode of no steps.
    A step the latent cannot make (outside its model) counts as probability 0."""
    p = MaxEntModel(latent, policy).step_probabilities(states)
    return float(np.mean(p)) if len(p) else float("nan")


@dataclass
class MaxEntModel:
    """A learned reward's soft-optimal policy on its latent: the demonstrator MaxEnt IRL assumed."""

    latent: object
    policy: np.ndarray
    reward_sha256: str | None = None

    @classmethod
    def from_reward(cls, table) -> "MaxEntModel":
        latent = table.latent()
        return cls(latent=latent, policy=maxent_policy(latent, np.asarray(table.reward, np.float64), _gamma_of(table)),
                   reward_sha256=table.metadata.get("reward_sha256"))

    def step_probabilities(self, states) -> np.ndarray:
        """pi(step taken | latent state) per step of an episode's states (empty for fewer than two states);
        a step the latent cannot make counts as 0."""
        idx = self.latent.indices(np.asarray(states, dtype=np.int64))
        if len(idx) < 2:
            return np.zeros(0)
        here, there = idx[:-1], idx[1:]
        took = np.asarray(self.latent.next_state)[here] == there[:, None]
        return np.sum(np.asarray(self.policy)[here] * took, axis=1)


def log_likelihood_ratio(style: MaxEntModel, content: MaxEntModel, states) -> float:
    """The raw score of the module's doc: the mean per-step log ratio; NaN for an episode of no steps."""
    ps, pc = style.step_probabilities(states), content.step_probabilities(states)
    if len(ps) == 0:
        return float("nan")
    return float(np.mean(np.log(np.maximum(ps, FLOOR)) - np.log(np.maximum(pc, FLOOR))))


def content_model(scenario: str) -> MaxEntModel:
    """The content's MaxEnt demonstrator for ``scenario``: its learned reward (runs/irl/ first, then models/);
    ValueError with the ``irl`` command when none is learned."""
    from npst_robot.policies.artifacts import find_reward
    from npst_robot.policies.reward_io import load_reward

    directory = find_reward(scenario, "content")
    if directory is None:
        raise ValueError(f"no {scenario} content reward is learned, and a style is scored against it; learn it "
                         f"with `npst-robot irl --scenario {scenario} --behaviour content`")
    return MaxEntModel.from_reward(load_reward(directory))


def score_reference(style: MaxEntModel, content: MaxEntModel, style_histories, content_histories,
                    gamma: float = DEFAULT_GAMMA) -> dict:
    """The references of the module's doc: {method, gamma, style_demos, content_demos, separation,
    style_episodes, content_episodes, content_reward_sha256}."""
    s = np.array([log_likelihood_ratio(style, content, h) for h in style_histories], dtype=np.float64)
    c = np.array([log_likelihood_ratio(style, content, h) for h in content_histories], dtype=np.float64)
    s, c = s[np.isfinite(s)], c[np.isfinite(c)]
    if len(s) == 0 or len(c) == 0:
        raise ValueError("score_reference needs the style's demos and the content's (episodes of at least one step)")
    spread = float(np.sqrt(c.var())) if c.var() > 1e-12 else float(np.sqrt((s.var() + c.var()) / 2.0))
    gap = float(s.mean() - c.mean())
    separation = gap / spread if spread > 1e-12 else (float("inf") if gap > 0 else 0.0)
    return {"method": METHOD, "gamma": float(gamma), "style_demos": float(s.mean()), "content_demos": float(c.mean()),
            "separation": separation if np.isfinite(separation) else 1e6,
            "style_episodes": int(len(s)), "content_episodes": int(len(c)),
            "content_reward_sha256": content.reward_sha256}


def distinguishable(reference: dict) -> bool:
    return reference["style_demos"] > reference["content_demos"] and reference["separation"] >= MIN_SEPARATION


def _gamma_of(table) -> float:
    gamma = getattr(table, "gamma", None)
    return DEFAULT_GAMMA if gamma is None else float(gamma)


@dataclass
class StyleScorer:
    """Scores episodes with one style's learned reward against the content's (module doc)."""

    style: MaxEntModel
    content: MaxEntModel
    reference: dict

    @classmethod
    def from_reward(cls, table, content: MaxEntModel | None = None) -> "StyleScorer":
        """The scorer of a loaded style reward (``content``: the content's model, default the scenario's learned
        content reward); a reward saved without a current ``score_reference`` (older files, another method,
        or one made against another content reward than ``content``: a reproduce seed's own) gets its
        references from the style's registered demos and the shipped content demos now."""
        content = content or content_model(table.scenario)
        style = MaxEntModel.from_reward(table)
        ref = table.metadata.get("score_reference")
        made_against = ref.get("content_reward_sha256") if isinstance(ref, dict) else None
        if (not isinstance(ref, dict) or ref.get("method") != METHOD
                or (made_against and content.reward_sha256 and made_against != content.reward_sha256)):
            ref = _reference_from_demos(table, style, content)  # older, or made against another content reward
        return cls(style=style, content=content, reference=ref)

    def raw(self, states) -> float:
        return log_likelihood_ratio(self.style, self.content, states)

    def score(self, states) -> float:
        """The episode's score (module doc); 0 (the content's) for an episode of no steps."""
        s, c = self.reference["style_demos"], self.reference["content_demos"]
        raw = self.raw(states)
        gap = s - c
        if abs(gap) < 1e-12 or not np.isfinite(raw):
            return 0.0
        return (raw - c) / gap


def _reference_from_demos(table, style: MaxEntModel, content: MaxEntModel) -> dict:
    from npst_robot.envs.demos import DemoError, load_demo_set
    from npst_robot.styles import get

    try:
        style_root = get(table.behaviour).demos_dir(table.scenario).parent.parent
        mine = load_demo_set(table.scenario, table.behaviour, root=style_root)
        theirs = load_demo_set(table.scenario, "content")
    except (DemoError, ValueError) as exc:
        raise ValueError(f"{table.directory or 'the reward'}: field 'score_reference': missing or made by another "
                         f"method, and the demos to compute it do not load ({exc}); learn the reward again "
                         f"(`npst-robot styles learn {table.behaviour} --scenario {table.scenario}`)") from None
    return score_reference(style, content, [ep.states for ep in mine], [ep.states for ep in theirs],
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


def scorer_from_dirs(style_reward_dir, content_reward_dir) -> StyleScorer:
    """The StyleScorer of the rewards in two folders (a reproduce seed's own style and content rewards)."""
    from npst_robot.policies.reward_io import load_reward

    return StyleScorer.from_reward(load_reward(style_reward_dir),
                                   content=MaxEntModel.from_reward(load_reward(content_reward_dir)))


def scorer_if_learned(scenario: str, style: str):
    """:func:`scorer_for`, or None where the style (or the content) has no learned reward for ``scenario``:
    the score is shown where it can be, and a paper style without it keeps its own counters."""
    try:
        return scorer_for(scenario, style)
    except ValueError:
        return None


__all__ = ["FLOOR", "METHOD", "MIN_SEPARATION", "MaxEntModel", "StyleScorer", "content_model", "distinguishable",
           "episode_step_probability", "log_likelihood_ratio", "maxent_policy", "score_reference", "scorer_for", "scorer_from_dirs",
           "scorer_if_learned"]
