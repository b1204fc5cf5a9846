"""`npst-robot train`'s "kept:" line (app/cli/train.py, policies/selection.py)."""

from __future__ import annotations


def test_train_prints_which_training_was_kept():
    """`train`'s "kept:" line names the restart and its seed when there was one, and nothing more when not."""
    from npst_robot.app.cli.train import selection_text

    one = {"selected_episode": 619, "last_episode": 619, "extra_episodes": 0, "passes": True, "checks": 30,
           "checks_passed": 8, "attempt": 0, "seed": 4, "attempts": [{"attempt": 0}]}
    assert selection_text(one) == "the last net (8 of 30 greedy checks on validation episodes passed; passed)"
    two = {**one, "selected_episode": 500, "attempt": 1, "seed": 123456, "attempts": [{"attempt": 0}, {"attempt": 1}]}
    text = selection_text(two)
    assert text.startswith("the net of episode 500 (8 of 30 greedy checks on validation episodes passed; passed)")
    assert "training 2 of 2 (seed 123456; 1 restart after no check passed)" in text
