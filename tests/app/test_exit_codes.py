"""One exit-code convention for every command (0 ok, 1 failed, 2 bad usage, 130 interrupted), table-driven.

Each case runs ``npst-robot`` in-process twice: as typed, and with ``--json``, where stdout
must hold exactly one JSON document, on a failure ``{"error": {"kind", "message"}}``.
No case may end in a traceback, and the cases that must fail before any work leave
nothing behind.
"""

from __future__ import annotations

import io
import json
import shutil

import pytest

from npst_robot.app.cli.main import main
from npst_robot.paths import config_dir, demos_dir

GRID_DEMO = demos_dir() / "grid" / "content" / "episode_000.json"
TRAIN = ["train", "--scenario", "grid", "--behaviour", "content", "--arch", "dqn"]
IRL = ["irl", "--scenario", "grid", "--behaviour", "content"]
TRANSFER = ["transfer", "--scenario", "grid", "--style", "nervous", "--arch", "dqn"]
EVALUATE = ["evaluate", "--scenario", "grid", "--style", "nervous", "--arch", "dqn"]
RECORD = ["record", "--scenario", "grid", "--behaviour", "fall"]


@pytest.fixture
def where(tmp_path):
    """Paths the cases use: a file (so ``<file>/out`` can never be created), bad TOMLs, a NaN demo."""
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder\n")
    bad_robot = tmp_path / "robot.toml"
    bad_robot.write_text((config_dir() / "robot" / "teo_right_arm.toml").read_text()
                         .replace("max_deg = 22.4", 'max_deg = "lots"'))
    not_toml = tmp_path / "not.toml"
    not_toml.write_text("this = = not toml\n")
    bad_preset = tmp_path / "eps.toml"
    bad_preset.write_text('extends = "fast"\n[qlearning.grid]\nepsilon_end = 3.0\n')
    existing = tmp_path / "existing"
    existing.mkdir()
    (existing / "reward.safetensors").write_bytes(b"x")
    nan_dir = tmp_path / "nan" / "grid" / "content"
    nan_dir.mkdir(parents=True)
    doc = json.loads(GRID_DEMO.read_text())
    doc["episode"]["rewards"][0] = float("nan")
    (nan_dir / "episode_000.json").write_text(json.dumps(doc))  # NaN: valid Python JSON, not valid data
    return {"out": str(blocker / "out"), "robot": str(bad_robot), "not_toml": str(not_toml),
            "eps": str(bad_preset), "existing": str(existing), "nan": str(tmp_path / "nan"),
            "grid_demo": str(GRID_DEMO), "tmp": tmp_path}


# (id, argv with {placeholders}, stdin text or None for a closed stdin or "" for none given, exit status)
CASES = [
    ("demos-list", ["demos", "list"], "", 0),
    ("env-play", ["env", "play", "--policy", "keys", "--keys", "3333", "--quiet"], "", 0),
    ("demos-show-missing", ["demos", "show", "{tmp}/nope.json"], "", 1),
    ("demos-show-nan", ["demos", "show", "{nan}/grid/content/episode_000.json"], "", 1),
    ("demos-validate-nan", ["demos", "validate", "{nan}", "--no-replay"], "", 1),
    ("env-play-nan", ["env", "play", "--policy", "demo", "--demo", "{nan}/grid/content/episode_000.json"], "", 1),
    ("env-play-wrong-scenario", ["env", "play", "--scenario", "catch", "--demo", "{grid_demo}"], "", 2),
    ("argparse", ["train", "--scenario", "nope", "--behaviour", "content", "--arch", "dqn"], "", 2),
    ("train-unknown-preset", [*TRAIN, "--preset", "nosuch"], "", 2),
    ("train-bad-epsilon", [*TRAIN, "--preset", "{eps}"], "", 2),
    ("irl-unknown-preset-before-exists", [*IRL, "--preset", "nosuch", "--out", "{existing}"], "", 2),
    ("irl-exists", [*IRL, "--out", "{existing}"], "", 1),
    ("irl-nan-demo", [*IRL, "--demos", "{nan}", "--out", "{tmp}/irl"], "", 1),
    ("transfer-unknown-preset", [*TRANSFER, "--preset", "nosuch"], "", 2),
    ("evaluate-unknown-preset", [*EVALUATE, "--preset", "nosuch"], "", 2),
    ("reproduce-unknown-preset", ["reproduce", "--scenario", "grid", "--preset", "nosuch"], "", 2),
    ("run-unknown-preset", ["run", "--style", "nervous", "--preset", "nosuch"], "", 2),
    ("train-unwritable", [*TRAIN, "--out", "{out}"], "", 1),
    ("irl-unwritable", [*IRL, "--out", "{out}"], "", 1),
    ("transfer-unwritable", [*TRANSFER, "--out", "{out}"], "", 1),
    ("evaluate-unwritable", [*EVALUATE, "--out", "{out}"], "", 1),
    ("reproduce-unwritable", ["reproduce", "--scenario", "grid", "--out", "{out}"], "", 1),
    ("run-unwritable", ["run", "--style", "nervous", "--out", "{out}"], "", 1),
    ("record-unwritable", [*RECORD, "--out", "{out}"], "s\n", 1),
    ("record-stdin-closed", [*RECORD, "--out", "{tmp}/rec"], None, 2),
    ("hil-robot-not-a-number", ["hil", "check", "--robot-config", "{robot}"], "", 2),
    ("hil-robot-not-toml", ["hil", "check", "--robot-config", "{not_toml}"], "", 2),
    ("hil-bad-step", ["hil", "track", "--step-deg", "90"], "", 2),
    ("run-robot-not-a-number", ["run", "--style", "nervous", "--robot-config", "{robot}"], "", 2),
    ("record-robot-not-toml", [*RECORD, "--backend", "sim", "--robot-config", "{not_toml}", "--out", "{tmp}/r"],
     "s\n", 2),
    ("strength-unknown-preset", ["strength", "--preset", "nosuch"], "", 2),
    ("strength-bad-keep-task", ["strength", "--keep-task", "2"], "", 2),
    ("strength-unwritable", ["strength", "--style", "nervous", "--arch", "sqn", "--shipped", "--out", "{out}"], "", 1),
    ("run-bad-strength", ["run", "--style", "nervous", "--strength", "0"], "", 2),
    ("reproduce-too-many-seeds", ["reproduce", "--scenario", "grid", "--seeds", "0-5000", "--dry-run"], "", 2),
    ("tui-no-terminal", ["tui"], "", 2),
]
# a device this machine lacks is bad environment (2) on every command that takes --device
if not __import__("torch").cuda.is_available():
    CASES += [(f"{argv[0]}-no-cuda", [*argv, "--device", "cuda", "--out", "{tmp}/dev"], "", 2) for argv in (
        TRAIN, IRL, TRANSFER, EVALUATE, ["reproduce", "--scenario", "grid"], ["run", "--style", "fall"],
        ["strength", "--style", "fall"])]


def _argv(argv, where):
    return [a.format(**where) for a in argv]


def _run(argv, stdin, monkeypatch):
    monkeypatch.setattr("sys.stdin", None if stdin is None else io.StringIO(stdin))
    try:
        return main(argv)
    except SystemExit as exc:  # argparse
        return exc.code


@pytest.mark.parametrize("json_flag", [False, True], ids=["text", "json"])
@pytest.mark.parametrize("name,argv,stdin,code", CASES, ids=[c[0] for c in CASES])
def test_exit_status_and_json_error_document(name, argv, stdin, code, json_flag, where, monkeypatch, capsys):
    args = _argv(argv, where) + (["--json"] if json_flag else [])
    assert _run(args, stdin, monkeypatch) == code
    out, err = capsys.readouterr()
    assert "Traceback" not in err and "Traceback" not in out
    if code:
        assert "error" in err
    if json_flag:
        doc = json.loads(out)  # exactly one document
        if code and name != "demos-validate-nan":  # validate's report is its document
            assert set(doc) == {"error"} and doc["error"]["kind"] and doc["error"]["message"]
            assert doc["error"]["exit_code"] == code
    if name.endswith("unwritable"):
        assert not (where["tmp"] / "a-file").is_dir()


def test_errors_name_the_file_the_table_and_the_key(where, monkeypatch, capsys):
    assert _run(["hil", "check", "--robot-config", where["robot"]], "", monkeypatch) == 2
    err = capsys.readouterr().err
    assert where["robot"] in err and "[[joints]] #1 (joint SagittalRightShoulder)" in err and "max_deg" in err
    assert _run([*TRAIN, "--preset", where["eps"]], "", monkeypatch) == 2
    err = capsys.readouterr().err
    assert where["eps"] in err and "qlearning.grid.epsilon_end must be <= 1" in err
    assert _run([*IRL, "--demos", where["nan"], "--out", str(where["tmp"] / "irl")], "", monkeypatch) == 1
    err = capsys.readouterr().err
    assert "episode_000.json" in err and "episode.rewards[0]" in err and "NaN" in err


def test_interrupt_is_130_and_an_unexpected_error_is_one_line(monkeypatch, capsys):
    import npst_robot.app.cli.demos as demos

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(demos, "list_demo_sets", interrupted)
    assert main(["demos", "list", "--json"]) == 130
    out, err = capsys.readouterr()
    assert json.loads(out)["error"]["kind"] == "interrupted" and "interrupted" in err

    def broken(*a, **k):
        raise RuntimeError("something odd")

    monkeypatch.setattr(demos, "list_demo_sets", broken)
    monkeypatch.delenv("NPST_ROBOT_DEBUG", raising=False)
    assert main(["demos", "list", "--json"]) == 1
    out, err = capsys.readouterr()
    assert json.loads(out)["error"] == {"kind": "RuntimeError", "exit_code": 1,
                                        "message": json.loads(out)["error"]["message"]}
    assert "something odd" in err and "Traceback" not in err


def test_nothing_is_created_by_a_refused_command(tmp_path, monkeypatch, capsys):
    out = tmp_path / "irl"
    assert _run([*IRL, "--preset", "nosuch", "--out", str(out)], "", monkeypatch) == 2
    assert not out.exists()
    shutil.rmtree(tmp_path, ignore_errors=True)


@pytest.mark.parametrize("argv, words", [
    (["evaluate", "--scenario", "grid", "--repetitions", "1000000000000"], "--repetitions must be between 1 and 10,000"),
    (["reproduce", "--scenario", "grid", "--jobs", "100000", "--dry-run"], "--jobs must be between 1 and 256"),
    (["sweep", "--grid", "eta=0.1", "--repetitions", "0"], "--repetitions must be between 1 and 10,000"),
    (["train", "--scenario", "grid", "--behaviour", "fall", "--arch", "sqn", "--episodes", "99999999999"],
     "--episodes must be between 1 and 1,000,000"),
    (["hil", "latency", "--ticks", "10000000000"], "--ticks must be between 1 and 10,000,000"),
    (["evaluate", "--scenario", "grid", "--vanilla", "--seeds", "x"], "--seeds must be an integer"),
])
def test_counts_are_bounded_before_anything_is_built(argv, words, monkeypatch, capsys):
    """A count too large for its work is refused by the parser, with the bound, before any allocation."""
    assert _run(argv, "", monkeypatch) == 2
    assert words in capsys.readouterr().err


class _CtrlC:
    """A stand-in that raises KeyboardInterrupt when called: Ctrl-C in the middle of a command's work."""

    def __call__(self, *a, **k):
        raise KeyboardInterrupt


class _KeysThenCtrlC(io.StringIO):
    def readline(self, *a):
        raise KeyboardInterrupt


# (id, argv, the function a Ctrl-C lands in): every command ends with exit status 130, no traceback
INTERRUPTS = [
    ("demos-validate", ["demos", "validate", "--no-replay"], "npst_robot.app.cli.demos.load_episode"),
    ("irl", [*IRL, "--out", "{tmp}/irl"], "npst_robot.app.cli.irl.learn_reward"),
    ("train", [*TRAIN, "--out", "{tmp}/train"], "npst_robot.policies.qlearning.train_qnet"),
    ("transfer", [*TRANSFER, "--shipped", "--out", "{tmp}/t"], "npst_robot.policies.npst.npst_transfer"),
    ("evaluate", [*EVALUATE, "--shipped", "--out", "{tmp}/e"], "npst_robot.policies.eval.tables.evaluate_combo"),
    ("strength", ["strength", "--style", "nervous", "--arch", "sqn", "--shipped", "--out", "{tmp}/s"],
     "npst_robot.policies.strength.resolve_strength"),
    ("reproduce", ["reproduce", "--scenario", "grid", "--out", "{tmp}/r"], "npst_robot.app.reproduce.jobs.run_graph"),
    ("sweep", ["sweep", "--grid", "content_ratio=0.2", "--out", "{tmp}/sw"], "npst_robot.app.reproduce.graph.run_graph"),
    ("run", ["run", "--style", "nervous", "--shipped", "--out", "{tmp}/run"], "npst_robot.policies.npst.npst_transfer"),
    ("replay", ["replay", "{grid_demo}", "--backend", "sim"], "npst_robot.app.pipeline.replay.open_rig"),
    ("hil", ["hil", "check", "--backend", "sim"], "npst_robot.app.cli.hil.run_check"),
    ("env-play", ["env", "play", "--policy", "keys", "--keys", "3333", "--quiet"], "npst_robot.app.cli.env.make_env"),
]


@pytest.mark.parametrize("name,argv,target", INTERRUPTS, ids=[c[0] for c in INTERRUPTS])
def test_ctrl_c_exits_130_on_every_command(name, argv, target, where, monkeypatch, capsys):
    monkeypatch.setattr(target, _CtrlC())
    assert _run(_argv(argv, where), "", monkeypatch) == 130
    out, err = capsys.readouterr()
    assert "Traceback" not in err + out and "interrupted" in err


def test_ctrl_c_while_recording_exits_130(where, monkeypatch, capsys):
    monkeypatch.setattr("sys.stdin", _KeysThenCtrlC(""))
    assert main([*RECORD, "--out", str(where["tmp"] / "rec")]) == 130
    assert "interrupted" in capsys.readouterr().err


@pytest.mark.parametrize("argv,stdin", [
    (["run", "--style", "nervous"], ""),
    (["hil", "check"], ""),
    (["replay", "{grid_demo}"], ""),
    ([*RECORD, "--out", "{tmp}/rec"], "s\n"),
], ids=["run", "hil", "replay", "record"])
def test_a_backend_whose_software_is_missing_is_bad_environment(argv, stdin, tmp_path, monkeypatch, capsys):
    """A package this machine lacks is exit status 2 on every arm command, with the install hint,
    before anything is built or written."""
    from npst_robot.drivers.registry import BACKENDS

    monkeypatch.setitem(BACKENDS, "absent", "npst_robot.drivers.no_such_backend:Arm")
    where = {"tmp": str(tmp_path), "grid_demo": str(demos_dir() / "grid" / "fall" / "episode_000.json")}
    code = _run([*_argv(argv, where), "--backend", "absent", "--json"], stdin, monkeypatch)
    out = capsys.readouterr().out
    assert code == 2, out
    doc = json.loads(out)["error"]
    assert doc["kind"] == "environment" and "the absent arm backend is not available" in doc["message"]
    assert not (tmp_path / "rec").exists()
