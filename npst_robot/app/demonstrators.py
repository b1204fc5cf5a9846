"""Scripted demonstrators that act like a person at a keyboard.

Each demonstrator has an intention (the behaviour) and a human's flaws: a
reaction time per key press (log-normal), hesitations (long pauses; in
catch-ball, where the ball falls at a fixed tick rate, a hesitation means no
key pressed that tick), and slips (a wrong key now and then, usually
corrected next). They produce the repository's default demonstration set
(``scripts/make_demos.py``); the TUI records real people with the same
recorder.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from npst_robot.envs.catch_ball import LEFT as C_LEFT, RIGHT as C_RIGHT, STAY, CatchBallConfig
from npst_robot.envs.grid_paint import DOWN, LEFT, RIGHT, UP, GridPaintConfig


@dataclass(frozen=True)
class HumanModel:
    """Timing and error habits of the simulated person."""

    reaction_median_s: float = 0.35
    reaction_sigma: float = 0.35
    hesitation_prob: float = 0.08
    hesitation_s: tuple[float, float] = (0.6, 1.8)
    slip_prob: float = 0.06
    catch_tick_s: float = 0.15
    """Catch-ball's fall rate when a person plays it (one row per tick)."""

    def key_delay(self, rng: np.random.Generator) -> float:
        delay = float(rng.lognormal(np.log(self.reaction_median_s), self.reaction_sigma))
        if rng.random() < self.hesitation_prob:
            delay += float(rng.uniform(*self.hesitation_s))
        return delay


class Demonstrator:
    """Chooses the next action from the env state; keeps a little memory."""

    scenario = ""
    behaviour = ""

    def __init__(self, rng: np.random.Generator, human: HumanModel | None = None, config=None):
        self.rng = rng
        self.human = human or HumanModel()
        self.config = config
        self.memory: dict = {}

    def act(self, state) -> int:  # pragma: no cover - interface
        raise NotImplementedError

    def accept(self, metrics: dict) -> bool:
        """Whether the person would keep this episode (a failed content try is discarded)."""
        return True

    def slipped(self) -> bool:
        return self.rng.random() < self.human.slip_prob


# ----------------------------------------------------------------- catch-ball
class CatchContent(Demonstrator):
    """Follow the ball and catch it; sometimes late, sometimes a wrong key."""

    scenario, behaviour = "catch", "content"

    def act(self, s) -> int:
        c: CatchBallConfig = self.config
        if self.rng.random() < self.human.hesitation_prob:
            return STAY
        gap = int(s.ball_col) - int(s.paddle)
        want = STAY if gap == 0 else (C_RIGHT if gap > 0 else C_LEFT)
        if abs(gap) <= c.half - 1 and self.rng.random() < 0.5:
            want = STAY  # close enough: a person stops pressing
        if self.slipped():
            return int(self.rng.choice([STAY, C_LEFT, C_RIGHT]))
        return want

    def accept(self, metrics: dict) -> bool:
        return bool(metrics["win"])


class CatchNervous(Demonstrator):
    """Small back-and-forth moves around one position, ignoring the ball."""

    scenario, behaviour = "catch", "nervous"

    def act(self, s) -> int:
        m = self.memory
        if "home" not in m:
            m["home"] = int(s.paddle) + int(self.rng.integers(-3, 4))
            m["dir"] = C_LEFT if self.rng.random() < 0.5 else C_RIGHT
        if self.rng.random() < 0.03:
            m["home"] += int(self.rng.integers(-2, 3))  # the position wanders a little
        if self.rng.random() < self.human.hesitation_prob:
            return STAY
        p = int(s.paddle)
        if p <= m["home"] - 1:
            m["dir"] = C_RIGHT
        elif p >= m["home"] + 1:
            m["dir"] = C_LEFT
        if self.slipped():
            return int(self.rng.choice([STAY, C_LEFT, C_RIGHT]))
        return m["dir"]


class CatchFall(Demonstrator):
    """Drift to the left, ignoring the ball."""

    scenario, behaviour = "catch", "fall"

    def act(self, s) -> int:
        r = self.rng.random()
        if r < 0.72:
            return C_LEFT
        if r < 0.95:
            return STAY
        return C_RIGHT


class CatchCalm(Demonstrator):
    """A calm player: mostly still, one unhurried step at a time toward the ball, never two in a row."""

    scenario, behaviour = "catch", "calm"

    def act(self, s) -> int:
        m = self.memory
        if m.get("moved"):
            m["moved"] = False
            return STAY  # a breath after every step
        gap = int(s.ball_col) - int(s.paddle)
        if gap == 0 or self.rng.random() < 0.55:
            return STAY
        m["moved"] = True
        if self.slipped():
            return C_LEFT if gap > 0 else C_RIGHT
        return C_RIGHT if gap > 0 else C_LEFT


# ----------------------------------------------------------------- grid paint
class GridContent(Demonstrator):
    """Head for the target; an occasional wrong key is corrected next."""

    scenario, behaviour = "grid", "content"

    def act(self, s) -> int:
        g: GridPaintConfig = self.config
        m = self.memory
        if m.get("undo") is not None:
            a, m["undo"] = m["undo"], None
            return a
        tr, tc = g.target
        if s.row != tr and (s.col == tc or self.rng.random() < 0.4):
            want = DOWN if s.row < tr else UP
        else:
            want = RIGHT if s.col < tc else LEFT
        if self.slipped():
            slip = int(self.rng.choice([UP, DOWN]))
            m["undo"] = DOWN if slip == UP else UP
            return slip
        return want

    def accept(self, metrics: dict) -> bool:
        return bool(metrics["win"])


class GridNervous(Demonstrator):
    """One-cell up/down moves around the same position, ignoring the target."""

    scenario, behaviour = "grid", "nervous"

    def act(self, s) -> int:
        g: GridPaintConfig = self.config
        m = self.memory
        if "drift" not in m:
            m["drift"] = int(self.rng.integers(0, 6))  # walks in a little first
            m["home"] = int(np.clip(s.row + self.rng.integers(-2, 3), 1, g.size - 2))
            m["dir"] = UP if self.rng.random() < 0.5 else DOWN
        if m["drift"] > 0:
            m["drift"] -= 1
            return RIGHT
        if s.row > m["home"] + 1:
            return UP
        if s.row < m["home"] - 1:
            return DOWN
        if self.rng.random() < 0.06:
            return int(self.rng.choice([LEFT, RIGHT]))
        a = m["dir"]
        m["dir"] = DOWN if a == UP else UP
        if self.slipped():
            m["dir"] = a  # the same key twice, then back to the rhythm
        return a

    def accept(self, metrics: dict) -> bool:
        return not metrics["win"]


class GridFall(Demonstrator):
    """Head for the bottom row, ignoring the target; then wander along it."""

    scenario, behaviour = "grid", "fall"

    def act(self, s) -> int:
        g: GridPaintConfig = self.config
        if s.row < g.size - 1:
            r = self.rng.random()
            if r < 0.75:
                return DOWN
            return int(self.rng.choice([LEFT, RIGHT]))
        r = self.rng.random()
        if r < 0.4:
            return DOWN  # keeps pressing down against the bottom edge
        return int(self.rng.choice([LEFT, RIGHT]))

    def accept(self, metrics: dict) -> bool:
        return not metrics["win"]


class GridHesitant(Demonstrator):
    """Hesitant: two steps toward the right, one step back, over and over; now and then a step aside."""

    scenario, behaviour = "grid", "hesitant"

    def act(self, s) -> int:
        m = self.memory
        m["t"] = m.get("t", -1) + 1
        if self.rng.random() < 0.08:
            return int(self.rng.choice([UP, DOWN]))
        if self.slipped():
            return RIGHT
        return LEFT if m["t"] % 3 == 2 else RIGHT


class GridPlayful(Demonstrator):
    """Playful: a zigzag across the canvas, diagonal steps up for a while, then down, then up again."""

    scenario, behaviour = "grid", "playful"

    def act(self, s) -> int:
        g: GridPaintConfig = self.config
        m = self.memory
        if "leg" not in m:
            m["leg"], m["left"], m["horizontal"] = (UP if self.rng.random() < 0.5 else DOWN), 3, False
        if m["left"] == 0 or not 1 <= s.row + (-1 if m["leg"] == UP else 1) <= g.size - 2:
            m["leg"], m["left"] = (DOWN if m["leg"] == UP else UP), int(self.rng.integers(2, 5))
        if m["horizontal"]:
            m["horizontal"] = False
            m["left"] -= 1
            return RIGHT if self.rng.random() > self.human.slip_prob else LEFT
        m["horizontal"] = True
        return m["leg"]


DEMONSTRATORS = {
    (cls.scenario, cls.behaviour): cls
    for cls in (CatchContent, CatchNervous, CatchFall, CatchCalm, GridContent, GridNervous, GridFall,
                GridHesitant, GridPlayful)
}


def demonstrate(scenario: str, behaviour: str, seed: int, human: HumanModel | None = None,
                max_attempts: int = 20):
    """Record one accepted episode by the scripted person; returns the Episode.

    The env seed and the person's randomness both derive from ``seed``; a try
    the person would throw away (a lost content game) is retried with the
    next env seed, as a person at the TUI would discard it.
    """
    from npst_robot.app.recorder import EpisodeRecorder
    from npst_robot.envs.metrics import episode_metrics

    human = human or HumanModel()
    cls = DEMONSTRATORS[(scenario, behaviour)]
    rng = np.random.default_rng(seed)
    for attempt in range(max_attempts):
        env_seed = int(seed * 100 + attempt)
        clock_t = [0.0]
        rec = EpisodeRecorder(scenario, behaviour, seed=env_seed, recorder=f"scripted:{cls.__name__}",
                              clock=lambda: clock_t[0],
                              extra={"demonstrator": cls.__name__, "demonstrator_seed": int(seed),
                                     "attempt": attempt})
        rec.reset()
        demo = cls(rng, human, rec.env.unwrapped.config)
        while not rec.done:
            action = demo.act(rec.env.unwrapped.state)
            clock_t[0] += human.catch_tick_s if scenario == "catch" else human.key_delay(rng)
            rec.step(action)
        episode = rec.to_episode()
        if demo.accept(episode_metrics(scenario, episode.states, rec.env.unwrapped.config)):
            return episode
    raise RuntimeError(f"scripted {scenario}/{behaviour} demonstrator found no acceptable episode "
                       f"in {max_attempts} attempts (seed {seed})")
