"""``npst-robot styles new|list|show|learn|remove|restore``: your own moods, from demonstrations alone.

    npst-robot styles new sway --scenario grid --description "drifts side to side"
    npst-robot record --scenario grid --behaviour sway      # a few times (keys from stdin, or the TUI)
    npst-robot styles learn sway --scenario grid             # IRL, then the style net (dqn)
    npst-robot run --style sway --backend sim

The registry is :mod:`npst_robot.styles`; learning is :mod:`npst_robot.app.pipeline.style_learn`.
"""

from __future__ import annotations

import sys

from npst_robot.app.cli.options import add_command, style_arg
from npst_robot.app.output import EXIT_OK, emit_json, fail, info, table, usage
from npst_robot.vocab import ARCHS, SCENARIOS


def register(sub) -> None:
    p = sub.add_parser("styles", help="your own styles: register, learn from demos, list, show, remove",
                       description="Styles are data: the shipped ones (data/styles/) and yours (runs/styles/, "
                                   "one folder per style). Register a style, record its demos with "
                                   "`npst-robot record --behaviour NAME`, learn it, then run it on the arm. "
                                   "Nothing is deleted outright: remove moves a style to runs/trash/styles/.")
    ssub = p.add_subparsers(dest="styles_command", metavar="ACTION")
    ssub.required = True

    pn = add_command(ssub, "new", cmd_new, help="register a new style")
    pn.add_argument("name", help="the style's name: a lower-case letter, then up to 31 lower-case letters, "
                                 "digits or underscores; not 'content' nor a registered style")
    pn.add_argument("--scenario", choices=SCENARIOS, action="append", required=True,
                    help="the scenario its demos are for (repeatable)")
    pn.add_argument("--description", default="", help="one line on the mood")
    pn.add_argument("--json", action="store_true", help="print one JSON document")

    pl = add_command(ssub, "list", cmd_list, help="list every registered style, shipped and yours")
    pl.add_argument("--json", action="store_true", help="print one JSON document")

    ps = add_command(ssub, "show", cmd_show, help="one style: its demos, learned reward and nets, and its score")
    ps.add_argument("name", type=style_arg, metavar="NAME")
    ps.add_argument("--json", action="store_true", help="print one JSON document")

    pe = add_command(ssub, "learn", cmd_learn, help="learn a style: its reward (IRL), then its nets")
    pe.add_argument("name", type=style_arg, metavar="NAME")
    pe.add_argument("--scenario", choices=SCENARIOS, required=True)
    pe.add_argument("--arch", choices=ARCHS, action="append", help="architectures to train (repeatable; default dqn)")
    pe.add_argument("--preset", default="fast", help="preset: fast (default), paper, paper-literal or a .toml")
    pe.add_argument("--seed", type=int, default=0, help="seed of the IRL and training runs (default 0)")
    pe.add_argument("--latent", choices=("generic", "paper"), default=None,
                    help="the reward's latent space (default: the style's own; the paper's hand-made latents "
                         "exist for nervous and fall only)")
    pe.add_argument("--json", action="store_true", help="print one JSON document")

    pr = add_command(ssub, "remove", cmd_remove, help="move one of your styles (and its demos) to the trash")
    pr.add_argument("name", help="the style's name")
    pr.add_argument("--json", action="store_true", help="print one JSON document")

    pt = add_command(ssub, "restore", cmd_restore, help="bring a removed style back from the trash")
    pt.add_argument("name", help="the style's name")
    pt.add_argument("--json", action="store_true", help="print one JSON document")


def cmd_new(args) -> int:
    """Register a style under runs/styles/NAME/style.toml (the generic latent: nothing else to write).
    Then record its demos with `npst-robot record --scenario S --behaviour NAME` (or the TUI's Record
    screen) and learn it with `npst-robot styles learn NAME --scenario S`."""
    from npst_robot.styles import StyleError, create

    try:
        entry = create(args.name, args.scenario, args.description)
    except StyleError as exc:
        return usage(exc)
    if args.json:
        emit_json(entry.to_dict())
    else:
        info(f"registered style {entry.name!r} ({', '.join(entry.scenarios)}) in {entry.to_dict()['folder']}")
        for s in entry.scenarios:
            info(f"next: record demos with `npst-robot record --scenario {s} --behaviour {entry.name}` "
                 f"(at least 3), then `npst-robot styles learn {entry.name} --scenario {s}`")
    return EXIT_OK


def _demo_counts(entry, scenario: str) -> dict:
    from npst_robot.envs.demos import list_demo_sets

    folder = entry.demos_dir(scenario)
    root = folder.parent.parent
    found = [s for s in list_demo_sets(root) if s["scenario"] == scenario and s["behaviour"] == entry.name] \
        if root.is_dir() else []
    sets = found[0] if found else {"episodes": 0, "interrupted": 0, "invalid": 0}
    from npst_robot.paths import display_path

    return {"folder": display_path(folder), "episodes": sets["episodes"], "interrupted": sets["interrupted"],
            "invalid": sets["invalid"]}


def _learned(entry, scenario: str) -> dict:
    from npst_robot.policies.artifacts import model_candidates, resolve_reward

    reward = resolve_reward(scenario, entry.name)
    nets = {}
    for arch in ARCHS:
        found = model_candidates(scenario, entry.name, arch)
        if found:
            nets[arch] = found[0].to_dict()
    return {"reward": None if reward is None else reward.to_dict(), "nets": nets}


def _summary(entry) -> dict:
    doc = entry.to_dict()
    doc["per_scenario"] = {s: {"demos": _demo_counts(entry, s), **_learned(entry, s),
                               "metric": entry.metric(s)} for s in entry.scenarios}
    return doc


def cmd_list(args) -> int:
    """List the registered styles: shipped (data/styles/) and yours (runs/styles/), with their demos and
    what is learned per scenario."""
    from npst_robot.styles import StyleError, registered

    try:
        entries = registered()
    except StyleError as exc:
        return fail(exc)
    docs = [_summary(e) for e in entries]
    if args.json:
        emit_json({"styles": docs})
        return EXIT_OK
    rows = []
    for d in docs:
        for s, per in d["per_scenario"].items():
            rows.append({"style": d["name"], "origin": d["origin"], "scenario": s, "latent": d["latent"],
                         "demos": per["demos"]["episodes"], "reward": "yes" if per["reward"] else "no",
                         "nets": ", ".join(per["nets"]) or "none", "description": d["description"][:48]})
    print(table(rows, ["style", "origin", "scenario", "latent", "demos", "reward", "nets", "description"]))
    return EXIT_OK


def _demo_scores(entry, scenario: str) -> dict | None:
    """The learned score of each of the style's demos and the content demos' mean (None: nothing learned)."""
    from npst_robot.envs.demos import DemoError, load_demo_set
    from npst_robot.policies.style_score import scorer_for

    try:
        scorer = scorer_for(scenario, entry.name)
    except ValueError:
        return None
    try:
        demos = load_demo_set(scenario, entry.name, root=entry.demos_dir(scenario).parent.parent)
    except DemoError:
        demos = []
    try:
        content = load_demo_set(scenario, "content")
    except DemoError:
        content = []
    from pathlib import Path

    per = {Path(ep.path).name: round(scorer.score(ep.states), 3) for ep in demos}
    mean = lambda v: round(sum(v) / len(v), 3) if v else None  # noqa: E731
    return {"demos": per, "demos_mean": mean(list(per.values())),
            "content_demos_mean": mean([scorer.score(ep.states) for ep in content]),
            "reference": scorer.reference}


def cmd_show(args) -> int:
    """Show one style: its entry, its demos per scenario, the learned reward and nets (with their origin
    and how their training ended) and the learned score of each demo (the style's demos average 1,
    the content demos 0)."""
    from npst_robot.styles import get

    entry = get(args.name)
    doc = _summary(entry)
    for s in entry.scenarios:
        doc["per_scenario"][s]["score"] = _demo_scores(entry, s)
    if args.json:
        emit_json(doc)
        return EXIT_OK
    print(f"{entry.name} ({entry.origin}): {entry.description or '(no description)'}")
    print(f"  folder {doc['folder']}; latent {entry.latent}")
    for s, per in doc["per_scenario"].items():
        d = per["demos"]
        print(f"  {s}: {d['episodes']} demos in {d['folder']}"
              + (f" ({d['interrupted']} interrupted)" if d["interrupted"] else "")
              + (f", {d['invalid']} invalid" if d["invalid"] else ""))
        print(f"    reward: {per['reward']['path'] + ' (' + per['reward']['origin'] + ')' if per['reward'] else 'not learned'}")
        for arch, net in per["nets"].items():
            print(f"    {arch}: {net['path']} ({net['origin']}, {net['status']})")
        if not per["nets"]:
            print(f"    nets: none; `npst-robot styles learn {entry.name} --scenario {s}`")
        sc = per["score"]
        if sc is not None:
            print(f"    style side: {per['metric']}; learned score: its demos {sc['demos_mean']}, "
                  f"content demos {sc['content_demos_mean']} (separation {sc['reference']['separation']:.2f})")
    return EXIT_OK


def cmd_learn(args) -> int:
    """Learn a registered style on one scenario: validate its demos (at least 3 complete ones; a bad file
    is named), learn its reward with MaxEnt Deep IRL on its latent (the generic one for your styles)
    into runs/irl/<scenario>-NAME/, then train its nets for each --arch (default dqn) into
    runs/train/<scenario>-NAME-<arch>/, reusing the content nets (yours, else the shipped ones; trained
    first where there are none). A step whose result is already there and current is skipped, so an
    interrupted learn resumes; results are written atomically, and an out-of-date reward or net is moved
    to runs/trash/ before it is learned again. Warns when the demos are hard to tell from the content's.
    """
    from npst_robot.app.pipeline.style_learn import StyleLearnError, learn_style
    from npst_robot.policies.preset_check import check_preset
    from npst_robot.styles import StyleError

    try:
        check_preset(args.preset)
    except ValueError as exc:
        return usage(exc)
    log = (lambda m: print(m, file=sys.stderr)) if args.json else info
    try:
        report = learn_style(args.name, args.scenario, archs=args.arch or ["dqn"], preset=args.preset,
                             seed=args.seed, latent=args.latent, log=log,
                             show_progress=False if args.json and not sys.stderr.isatty() else None)
    except StyleError as exc:
        return usage(exc)
    except StyleLearnError as exc:
        return fail(exc)
    if args.json:
        emit_json(report)
    else:
        nets = ", ".join(f"{a} {n['style']}" for a, n in report["nets"].items())
        ref = report["reward"]["score_reference"]
        info(f"learned {args.name} on {args.scenario} in {report['wall_s']} s: reward {report['reward']['directory']}, "
             f"nets {nets}; demos' score separation {ref['separation']:.2f}")
        if args.scenario == "grid":
            info(f"next: `npst-robot run --style {args.name} --backend sim`")
    return EXIT_OK


def cmd_remove(args) -> int:
    """Move one of your styles to runs/trash/styles/<stamp>-NAME/: its registration and its demos.
    Its learned reward and nets stay in runs/irl/ and runs/train/ (runs that used them keep working);
    `npst-robot styles restore NAME` brings it back. Shipped styles cannot be removed."""
    from npst_robot.paths import display_path
    from npst_robot.styles import StyleError, remove

    try:
        trash = remove(args.name)
    except StyleError as exc:
        return usage(exc)
    if args.json:
        emit_json({"style": args.name, "trash": display_path(trash)})
    else:
        info(f"removed style {args.name!r}: moved to {display_path(trash)} (`npst-robot styles restore "
             f"{args.name}` brings it back)")
    return EXIT_OK


def cmd_restore(args) -> int:
    """Bring the newest removed copy of a style back from runs/trash/styles/ (its demos too)."""
    from npst_robot.styles import StyleError, restore

    try:
        entry = restore(args.name)
    except StyleError as exc:
        return usage(exc)
    if args.json:
        emit_json(entry.to_dict())
    else:
        info(f"restored style {entry.name!r} to {entry.to_dict()['folder']}")
    return EXIT_OK
