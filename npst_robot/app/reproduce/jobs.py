"""``npst-robot reproduce``: the paper's whole pipeline as a graph of independent jobs.

The graph is data (app/reproduce/graph.py runs it): ``{job_id: {"fn": <name of a
function in this module>, "kwargs": {...JSON-able...}, "deps": [job ids]}}``. Each
job function takes plain keyword arguments (strings, numbers, lists) and returns a
JSON-able dict whose ``"outputs"`` lists the files it wrote; nothing else is passed
between jobs (a job reads its inputs from the files its dependencies wrote), so the
same graph runs unchanged on either executor (app/reproduce/executors.py: local
processes, or Ray).

Jobs per scenario (ids ``<scenario>/...``):

- ``irl/<behaviour>``: MaxEnt Deep IRL for content and each style (nervous and fall by
  default; ``--style`` takes any registered style, learned from its registered demos on its
  own latent, or on the generic one for every style with ``--latent generic``).
- ``train/<behaviour>-<arch>``: Q-learning of the nine nets (after its IRL job).
- ``bar/<behaviour>-<arch>``: each trained net's behaviour bar (greedy episodes; after
  its training, and for grid fall after the content net's of that arch too: its bar
  compares with it). A separate job, so the train jobs' inputs stay as they were and
  existing folders resume without retraining.
- ``npst/<style>-<arch>``: the paper's three rows for one (style, arch): vanilla
  content, vanilla style and NPST generated over ``repetitions`` seeds (after the
  content and style trainings of that arch), each row with the learned style score of
  the seed's own style and content rewards (policies/style_score.py), which is the style
  side of the claim and of the strength rule for a style without a paper counter.
- ``report``: tables, figures, report.md and claims.json (the scored claims and the
  bars, app/reproduce/scoring.py; after every npst and bar job; it also runs when some
  of them failed, and lists the missing rows).

:func:`build_seeds_graph` is one graph for several training seeds: each seed's jobs as
above under ``<out>/seed-<N>/`` (ids ``seed-<N>/<id>``, markers in ``seed-<N>/jobs/``).

Resumable: see app/reproduce/graph.py (finished jobs are skipped, a job whose
output is gone runs again with everything downstream of it).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from npst_robot.app.reproduce.graph import (dependents, failures, is_finished, marker_path, plan,
                                           run_graph as run_job_graph, topological_waves)
from npst_robot.app.pipeline.evaluate import evaluation_config
from npst_robot.app.reproduce.claims import claim_checks
from npst_robot.app.reproduce.report import report_text, scenario_section
from npst_robot.app.reproduce.scoring import CLAIMS_FILE, bar_entry, claim_json, scored_claims
from npst_robot.vocab import ARCHS, STYLES, Arch, behaviours_with, paper_first

__all__ = ["COST", "build_graph", "build_seeds_graph", "run_graph", "run_job", "job_irl", "job_train", "job_bar",
           "job_npst", "job_report", "seed_dir", "CLAIMS_FILE",
           "npst_config", "ARCHS", "STYLES",
           # re-exported: the graph's and the report's public names, where callers found them before
           "claim_checks", "dependents", "is_finished", "marker_path", "plan", "topological_waves"]

COST = {Arch.DRQN: 3, Arch.DQN: 2, Arch.SQN: 1}
"""Relative cost per architecture: within a wave, costlier jobs are submitted first."""


# ------------------------------------------------------------------ jobs


def job_irl(scenario: str, behaviour: str, preset: str, out_dir: str, seed: int = 0, latent: str | None = None,
            demos_root: str | None = None) -> dict:
    """MaxEnt Deep IRL for one behaviour; writes reward.safetensors + irl.json to ``out_dir``.

    ``latent``: "paper" or "generic" (None: the style's registered latent); ``demos_root``: where a
    user style's demos are (None: the shipped data/demos/)."""
    from npst_robot.policies.irl import META_FILE, REWARD_FILE, learn_reward, save_reward

    result = learn_reward(scenario, behaviour, preset=preset, seed=seed, latent=latent, demos_root=demos_root)
    directory = save_reward(result, Path(out_dir), overwrite=True)  # the executor decided to (re)run it
    gaps = result.feature_gap_l2
    return {"outputs": [str(directory / REWARD_FILE), str(directory / META_FILE)],
            "iterations": result.config.iterations,
            "feature_gap_first": float(gaps[0]), "feature_gap_last": float(gaps[-1])}


def job_train(scenario: str, behaviour: str, arch: str, preset: str, reward_dir: str, out_dir: str,
              seed: int = 0, compute: dict | None = None) -> dict:
    """Q-learning of one net on its IRL reward (``npst-robot train``'s own code path).

    ``compute``: --device / --precision given to ``reproduce`` (else the preset's [device]).
    """
    from npst_robot.app.pipeline.train import train_and_save
    from npst_robot.policies.compute import ComputeConfig
    from npst_robot.policies.irl import load_reward
    from npst_robot.policies.qlearning import QLearningConfig

    config = QLearningConfig.from_preset(preset, scenario, arch)
    compute_config = ComputeConfig.from_preset(preset, scenario, **(compute or {}))
    reward = load_reward(Path(reward_dir))
    if (reward.scenario, reward.behaviour) != (scenario, behaviour):
        raise ValueError(f"{reward_dir} holds the reward of {reward.scenario}/{reward.behaviour}")
    out = Path(out_dir)
    path, result = train_and_save(scenario, behaviour, arch, config, reward, Path(reward_dir), out,
                                  preset=preset, seed=seed, overwrite=True, compute=compute_config)
    summary = {k: v for k, v in result.summary.items() if isinstance(v, (int, float, bool, str))}
    return {"outputs": [str(path), str(out / "model.json"), str(out / "curve.csv"), str(out / "curve.png")],
            "summary": summary}


def job_bar(scenario: str, behaviour: str, arch: str, model: str, out: str, content_model: str | None = None,
            episodes: int = 10) -> dict:
    """One trained net's behaviour bar (app/pipeline/train.behaviour_bar, as ``npst-robot train``); writes ``out``."""
    from npst_robot.app.pipeline.train import behaviour_bar
    from npst_robot.io import atomic_write_bytes, to_jsonable
    from npst_robot.policies.checkpoints import load_checkpoint

    ckpt = load_checkpoint(Path(model), arch=arch, scenario=scenario, behaviour=behaviour)
    metrics, bar = behaviour_bar(scenario, behaviour, arch, ckpt.net,
                                 content_model=Path(content_model) if content_model else None, episodes=episodes)
    doc = to_jsonable({"scenario": scenario, "behaviour": behaviour, "arch": arch, "model": model,
                       "bar": bar, "metrics": metrics})
    atomic_write_bytes(Path(out), (json.dumps(doc, indent=1) + "\n").encode(), overwrite=True)
    return {"outputs": [out], "bar": doc["bar"], "metrics": doc["metrics"]}


def job_npst(scenario: str, style: str, arch: str, npst: dict, content_model: str, style_model: str,
             out_dir: str, repetitions: int = 10, evaluation: dict | None = None,
             strength: dict | None = None, style_reward_dir: str | None = None,
             content_reward_dir: str | None = None) -> dict:
    """The paper's three rows for one (scenario, style, arch); writes combo.json and log.csv.

    ``npst`` is the NPSTConfig as a dict (in the kwargs, so a changed preset [npst]
    makes the finished job stale and it runs again); ``evaluation`` the preset's
    EvaluationConfig when it varies the episodes (None: deterministic rows);
    ``strength`` how the style strength is set (:func:`strength_kwargs`; None: ``npst`` as it
    stands): the choice, its validation rates and its frontier are kept in the generated row.
    ``style_reward_dir`` and ``content_reward_dir``: the seed's own rewards, which score every row
    (``style_score``) and, for a style without a paper counter, the strength rule's style side.
    """
    from npst_robot.io import atomic_write_bytes, to_jsonable
    from npst_robot.policies.checkpoints import load_checkpoint
    from npst_robot.policies.npst import NPSTConfig, check_pair, log_csv
    from npst_robot.policies.eval.tables import EvaluationConfig, evaluate_combo
    from npst_robot.app.pipeline.evaluate import mark_strength

    config = NPSTConfig(**npst)
    c = load_checkpoint(Path(content_model), arch=arch, scenario=scenario, behaviour="content")
    s = load_checkpoint(Path(style_model), arch=arch, scenario=scenario, behaviour=style)
    check_pair(c.meta, s.meta)
    scorer = None
    if style_reward_dir and content_reward_dir:
        from npst_robot.policies.style_score import scorer_from_dirs

        scorer = scorer_from_dirs(Path(style_reward_dir), Path(content_reward_dir))
    choice = None if strength is None else strength_choice(strength, c, s, arch, scenario, style, config, scorer)
    if choice is not None:
        config = choice.apply(config)
    res = evaluate_combo(c.net, s.net, arch, scenario, style, config, repetitions=repetitions,
                         evaluation=EvaluationConfig(**evaluation) if evaluation else None, scorer=scorer)
    if choice is not None:
        mark_strength(res.rows, choice)
    out = Path(out_dir)
    atomic_write_bytes(out / "log.csv", log_csv(res.logs[0]).encode(), overwrite=True)
    doc = {"scenario": scenario, "style": style, "arch": arch, "config": config.to_dict(),
           "rows": res.rows, "visits": res.visits, "log": res.logs[0]}
    atomic_write_bytes(out / "combo.json", json.dumps(to_jsonable(doc)).encode(), overwrite=True)
    return {"outputs": [str(out / "log.csv"), str(out / "combo.json")], "rows": to_jsonable(res.rows)}


def strength_kwargs(preset: str, scenario: str, manual: float | None = None,
                    keep_task: float | None = None) -> dict:
    """The ``strength`` kwargs of an NPST job: ``{"manual": value}`` (``--strength``), else
    ``{"rule": StrengthConfig as a dict}`` (the preset's [strength], ``--keep-task`` on top). In the
    kwargs, so a changed rule makes finished jobs stale and they run again."""
    from npst_robot.policies.strength import StrengthConfig

    if manual is not None:
        return {"manual": float(manual)}
    return {"rule": StrengthConfig.from_preset(preset, scenario, keep_task=keep_task).to_dict()}


def strength_choice(strength: dict, c, s, arch: str, scenario: str, style: str, config, scorer=None):
    """The StrengthChoice of one NPST job from its ``strength`` kwargs (the search runs inside the job)."""
    from npst_robot.policies.strength import StrengthConfig, resolve_strength

    rule = StrengthConfig(**strength["rule"]) if strength.get("rule") else None
    # the shipped nets' stored choices (or an earlier search's) are reused; the job's result is its own record
    return resolve_strength(c, s, arch, scenario, style, config, strength=strength.get("manual"), config=rule,
                            store=False, scorer=scorer)


def npst_config(preset: str, scenario: str, style: str, arch: str | None = None):
    """The NPST config of a preset for one scenario, style and arch (its per-style and per-arch tables included)."""
    from npst_robot.policies.npst import NPSTConfig

    return NPSTConfig.from_preset(preset, scenario, style=style, arch=arch)


def _bar_entries(scenario: str, bar_files: dict, jobs_dir: Path, failed: dict, seed: int) -> list[dict]:
    """bar_entry of each bar job of a scenario ({job id: bar.json}); a job without a marker is not evaluated."""
    out = []
    for job_id, path in sorted(bar_files.items()):
        behaviour, arch = job_id.rsplit("/", 1)[1].split("-")
        p = Path(path)
        doc = json.loads(p.read_text()) if p.exists() and marker_path(jobs_dir, job_id).exists() else None
        out.append(bar_entry(scenario, behaviour, arch, seed, doc,
                             failed.get(job_id, "not run (a job it depends on failed)")))
    return out


def job_report(scenarios: list, preset: str, combos: dict, out_dir: str, jobs_dir: str, repetitions: int,
               command: str = "", bars: dict | None = None, seed: int = 0) -> dict:
    """Tables, figures, report.md and claims.json from the npst and bar jobs' files (missing ones are listed)."""
    from npst_robot.app.pipeline.evaluate import write_evaluation
    from npst_robot.io import atomic_write_bytes

    out = Path(out_dir)
    outputs, sections, missing = [], [], []
    failed = failures(Path(jobs_dir))
    all_rows, configs, claims, entries = {}, {}, {}, []
    for scenario in scenarios:
        rows, visits, logs = [], {}, {}
        configs[scenario] = {}
        for job_id, path in sorted(combos[scenario].items()):
            p = Path(path)
            if not (p.exists() and marker_path(Path(jobs_dir), job_id).exists()):  # no marker: failed or not run
                missing.append((job_id, failed.get(job_id, "not run (a job it depends on failed)")))
                continue
            doc = json.loads(p.read_text())
            key = (doc["style"], doc["arch"])
            configs[scenario].setdefault(json.dumps(doc["config"]), set()).add(f"{doc['style']} {doc['arch']}")
            rows += doc["rows"]
            visits[key] = doc["visits"]
            logs[key] = doc["log"]
        all_rows[scenario] = rows
        sc_bars = _bar_entries(scenario, (bars or {}).get(scenario, {}), Path(jobs_dir), failed, seed)
        entries += sc_bars
        claims[scenario] = scored_claims(scenario, rows, {(e["behaviour"], e["arch"]): e for e in sc_bars})
        if rows:
            sub = out / scenario
            write_evaluation(scenario, rows, visits, logs, sub, paper_first(r["style"] for r in rows), list(ARCHS))
            outputs += [str(sub / "rows.json")]
        sections.append(scenario_section(scenario, rows, out, claims[scenario], sc_bars))
    text = report_text(scenarios, preset, repetitions, command, sections, missing, all_rows, Path(jobs_dir),
                       configs, claims)
    atomic_write_bytes(out / "report.md", text.encode(), overwrite=True)
    doc = {"seed": seed, "scenarios": list(scenarios), "bars": entries, "missing": [m[0] for m in missing],
           "claims": [claim_json(sc, seed, ch) for sc in scenarios for ch in claims[sc]]}
    atomic_write_bytes(out / CLAIMS_FILE, (json.dumps(doc, indent=1) + "\n").encode(), overwrite=True)
    outputs += [str(out / "report.md"), str(out / CLAIMS_FILE)]
    return {"outputs": outputs, "missing": [m[0] for m in missing],
            "rows": sum(len(r) for r in all_rows.values())}


# ------------------------------------------------------------------ graph


def irl_source(scenario: str, behaviour: str, latent: str | None = None) -> dict:
    """The IRL job's kwargs beyond the defaults for ``behaviour``: ``latent`` where it is asked for (a style's
    own latent otherwise) and ``demos_root`` for a style whose demos are not the shipped ones. Only what
    differs is added, so the jobs of a default run keep the kwargs (and the finished jobs) they had."""
    if behaviour == "content":
        return {}
    from npst_robot.paths import demos_dir
    from npst_robot.styles import get

    entry = get(behaviour, scenario)
    out = {} if latent is None or latent == entry.latent else {"latent": latent}
    root = entry.demos_dir(scenario).parent.parent
    if root.resolve() != demos_dir().resolve():
        out["demos_root"] = str(root)
    return out


def _scenario_jobs(sc: str, preset: str, out: Path, repetitions: int, seed: int, archs,
                   compute: dict | None = None, styles=STYLES, strength: dict | None = None,
                   latent: str | None = None) -> tuple[dict, dict, dict]:
    """(jobs, {npst job id: combo.json}, {bar job id: bar.json}) of one scenario; ``strength``:
    {"manual": value} or {"keep_task": rate} from the command line (None: the preset's rule);
    ``latent``: every style's latent (None: each style's registered one)."""
    graph, combos, bars = {}, {}, {}
    behaviours = behaviours_with(styles)
    model = {(b, a): str(out / "train" / f"{sc}-{b}-{a}" / "model.safetensors") for b in behaviours for a in archs}
    for b in behaviours:
        graph[f"{sc}/irl/{b}"] = {"fn": "job_irl", "deps": [], "kwargs": {
            "scenario": sc, "behaviour": b, "preset": preset, "out_dir": str(out / "irl" / f"{sc}-{b}"),
            "seed": seed, **irl_source(sc, b, latent)}}
    for b in behaviours:
        for a in archs:
            graph[f"{sc}/train/{b}-{a}"] = {"fn": "job_train", "deps": [f"{sc}/irl/{b}"], "cost": COST[a], "kwargs": {
                "scenario": sc, "behaviour": b, "arch": a, "preset": preset,
                "reward_dir": str(out / "irl" / f"{sc}-{b}"), "out_dir": str(out / "train" / f"{sc}-{b}-{a}"),
                "seed": seed}}
            if compute:  # only then: runs without --device/--precision keep their finished jobs' kwargs
                graph[f"{sc}/train/{b}-{a}"]["kwargs"]["compute"] = dict(compute)
            jid = f"{sc}/bar/{b}-{a}"
            compare = sc == "grid" and b == "fall"  # app/pipeline/train.needs_content_net
            bars[jid] = str(out / "bars" / f"{sc}-{b}-{a}.json")
            deps = [f"{sc}/train/{b}-{a}"] + ([f"{sc}/train/content-{a}"] if compare else [])
            graph[jid] = {"fn": "job_bar", "deps": deps,
                          "kwargs": {"scenario": sc, "behaviour": b, "arch": a, "model": model[(b, a)],
                                     "out": bars[jid], "content_model": model[("content", a)] if compare else None}}
    evaluation = evaluation_config(preset, sc)
    for st in styles:
        for a in archs:
            jid = f"{sc}/npst/{st}-{a}"
            d = out / "npst" / f"{sc}-{st}-{a}"
            graph[jid] = {"fn": "job_npst", "deps": [f"{sc}/train/content-{a}", f"{sc}/train/{st}-{a}"],
                          "cost": COST[a],
                          "kwargs": {"scenario": sc, "style": st, "arch": a,
                                     "npst": npst_config(preset, sc, st, a).to_dict(),
                                     "content_model": model[("content", a)], "style_model": model[(st, a)],
                                     "out_dir": str(d), "repetitions": repetitions,
                                     "strength": strength_kwargs(preset, sc, **(strength or {})),
                                     "style_reward_dir": str(out / "irl" / f"{sc}-{st}"),
                                     "content_reward_dir": str(out / "irl" / f"{sc}-content")}}
            if evaluation.varied:  # only then: deterministic runs keep their finished jobs' kwargs
                graph[jid]["kwargs"]["evaluation"] = evaluation.to_dict()
            combos[jid] = str(d / "combo.json")
    return graph, combos, bars


def build_graph(scenarios, preset: str, out_dir, repetitions: int = 10, seed: int = 0, command: str = "",
                archs=ARCHS, prefix: str = "", compute: dict | None = None, styles=STYLES,
                strength: dict | None = None, latent: str | None = None) -> dict:
    """The job graph for ``scenarios`` (a list of "grid" / "catch"), all outputs under ``out_dir``.

    ``archs`` restricts the nets and rows to some architectures (default all three), ``styles``
    to some styles (default the paper's two; any registered style, the paper's first; the content nets
    are always there), ``latent`` sets every style's latent ("paper" or "generic"; None: each style's
    registered one). The jobs kept have the
    same ids and inputs as in the whole graph, so a later run of the whole graph in the same
    folder skips them.
    ``compute`` ({"device": ..., "precision": ...}) goes to every training job; ``strength``
    ({"manual": value} or {"keep_task": rate}, from --strength / --keep-task) to every NPST job.
    With a ``prefix`` (e.g. "seed-3/") the ids are prefixed and each job files its
    marker under ``out_dir/jobs/`` by its unprefixed id (graph.job_marker).
    """
    archs = [a for a in ARCHS if a in archs]
    styles = paper_first(styles)
    out = Path(out_dir).resolve()
    preset = str(Path(preset).resolve()) if str(preset).endswith(".toml") else str(preset)
    graph, combos, bars = {}, {}, {}
    for sc in scenarios:
        jobs, combos[sc], bars[sc] = _scenario_jobs(sc, preset, out, repetitions, seed, archs, compute, styles,
                                                    strength, latent)
        graph.update(jobs)
    graph["report"] = {"fn": "job_report",
                       "deps": [j for sc in scenarios for j in [*combos[sc], *bars[sc]]],
                       "run_if_deps_fail": True,
                       "kwargs": {"scenarios": list(scenarios), "preset": preset, "combos": combos,
                                  "out_dir": str(out), "jobs_dir": str(out / "jobs"), "repetitions": repetitions,
                                  "command": command, "bars": bars, "seed": seed}}
    if not prefix:
        return graph
    return {prefix + j: {**job, "deps": [prefix + d for d in job["deps"]], "name": j, "jobs_dir": str(out / "jobs")}
            for j, job in graph.items()}


def seed_dir(out_dir, seed: int) -> Path:
    """A multi-seed run's folder for one seed: ``<out>/seed-<N>/``."""
    return Path(out_dir) / f"seed-{seed}"


def build_seeds_graph(scenarios, preset: str, out_dir, seeds, repetitions: int = 10, commands=None,
                      archs=ARCHS, compute: dict | None = None, styles=STYLES, strength: dict | None = None,
                      latent: str | None = None) -> dict:
    """One graph of every seed's jobs: :func:`build_graph` per seed in ``seed_dir(out_dir, seed)``.

    Ids are ``seed-<N>/<id>``; each seed's markers are in its folder's ``jobs/``.

    ``commands`` maps a seed to the command its report shows (default none).
    """
    graph = {}
    for seed in seeds:
        graph.update(build_graph(scenarios, preset, seed_dir(out_dir, seed), repetitions=repetitions, seed=seed,
                                 command=(commands or {}).get(seed, ""), archs=archs, prefix=f"seed-{seed}/",
                                 compute=compute, styles=styles, strength=strength, latent=latent))
    return graph


# ------------------------------------------------------------------ running


def run_job(fn: str, kwargs: dict) -> dict:
    """Run one job of this module by name (in a worker process: its share of the cores as torch threads)."""
    import torch

    from npst_robot.app.reproduce.executors import JOB_THREADS_ENV

    torch.set_num_threads(max(1, int(os.environ.get(JOB_THREADS_ENV, "1"))))
    func = globals().get(fn)
    if not (fn.startswith("job_") and callable(func)):
        raise ValueError(f"unknown job function {fn!r}")
    t0 = time.perf_counter()
    result = func(**kwargs)
    return {"result": result, "wall_s": round(time.perf_counter() - t0, 3)}


def run_graph(job_graph: dict, out_dir, workers: int = 1, log=print, executor=None, retries: int = 0) -> dict:
    """app/reproduce/graph.run_graph with this module's jobs (see there for the summary it returns)."""
    return run_job_graph(job_graph, out_dir, run_job, workers=workers, log=log, executor=executor, retries=retries)
