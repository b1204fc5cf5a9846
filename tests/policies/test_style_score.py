"""The learned style score (policies/style_score.py): demos at 1, content demos at 0, no code per style."""

import numpy as np
import pytest

from npst_robot.envs.demos import load_demo_set
from npst_robot.policies.irl import learn_reward
from npst_robot.policies.style_score import StyleScorer, distinguishable, score_reference


@pytest.mark.parametrize("style", ["nervous", "fall"])
def test_a_generic_reward_separates_the_shipped_demos_and_scores_them_on_its_scale(style):
    result = learn_reward("grid", style, preset="fast", iterations=30, latent="generic")
    ref = result.score_reference
    assert result.latent_spec == {"kind": "generic", "moves": 2, "columns": False}
    assert ref["style_episodes"] == 5 and ref["content_episodes"] == 5
    assert distinguishable(ref), ref

    class Table:  # what StyleScorer reads from a loaded reward
        metadata = {"score_reference": ref, "env_kwargs": result.env_kwargs, "latent": result.latent_spec}
        reward, behaviour, scenario, directory = result.reward, style, "grid", None

        def latent(self):
            from npst_robot.envs.latent import latent_space
            return latent_space("grid", style, spec=result.latent_spec)

    scorer = StyleScorer.from_reward(Table())
    mine = [scorer.score(ep.states) for ep in load_demo_set("grid", style)]
    content = [scorer.score(ep.states) for ep in load_demo_set("grid", "content")]
    assert np.mean(mine) == pytest.approx(1.0) and np.mean(content) == pytest.approx(0.0, abs=1e-9)
    assert min(mine) > max(content)


def test_identical_demos_are_called_indistinguishable():
    from npst_robot.envs.latent import generic_latent

    latent = generic_latent("grid", "x")
    demos = [ep.states for ep in load_demo_set("grid", "content")]
    ref = score_reference(latent, np.random.default_rng(0).normal(size=latent.n_states), demos, demos)
    assert ref["separation"] == 0.0 and not distinguishable(ref)
