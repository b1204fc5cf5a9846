import numpy as np
import pytest

from npst_robot.policies.eval import figures


def _log(n_actions, steps=6):
    rng = np.random.default_rng(0)
    return {"step": list(range(steps)), "state": [(i, 0) for i in range(steps)],
            "q_c": rng.normal(size=(steps, n_actions)), "q_g": rng.normal(size=(steps, n_actions))}


@pytest.fixture
def captured(monkeypatch):
    figs = []

    def keep(fig, path):
        figs.append(fig)
        return path

    monkeypatch.setattr(figures, "save_png", keep)
    return figs


def _labels(fig):
    return [t.get_text() for t in fig.axes[0].get_xticklabels()]


def test_q_bars_are_labelled_with_the_scenarios_actions(captured):
    figures.q_bars_figure(_log(4), "q.png", scenario="grid")
    figures.q_bars_figure(_log(3), "q.png", scenario="catch")
    figures.q_bars_figure(_log(3), "q.png")
    figures.q_bars_figure(_log(3), "q.png", scenario="grid")  # 3 values, 4 names: indices, not a wrong label
    assert _labels(captured[0]) == ["up", "down", "left", "right"]
    assert _labels(captured[1]) == ["stay", "left", "right"]
    assert _labels(captured[2]) == ["0", "1", "2"]
    assert _labels(captured[3]) == ["0", "1", "2"]
    assert len(captured[0].axes) == 4  # four sampled steps


def test_figures_are_written_as_png(tmp_path):
    path = figures.q_bars_figure(_log(4), tmp_path / "q.png", scenario="grid")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
