"""``npst-robot replay``: a recorded arm episode and a run's trace reproduce their cells on sim."""

import json

from npst_robot.app.cli.main import main
from npst_robot.app.recorder import EpisodeRecorder


def _record_on_sim(tmp_path, actions):
    from npst_robot.app.pipeline.embodied import open_embodied

    env = open_embodied()
    try:
        rec = EpisodeRecorder("grid", "fall", 0, env=env, extra={"backend": "sim"})
        rec.reset()
        for a in actions:
            rec.step(a)
        return rec.save(directory=tmp_path, interrupted=True)
    finally:
        env.stop_arm()
        env.close()


def test_replay_reproduces_a_recorded_arm_episode_on_sim(tmp_path, capsys):
    path = _record_on_sim(tmp_path, [1, 1, 3, 0])
    assert main(["replay", str(path), "--backend", "sim", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["kind"] == "demo" and doc["steps"] == doc["recorded_steps"] == 4 and doc["all_match"]
    assert doc["reached_cells"] == [[9, 0], [10, 0], [10, 1], [9, 1]] == doc["recorded_cells"]


def test_replay_reports_a_mismatch_and_exits_1(tmp_path, capsys):
    trace = tmp_path / "trace.csv"
    trace.write_text("step,action,reached_row,reached_col\n1,3,8,1\n2,3,8,5\n")
    assert main(["replay", str(tmp_path), "--backend", "sim", "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["kind"] == "run" and doc["matches"] == 1
    assert doc["mismatches"] == [{"step": 2, "reached": [8, 2], "recorded": [8, 5]}]


def test_replay_names_the_bad_file_and_field(tmp_path, capsys):
    bad = tmp_path / "trace.csv"
    bad.write_text("step,action\n1,3\n")
    assert main(["replay", str(bad)]) == 1
    err = capsys.readouterr().err
    assert str(bad) in err and "reached_row" in err
    assert main(["replay", str(tmp_path / "missing.json")]) == 1
    assert "no such file" in capsys.readouterr().err


def test_a_trace_cut_mid_row_or_short_of_its_summary_is_refused(tmp_path, capsys):
    """A run's trace.csv cut off (a full disk, a crash) is not replayed as if it were the whole run."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "summary.json").write_text(json.dumps({"steps": 3}))
    header = "step,action,reached_row,reached_col,tool_x\n"
    (run / "trace.csv").write_text(header + "1,3,8,1,0.1\n2,3,8,2,0.2\n3,3,8,3")  # the last row cut off
    assert main(["replay", str(run), "--backend", "sim"]) == 1
    err = capsys.readouterr().err
    assert "row 3 has 4 of the header's 5 fields" in err and "cut off" in err
    (run / "trace.csv").write_text(header + "1,3,8,1,0.1\n2,3,8,2,0.2\n")  # whole rows, one missing
    assert main(["replay", str(run), "--backend", "sim"]) == 1
    err = capsys.readouterr().err
    assert "2 rows, but summary.json says the run took 3 steps" in err
    (run / "trace.csv").write_text(header + "1,3,8,1,0.1\n2,3,8,2,0.2\n3,3,8,3,0.3\n")
    assert main(["replay", str(run), "--backend", "sim", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["steps"] == 3
