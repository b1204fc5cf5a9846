"""The learned style score: how much of a style an episode shows, measured by what IRL learned.

No code per style: the score of an episode is the mean of the style's learned reward
R(s_t) over its steps t = 1..T (the latent states the episode visits after its start),
placed on the scale its demonstrations set:

    score = (mean R along the episode - c) / (s - c)

where ``s`` is that mean averaged over the style's own demonstrations and ``c`` over the
scenario's content demonstrations (both in the style's latent). So the style's demos
score 1 on average and the content demos 0: a generated policy with score 0.6 is 60 % of
the way from the task's way of moving to the mood's. IRL's reward is defined only up to
an offset and a scale; this scale removes both.

The references are computed when the reward is learned and stored in its ``irl.json``
(``score_reference``), with the *separation*: the gap s - c in units of the episodes'
spread, ``(s - c) / sqrt((var_s + var_c) / 2)``. Below :data:`MIN_SEPARATION` the style's
demos are hard to tell from the content's with this reward: ``styles learn`` warns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MIN_SEPARATION = 1.0
"""Separation (in episode standard deviations) under which a style's demos are called indistinguishable."""


def episode_mean_reward(latent, reward: np.ndarray, states) -> float:
    """The mean of ``reward`` over the latent states of an episode's steps 1..T (its start only when T = 0)."""
    idx = latent.indices(np.asarray(states, dtype=np.int64))
    visited = idx[1:] if len(idx) > 1 else idx
    return float(np.mean(np.asarray(reward, dtype=np.float64)[visited]))


def score_reference(latent, reward: np.ndarray, style_histories, content_histories) -> dict:
    """The references of the module's doc: {style_demos, content_demos, separation, style_episodes, content_episodes}."""
    s = np.array([episode_mean_reward(latent, reward, h) for h in style_histories], dtype=np.float64)
    c = np.array([episode_mean_reward(latent, reward, h) for h in content_histories], dtype=np.float64)
    if len(s) == 0 or len(c) == 0:
        raise ValueError("score_reference needs the style's demos and the content's")
    spread = float(np.sqrt((s.var() + c.var()) / 2.0))
    gap = float(s.mean() - c.mean())
    separation = gap / spread if spread > 1e-12 else (float("inf") if gap > 0 else 0.0)
    return {"style_demos": float(s.mean()), "content_demos": float(c.mean()),
            "separation": separation if np.isfinite(separation) else 1e6,
            "style_episodes": int(len(s)), "content_episodes": int(len(c))}


def distinguishable(reference: dict) -> bool:
    return reference["style_demos"] > reference["content_demos"] and reference["separation"] >= MIN_SEPARATION


@dataclass
class StyleScorer:
    """Scores episodes with one style's learned reward (a RewardTable with a ``score_reference``)."""

    latent: object
    reward: np.ndarray
    reference: dict

    @classmethod
    def from_reward(cls, table) -> "StyleScorer":
        """The scorer of a loaded reward; a reward saved before ``score_reference`` existed gets its
        references from the style's registered demos and the shipped content demos now."""
        latent = table.latent()
        reward = np.asarray(table.reward, dtype=np.float64)
        ref = table.metadata.get("score_reference")
        if not isinstance(ref, dict) or not {"style_demos", "content_demos"} <= set(ref):
            ref = _reference_from_demos(table, latent, reward)
        return cls(latent=latent, reward=reward, reference=ref)

    def raw(self, states) -> float:
        return episode_mean_reward(self.latent, self.reward, states)

    def score(self, states) -> float:
        s, c = self.reference["style_demos"], self.reference["content_demos"]
        gap = s - c
        if abs(gap) < 1e-12:
            return 0.0
        return (self.raw(states) - c) / gap


def _reference_from_demos(table, latent, reward) -> dict:
    from npst_robot.envs.demos import DemoError, load_demo_set
    from npst_robot.styles import get

    try:
        style_root = get(table.behaviour).demos_dir(table.scenario).parent.parent
        style = load_demo_set(table.scenario, table.behaviour, root=style_root)
        content = load_demo_set(table.scenario, "content")
    except (DemoError, ValueError) as exc:
        raise ValueError(f"{table.directory or 'the reward'}: field 'score_reference': missing, and the demos to "
                         f"compute it do not load ({exc}); learn the reward again (`npst-robot styles learn "
                         f"{table.behaviour} --scenario {table.scenario}`)") from None
    return score_reference(latent, reward, [ep.states for ep in style], [ep.states for ep in content])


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


__all__ = ["MIN_SEPARATION", "StyleScorer", "distinguishable", "episode_mean_reward", "score_reference",
           "scorer_for"]
