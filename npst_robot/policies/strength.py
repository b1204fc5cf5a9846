"""The style strength that keeps the task: NPST's strength knob chosen per (style, arch) pair.

    choice = choose_strength(content_net, style_net, "dqn", "grid", "nervous", npst_config,
                             StrengthConfig.from_preset("fast", "grid"))
    config = choice.apply(npst_config)     # the NPSTConfig with the chosen strength

NPST trades the content's task for the style's mood, and how far depends on the pair
(the nets' distance, their value scales) in a way that is not monotone in the knob
(docs/npst.md, "The strength rule"). So the strength is *searched*, not interpolated:

1. The knob is the style step's strength for the scenario's style objective:
   ``content_ratio`` for the ratio step (grid), ``eta`` for the interpolation (catch).
   Other objectives (the paper-literal norm) have no strength: the rule does not apply.
2. Every candidate value runs NPST over a *validation set* the evaluation never plays:
   grid, the starts next to the fixed one (rows start +- 1 and +- 2 on the left edge and
   one cell in from the start), epsilon-greedy with seeds from ``seed_base``; catch,
   ball columns the evaluation's seeds 0..``evaluation_seeds``-1 never drop, one seed each.
3. The task rate of each candidate (grid: partial wins; catch: catches) is compared with
   the target: ``keep_task`` (grid: of the episodes; catch: times the content net's own
   catch rate on the same episodes), raised to the paper's rate for the generated row of
   that (style, arch) where the paper has one and ``match_paper`` is on.
4. The chosen value is picked by ``choice`` (:func:`pick`): by default the one with the
   most style (:func:`style_score`) among those that reach the target (ties: the larger
   value); when none does, the one with the highest task rate (ties: the more style),
   reported with ``target_met = False``.

Everything the choice rests on (every candidate's rates and scores, the target, the
validation set) is kept in :class:`StrengthChoice`, so the run folder and ``--json`` say
which strength was used and why. Choices are cached by :func:`cache_key` (the two nets'
weights, the NPST and strength settings), so a pair is searched once.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from npst_robot.policies.strength_config import (StrengthChoice, StrengthConfig, knob_of, manual_choice,
                                                 preset_choice)
from npst_robot.policies.strength_pick import (CHOICES, decide, paper_task_rate, pick, style_score,  # noqa: F401
                                               style_text, task_done, task_name)

def validation_set(scenario: str, config: StrengthConfig, env=None) -> list[dict]:
    """The validation episodes: ``[{"seed": s, "start": (row, col) or None}, ...]``.

    Grid: the starts next to the env's fixed start (rows +-1, +-2 on its column, and one
    cell in), in turn, with seeds ``seed_base + i``. Catch: the first seeds from
    ``seed_base`` whose ball column is none of the evaluation seeds' columns.
    """
    from npst_robot.envs import make_env

    env = env or make_env(scenario)
    cfg = env.unwrapped.config
    if scenario == "grid":
        r0, c0 = cfg.start
        cells = [(r0 + d, c0) for d in (-1, 1, -2, 2)] + [(r0, c0 + 1)]
        cells = [c for c in cells if 0 <= c[0] < cfg.size and 0 <= c[1] < cfg.size and tuple(c) != tuple(cfg.target)]
        return [{"seed": config.seed_base + i, "start": cells[i % len(cells)]} for i in range(config.episodes)]
    used = {int(env.reset(seed=s)[1]["ball_col"]) for s in range(config.evaluation_seeds)}
    out, seed = [], config.seed_base
    if len(used) >= cfg.grid_size:
        raise ValueError(f"strength.evaluation_seeds {config.evaluation_seeds}: the evaluation drops the ball in "
                         f"every column, no column is left for validation")
    while len(out) < config.episodes:
        if int(env.reset(seed=seed)[1]["ball_col"]) not in used:
            out.append({"seed": seed, "start": None})
        seed += 1
    return out


def cache_key(content_sha: str | None, style_sha: str | None, arch: str, scenario: str, style: str,
              npst_config, config: StrengthConfig, score: dict | None = None) -> str:
    """A hash of everything a search depends on: both nets' weights, the pair, the NPST and strength
    settings, and for a style measured by its learned score (``score``: :func:`score_identity`) the score's
    method and reward. Not the knob's own value nor ``strength.choice``: they only pick from the searched
    frontier, which :func:`repick` does again on a stored choice."""
    base = {k: v for k, v in npst_config.to_dict().items() if k != knob_of(npst_config)}
    rule = {k: v for k, v in config.to_dict().items() if k != "choice"}
    doc = {"content": content_sha, "style": style_sha, "arch": arch, "scenario": scenario, "style_name": style,
           "npst": base, "strength": rule, "version": 1}
    if score is not None:
        doc["score"] = score
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()[:20]


def _content_episodes(content_net, arch: str, scenario: str, episodes: list[dict], epsilon: float, env) -> list[tuple]:
    from npst_robot.policies.eval.tables import play_with_content_loss

    played = [play_with_content_loss(content_net, content_net, arch, scenario, e["seed"], env, epsilon, e["start"])
              for e in episodes]
    return [(p["metrics"], p["states"]) for p in played]


def score_identity(scenario: str, style: str, scorer=None) -> dict | None:
    """What a stored search's style side depends on when it is the learned score (its method, the style's
    and the content's reward: ``scorer``'s, else the learned ones found); None for a style with a paper
    counter, or no learned reward."""
    from npst_robot.policies.artifacts import find_reward
    from npst_robot.policies.strength_pick import style_metric
    from npst_robot.styles import SCORE

    if style_metric(scenario, style) != SCORE:
        return None
    from npst_robot.policies.style_score import METHOD

    if scorer is not None:
        return {"method": METHOD, "style_reward": scorer.style.reward_sha256,
                "content_reward": scorer.content.reward_sha256}

    def sha(behaviour):
        directory = find_reward(scenario, behaviour)
        if directory is None:
            return None
        try:
            return json.loads((directory / "irl.json").read_text()).get("reward_sha256")
        except (OSError, ValueError):
            return None

    return {"method": METHOD, "style_reward": sha(style), "content_reward": sha("content")}


def scored_metrics(scenario: str, style: str, scorer=None):
    """``f(metrics, states)``: an episode's metrics, with ``style_score`` added where the style's side is
    its learned score (a style without a paper counter; policies/style_score.py), by ``scorer`` (else the
    style's learned reward found)."""
    from npst_robot.policies.strength_pick import style_metric
    from npst_robot.styles import SCORE

    if style_metric(scenario, style) != SCORE:
        return lambda metrics, states: metrics
    from npst_robot.policies.style_score import scorer_for

    scorer = scorer or scorer_for(scenario, style)
    return lambda metrics, states: {**metrics, SCORE: scorer.score(states)}


def choose_strength(content_net, style_net, arch: str, scenario: str, style: str, npst_config,
                    config: StrengthConfig | None = None, keep_task: float | None = None, device="cpu",
                    progress=None, key: str | None = None, scorer=None) -> StrengthChoice:
    """Search the candidates on the validation set; the choice (see the module's docstring).

    ``keep_task`` overrides the config's; ``progress(done, total, value)`` after every
    validation episode. The nets are not modified. ``scorer``: the learned score's StyleScorer for a style
    measured by it (default: the style's learned reward found; a reproduce seed passes its own).
    """
    from npst_robot.envs import make_env
    from npst_robot.policies.npst import npst_transfer

    config = config or StrengthConfig()
    if keep_task is not None:
        config = replace(config, keep_task=float(keep_task))
    knob = knob_of(npst_config)
    if knob is None:
        return preset_choice(npst_config, f"style_objective {npst_config.style_objective!r} has no strength")
    if not config.rule:
        return preset_choice(npst_config, "strength.rule = false")
    t0 = time.perf_counter()
    env = make_env(scenario)
    episodes = validation_set(scenario, config, env)
    scored = scored_metrics(scenario, style, scorer)
    content_metrics = [scored(m, s) for m, s in _content_episodes(content_net, arch, scenario, episodes,
                                                                  config.epsilon, env)]
    content_rate = float(np.mean([task_done(scenario, m) for m in content_metrics]))
    content_score = float(np.mean([style_score(scenario, style, m) for m in content_metrics]))
    target = config.keep_task if scenario == "grid" else config.keep_task * content_rate
    paper = paper_task_rate(scenario, style, arch) if config.match_paper else None
    if paper is not None:
        target = max(target, paper)
    total, done, frontier = len(config.candidates) * len(episodes), 0, []
    for value in config.candidates:
        cfg = replace(npst_config, **{knob: float(value)})
        metrics = []
        for e in episodes:
            res = npst_transfer(content_net, style_net, arch, scenario, cfg, seed=e["seed"], env=env,
                                epsilon=config.epsilon, start=e["start"], device=device)
            metrics.append(scored(res.metrics, res.states))
            done += 1
            if progress is not None:
                progress(done, total, value)
        rate = float(np.mean([task_done(scenario, m) for m in metrics]))
        score = float(np.mean([style_score(scenario, style, m) for m in metrics]))
        frontier.append({"value": float(value), "task_rate": rate, "style_score": score,
                         "meets_target": bool(rate >= target - 1e-9)})
    preset_value = float(getattr(npst_config, knob))
    best, passing, reason = decide(frontier, config, knob, scenario, style, target, paper, content_score,
                                   len(episodes), preset_value)
    validation = {"episodes": len(episodes), "epsilon": config.epsilon, "seeds": [e["seed"] for e in episodes],
                  "starts": [None if e["start"] is None else list(e["start"]) for e in episodes],
                  "task": task_name(scenario), "style_score": style_text(scenario, style),
                  "keep_task": config.keep_task,
                  "paper_task_rate": paper, "preset_value": preset_value}
    return StrengthChoice(knob=knob, value=best["value"], source="rule", choice=config.choice, target=float(target),
                          task_rate=best["task_rate"], style_score=best["style_score"], target_met=bool(passing),
                          content_task_rate=content_rate, content_style_score=content_score, frontier=frontier,
                          validation=validation, reason=reason, key=key,
                          wall_s=round(time.perf_counter() - t0, 3))


def repick(choice: StrengthChoice, config: StrengthConfig, scenario: str, style: str,
           npst_config) -> StrengthChoice:
    """A stored search's choice picked again by ``config.choice`` and the preset's current value
    (the frontier, the target and the validation set stay as searched)."""
    knob = knob_of(npst_config)
    if choice.source != "rule" or not choice.frontier or knob is None or choice.knob != knob:
        return choice
    preset_value = float(getattr(npst_config, knob))
    if choice.choice == config.choice and choice.validation.get("preset_value", preset_value) == preset_value:
        return choice
    paper = choice.validation.get("paper_task_rate")
    best, passing, reason = decide(choice.frontier, config, knob, scenario, style, float(choice.target), paper,
                                   float(choice.content_style_score or 0.0),
                                   int(choice.validation.get("episodes", len(choice.frontier))), preset_value)
    return replace(choice, value=best["value"], task_rate=best["task_rate"], style_score=best["style_score"],
                   target_met=bool(passing), reason=reason, choice=config.choice,
                   validation={**choice.validation, "preset_value": preset_value})


# ---------------------------------------------------------------- the cache of choices


def load_cached(key: str, folders) -> StrengthChoice | None:
    """The choice stored under ``key`` in the first of ``folders`` that has it (unreadable files are skipped)."""
    for folder in folders:
        path = Path(folder) / f"{key}.json"
        try:
            doc = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(doc, dict) and doc.get("key") == key:
            return StrengthChoice.from_dict(doc)
    return None


def save_cached(choice: StrengthChoice, folder) -> Path:
    """Store ``choice`` as ``<folder>/<key>.json`` (atomically; an existing equal key is replaced)."""
    from npst_robot.io import atomic_write_bytes

    if not choice.key:
        raise ValueError("a strength choice needs its cache key to be stored")
    path = Path(folder) / f"{choice.key}.json"
    atomic_write_bytes(path, (json.dumps(choice.to_dict(), indent=2, default=float) + "\n").encode(), overwrite=True)
    return path


def cache_folders(scenario: str) -> list[Path]:
    """Where stored choices are looked up: the shipped ones beside the shipped models, then the user's."""
    from npst_robot.paths import models_dir, runs_dir

    return [models_dir() / scenario / "strength", runs_dir("strength")]


def resolve_strength(content, style, arch: str, scenario: str, style_name: str, npst_config, preset="fast",
                     keep_task: float | None = None, strength: float | None = None, device="cpu",
                     progress=None, use_cache: bool = True, store: bool = True,
                     config: StrengthConfig | None = None, scorer=None) -> StrengthChoice:
    """The strength for one pair of checkpoints (``content``, ``style``: objects with ``net`` and ``meta``).

    ``strength`` (``--strength``): set by hand. Otherwise the rule of the preset's [strength]
    (``keep_task``: ``--keep-task``), its choice taken from the cache where the same nets and
    settings were searched before (shipped choices first), else searched and stored under
    ``runs/strength/``. A cache that cannot be written costs the next run a new search, nothing else.
    ``config``: the rule's settings as they stand (a reproduce job's kwargs), instead of the preset's;
    ``scorer``: the learned score to measure a score style by (:func:`choose_strength`).
    """
    if strength is not None:
        return manual_choice(npst_config, strength)
    if config is None:
        config = StrengthConfig.from_preset(preset, scenario,
                                            **({} if keep_task is None else {"keep_task": keep_task}))
    if knob_of(npst_config) is None or not config.rule:
        return choose_strength(content.net, style.net, arch, scenario, style_name, npst_config, config,
                               scorer=scorer)
    key = cache_key(content.meta.get("weights_sha256"), style.meta.get("weights_sha256"), arch, scenario,
                    style_name, npst_config, config, score=score_identity(scenario, style_name, scorer))
    if use_cache:
        cached = load_cached(key, cache_folders(scenario))
        if cached is not None:
            return repick(cached, config, scenario, style_name, npst_config)
    choice = choose_strength(content.net, style.net, arch, scenario, style_name, npst_config, config,
                             device=device, progress=progress, key=key, scorer=scorer)
    if store:
        try:
            save_cached(choice, cache_folders(scenario)[-1])
        except OSError:
            pass  # only a cache: the next run searches again
    return choice


# the rule's settings and result, and the picks, are importable from here as before
__all__ = ["CHOICES", "StrengthChoice", "StrengthConfig", "cache_folders", "cache_key", "choose_strength", "knob_of",
           "load_cached", "manual_choice", "paper_task_rate", "pick", "preset_choice", "repick", "resolve_strength",
           "save_cached", "score_identity", "scored_metrics", "style_score", "style_text", "task_done", "task_name",
           "validation_set"]
