"""scripts/keep_rule_study.py: the keep rules applied to recorded checks."""

import json
import runpy
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "keep_rule_study.py"


def _main(argv):
    return runpy.run_path(str(SCRIPT))["main"](argv)


def _check(episode, won):
    return {"episode": episode, "wins": [1] * won + [0] * (40 - won)}


def test_rules_on_a_recorded_run(tmp_path, capsys):
    """Checks at 82.5 %, 87.5 %, 77.5 % in training, then 90 %, 95 %, 85 % after it; bar columns 0-9 always won."""
    wins = [33, 35, 31, 36, 38, 34] + [34] * 14
    run = {"seed": 7, "arch": "sqn", "training_end": 59, "bar_columns": list(range(10)), "seconds": 1.0,
           "checks": [_check(19 + 20 * i, w) for i, w in enumerate(wins)]}
    path = tmp_path / "run.json"
    path.write_text(json.dumps(run))
    assert _main(["rules", str(path), "--json"]) == 0
    rows = {k: v[0] for k, v in json.loads(capsys.readouterr().out)["rules"].items()}
    assert (rows["R0"]["episode"], rows["R0"]["more_episodes"]) == (39, 0)   # the latest passing check
    assert (rows["R1"]["columns_pct"], rows["R1"]["episode"]) == (87.5, 39)  # the best training check
    assert (rows["R2"]["columns_pct"], rows["R2"]["more_episodes"]) == (95.0, 200)
    assert (rows["R3"]["columns_pct"], rows["R3"]["more_episodes"]) == (90.0, 20)  # stops at the first >= 90
    assert (rows["R4"]["columns_pct"], rows["R4"]["more_episodes"]) == (95.0, 340)
    assert all(r["bar_pct"] == 100.0 for r in rows.values())
    run["checks"][1]["wins"] = [0] * 10 + [1] * 30   # 75 % overall, but none of the bar's columns
    path.write_text(json.dumps(run))
    _main(["rules", str(path), "--json"])
    rows = {k: v[0] for k, v in json.loads(capsys.readouterr().out)["rules"].items()}
    assert rows["R0"]["episode"] == 19 and rows["R0"]["bar_pct"] == 100.0


def test_train_refuses_to_replace_a_run(tmp_path, capsys):
    out = tmp_path / "run.json"
    out.write_text("{}")
    assert _main(["train", "--seed", "0", "--reward", str(tmp_path), "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err and out.read_text() == "{}"
