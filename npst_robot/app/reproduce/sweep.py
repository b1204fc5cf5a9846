"""``npst-robot sweep``: NPST settings x (style, arch) pairs x training seeds, as a resumable job graph.

A sweep is a grid of NPST knobs (any :class:`~npst_robot.policies.npst.NPSTConfig`
field: ``lr``, ``eta``, ``style_objective``, ``optimizer``, ``batch_size``, ...) given as
``--grid lr=0.01,0.015`` or in a TOML spec (``[grid]`` with a list per key). Every
setting of the grid's product runs on every pair and seed as one ``job_npst`` of
app/reproduce/jobs.py (the paper's three rows: vanilla content, vanilla style, NPST
generated), so finished runs are skipped on a re-run exactly as in ``reproduce``.
The last job, ``sweep_report``, checks the paper's claim on each run's rows
(app/reproduce/claims.py) and writes ``sweep.csv``, ``sweep.md`` and
``claim_rate.png`` (the share of (pair, seed) runs whose claim holds, per setting).

The nets: the shipped models (seed 0), or a ``reproduce`` output folder (``--models``;
with ``--seeds`` its ``seed-<N>/`` folders).
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import re
import time
import tomllib
from dataclasses import fields
from pathlib import Path

from npst_robot.app.reproduce.graph import marker_path

SPEC_KEYS = ("grid",)
"""The tables a sweep spec may have."""


def npst_fields() -> dict:
    """{field name: its type} of NPSTConfig: the knobs a sweep may vary."""
    from npst_robot.policies.npst import NPSTConfig

    return {f.name: f.type for f in fields(NPSTConfig)}


def _value(key: str, text, kind: str, where: str):
    """One grid value as its field's type; ValueError naming the key and the value."""
    if not isinstance(text, str):
        value = text
    elif kind in ("float", float):
        try:
            value = float(text)
        except ValueError:
            raise ValueError(f"{where}: {key} value {text!r} is not a number") from None
    elif kind in ("int", int):
        try:
            value = int(text)
        except ValueError:
            raise ValueError(f"{where}: {key} value {text!r} is not an integer") from None
    elif kind in ("bool", bool):
        if text.lower() not in ("true", "false"):
            raise ValueError(f"{where}: {key} value {text!r} is not true or false")
        value = text.lower() == "true"
    else:
        value = text
    return value


def parse_grid(items, where: str = "--grid") -> dict[str, list]:
    """``["lr=0.01,0.015", "eta=0.07"]`` -> {"lr": [0.01, 0.015], "eta": [0.07]}; ValueError naming the item."""
    known = npst_fields()
    grid: dict[str, list] = {}
    for item in items:
        key, sep, values = str(item).partition("=")
        key = key.strip()
        if not sep or not key or not values.strip():
            raise ValueError(f"{where} {item!r} is not KEY=VALUE[,VALUE...] (e.g. eta=0.07,0.09)")
        _add(grid, key, [v.strip() for v in values.split(",")], known, where)
    return grid


def _add(grid: dict, key: str, values: list, known: dict, where: str) -> None:
    if key not in known:
        raise ValueError(f"{where}: unknown NPST setting {key!r}; known: {', '.join(known)}")
    if not values or any(v == "" for v in values):
        raise ValueError(f"{where}: {key} has an empty value")
    grid.setdefault(key, [])
    for v in values:
        v = _value(key, v, known[key], where)
        if v not in grid[key]:
            grid[key].append(v)


def load_spec(path) -> dict[str, list]:
    """A sweep spec: TOML with a ``[grid]`` table of ``key = [values]``; ValueError naming the file."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise ValueError(f"sweep spec {path}: cannot read it ({exc.strerror or exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"sweep spec {path} does not parse: {exc}") from None
    extra = sorted(set(data) - set(SPEC_KEYS))
    if extra:
        raise ValueError(f"sweep spec {path}: unknown keys {', '.join(extra)} (a spec has a [grid] table)")
    table = data.get("grid")
    if not isinstance(table, dict) or not table:
        raise ValueError(f"sweep spec {path}: no [grid] table with at least one setting")
    known, grid = npst_fields(), {}
    for key, values in table.items():
        _add(grid, key, values if isinstance(values, list) else [values], known, f"sweep spec {path} [grid]")
    return grid


def settings(grid: dict[str, list]) -> list[dict]:
    """Every setting of the grid's product (keys in sorted order)."""
    keys = sorted(grid)
    return [dict(zip(keys, combo)) for combo in itertools.product(*(grid[k] for k in keys))]


def setting_label(setting: dict) -> str:
    return " ".join(f"{k}={v}" for k, v in setting.items())


def setting_id(setting: dict) -> str:
    return re.sub(r"[^A-Za-z0-9_.=-]", "_", "_".join(f"{k}={v}" for k, v in setting.items()))


def model_path(scenario: str, behaviour: str, arch: str, seed: int, models: Path | None, multi: bool) -> Path:
    """The net a sweep uses: shipped (``models`` None), or from a reproduce folder (``seed-<N>/`` when ``multi``)."""
    if models is None:
        from npst_robot.policies.artifacts import shipped_model_dir

        return shipped_model_dir(scenario, behaviour, arch) / "model.safetensors"
    root = Path(models) / f"seed-{seed}" if multi else Path(models)
    return root / "train" / f"{scenario}-{behaviour}-{arch}" / "model.safetensors"


def build_sweep_graph(scenario: str, preset: str, grid: dict, styles, archs, seeds, out_dir, models=None,
                      multi: bool = False, repetitions: int = 1, command: str = "",
                      keep_task: float | None = None) -> dict:
    """The sweep's jobs (``npst/<setting>/<scenario>-<style>-<arch>-seed<N>``) and its ``sweep_report``.

    A setting that sets the style strength's knob (content_ratio of the ratio step, eta of the
    interpolation) uses that value by hand; any other setting has its strength chosen by the
    preset's strength rule (``keep_task``: ``--keep-task``), inside each job.
    ValueError naming the file when a net is missing or a setting is invalid (before any work).
    """
    from npst_robot.app.pipeline.evaluate import evaluation_config
    from npst_robot.app.reproduce.jobs import COST, strength_kwargs
    from npst_robot.policies.npst import NPSTConfig
    from npst_robot.policies.strength import knob_of

    out = Path(out_dir).resolve()
    preset = str(Path(preset).resolve()) if str(preset).endswith(".toml") else str(preset)
    evaluation = evaluation_config(preset, scenario)
    graph, runs = {}, {}
    for setting in settings(grid):
        for style, arch, seed in itertools.product(styles, archs, seeds):
            c, s = (model_path(scenario, b, arch, seed, models, multi) for b in ("content", style))
            for p in (c, s):
                if not p.exists():
                    raise ValueError(f"no net at {p} (seed {seed}); train it first (npst-robot reproduce)")
            try:
                config = NPSTConfig.from_preset(preset, scenario, style=style, arch=arch, **setting)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"setting {setting_label(setting)}: {exc}") from None
            jid = f"npst/{setting_id(setting)}/{scenario}-{style}-{arch}-seed{seed}"
            d = out / "npst" / setting_id(setting) / f"{scenario}-{style}-{arch}-seed{seed}"
            knob = knob_of(config)
            manual = setting[knob] if knob in setting else None
            kwargs = {"scenario": scenario, "style": style, "arch": arch, "npst": config.to_dict(),
                      "content_model": str(c), "style_model": str(s), "out_dir": str(d),
                      "repetitions": repetitions,
                      "strength": strength_kwargs(preset, scenario, manual=manual,
                                                  keep_task=None if manual is not None else keep_task)}
            if evaluation.varied:
                kwargs["evaluation"] = evaluation.to_dict()
            graph[jid] = {"fn": "job_npst", "deps": [], "cost": COST.get(arch, 1), "kwargs": kwargs}
            runs[jid] = {"combo": str(d / "combo.json"), "setting": setting, "style": style, "arch": arch,
                         "seed": seed}
    graph["sweep_report"] = {"fn": "job_sweep_report", "deps": sorted(runs), "run_if_deps_fail": True,
                             "kwargs": {"scenario": scenario, "runs": runs, "keys": sorted(grid),
                                        "out_dir": str(out), "jobs_dir": str(out / "jobs"), "command": command}}
    return graph


def run_sweep_job(fn: str, kwargs: dict) -> dict:
    """The sweep's runner: ``job_npst`` of app/reproduce/jobs.py, or ``job_sweep_report``."""
    if fn == "job_sweep_report":
        t0 = time.perf_counter()
        return {"result": job_sweep_report(**kwargs), "wall_s": round(time.perf_counter() - t0, 3)}
    from npst_robot.app.reproduce.jobs import run_job

    return run_job(fn, kwargs)


# ------------------------------------------------------------------ the report


ROW_KEYS = {"grid": ("nervous_moves", "mean_row", "partial_wins_pct", "wins_pct", "l_content", "l_style"),
            "catch": ("nervous_moves", "mean_paddle", "wins_pct", "l_content", "l_style")}


def sweep_rows(scenario: str, runs: dict, jobs_dir: Path) -> tuple[list[dict], list[str]]:
    """(one row per finished run: setting, pair, seed, claim and the generated numbers; missing job ids)."""
    from npst_robot.app.reproduce.claims import PAPER_PARTS, claim_checks

    rows, missing = [], []
    for jid, run in sorted(runs.items()):
        p = Path(run["combo"])
        if not (p.exists() and marker_path(jobs_dir, jid).exists()):
            missing.append(jid)
            continue
        doc = json.loads(p.read_text())
        (check,) = [c for c in claim_checks(scenario, doc["rows"]) if (c["style"], c["arch"]) ==
                    (run["style"], run["arch"])]
        gen = next(r for r in doc["rows"] if r["row"] == "npst_generated")
        strength = gen.get("strength") or {}
        row = {"setting": setting_label(run["setting"]), **run["setting"], "style": run["style"],
               "arch": run["arch"], "seed": run["seed"], "holds": check["holds"], "holds_paper": check["holds_paper"],
               **{k: check["parts"][k][0] for k in PAPER_PARTS if k in check["parts"]},
               "task_kept": check["parts"]["task_kept"][0], "style_side": check["sides"]["style"],
               "task_side": check["sides"]["task"], "strength_source": strength.get("source"),
               "strength_value": strength.get("value"),
               **{f"generated_{k}": gen.get(k) for k in ROW_KEYS[scenario]}}
        rows.append(row)
    return rows, missing


def claim_rates(rows: list[dict]) -> list[dict]:
    """Per setting (in order of first appearance): runs, holding (stricter checks), holding on the paper's four."""
    out = {}
    for r in rows:
        s = out.setdefault(r["setting"], {"setting": r["setting"], "runs": 0, "holding": 0, "holding_paper": 0})
        s["runs"] += 1
        s["holding"] += bool(r["holds"])
        s["holding_paper"] += bool(r["holds_paper"])
    for s in out.values():
        s["rate"] = s["holding"] / s["runs"]
        s["rate_paper"] = s["holding_paper"] / s["runs"]
    return list(out.values())


def _csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    if rows:
        keys = list(dict.fromkeys(k for r in rows for k in r))
        w = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    return buf.getvalue()


def _markdown(scenario: str, rows: list[dict], rates: list[dict], missing: list[str], command: str) -> str:
    lines = [f"# NPST sweep: {scenario}", "", f"- command: `{command}`" if command else "- command: (library call)",
             f"- runs: {len(rows)} finished" + (f", {len(missing)} missing" if missing else ""),
             "- a run's claim: the paper's four parts and the stricter checks (app/reproduce/claims.py)", "",
             "## Claim rate per setting", "", "| setting | runs | claim holds | paper's four parts |", "|---|---|---|---|"]
    for s in rates:
        lines.append(f"| {s['setting']} | {s['runs']} | {s['holding']} ({100 * s['rate']:.0f} %) | "
                     f"{s['holding_paper']} ({100 * s['rate_paper']:.0f} %) |")
    lines += ["", "Figure: [claim_rate.png](claim_rate.png); every run: `sweep.csv`.", "", "## Every run", "",
              "The task side is the task kept (the paper's generated task rate, or the stated target); the paper's "
              "own task part (more than the style net, which never wins) is in `sweep.csv` as `task`.", "",
              "| setting | style | arch | seed | strength | holds | paper's four | style side | task side | "
              "L_content | L_style |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    yn = lambda v: "yes" if v else "no"  # noqa: E731
    for r in rows:
        strength = ("---" if r.get("strength_value") is None
                    else f"{r['strength_value']:g} ({r.get('strength_source')})")
        lines.append(f"| {r['setting']} | {r['style']} | {r['arch'].upper()} | {r['seed']} | {strength} | "
                     f"{yn(r['holds'])} | {yn(r['holds_paper'])} | {yn(r.get('style_side'))} | "
                     f"{yn(r.get('task_side'))} | {yn(r.get('l_content'))} | {yn(r.get('l_style'))} |")
    if missing:
        lines += ["", "## Missing runs", "", "Failed or not run; the same command retries them:", ""]
        lines += [f"- `{m}`" for m in missing]
    return "\n".join(lines) + "\n"


def _figure(rates: list[dict], path: Path, scenario: str) -> None:
    from npst_robot.policies.eval.figures import pyplot

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(max(4.0, 0.9 * len(rates) + 2), 3.6))
    x = range(len(rates))
    ax.bar([i - 0.2 for i in x], [100 * s["rate"] for s in rates], 0.4, label="claim holds")
    ax.bar([i + 0.2 for i in x], [100 * s["rate_paper"] for s in rates], 0.4, label="paper's four parts")
    ax.set_xticks(list(x), [s["setting"].replace(" ", "\n") for s in rates], fontsize=7)
    ax.set_ylabel("% of (pair, seed) runs")
    ax.set_ylim(0, 105)
    ax.set_title(f"{scenario}: claim rate per NPST setting")
    ax.legend(fontsize=7)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    from npst_robot.io import atomic_write_bytes

    atomic_write_bytes(path, buf.getvalue(), overwrite=True)


def job_sweep_report(scenario: str, runs: dict, keys: list, out_dir: str, jobs_dir: str, command: str = "") -> dict:
    """sweep.csv (every run), sweep.md (claim rate per setting, every run, the missing ones) and claim_rate.png."""
    from npst_robot.io import atomic_write_bytes

    out = Path(out_dir)
    rows, missing = sweep_rows(scenario, runs, Path(jobs_dir))
    rates = claim_rates(rows)
    atomic_write_bytes(out / "sweep.csv", _csv(rows).encode(), overwrite=True)
    atomic_write_bytes(out / "sweep.md", _markdown(scenario, rows, rates, missing, command).encode(), overwrite=True)
    outputs = [str(out / "sweep.csv"), str(out / "sweep.md")]
    if rates:
        _figure(rates, out / "claim_rate.png", scenario)
        outputs.append(str(out / "claim_rate.png"))
    return {"outputs": outputs, "runs": len(rows), "missing": missing, "rates": rates}
