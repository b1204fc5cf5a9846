"""Training one Q-network on a behaviour's IRL reward, and the checkpoint it writes.

Shared by ``npst-robot train``, ``npst-robot reproduce`` (its train jobs) and the
TUI's Train screen (pipeline/train_tasks.py): the same metadata (model.json), the
same files (model.safetensors/.json, curve.csv/.png).
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from npst_robot.app.output import progress
from npst_robot.paths import display_path


def config_name(preset) -> str:
    """A preset's name as files and reports show it: a .toml path by its stem."""
    return Path(preset).stem if str(preset).endswith(".toml") else str(preset)


def find_or_learn_reward(scenario: str, behaviour: str, preset="fast", reward_dir: Path | None = None,
                         log: Callable[[str], None] = print):
    """(RewardTable, its directory): ``reward_dir``, else runs/irl/, else models/, else IRL runs now.

    Raises ValueError when the reward found is another scenario's or behaviour's.
    """
    from npst_robot.policies.artifacts import find_reward, run_reward_dir
    from npst_robot.policies.irl import IRLConfig, learn_reward, load_reward, save_reward

    from npst_robot.policies.artifacts import describe_reward

    directory = reward_dir or find_reward(scenario, behaviour)
    if directory is not None:
        log(f"reward: {describe_reward(directory).describe()}")
    if directory is None:
        log(f"no IRL reward for {scenario}/{behaviour} yet: running IRL ({preset})")
        total = IRLConfig.from_preset(preset, scenario, behaviour).iterations + 1
        with progress(total=total, desc=f"irl {scenario}/{behaviour}", leave=False) as bar:
            result = learn_reward(scenario, behaviour, preset=preset,
                                  progress=lambda rec: (bar.update(1),
                                                        bar.set_postfix(gap=f"{rec['feature_gap_l2']:.3g}")))
        from npst_robot.io import write_or_rescue

        # an unwritable runs/irl/ never loses the learned reward: it goes to runs/rescued/, the error says so
        directory = write_or_rescue(lambda d: save_reward(result, d), run_reward_dir(scenario, behaviour),
                                    f"irl-{scenario}-{behaviour}")
        log(f"reward: {describe_reward(directory).describe()}, learned now")
    reward = load_reward(directory)
    if (reward.scenario, reward.behaviour) != (scenario, behaviour):
        raise ValueError(f"{directory} is the reward of {reward.scenario}/{reward.behaviour}, "
                         f"not {scenario}/{behaviour}")
    return reward, Path(directory)


def qnet_shape(scenario: str, arch: str) -> tuple[list[int], int]:
    """(observation shape, action count) of an ``arch`` net for ``scenario``."""
    from npst_robot.envs import make_env
    from npst_robot.policies.qnets import default_frames

    env = make_env(scenario)
    size = env.observation_space.shape[-1]
    return [default_frames(arch), size, size], int(env.action_space.n)


def training_meta(scenario: str, behaviour: str, arch: str, preset: str, seed: int, reward_source: dict,
                  training: dict):
    """The CheckpointMeta (model.json) of a net trained by Q-learning."""
    from npst_robot.policies.checkpoints import CheckpointMeta

    obs_shape, n_actions = qnet_shape(scenario, arch)
    return CheckpointMeta(arch=arch, scenario=scenario, behaviour=behaviour, obs_shape=obs_shape,
                          n_actions=n_actions, preset=preset, seed=seed, reward_source=reward_source,
                          training=training)


PENDING_BAR = {"passes": None, "pending": True,
               "text": "the behaviour bar was not checked: the training was cut off after the net was saved"}
"""``training.bar`` of a net ``train`` has saved but not checked yet (artifacts.UNCHECKED until
:func:`check_and_record_bar` replaces it): the completeness marker, written last."""


def train_and_save(scenario: str, behaviour: str, arch: str, config, reward, reward_dir: Path, out: Path,
                   preset="fast", seed: int = 0, overwrite: bool = False, progress=None, compute=None,
                   bar_pending: bool = False):
    """Train one Q-network on a loaded reward and write model.safetensors/.json, curve.csv/.png to ``out``.

    ``config`` is a QLearningConfig, ``reward`` a RewardTable (irl.load_reward), ``compute``
    a ComputeConfig (None: the preset's ``[device]``). Returns
    (model path, TrainResult); raises TrainingError, and CheckpointError on an existing
    model without ``overwrite``. Shared by ``npst-robot train`` and ``npst-robot reproduce``.
    ``bar_pending``: save the net marked :data:`PENDING_BAR` (``train`` checks and records the bar
    next; a process killed in between leaves a net that is never picked automatically).
    """
    from npst_robot.io import write_or_rescue
    from npst_robot.policies.checkpoints import save_checkpoint
    from npst_robot.policies.compute import ComputeConfig
    from npst_robot.policies.qlearning import train_qnet, write_curve

    compute = compute or ComputeConfig.from_preset(preset, scenario)
    result = train_qnet(scenario, behaviour, arch, reward.reward, bool(reward.demos_terminate), config,
                        seed=seed, latent=reward.latent(), reward_gamma=reward.gamma, progress=progress, compute=compute)
    source = {"directory": display_path(reward_dir), "reward_sha256": reward.metadata.get("reward_sha256"),
              "demos_terminate": reward.demos_terminate}
    summary = {**result.summary, "bar": dict(PENDING_BAR)} if bar_pending else result.summary
    meta = training_meta(scenario, behaviour, arch, config_name(preset), seed, source, summary)

    def write(folder: Path) -> Path:
        path = save_checkpoint(result.net, folder / "model", meta, overwrite=overwrite)
        write_curve(result.curve, folder / "curve.csv", folder / "curve.png",
                    title=f"{scenario}/{behaviour}/{arch} ({meta.preset})")
        return path

    # an unwritable --out never loses the trained net: it goes to runs/rescued/ and the error says so
    return write_or_rescue(write, out, f"train-{scenario}-{behaviour}-{arch}"), result


BAR_EPISODES = 10
"""Greedy episodes (seeds 0..9) a trained net plays for its behaviour bar (as ``evaluate --vanilla``)."""


def needs_content_net(scenario: str, behaviour: str) -> bool:
    """Whether the bar of ``(scenario, behaviour)`` compares with the content net (grid fall's corner rule)."""
    return (scenario, behaviour) == ("grid", "fall")


def behaviour_bar(scenario: str, behaviour: str, arch: str, net, content_model: Path | None = None,
                  episodes: int = BAR_EPISODES) -> tuple[dict, dict | None]:
    """(scalar metrics, bar or None): greedy episodes of a trained net against its behaviour bar.

    ``content_model`` is the content net's model.safetensors (same scenario and arch)
    the grid fall bar compares with; without one it compares against 0 %
    (policies/eval/evaluate.fall_corner_rule). Raises CheckpointError on a bad content model.
    """
    from npst_robot.policies.checkpoints import load_checkpoint
    from npst_robot.policies.eval.evaluate import bar_check, evaluate_net

    res = evaluate_net(net, arch, scenario, range(episodes))
    content = None
    if content_model is not None and needs_content_net(scenario, behaviour):
        ckpt = load_checkpoint(Path(content_model), arch=arch, scenario=scenario, behaviour="content")
        content = evaluate_net(ckpt.net, arch, scenario, range(episodes))
    bar = bar_check(scenario, behaviour, res, content=content)
    if bar is not None and content_model is not None and content is not None:
        bar["content_model"] = display_path(Path(content_model))
    metrics = {k: v for k, v in res.items() if isinstance(v, (int, float, bool))}
    return metrics, bar


def bar_record(scenario: str, behaviour: str, bar: dict | None) -> dict:
    """What model.json's ``training.bar`` holds: ``passes`` (true, false, or null where no bar applies) and the bar."""
    if bar is None:
        return {"passes": None, "text": f"no behaviour bar for {scenario}/{behaviour}"}
    return {"passes": bool(bar["passed"]), **bar}


def record_bar(path: Path, net, record: dict) -> Path:
    """Rewrite the checkpoint at ``path`` with ``training.bar = record`` (so artifacts.model_status sees it)."""
    from npst_robot.policies.checkpoints import CheckpointMeta, read_metadata, save_checkpoint

    meta = CheckpointMeta.from_dict(read_metadata(path), source=path)
    training = {**(meta.training or {}), "bar": record}
    return save_checkpoint(net, path, meta.replace(training=training, weights_sha256=None), overwrite=True)


def check_and_record_bar(scenario: str, behaviour: str, arch: str, net, path: Path,
                         content_model: Path | None = None) -> tuple[dict, dict | None]:
    """:func:`behaviour_bar` of a freshly saved net, recorded in its model.json as ``training.bar``.

    A bar that cannot be checked (a broken content net) is recorded with ``passes`` null
    and the error, then the CheckpointError propagates; the model stays saved.
    """
    from npst_robot.policies.checkpoints import CheckpointError

    try:
        metrics, bar = behaviour_bar(scenario, behaviour, arch, net, content_model=content_model)
    except CheckpointError as exc:
        record_bar(path, net, {"passes": None, "error": str(exc)})
        raise
    record_bar(path, net, bar_record(scenario, behaviour, bar))
    return metrics, bar
