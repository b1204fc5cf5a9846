"""The paper's four results tables, as numbers (for reports that put ours next to them).

Keys: (scenario, style) -> {(row, arch): {column: value}}, with row one of
vanilla_content, vanilla_style, npst_generated and None where the paper prints
"---". Catch tables have no average_steps or partial_wins_pct. Nervous moves are
the paper's totals over 10 repetitions.
"""

from __future__ import annotations

COLUMNS = ("l_content", "l_style", "nervous_moves", "average_steps", "wins_pct", "partial_wins_pct")


def _rows(spec: str, grid: bool) -> dict:
    out = {}
    for line in spec.strip().splitlines():
        row, arch, *vals = line.split()
        vals = [None if v == "-" else float(v) for v in vals]
        cols = COLUMNS if grid else ("l_content", "l_style", "nervous_moves", "wins_pct")
        out[(row, arch)] = dict(zip(cols, vals))
    return out


PAPER_TABLES = {
    ("catch", "nervous"): _rows("""
vanilla_content dqn  - 32857.59 75 100
vanilla_content sqn  - 16805.58 73 100
vanilla_content drqn - 33766.86 28 30
vanilla_style dqn  1.51 - 280 20
vanilla_style sqn  1.70 - 298 20
vanilla_style drqn 1.77 - 45 20
npst_generated dqn  0.17 0.97 160 60
npst_generated sqn  0.32 3.03 166 40
npst_generated drqn 0.17 1.61 57 30
""", grid=False),
    ("catch", "fall"): _rows("""
vanilla_content dqn  - 16816.59 73 100
vanilla_content sqn  - 32837.50 82 50
vanilla_content drqn - 33753.42 28 30
vanilla_style dqn  1.21 - 2 30
vanilla_style sqn  2.19 - 14 0
vanilla_style drqn 1.33 - 10 0
npst_generated dqn  0.20 0.94 48 50
npst_generated sqn  0.34 3.81 63 50
npst_generated drqn 0.16 2.54 44 20
""", grid=False),
    ("grid", "nervous"): _rows("""
vanilla_content dqn  - 1064.41 0 15 100 100
vanilla_content sqn  - 1370.71 0 37 50 100
vanilla_content drqn - 2205.27 0 15 100 100
vanilla_style dqn  20.41 - 580 60 0 0
vanilla_style sqn  31.34 - 299 60 0 0
vanilla_style drqn 22.67 - 599 60 0 0
npst_generated dqn  127.08 3.20 46 58 20 80
npst_generated sqn  14.50 3.75 28 60 0 60
npst_generated drqn 1.66 5.16 19 55 20 100
""", grid=True),
    ("grid", "fall"): _rows("""
vanilla_content dqn  - 1068.48 0 15 100 100
vanilla_content sqn  - 1380.58 0 37 50 100
vanilla_content drqn - 2209.30 0 15 100 100
vanilla_style dqn  115.50 - 0 60 0 0
vanilla_style sqn  78.63 - 0 60 0 0
vanilla_style drqn 72.28 - 0 60 0 0
npst_generated dqn  14.03 3.05 43 60 0 40
npst_generated sqn  10.14 3.47 46 58 20 50
npst_generated drqn 2.60 4.43 10 51 40 100
""", grid=True),
}


def paper_row(scenario: str, style: str, row: str, arch: str) -> dict | None:
    return PAPER_TABLES.get((scenario, style), {}).get((row, arch))
