"""IRL and Q-learning as cancellable tasks with callbacks and cancellation (the TUI's Train screen).

``irl_task`` writes ``runs/irl/<scenario>-<behaviour>/``, ``train_task``
``runs/train/<scenario>-<behaviour>-<arch>/`` (the folders ``npst-robot irl``
and ``npst-robot train`` use); neither replaces existing files unless
``overwrite``. Cancelling raises :class:`Cancelled` (IRL, between iterations)
or ends training early (Q-learning's ``should_stop``; the net trained so far
is saved with ``cancelled`` in its training summary).
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable


class Cancelled(RuntimeError):
    """The job was cancelled before it finished."""


def irl_task(scenario: str, behaviour: str, preset: str = "fast", demos_root=None, out: Path | None = None,
            overwrite: bool = False, on_iteration: Callable[[int, int, dict], None] | None = None,
            should_stop: Callable[[], bool] | None = None) -> Path:
    from npst_robot.policies.irl import IRLConfig, learn_reward, save_reward
    from npst_robot.policies.presets import load_preset
    from npst_robot.policies.artifacts import run_reward_dir

    total = IRLConfig.from_preset(load_preset(preset), scenario, behaviour).iterations + 1
    seen = [0]

    def callback(rec: dict) -> None:
        seen[0] += 1
        if on_iteration is not None:
            on_iteration(seen[0], total, rec)
        if should_stop is not None and should_stop():
            raise Cancelled("IRL cancelled")

    result = learn_reward(scenario, behaviour, preset=preset, demos_root=demos_root, progress=callback)
    return save_reward(result, out or run_reward_dir(scenario, behaviour), overwrite=overwrite)


def train_task(scenario: str, behaviour: str, arch: str, preset: str = "fast", episodes: int | None = None,
              out: Path | None = None, overwrite: bool = False, seed: int = 0, reward_dir: Path | None = None,
              on_episode: Callable[[int, int, dict], None] | None = None,
              should_stop: Callable[[], bool] | None = None) -> Path:
    import torch

    from npst_robot.app.pipeline.train import training_meta
    from npst_robot.policies.artifacts import find_reward, run_model_dir
    from npst_robot.policies.checkpoints import save_checkpoint
    from npst_robot.policies.compute import ComputeConfig
    from npst_robot.policies.irl import load_reward
    from npst_robot.policies.qlearning import QLearningConfig, planned_episodes, train_qnet, write_curve

    torch.set_num_threads(1)
    out = Path(out or run_model_dir(scenario, behaviour, arch))
    if (out / "model.safetensors").exists() and not overwrite:
        raise FileExistsError(f"{out / 'model.safetensors'} exists (turn on overwrite to replace it)")
    config = QLearningConfig.from_preset(preset, scenario, arch, training_episodes=episodes)
    reward_dir = reward_dir or find_reward(scenario, behaviour)
    if reward_dir is None:
        raise FileNotFoundError(f"no IRL reward for {scenario}/{behaviour}: run IRL first")
    reward = load_reward(reward_dir)
    total = planned_episodes(config, scenario, behaviour)

    done = 0

    def progress(row: dict) -> None:
        nonlocal done
        done += 1
        if on_episode is not None:  # extra episodes and restarts (policies/selection.py) grow the total
            on_episode(done, max(total, done), row)

    result = train_qnet(scenario, behaviour, arch, reward.reward, bool(reward.demos_terminate), config,
                        seed=seed, latent=reward.latent(), reward_gamma=reward.gamma, progress=progress, should_stop=should_stop,
                        compute=ComputeConfig.from_preset(preset, scenario))
    cancelled = bool(should_stop and should_stop())
    from npst_robot.app.pipeline.train import PENDING_BAR

    # until the bar is recorded (last), the net is marked unchecked: a process killed in between
    # leaves a net that is never picked automatically (policies/artifacts.UNCHECKED)
    meta = training_meta(scenario, behaviour, arch, str(preset), seed, {"directory": str(reward_dir)},
                         {**result.summary, "cancelled": cancelled, **({} if cancelled else {"bar": dict(PENDING_BAR)})})
    from npst_robot.io import write_or_rescue

    def write(folder: Path) -> Path:
        saved = save_checkpoint(result.net, folder / "model", meta, overwrite=overwrite)
        write_curve(result.curve, folder / "curve.csv", folder / "curve.png", title=f"{scenario}/{behaviour}/{arch}")
        return saved

    # an unwritable folder never loses the trained net: it goes to runs/rescued/ and the error says where
    path = write_or_rescue(write, out, f"train-{scenario}-{behaviour}-{arch}")
    if not cancelled:  # the behaviour bar goes into model.json (training.bar): a failed one is never picked
        from npst_robot.app.pipeline.train import check_and_record_bar, needs_content_net
        from npst_robot.policies.artifacts import find_model
        from npst_robot.policies.checkpoints import CheckpointError

        content = find_model(scenario, "content", arch) if needs_content_net(scenario, behaviour) else None
        try:
            check_and_record_bar(scenario, behaviour, arch, result.net, path, content_model=content)
        except CheckpointError:
            pass  # recorded in model.json with passes null and the error
    return path
