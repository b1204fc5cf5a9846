"""The paper's qualitative claim, checked per (style, arch) on a scenario's rows."""

from __future__ import annotations

from npst_robot.vocab import ARCHS, STYLES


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
