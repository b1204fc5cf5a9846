"""The learned style score (policies/style_score.py): demos at 1, content demos at 0, no code per style."""

import numpy as np
import pytest

from npst_robot.envs.demos import load_demo_set
from npst_robot.policies.irl import learn_reward
from npst_robot.policies.style_score import MaxEntModel, StyleScorer, content_model, distinguishable, maxent_policy, \
    score_reference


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
    style = MaxEntModel(latent, maxent_policy(latent, np.random.default_rng(0).normal(size=latent.n_states), 0.9))
    ref = score_reference(style, content_model("grid"), demos, demos)
    assert ref["separation"] == 0.0 and not distinguishable(ref)


def test_a_step_s_probability_is_the_policy_s_and_an_old_reference_is_made_again():
    from npst_robot.envs.latent import generic_latent
    from npst_robot.policies.style_score import METHOD, episode_step_probability, maxent_policy

    latent = generic_latent("grid", "x")
    uniform = maxent_policy(latent, np.zeros(latent.n_states), 0.9)
    straight = [ep.states for ep in load_demo_set("grid", "content")][0]
    first = latent.indices(np.asarray(straight[:2], dtype=np.int64))
    right = int(np.flatnonzero(latent.next_state[first[0]] == first[1])[0])
    assert episode_step_probability(latent, uniform, straight[:2]) == pytest.approx(uniform[first[0], right])
    assert uniform[first[0], right] == pytest.approx(0.25, abs=0.01)  # no reward: every move about as likely
    assert np.isnan(episode_step_probability(latent, uniform, straight[:1]))

    from npst_robot.policies.style_score import FLOOR, log_likelihood_ratio

    mood, task = MaxEntModel(latent, uniform), content_model("grid")
    p_task = task.step_probabilities(straight[:2])[0]
    assert p_task > 0.5  # the content's demonstrator moves right on its own straight line
    assert log_likelihood_ratio(mood, task, straight[:2]) == pytest.approx(np.log(uniform[first[0], right]) - np.log(p_task))
    jump = np.asarray([straight[0], straight[5]])  # a step neither latent can make: a floor on both sides, no side taken
    assert log_likelihood_ratio(mood, task, jump) == pytest.approx(np.log(FLOOR) - np.log(FLOOR))

    space = latent

    class Old:  # an irl.json whose reference was made by an earlier method
        metadata = {"score_reference": {"style_demos": 5.0, "content_demos": 1.0, "separation": 3.0}}
        reward = np.zeros(space.n_states)
        behaviour, scenario, directory = "nervous", "grid", None

        def latent(self):
            return space

    scorer = StyleScorer.from_reward(Old())
    assert scorer.reference["method"] == METHOD and scorer.reference["style_episodes"] == 5
