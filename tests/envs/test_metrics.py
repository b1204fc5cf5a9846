import pytest
import numpy as np

from npst_robot.envs.metrics import catch_metrics, catch_nervous_moves, grid_metrics, grid_nervous_moves


def test_catch_nervous_moves_skip_stays():
    assert catch_nervous_moves([20, 19, 19, 20, 21, 20]) == 2  # L, (stay), R, R, L
    assert catch_nervous_moves([20, 20, 20]) == 0
    assert catch_nervous_moves([20, 19, 18, 17]) == 0


def test_grid_nervous_moves_definition():
    assert grid_nervous_moves([8, 7, 8, 7, 8]) == 3
    assert grid_nervous_moves([8, 8, 8, 8]) == 0  # no vertical change
    assert grid_nervous_moves([8, 7, 6, 7]) == 1
    assert grid_nervous_moves([8, 7]) == 0


def test_grid_metrics():
    states = np.array([[8, 0], [9, 0], [9, 1], [8, 1]] + [[8, c] for c in range(2, 16)])
    m = grid_metrics(states)
    assert m["win"] and m["partial_win"] and m["steps"] == len(states) - 1
    assert m["visited_counts"].sum() == len(states) and m["visited_counts"][8, 1] == 1
    m = grid_metrics(np.array([[8, 0], [9, 0], [9, 15]]))
    assert not m["win"] and m["partial_win"] and m["final_row"] == 9


def test_catch_metrics():
    states = np.array([[r, 10, 20 - min(r, 8)] for r in range(40)])
    m = catch_metrics(states)
    assert m["win"] and m["steps"] == 39
    assert m["paddle_counts"].sum() == 40 and m["paddle_counts"][12 - 2] == 32
    lost = states.copy()
    lost[:, 1] = 30
    assert not catch_metrics(lost)["win"]


def test_mean_ci95():
    from npst_robot.envs.metrics import mean_ci95

    assert mean_ci95([3.0]) is None
    assert mean_ci95([2.0, 2.0, 2.0]) == (2.0, 2.0)  # no variation: zero width
    lo, hi = mean_ci95([0.0, 100.0])  # t(0.975, 1) = 12.706, sem = 50
    assert np.isclose(lo, 50 - 12.7062 * 50, rtol=1e-4) and np.isclose(hi, 50 + 12.7062 * 50, rtol=1e-4)
    lo, hi = mean_ci95(range(10))
    assert lo < 4.5 < hi and isinstance(lo, float)
    import pytest

    with pytest.raises(ValueError, match="finite"):
        mean_ci95([1.0, float("nan")])


@pytest.mark.parametrize("paddle,reversals", [
    ([5, 6, 5, 6, 5], 3),             # R L R L
    ([5, 6, 6, 5], 1),                # R (stay) L
    ([20, 19, 19, 19, 18, 19], 1),    # L (stay) (stay) L R
    ([1, 2, 3, 2, 1, 2], 2),          # R R L L R
    ([9, 8, 9, 8, 9, 8, 9], 5),
    ([3], 0), ([3, 4], 0),
])
def test_catch_nervous_moves_count_direction_reversals(paddle, reversals):
    assert catch_nervous_moves(paddle) == reversals
