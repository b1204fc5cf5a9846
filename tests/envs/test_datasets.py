"""Minari export and import with the real ``minari`` package (the datasets extra; CI installs it)."""

import json

import numpy as np
import pytest

minari = pytest.importorskip("minari", reason="needs the datasets extra: pip install -e '.[datasets]'")
h5py = pytest.importorskip("h5py", reason="needs h5py (the datasets extra)")

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")  # Minari's advice on unset dataset fields

from npst_robot.app.cli.main import main  # noqa: E402
from npst_robot.envs import make_env  # noqa: E402
from npst_robot.envs.datasets import DatasetError, export_minari, read_minari  # noqa: E402
from npst_robot.envs.demos import demos_dir, load_episode  # noqa: E402


def shipped(scenario):
    return [load_episode(f) for f in sorted((demos_dir() / scenario).rglob("episode_*.json"))]


def test_every_shipped_episode_round_trips_exactly_and_minari_replays_them(tmp_path, capsys, monkeypatch):
    root = tmp_path / "datasets"
    count = {s: len(shipped(s)) for s in ("grid", "catch")}
    total = sum(count.values())
    assert total >= 30  # the paper's six sets of five, and the project's own styles
    for scenario in ("grid", "catch"):
        assert main(["demos", "export", "--format", "minari", str(demos_dir() / scenario),
                     "--name", f"npst/{scenario}-v0", "--datasets-root", str(root), "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["episodes"] == count[scenario]
    out = tmp_path / "imported"
    for scenario in ("grid", "catch"):
        assert main(["demos", "import", f"npst/{scenario}-v0", "--datasets-root", str(root), "--out", str(out),
                     "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["episodes"] == count[scenario]
    originals = {(e.scenario, e.behaviour, int(e.path.stem[-3:])): e for s in ("grid", "catch") for e in shipped(s)}
    imported = sorted(out.rglob("episode_*.json"))
    assert len(imported) == total
    equal = 0
    for f in imported:
        got = load_episode(f, replay_check=True)
        want = originals[(got.scenario, got.behaviour, int(f.stem[-3:]))]
        same = got.to_document() == want.to_document()
        equal += same and np.array_equal(got.states, want.states) and got.seed == want.seed
    assert equal == total

    # Minari's own reader: every episode, reset with its seed (and options) and stepped with its actions,
    # gives the stored states and observations
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    replayed = 0
    for scenario in ("grid", "catch"):
        ds = minari.load_dataset(f"npst/{scenario}-v0")
        env = ds.recover_environment()
        metas = list(ds.storage.get_episode_metadata(range(ds.total_episodes)))
        for ep, meta in zip(ds.iterate_episodes(), metas):
            obs, _ = env.reset(seed=int(meta["seed"]), options=meta.get("options"))
            states = [env.unwrapped.state.to_array()]
            ok = np.array_equal(obs, ep.observations[0])
            for t, a in enumerate(ep.actions):
                obs, *_ = env.step(int(a))
                states.append(env.unwrapped.state.to_array())
                ok &= np.array_equal(obs, ep.observations[t + 1])
            replayed += bool(ok and np.array_equal(np.asarray(states), ep.infos["state"]))
    assert replayed == total


def test_export_refuses_an_existing_name_and_force_replaces_it_only_when_complete(tmp_path, monkeypatch):
    import npst_robot.envs.datasets as datasets

    root = tmp_path / "datasets"
    eps = shipped("grid")
    path = export_minari(eps[:3], "npst/g-v0", root)
    with pytest.raises(FileExistsError, match="--force"):
        export_minari(eps, "npst/g-v0", root)
    before = {p: p.read_bytes() for p in path.rglob("*") if p.is_file()}

    def broken(*a, **k):
        raise KeyboardInterrupt  # interrupted after the new dataset is written, before it is in place

    monkeypatch.setattr(datasets, "_place", broken)
    with pytest.raises(KeyboardInterrupt):
        export_minari(eps, "npst/g-v0", root, force=True)
    assert {p: p.read_bytes() for p in path.rglob("*") if p.is_file()} == before
    assert not [p for p in root.iterdir() if p.name.startswith(".")]  # no half-written dataset left
    monkeypatch.undo()
    export_minari(eps, "npst/g-v0", root, force=True)
    assert len(read_minari(path).episodes) == len(eps)


def test_export_checks_the_name_and_one_scenario(tmp_path):
    with pytest.raises(DatasetError, match="NAME-vVERSION"):
        export_minari(shipped("grid")[:1], "grid nervous", tmp_path)
    with pytest.raises(DatasetError, match="mix"):
        export_minari(shipped("grid")[:1] + shipped("catch")[:1], "npst/x-v0", tmp_path)
    assert not (tmp_path / "npst" / "x-v0").exists()


def test_import_names_the_first_episode_that_fails_replay_and_skip_bad_keeps_the_rest(tmp_path, capsys):
    root = tmp_path / "datasets"
    path = export_minari(shipped("grid"), "npst/g-v0", root)
    with h5py.File(path / "data" / "main_data.hdf5", "a") as f:  # episode 4's third move changed
        actions = f["episode_4"]["actions"]
        actions[2] = (int(actions[2]) + 1) % 4
    out = tmp_path / "imported"
    assert main(["demos", "import", str(path), "--out", str(out)]) == 1
    assert "episode 4" in capsys.readouterr().err and not out.exists()
    assert main(["demos", "import", str(path), "--out", str(out), "--skip-bad", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    n = len(shipped("grid"))
    assert doc["episodes"] == n - 1 and len(doc["skipped"]) == 1 and "episode 4" in doc["skipped"][0]
    assert len(list(out.rglob("episode_*.json"))) == n - 1


def test_import_refuses_a_dataset_of_another_env(tmp_path, capsys, monkeypatch):
    import gymnasium
    from minari.data_collector.episode_buffer import EpisodeBuffer

    cart = gymnasium.make("CartPole-v1")
    obs, _ = cart.reset(seed=0)
    o2, r, term, trunc, _ = cart.step(0)
    buf = EpisodeBuffer(id=0, seed=0, observations=[obs, o2], actions=[0], rewards=[r], terminations=[True],
                        truncations=[False], infos={})
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "datasets"))
    minari.create_dataset_from_buffers("other/cart-v0", [buf], env="CartPole-v1")
    assert main(["demos", "import", "other/cart-v0", "--datasets-root", str(tmp_path / "datasets"),
                 "--out", str(tmp_path / "out")]) == 1
    assert "CartPole-v1, not one of ours" in capsys.readouterr().err and not (tmp_path / "out").exists()


def test_a_dataset_made_elsewhere_imports_with_behaviour_given(tmp_path, capsys, monkeypatch):
    """A Minari dataset of our env without our metadata: the states come from replaying seed + actions."""
    from minari.data_collector.episode_buffer import EpisodeBuffer

    env = make_env("grid")
    obs, _ = env.reset(seed=3)
    observations, actions, rewards, terms, truncs = [obs], [], [], [], []
    for _ in range(15):
        o, r, t, u, _ = env.step(3)
        observations.append(o), actions.append(3), rewards.append(r), terms.append(t), truncs.append(u)
    buf = EpisodeBuffer(id=0, seed=3, observations=observations, actions=actions, rewards=rewards,
                        terminations=terms, truncations=truncs, infos={})
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "datasets"))
    minari.create_dataset_from_buffers("someone/grid-v0", [buf], env=env.spec)
    args = ["demos", "import", "someone/grid-v0", "--datasets-root", str(tmp_path / "datasets"),
            "--out", str(tmp_path / "out")]
    assert main(args) == 1
    assert "--behaviour" in capsys.readouterr().err
    assert main(args + ["--behaviour", "content"]) == 0
    ep = load_episode(tmp_path / "out" / "grid" / "content" / "episode_000.json", replay_check=True)
    assert ep.states[-1].tolist() == [8, 15] and ep.recorder == "minari"


def test_irl_learns_from_an_imported_dataset_folder_in_place(tmp_path, capsys):
    from npst_robot.envs.datasets import load_minari_set

    path = export_minari(shipped("grid"), "npst/g-v0", tmp_path / "datasets")
    eps = load_minari_set("grid", "nervous", path, replay_check=True)
    assert len(eps) == 5 and all(e.behaviour == "nervous" for e in eps)
    out = tmp_path / "reward"
    assert main(["irl", "--scenario", "grid", "--behaviour", "content", "--demos", str(path),
                 "--iterations", "2", "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["demo_files"] == [f"minari episode {i}" for i in range(5)] and (out / "reward.safetensors").exists()


def test_without_minari_the_commands_say_what_to_install(tmp_path, monkeypatch, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "minari", None)
    assert main(["demos", "export", str(demos_dir() / "grid"), "--name", "npst/g-v0"]) == 2
    assert 'pip install -e ".[datasets]"' in capsys.readouterr().err
    assert main(["demos", "import", "npst/g-v0"]) == 2


def test_import_interrupted_mid_way_leaves_only_whole_episode_files(tmp_path, monkeypatch, capsys):
    import npst_robot.envs.demo_tools as tools

    path = export_minari(shipped("catch"), "npst/c-v0", tmp_path / "datasets")
    real = tools.save_episode
    calls = []

    def save(ep, p, **kw):
        calls.append(p)
        if len(calls) == 6:
            raise KeyboardInterrupt
        return real(ep, p, **kw)

    monkeypatch.setattr(tools, "save_episode", save)
    out = tmp_path / "imported"
    assert main(["demos", "import", str(path), "--out", str(out)]) == 130
    assert f"interrupted after 5 of {len(shipped('catch'))} episodes" in capsys.readouterr().err
    files = sorted(out.rglob("*"))
    episodes = [f for f in files if f.is_file()]
    assert len(episodes) == 5 and all(f.name.startswith("episode_") for f in episodes)  # no temp file left
    for f in episodes:
        load_episode(f, replay_check=True)  # each one whole
