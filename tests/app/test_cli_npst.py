"""``npst-robot transfer`` and ``npst-robot evaluate`` (NPST tables) on small fresh grid nets."""

import json

import pytest
import torch

from npst_robot.app.cli.main import main
from npst_robot.policies.checkpoints import load_checkpoint, save_checkpoint
from npst_robot.policies.qnets import build_qnet


def _save(tmp_path, behaviour, arch, seed, scenario="grid"):
    torch.manual_seed(seed)
    size, n = (16, 4) if scenario == "grid" else (80, 3)
    frames = 1 if arch == "drqn" else 4
    net = build_qnet(arch, (frames, size, size), n)
    meta = {"arch": arch, "scenario": scenario, "behaviour": behaviour, "obs_shape": [frames, size, size],
            "n_actions": n, "git_commit": "test"}
    return save_checkpoint(net, tmp_path / f"{behaviour}-{arch}" / "model", meta)


@pytest.fixture
def models(tmp_path, monkeypatch):
    paths = {(b, "sqn"): _save(tmp_path, b, "sqn", i) for i, b in enumerate(("content", "nervous", "fall"))}
    import npst_robot.policies.artifacts as registry

    monkeypatch.setattr(registry, "find_model", lambda s, b, a, prefer_shipped=False: paths.get((b, a)))
    return paths


def test_transfer_writes_model_log_and_plots(tmp_path, models, capsys):
    out = tmp_path / "run"
    rc = main(["transfer", "--scenario", "grid", "--style", "nervous", "--arch", "sqn", "--out", str(out), "--json"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["steps"] == 60 and doc["l_style_mean"] > 0
    for name in ("model.safetensors", "model.json", "log.csv", "losses.png", "qvalues.png"):
        assert (out / name).stat().st_size > 0
    ck = load_checkpoint(out / "model.safetensors", arch="sqn", scenario="grid", behaviour="npst-nervous")
    from npst_robot.policies.npst import NPSTConfig

    assert ck.meta["npst"]["config"] == NPSTConfig.from_preset("fast", "grid", style="nervous", arch="sqn").to_dict()
    assert len((out / "log.csv").read_text().splitlines()) == 61
    # a second run refuses to overwrite
    assert main(["transfer", "--scenario", "grid", "--style", "nervous", "--arch", "sqn", "--out", str(out)]) == 1


def test_transfer_refuses_mismatched_nets_and_writes_nothing(tmp_path, models, capsys):
    other = _save(tmp_path, "nervous", "dqn", 5)
    out = tmp_path / "bad"
    rc = main(["transfer", "--scenario", "grid", "--style", "nervous", "--arch", "sqn", "--style-model", str(other),
               "--out", str(out)])
    assert rc == 1 and "arch" in capsys.readouterr().err
    assert not out.exists()


def test_transfer_refuses_a_broken_checkpoint(tmp_path, models, capsys):
    broken = tmp_path / "broken.safetensors"
    broken.write_bytes(b"\x10\x00\x00\x00\x00\x00\x00\x00{not json")
    out = tmp_path / "bad"
    rc = main(["transfer", "--scenario", "grid", "--style", "fall", "--arch", "sqn", "--content", str(broken),
               "--out", str(out)])
    assert rc == 1 and "not an npst-robot checkpoint" in capsys.readouterr().err
    assert not out.exists()


def test_transfer_unknown_preset_is_an_error(tmp_path, models, capsys):
    rc = main(["transfer", "--scenario", "grid", "--style", "fall", "--arch", "sqn", "--preset", "nope",
               "--out", str(tmp_path / "x")])
    assert rc == 2 and "unknown preset" in capsys.readouterr().err  # bad usage, as in every command


def test_evaluate_writes_the_paper_tables(tmp_path, models, capsys):
    out = tmp_path / "eval"
    rc = main(["evaluate", "--scenario", "grid", "--style", "nervous", "--arch", "sqn", "--repetitions", "2",
               "--epsilon", "0", "--out", str(out), "--json"])  # deterministic (the preset says 0.01)
    assert rc == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["row"] for r in rows] == ["vanilla_content", "vanilla_style", "npst_generated"]
    keys = ["scenario", "style", "arch", "row", "l_content", "l_style", "nervous_moves", "average_steps",
            "wins_pct", "partial_wins_pct"]
    assert all(list(r)[:len(keys)] == keys for r in rows)
    vc, vs, gen = rows
    assert vc["l_content"] is None and vc["l_style"] > 0
    assert vs["l_style"] is None and vs["l_content"] > 0
    assert gen["l_style"] > 0 and gen["repetitions"] == 2
    assert gen["distinct_episodes"] == 1  # grid: fixed start, deterministic NPST
    for name in ("table_nervous.md", "table_nervous.csv", "table_nervous_vs_paper.md", "rows.json",
                 "heatmap_nervous.png", "qvalues_nervous_sqn.png", "losses_nervous_sqn.png"):
        assert (out / name).stat().st_size > 0
    assert "| NPST Nervous Generated SQN |" in (out / "table_nervous.md").read_text()
    assert "(14.50)" in (out / "table_nervous_vs_paper.md").read_text()  # the paper's L_content, SQN


def test_evaluate_missing_model_fails_before_any_output(tmp_path, models, capsys):
    out = tmp_path / "eval"
    rc = main(["evaluate", "--scenario", "grid", "--style", "nervous", "--arch", "dqn", "--out", str(out)])
    assert rc == 1 and "npst-robot train" in capsys.readouterr().err
    assert not out.exists()


def test_evaluate_vanilla_keeps_the_behaviour_bars(tmp_path, models, capsys):
    rc = main(["evaluate", "--scenario", "grid", "--vanilla", "--behaviour", "content", "--arch", "sqn",
               "--seeds", "1", "--json"])
    rows = json.loads(capsys.readouterr().out)
    assert rows[0]["row"] == "vanilla_content" and "bar" in rows[0]
    assert rc == (0 if rows[0]["bar"]["passed"] else 1)  # a random net fails its bar: exit 1
