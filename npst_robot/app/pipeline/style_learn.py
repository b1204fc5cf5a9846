"""``npst-robot styles learn``: from a registered style's demos to nets ``run`` can use.

    report = learn_style("sway", "grid", archs=["dqn"], preset="fast")

Steps, each skipped when its result is already there and current (so an interrupted
learn resumes where it stopped, and a second learn is quick):

1. the demos (:meth:`StyleEntry.demos_dir`): at least :data:`MIN_DEMOS` complete
   episodes, every one validated and replayed (a bad one is named);
2. the style reward (MaxEnt Deep IRL on the style's latent, the generic one for a user
   style) into ``runs/irl/<scenario>-<name>/``, with the learned score's references;
   a reward learned from other demos, another latent or preset is moved to
   ``runs/trash/irl/`` and learned again;
3. per architecture, the content net (the user's or the shipped one; trained first
   where there is none) and the style net, trained on the reward into
   ``runs/train/<scenario>-<name>-<arch>/``; a net trained on another reward, or cut
   off, is moved to ``runs/trash/train/`` and trained again.

Every file is written atomically by the steps it reuses (IRL's ``save_reward``,
training's ``save_checkpoint``), so a kill leaves a step done or not done, never half.

``on_progress(stage, done, total, value, text)`` (the TUI's Train screen) is called after
every IRL evaluation (value: the feature gap) and every training episode (the episode's
return), beside the terminal's bars; an exception it
raises (the screen's cancel) stops the step before anything of it is written.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path
from typing import Callable

from npst_robot.app.output import progress as progress_bar
from npst_robot.paths import display_path, runs_dir

MIN_DEMOS = 3
"""Complete (not interrupted) demonstrations a style needs before it is learned."""


class StyleLearnError(ValueError):
    """The style cannot be learned as asked (no demos, too few, a bad one, not registered)."""


def _to_trash(path: Path, kind: str, label: str) -> Path:
    dest = runs_dir("trash", kind, f"{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())}-{label}")
    n = 1
    while dest.exists():
        n += 1
        dest = dest.with_name(f"{dest.name.rsplit('~', 1)[0]}~{n}")
    dest.parent.mkdir(parents=True, exist_ok=True)
    shutil.move(str(path), str(dest))
    return dest


def style_demos(entry, scenario: str, include_interrupted: bool = False):
    """(episodes, excluded, demos root) of a style on ``scenario``; StyleLearnError when too few or none."""
    from npst_robot.envs.demos import DemoError
    from npst_robot.policies.irl import load_irl_demos

    folder = entry.demos_dir(scenario)
    root = folder.parent.parent
    hint = f"record them with `npst-robot record --scenario {scenario} --behaviour {entry.name}`"
    if not folder.is_dir() or not any(folder.glob("episode_*.json")):
        raise StyleLearnError(f"style {entry.name!r} has no {scenario} demonstrations in {display_path(folder)}; {hint}")
    try:
        episodes, excluded = load_irl_demos(scenario, entry.name, demos_root=root,
                                            include_interrupted=include_interrupted)
    except DemoError as exc:
        raise StyleLearnError(f"{exc}; fix or remove that file (`npst-robot demos rm FILE`), then learn again") from None
    if len(episodes) < MIN_DEMOS:
        raise StyleLearnError(f"style {entry.name!r} has {len(episodes)} complete {scenario} demonstration"
                              f"{'s' if len(episodes) != 1 else ''} in {display_path(folder)}"
                              + (f" ({len(excluded)} interrupted left out)" if excluded else "")
                              + f"; it needs at least {MIN_DEMOS}: {hint}")
    return episodes, excluded, root


def _reward_current(directory: Path, episodes, root: Path, spec: dict, preset: str, seed: int) -> str | None:
    """Why the reward in ``directory`` is not current for these demos and settings (None: it is)."""
    from npst_robot.policies.irl_demos import demo_file_record
    from npst_robot.policies.reward_io import load_reward

    try:
        table = load_reward(directory)
    except ValueError as exc:
        return f"it does not load ({exc})"
    meta = table.metadata
    if sorted(r["sha256"] for r in meta.get("demo_files", [])) != sorted(
            demo_file_record(ep, root)["sha256"] for ep in episodes):
        return "the demonstrations changed since"
    if (meta.get("latent") or {"kind": "paper"}) != spec:
        return f"it was learned on another latent ({meta.get('latent')})"
    if meta.get("preset") != preset or meta.get("seed") != seed:
        return f"it was learned with preset {meta.get('preset')!r}, seed {meta.get('seed')}"
    if meta.get("score_reference") is None:
        return "it has no score references"
    return None


Progress = Callable[[str, int, int, float, str], None]
"""``on_progress(stage, done, total, value, text)``: a step's count so far, its planned total, the figure
a curve plots and a line of figures."""


def learn_style_reward(entry, scenario: str, preset: str = "fast", seed: int = 0, latent: str | None = None,
                       log: Callable[[str], None] = print, show_progress: bool | None = None,
                       on_progress: Progress | None = None) -> dict:
    """Step 1-2 of the module's doc: ``{directory, learned_now, score_reference, distinguishable, ...}``."""
    from npst_robot.envs.latent import latent_spec
    from npst_robot.io import write_or_rescue
    from npst_robot.policies.artifacts import run_reward_dir
    from npst_robot.policies.irl import IRLConfig, learn_reward, save_reward
    from npst_robot.policies.reward_io import load_reward
    from npst_robot.policies.style_score import MIN_SEPARATION, StyleScorer, distinguishable

    episodes, excluded, root = style_demos(entry, scenario)
    config = IRLConfig.from_preset(preset, scenario, entry.name)
    spec = latent_spec(scenario, entry.name, latent or entry.latent, config.generic_moves, config.generic_columns)
    directory = run_reward_dir(scenario, entry.name)
    learned_now, replaced = False, None
    if (directory / "irl.json").is_file():
        stale = _reward_current(directory, episodes, root, spec, Path(preset).stem if str(preset).endswith(".toml")
                                else str(preset), seed)
        if stale is None:
            log(f"reward: {display_path(directory)} is current ({len(episodes)} demos): kept")
        else:
            replaced = _to_trash(directory, "irl", f"{scenario}-{entry.name}")
            log(f"reward: {display_path(directory)} was out of date ({stale}); moved to {display_path(replaced)}")
    if not (directory / "irl.json").is_file():
        from npst_robot.app.pipeline.train import find_or_learn_reward

        # the score's other side (policies/style_score.py): "content reward: shipped reward models/..."
        find_or_learn_reward(scenario, "content", preset, log=lambda m: log(f"content {m}"))
        log(f"learning the {scenario}/{entry.name} reward from {len(episodes)} demos in "
            f"{display_path(entry.demos_dir(scenario))} ({spec['kind']} latent, preset {preset})")
        stage = f"irl {scenario}/{entry.name}"
        with progress_bar(total=config.iterations + 1, desc=stage, leave=False,
                          disable=True if show_progress is False else None) as bar:
            done = [0]  # counted here: a disabled bar does not count

            def on_evaluation(rec: dict) -> None:
                done[0] += 1
                bar.update(1)
                bar.set_postfix(gap=f"{rec['feature_gap_l2']:.3g}")
                if on_progress is not None:
                    gap = float(rec["feature_gap_l2"])
                    on_progress(stage, done[0], max(done[0], config.iterations + 1), gap, f"feature gap {gap:.4g}")

            result = learn_reward(scenario, entry.name, preset=preset, demos_root=root, seed=seed,
                                  latent=spec["kind"], progress=on_evaluation)
        if result.score_reference is None:
            raise StyleLearnError(f"no {scenario} content demonstrations load, so the style's score has no "
                                  f"reference; restore data/demos/{scenario}/content/ (and its learned reward)")
        directory = write_or_rescue(lambda d: save_reward(result, d), directory, f"irl-{scenario}-{entry.name}")
        learned_now = True
    table = load_reward(directory)
    ref = StyleScorer.from_reward(table).reference  # the stored one, or made again when its method is older
    ok = distinguishable(ref)
    if not ok:
        log(f"warning: the {entry.name} demos are hard to tell from the content demos with the learned reward "
            f"(score separation {ref['separation']:.2f} episode standard deviations, under {MIN_SEPARATION:g}; "
            f"the mean log-likelihood ratio, style against content, of the demos' steps is {ref['style_demos']:.2f}, "
            f"of the content demos' {ref['content_demos']:.2f}): the style may "
            "not show; record demos that move more distinctly in the mood")
    return {"directory": display_path(directory), "learned_now": learned_now,
            "replaced": None if replaced is None else display_path(replaced), "demos": len(episodes),
            "excluded_demos": [display_path(f) for f in excluded], "latent": spec,
            "score_reference": ref, "distinguishable": ok, "reward_sha256": table.metadata.get("reward_sha256")}


def _net_current(path: Path, reward_sha: str | None) -> str | None:
    """Why the net at ``path`` must be trained again (None: it is complete and trained on this reward)."""
    import json

    from npst_robot.policies.artifacts import COMPLETE, model_status

    status = model_status(path)
    if status != COMPLETE:
        return f"its training ended {status}"
    try:
        doc = json.loads(path.with_suffix(".json").read_text())
    except (OSError, ValueError) as exc:
        return f"its model.json does not load ({exc})"
    if (doc.get("reward_source") or {}).get("reward_sha256") != reward_sha:
        return "it was trained on another reward"
    return None


def train_one(scenario: str, behaviour: str, arch: str, preset: str, seed: int, reward_dir: Path,
              log: Callable[[str], None], show_progress: bool | None, on_progress: Progress | None = None) -> Path:
    """Train and save one net on the reward in ``reward_dir`` (runs/train/<s>-<b>-<arch>/), its bar recorded."""
    from npst_robot.app.pipeline.train import check_and_record_bar, train_and_save
    from npst_robot.policies.artifacts import run_model_dir
    from npst_robot.policies.compute import ComputeConfig, set_job_threads
    from npst_robot.policies.qlearning import QLearningConfig, planned_episodes
    from npst_robot.policies.reward_io import load_reward

    config = QLearningConfig.from_preset(preset, scenario, arch)
    compute = ComputeConfig.from_preset(preset, scenario)
    set_job_threads(compute)
    reward = load_reward(reward_dir)
    stage = f"train {scenario}/{behaviour}/{arch}"
    planned = planned_episodes(config, scenario, behaviour)
    with progress_bar(total=planned, desc=stage, leave=False,
                      disable=True if show_progress is False else None) as bar:
        done = [0]  # counted here: a disabled bar does not count

        def on_episode(row):
            done[0] += 1
            if bar.total is not None and bar.n >= bar.total:
                bar.total += 1  # the selection's extra episodes (policies/selection.py)
            bar.update(1)
            if on_progress is not None:
                on_progress(stage, done[0], max(done[0], planned), float(row["return"]),
                            f"return {row['return']:.3g}, loss {row['loss']:.3g}, win {row['win']}")

        path, result = train_and_save(scenario, behaviour, arch, config, reward, Path(reward_dir),
                                      run_model_dir(scenario, behaviour, arch), preset=preset, seed=seed,
                                      progress=on_episode, compute=compute, bar_pending=True)
    check_and_record_bar(scenario, behaviour, arch, result.net, path)
    log(f"trained {display_path(path)} ({result.summary['env_steps']} env steps, {result.summary['wall_s']} s)")
    return path


def learn_style(name: str, scenario: str, archs=("dqn",), preset: str = "fast", seed: int = 0,
                latent: str | None = None, log: Callable[[str], None] = print,
                show_progress: bool | None = None, on_progress: Progress | None = None) -> dict:
    """The whole of the module's doc; returns the report ``styles learn --json`` prints."""
    from npst_robot.app.pipeline.train import find_or_learn_reward
    from npst_robot.policies.artifacts import find_reward, resolve_model, run_model_dir
    from npst_robot.styles import get

    t0 = time.perf_counter()
    entry = get(name, scenario)
    reward = learn_style_reward(entry, scenario, preset, seed, latent, log, show_progress, on_progress)
    reward_dir = find_reward(scenario, name)
    nets = {}
    for arch in archs:
        content = resolve_model(scenario, "content", arch)
        if content is None:
            log(f"no {scenario} content {arch} net yet: training it first (the style is measured against it)")
            content_reward, content_dir = find_or_learn_reward(scenario, "content", preset, log=log)
            train_one(scenario, "content", arch, preset, seed, content_dir, log, show_progress, on_progress)
            content = resolve_model(scenario, "content", arch)
        else:
            log(f"content {arch}: {content.describe()}")
        path = run_model_dir(scenario, name, arch) / "model.safetensors"
        trained_now, replaced = False, None
        if path.exists():
            why = _net_current(path, reward["reward_sha256"])
            if why is None:
                log(f"style {arch}: {display_path(path)} is current: kept")
            else:
                replaced = _to_trash(path.parent, "train", f"{scenario}-{name}-{arch}")
                log(f"style {arch}: {display_path(path)} must be trained again ({why}); moved to "
                    f"{display_path(replaced)}")
        if not path.exists():
            path = train_one(scenario, name, arch, preset, seed, reward_dir, log, show_progress, on_progress)
            trained_now = True
        nets[arch] = {"style": display_path(path), "trained_now": trained_now,
                      "replaced": None if replaced is None else display_path(replaced),
                      "content": content.to_dict() if content is not None else None}
    return {"style": name, "scenario": scenario, "preset": str(preset), "seed": seed, "reward": reward,
            "nets": nets, "wall_s": round(time.perf_counter() - t0, 1)}


__all__ = ["MIN_DEMOS", "Progress", "StyleLearnError", "learn_style", "learn_style_reward", "style_demos", "train_one"]
