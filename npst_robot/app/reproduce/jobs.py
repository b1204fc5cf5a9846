"""``npst-robot reproduce``: the paper's whole pipeline as a graph of independent jobs.

The graph is data: ``{job_id: {"fn": <name of a function in this module>,
"kwargs": {...JSON-able...}, "deps": [job ids]}}``. Each job function takes
plain keyword arguments (strings, numbers, lists) and returns a JSON-able dict
whose ``"outputs"`` lists the files it wrote; nothing else is passed between
jobs (a job reads its inputs from the files its dependencies wrote), so the
same graph can be handed to another executor (Ray) unchanged.

Jobs per scenario (ids ``<scenario>/...``):

- ``irl/<behaviour>``: MaxEnt Deep IRL for content, nervous, fall.
- ``train/<behaviour>-<arch>``: Q-learning of the nine nets (after its IRL job).
- ``npst/<style>-<arch>``: the paper's three rows for one (style, arch): vanilla
  content, vanilla style and NPST generated over ``repetitions`` seeds (after the
  content and style trainings of that arch).
- ``report``: tables, figures and report.md (after every npst job; it also runs
  when some of them failed, and lists the missing rows).

Resumable: when a job finishes, the executor writes ``jobs/<id>.json`` (its
kwargs, result and wall time) atomically, after every output. A job counts as
finished when that marker exists, was written for the same kwargs and all the
outputs it lists still exist; a job that is not finished runs again, and so
does every job downstream of it.
"""

from __future__ import annotations

import json
import os
import re
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

from npst_robot.vocab import ARCHS, BEHAVIOURS, STYLES, Arch

COST = {Arch.DRQN: 3, Arch.DQN: 2, Arch.SQN: 1}
"""Relative cost per architecture: within a wave, costlier jobs are submitted first."""


# ------------------------------------------------------------------ jobs


def job_irl(scenario: str, behaviour: str, preset: str, out_dir: str, seed: int = 0) -> dict:
    """MaxEnt Deep IRL for one behaviour; writes reward.safetensors + irl.json to ``out_dir``."""
    from npst_robot.policies.irl import META_FILE, REWARD_FILE, learn_reward, save_reward

    result = learn_reward(scenario, behaviour, preset=preset, seed=seed)
    directory = save_reward(result, Path(out_dir), overwrite=True)  # the executor decided to (re)run it
    gaps = result.feature_gap_l2
    return {"outputs": [str(directory / REWARD_FILE), str(directory / META_FILE)],
            "iterations": result.config.iterations,
            "feature_gap_first": float(gaps[0]), "feature_gap_last": float(gaps[-1])}


def job_train(scenario: str, behaviour: str, arch: str, preset: str, reward_dir: str, out_dir: str,
              seed: int = 0) -> dict:
    """Q-learning of one net on its IRL reward (``npst-robot train``'s own code path)."""
    from npst_robot.app.cli.train import train_and_save
    from npst_robot.policies.irl import load_reward
    from npst_robot.policies.qlearning import QLearningConfig

    config = QLearningConfig.from_preset(preset, scenario)
    reward = load_reward(Path(reward_dir))
    if (reward.scenario, reward.behaviour) != (scenario, behaviour):
        raise ValueError(f"{reward_dir} holds the reward of {reward.scenario}/{reward.behaviour}")
    out = Path(out_dir)
    path, result = train_and_save(scenario, behaviour, arch, config, reward, Path(reward_dir), out,
                                  preset=preset, seed=seed, overwrite=True)
    summary = {k: v for k, v in result.summary.items() if isinstance(v, (int, float, bool, str))}
    return {"outputs": [str(path), str(out / "model.json"), str(out / "curve.csv"), str(out / "curve.png")],
            "summary": summary}


def job_npst(scenario: str, style: str, arch: str, npst: dict, content_model: str, style_model: str,
             out_dir: str, repetitions: int = 10) -> dict:
    """The paper's three rows for one (scenario, style, arch); writes combo.json and log.csv.

    ``npst`` is the NPSTConfig as a dict (in the kwargs, so a changed preset [npst]
    makes the finished job stale and it runs again).
    """
    from npst_robot.app.output import to_jsonable
    from npst_robot.io import atomic_write_bytes
    from npst_robot.policies.checkpoints import load_checkpoint
    from npst_robot.policies.npst import NPSTConfig, check_pair, log_csv
    from npst_robot.policies.eval.tables import evaluate_combo

    config = NPSTConfig(**npst)
    c = load_checkpoint(Path(content_model), arch=arch, scenario=scenario, behaviour="content")
    s = load_checkpoint(Path(style_model), arch=arch, scenario=scenario, behaviour=style)
    check_pair(c.meta, s.meta)
    res = evaluate_combo(c.net, s.net, arch, scenario, style, config, repetitions=repetitions)
    out = Path(out_dir)
    atomic_write_bytes(out / "log.csv", log_csv(res.logs[0]).encode(), overwrite=True)
    doc = {"scenario": scenario, "style": style, "arch": arch, "config": config.to_dict(),
           "rows": res.rows, "visits": res.visits, "log": res.logs[0]}
    atomic_write_bytes(out / "combo.json", json.dumps(to_jsonable(doc)).encode(), overwrite=True)
    return {"outputs": [str(out / "log.csv"), str(out / "combo.json")], "rows": to_jsonable(res.rows)}


def npst_config(preset: str, scenario: str, style: str, arch: str | None = None):
    """The NPST config of a preset for one scenario, style and arch (its per-style and per-arch tables included)."""
    from npst_robot.policies.npst import NPSTConfig

    return NPSTConfig.from_preset(preset, scenario, style=style, arch=arch)


def job_report(scenarios: list, preset: str, combos: dict, out_dir: str, jobs_dir: str, repetitions: int,
               command: str = "") -> dict:
    """Tables, figures and report.md from the npst jobs' combo.json files (missing ones are listed)."""
    from npst_robot.app.cli.npst import write_evaluation
    from npst_robot.io import atomic_write_bytes

    out = Path(out_dir)
    outputs, sections, missing = [], [], []
    failures = _failures(Path(jobs_dir))
    all_rows, configs = {}, {}
    for scenario in scenarios:
        rows, visits, logs = [], {}, {}
        configs[scenario] = {}
        for job_id, path in sorted(combos[scenario].items()):
            p = Path(path)
            if not (p.exists() and marker_path(Path(jobs_dir), job_id).exists()):  # no marker: failed or not run
                missing.append((job_id, failures.get(job_id, "not run (a job it depends on failed)")))
                continue
            doc = json.loads(p.read_text())
            key = (doc["style"], doc["arch"])
            configs[scenario].setdefault(json.dumps(doc["config"]), set()).add(f"{doc['style']} {doc['arch']}")
            rows += doc["rows"]
            visits[key] = doc["visits"]
            logs[key] = doc["log"]
        all_rows[scenario] = rows
        if rows:
            sub = out / scenario
            write_evaluation(scenario, rows, visits, logs, sub, list(STYLES), list(ARCHS))
            outputs += [str(sub / "rows.json")]
        sections.append(_scenario_section(scenario, rows, out))
    text = _report_text(scenarios, preset, repetitions, command, sections, missing, all_rows, Path(jobs_dir),
                        configs)
    atomic_write_bytes(out / "report.md", text.encode(), overwrite=True)
    outputs.append(str(out / "report.md"))
    return {"outputs": outputs, "missing": [m[0] for m in missing],
            "rows": sum(len(r) for r in all_rows.values())}


# ------------------------------------------------------------------ report text


def _failures(jobs_dir: Path) -> dict:
    out = {}
    for p in sorted(jobs_dir.glob("*.failed.json")):
        try:
            doc = json.loads(p.read_text())
            out[doc["job"]] = doc["cause"]
        except (OSError, ValueError, KeyError):
            continue
    return out


def _fmt(v, digits=2) -> str:
    if v is None:
        return "---"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    return f"{v:.{digits}f}"


def claim_checks(scenario: str, rows: list[dict]) -> list[dict]:
    """The paper's qualitative claim per (style, arch), from our rows.

    Grid: nervous = more nervous moves than the content net; fall = visited cells lower
    (larger mean row) than the content net's; both = more partial wins than the style
    net. Catch: nervous = more nervous moves than the content net; fall = the paddle's
    mean position left of (smaller than) the content net's; both = more wins than the
    style net. Every scenario: L_content(generated) < L_content(vanilla style) and
    L_style(generated) < L_style(vanilla content).
    """
    by = {(r["style"], r["arch"], r["row"]): r for r in rows}
    checks = []
    for style in STYLES:
        for arch in ARCHS:
            g, c, s = (by.get((style, arch, k)) for k in ("npst_generated", "vanilla_content", "vanilla_style"))
            if g is None or c is None or s is None:
                continue
            parts = {}
            if style == "nervous":
                parts["behaviour"] = (g["nervous_moves"] > c["nervous_moves"],
                                      f"nervous moves {g['nervous_moves']} vs content {c['nervous_moves']}")
            elif scenario == "grid":
                parts["behaviour"] = (g["mean_row"] > c["mean_row"],
                                      f"mean row {g['mean_row']:.2f} vs content {c['mean_row']:.2f}")
            elif "mean_paddle" in g and "mean_paddle" in c:  # catch fall: the paddle drifts left
                parts["behaviour"] = (g["mean_paddle"] < c["mean_paddle"],
                                      f"mean paddle {g['mean_paddle']:.1f} vs content {c['mean_paddle']:.1f}")
            key = "partial_wins_pct" if scenario == "grid" else "wins_pct"
            name = "partial wins" if scenario == "grid" else "wins"
            parts["task"] = (g[key] > s[key], f"{name} {g[key]:.0f} % vs style {s[key]:.0f} %")
            parts["l_content"] = (g["l_content"] < s["l_content"],
                                  f"{g['l_content']:.3g} vs vanilla style {s['l_content']:.3g}")
            parts["l_style"] = (g["l_style"] < c["l_style"], f"{g['l_style']:.3g} vs vanilla content {c['l_style']:.3g}")
            checks.append({"style": style, "arch": arch, "parts": parts,
                           "holds": all(ok for ok, _ in parts.values())})
    return checks


def _scenario_section(scenario: str, rows: list[dict], out: Path) -> str:
    from npst_robot.policies.eval.paper_results import PAPER_TABLES
    from npst_robot.policies.eval.tables import markdown_table

    lines = [f"## {scenario}", ""]
    if not rows:
        return "\n".join(lines + ["No rows: every job of this scenario failed or was not run.", ""])
    for style in STYLES:
        srows = [r for r in rows if r["style"] == style]
        if not srows:
            continue
        lines += [f"### {scenario}, {style} style: ours (paper)", "",
                  markdown_table(srows, scenario, PAPER_TABLES.get((scenario, style))), ""]
        fig = f"{scenario}/{'heatmap' if scenario == 'grid' else 'paddle'}_{style}.png"
        lines += [f"Figure: [{fig}]({fig}); tables: `{scenario}/table_{style}.csv`, "
                  f"`{scenario}/table_{style}_vs_paper.md`.", ""]
    checks = claim_checks(scenario, rows)
    if checks:
        lines += [f"### {scenario}: the paper's claim, per (style, arch)", "",
                  "| style | arch | behaviour | task | L_content | L_style | holds |", "|---|---|---|---|---|---|---|"]
        for ch in checks:
            cells = []
            for k in ("behaviour", "task", "l_content", "l_style"):
                if k in ch["parts"]:
                    ok, text = ch["parts"][k]
                    cells.append(f"{'ok' if ok else 'FAILS'}: {text}")
                else:
                    cells.append("---")
            lines.append(f"| {ch['style']} | {ch['arch'].upper()} | " + " | ".join(cells)
                         + f" | {'yes' if ch['holds'] else 'no'} |")
        lines.append("")
    return "\n".join(lines)


def _differences(scenario: str, rows: list[dict]) -> list[str]:
    """Measured reasons our numbers differ from the paper's (one bullet each)."""
    from npst_robot.policies.eval.paper_results import paper_row

    out = []
    ls = [(r["l_style"], paper_row(scenario, r["style"], r["row"], r["arch"])) for r in rows
          if r["row"] == "vanilla_content"]
    ls = [(a, b["l_style"]) for a, b in ls if b and a is not None and b.get("l_style")]
    if ls:
        out.append(f"{scenario}: L_style of the vanilla content nets (their weight distance to the style net) is "
                   f"{min(a for a, _ in ls):.3g}-{max(a for a, _ in ls):.3g} here against the paper's "
                   f"{min(b for _, b in ls):.6g}-{max(b for _, b in ls):.6g}: our nets start from He-normal "
                   "initialisations and train for the preset's episodes, so they stay closer together; the "
                   "paper's initialisation scale is not given.")
    lc = [(r["l_content"], paper_row(scenario, r["style"], r["row"], r["arch"])) for r in rows
          if r["row"] == "vanilla_style"]
    lc = [(a, b["l_content"]) for a, b in lc if b and a is not None and b.get("l_content")]
    if lc:
        out.append(f"{scenario}: L_content of the vanilla style nets is {min(a for a, _ in lc):.3g}-"
                   f"{max(a for a, _ in lc):.3g} against {min(b for _, b in lc):.3g}-{max(b for _, b in lc):.3g}: "
                   "Q-value scales follow our reward scaling (docs/learning.md), not the paper's, so only the "
                   "ratios within a table compare.")
    gen = [r for r in rows if r["row"] == "npst_generated"]
    if scenario == "grid" and gen and all(r.get("distinct_episodes") == 1 for r in gen):
        out.append("grid: every NPST row's repetitions are one and the same episode (`distinct_episodes` = 1): "
                   "the start is fixed, acting is greedy and NPST draws no random numbers, so partial wins are "
                   "0 or 100 % and nervous moves are multiples of the repetition count; the paper's runs had "
                   "randomness we do not have (its 20 % / 80 % rows).")
    return out


def _report_text(scenarios, preset, repetitions, command, sections, missing, all_rows, jobs_dir: Path,
                 configs: dict) -> str:
    from npst_robot.policies.checkpoints import git_commit

    lines = [f"# Reproduction of the paper's tables: {', '.join(scenarios)}, preset `{preset}`", "",
             f"- command: `{command}`" if command else "- command: (library call)",
             f"- repetitions per row: {repetitions} (seeds 0..{repetitions - 1})",
             f"- code: {git_commit()}"]
    for scenario, cfgs in configs.items():  # the configs the rows were made with (from combo.json)
        for cfg, keys in sorted(cfgs.items()):
            lines.append(f"- NPST config ({scenario}, {', '.join(sorted(keys))}): {cfg}")
    lines += ["", "Cells read \"ours (paper)\"; \"---\" where the paper prints none. Nervous moves are totals "
              "over the repetitions (the paper's figures are cumulative); the other columns are means.", ""]
    if missing:
        lines += ["## Missing rows", "", "These jobs did not produce their rows (re-run the same command to "
                  "retry them; finished jobs are kept):", ""]
        lines += [f"- `{job}`: {cause}" for job, cause in missing]
        lines.append("")
    lines += sections
    lines += ["## Where we differ from the paper, and why", ""]
    bullets = []
    for scenario in scenarios:
        bullets += _differences(scenario, all_rows.get(scenario, []))
    bullets += [
        "The style step: one L-BFGS-B iteration of ||w_G - w_S|| (the paper's text) lands back on w_S and "
        "erases the content step (docs/npst.md, \"The trap\"); the presets interpolate toward w_S with a "
        "style strength eta instead (the NPST config above).",
        "Training budget: the `fast` preset trains each net for a few hundred episodes with a higher learning "
        "rate than the paper's 1e-6 (docs/learning.md); `paper` keeps the paper's numbers.",
    ]
    for scenario in scenarios:
        for ch in claim_checks(scenario, all_rows.get(scenario, [])):
            if not ch["holds"]:
                bad = [f"{k}: {t}" for k, (ok, t) in ch["parts"].items() if not ok]
                bullets.append(f"{scenario} {ch['style']} {ch['arch'].upper()}: the claim fails here ("
                               + "; ".join(bad) + ").")
    lines += [f"- {b}" for b in bullets] + [""]
    times = _job_times(jobs_dir)
    if times:
        lines += ["## Job wall times", "", "| job | wall s |", "|---|---|"]
        lines += [f"| `{j}` | {t:.1f} |" for j, t in times]
        lines.append("")
    return "\n".join(lines)


def _job_times(jobs_dir: Path) -> list[tuple[str, float]]:
    out = []
    for p in sorted(jobs_dir.glob("*.json")):
        if p.name.endswith(".failed.json"):
            continue
        try:
            doc = json.loads(p.read_text())
            out.append((doc["job"], float(doc["wall_s"])))
        except (OSError, ValueError, KeyError):
            continue
    return out


# ------------------------------------------------------------------ graph


def build_graph(scenarios, preset: str, out_dir, repetitions: int = 10, seed: int = 0, command: str = "",
                archs=ARCHS) -> dict:
    """The job graph for ``scenarios`` (a list of "grid" / "catch"), all outputs under ``out_dir``.

    ``archs`` restricts the nets and rows to some architectures (default all three).
    """
    archs = [a for a in ARCHS if a in archs]
    out = Path(out_dir).resolve()
    preset = str(Path(preset).resolve()) if str(preset).endswith(".toml") else str(preset)
    graph, combos = {}, {}
    for sc in scenarios:
        for b in BEHAVIOURS:
            graph[f"{sc}/irl/{b}"] = {"fn": "job_irl", "deps": [], "kwargs": {
                "scenario": sc, "behaviour": b, "preset": preset, "out_dir": str(out / "irl" / f"{sc}-{b}"),
                "seed": seed}}
        for b in BEHAVIOURS:
            for a in archs:
                graph[f"{sc}/train/{b}-{a}"] = {"fn": "job_train", "deps": [f"{sc}/irl/{b}"], "cost": COST[a], "kwargs": {
                    "scenario": sc, "behaviour": b, "arch": a, "preset": preset,
                    "reward_dir": str(out / "irl" / f"{sc}-{b}"), "out_dir": str(out / "train" / f"{sc}-{b}-{a}"),
                    "seed": seed}}
        combos[sc] = {}
        for st in STYLES:
            for a in archs:
                jid = f"{sc}/npst/{st}-{a}"
                d = out / "npst" / f"{sc}-{st}-{a}"
                graph[jid] = {"fn": "job_npst", "deps": [f"{sc}/train/content-{a}", f"{sc}/train/{st}-{a}"],
                              "cost": COST[a],
                              "kwargs": {"scenario": sc, "style": st, "arch": a,
                                         "npst": npst_config(preset, sc, st, a).to_dict(),
                                         "content_model": str(out / "train" / f"{sc}-content-{a}" / "model.safetensors"),
                                         "style_model": str(out / "train" / f"{sc}-{st}-{a}" / "model.safetensors"),
                                         "out_dir": str(d), "repetitions": repetitions}}
                combos[sc][jid] = str(d / "combo.json")
    graph["report"] = {"fn": "job_report", "deps": [j for sc in scenarios for j in combos[sc]],
                       "run_if_deps_fail": True,
                       "kwargs": {"scenarios": list(scenarios), "preset": preset, "combos": combos,
                                  "out_dir": str(out), "jobs_dir": str(out / "jobs"), "repetitions": repetitions,
                                  "command": command}}
    return graph


def topological_waves(graph: dict) -> list[list[str]]:
    """Jobs in waves: every job's dependencies lie in earlier waves (ids sorted within a wave)."""
    for jid, job in graph.items():
        for d in job["deps"]:
            if d not in graph:
                raise ValueError(f"job {jid} depends on unknown job {d}")
    done, waves = set(), []
    while len(done) < len(graph):
        wave = sorted(j for j, job in graph.items() if j not in done and all(d in done for d in job["deps"]))
        if not wave:
            raise ValueError("the job graph has a cycle: " + ", ".join(sorted(set(graph) - done)))
        waves.append(wave)
        done.update(wave)
    return waves


def dependents(graph: dict, roots) -> set[str]:
    """Every job downstream of ``roots`` (not including them)."""
    children = {j: [] for j in graph}
    for j, job in graph.items():
        for d in job["deps"]:
            children[d].append(j)
    out, stack = set(), list(roots)
    while stack:
        for c in children[stack.pop()]:
            if c not in out:
                out.add(c)
                stack.append(c)
    return out


def marker_path(jobs_dir: Path, job_id: str) -> Path:
    return Path(jobs_dir) / (re.sub(r"[^A-Za-z0-9_.-]", "_", job_id) + ".json")


def _failed_path(jobs_dir: Path, job_id: str) -> Path:
    return Path(jobs_dir) / (re.sub(r"[^A-Za-z0-9_.-]", "_", job_id) + ".failed.json")


def is_finished(graph: dict, job_id: str, jobs_dir: Path) -> bool:
    p = marker_path(jobs_dir, job_id)
    try:
        doc = json.loads(p.read_text())
    except (OSError, ValueError):
        return False
    if doc.get("kwargs") != graph[job_id]["kwargs"] or doc.get("fn") != graph[job_id]["fn"]:
        return False
    return all(Path(o).exists() for o in doc.get("result", {}).get("outputs", []))


def plan(graph: dict, jobs_dir: Path) -> tuple[set[str], set[str]]:
    """(jobs to run, jobs to skip): unfinished jobs and everything downstream of them run."""
    todo = {j for j in graph if not is_finished(graph, j, jobs_dir)}
    todo |= dependents(graph, todo)
    return todo, set(graph) - todo


def run_job(fn: str, kwargs: dict) -> dict:
    """Run one job by name (in a worker process: one torch thread)."""
    import torch

    torch.set_num_threads(1)
    func = globals().get(fn)
    if not (fn.startswith("job_") and callable(func)):
        raise ValueError(f"unknown job function {fn!r}")
    t0 = time.perf_counter()
    result = func(**kwargs)
    return {"result": result, "wall_s": round(time.perf_counter() - t0, 3)}


def _worker_init() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import torch

    torch.set_num_threads(1)


def run_graph(graph: dict, out_dir, workers: int = 1, log=print) -> dict:
    """Run the graph's unfinished jobs in topological waves on ``workers`` processes.

    A failed job is recorded (``jobs/<id>.failed.json``) and its dependents are not run,
    except those marked ``run_if_deps_fail`` (the report). Returns
    {jobs_total, jobs_run, jobs_skipped, failed: {id: cause}, blocked: [ids], wall_s}.
    """
    import multiprocessing

    from npst_robot.io import atomic_write_bytes

    t0 = time.perf_counter()
    jobs_dir = Path(out_dir) / "jobs"
    jobs_dir.mkdir(parents=True, exist_ok=True)
    waves = topological_waves(graph)
    todo, skipped = plan(graph, jobs_dir)
    if skipped:
        log(f"skipped {len(skipped)} finished jobs")
    failed, blocked, ran = {}, [], 0
    n_todo = len(todo)
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=max(1, workers), mp_context=ctx, initializer=_worker_init) as pool:
        for i, wave in enumerate(waves):
            runnable = []
            for j in wave:
                if j not in todo:
                    continue
                bad = [d for d in graph[j]["deps"] if d in failed or d in blocked]
                if bad and not graph[j].get("run_if_deps_fail"):
                    blocked.append(j)
                    log(f"blocked {j}: depends on failed {', '.join(bad)}")
                    continue
                runnable.append(j)
            if not runnable:
                continue
            runnable.sort(key=lambda j: -graph[j].get("cost", 0))
            log(f"wave {i + 1}/{len(waves)}: {len(runnable)} jobs")
            futures = {}
            for j in runnable:
                marker_path(jobs_dir, j).unlink(missing_ok=True)
                log(f"start {j}")
                futures[pool.submit(run_job, graph[j]["fn"], graph[j]["kwargs"])] = j
            pending = set(futures)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    j = futures[fut]
                    ran += 1
                    try:
                        out = fut.result()
                    except Exception as exc:  # noqa: BLE001 - any job failure is reported, others go on
                        cause = f"{type(exc).__name__}: {exc}"
                        failed[j] = cause
                        tb = "".join(traceback.format_exception(exc))
                        atomic_write_bytes(_failed_path(jobs_dir, j), json.dumps(
                            {"job": j, "cause": cause, "traceback": tb}, indent=1).encode(), overwrite=True)
                        log(f"FAILED {j} ({ran}/{n_todo}): {cause}")
                        continue
                    doc = {"job": j, "fn": graph[j]["fn"], "kwargs": graph[j]["kwargs"], **out}
                    atomic_write_bytes(marker_path(jobs_dir, j), (json.dumps(doc, indent=1) + "\n").encode(),
                                       overwrite=True)
                    _failed_path(jobs_dir, j).unlink(missing_ok=True)
                    log(f"done {j} ({ran}/{n_todo}, {out['wall_s']:.1f} s)")
    return {"jobs_total": len(graph), "jobs_run": ran, "jobs_skipped": len(skipped), "failed": failed,
            "blocked": blocked, "wall_s": round(time.perf_counter() - t0, 3)}
