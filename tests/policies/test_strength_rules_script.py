"""scripts/strength_rules.py: each choice rule's pick scored against a sweep of every candidate."""

import csv
import json
import runpy
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "strength_rules.py"


def _main(argv):
    return runpy.run_path(str(SCRIPT))["main"](argv)


def _frontier(rates, scores, target):
    return [{"value": v, "task_rate": r, "style_score": s, "meets_target": r >= target}
            for v, r, s in zip((0.05, 0.1, 0.2, 0.3, 0.45), rates, scores)]


def _combo(root: Path, seed: int, style: str, arch: str, frontier, target: float):
    d = root / f"seed-{seed}" / "npst" / f"grid-{style}-{arch}"
    d.mkdir(parents=True)
    strength = {"knob": "content_ratio", "value": 0.45, "source": "rule", "target": target, "task_rate": 0.8,
                "style_score": 9.0, "target_met": True, "content_style_score": 0.5, "frontier": frontier,
                "validation": {"episodes": 10}, "reason": "r", "key": f"k{seed}{style}{arch}"}
    rows = [{"row": "vanilla_content"}, {"row": "npst_generated", "strength": strength}]
    (d / "combo.json").write_text(json.dumps({"style": style, "arch": arch, "rows": rows}))


def test_each_rule_is_scored_on_the_claim_at_its_pick(tmp_path, capsys):
    dev, sweep = tmp_path / "dev", tmp_path / "sweep"
    # seed 1 nervous dqn: the validation says 0.45 keeps the task (most style), the evaluation disagrees;
    # the preset's 0.3 passes validation and holds
    _combo(dev, 1, "nervous", "dqn", _frontier([1.0, 1.0, 0.9, 0.8, 0.8], [1, 2, 3, 8, 14], 0.8), 0.8)
    # seed 1 fall sqn: 0.3 fails validation; 0.2 is nearest and holds; 0.05 has the highest rate and fails
    _combo(dev, 1, "fall", "sqn", _frontier([1.0, 0.9, 0.9, 0.5, 0.8], [8, 9, 10, 11, 12], 0.8), 0.8)
    holds = {("nervous", "dqn"): {0.05: False, 0.1: False, 0.2: True, 0.3: True, 0.45: False},
             ("fall", "sqn"): {0.05: False, 0.1: True, 0.2: True, 0.3: False, 0.45: True}}
    sweep.mkdir()
    with (sweep / "sweep.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["setting", "content_ratio", "style", "arch", "seed", "holds",
                                           "generated_partial_wins_pct"])
        w.writeheader()
        for (style, arch), by in holds.items():
            for v, h in by.items():
                w.writerow({"setting": f"content_ratio={v}", "content_ratio": v, "style": style, "arch": arch,
                            "seed": 1, "holds": h, "generated_partial_wins_pct": 90 if h else 30})
    assert _main(["--sweep", str(sweep), "--frontiers", str(dev), "--out", str(tmp_path / "r")]) == 0
    out = capsys.readouterr().out
    result = json.loads((tmp_path / "r" / "strength_rules.json").read_text())
    picks = {(p["style"], p["arch"]): p["picks"] for p in result["pairs"]}
    assert picks[("nervous", "dqn")] == {"most_style": 0.45, "preset_first": 0.3, "most_task": 0.1, "margin": 0.2}
    assert picks[("fall", "sqn")] == {"most_style": 0.45, "preset_first": 0.2, "most_task": 0.05, "margin": 0.2}
    t = result["tally"]
    assert (t["most_style"]["holds"], t["preset_first"]["holds"], t["most_task"]["holds"], t["margin"]["holds"]) \
        == (1, 2, 0, 2)
    assert t["fixed 0.3"] == {"holds": 1, "scored": 2} and t["any candidate"]["holds"] == 2
    assert "| preset_first | 2 / 2 |" in out and (tmp_path / "r" / "strength_rules.md").exists()
