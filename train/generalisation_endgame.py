"""Every cell of docs/generalisation.md flown by the lawnmower on the rows lane plan with each
re-acquisition endgame (planners.lawnmower_endgame), against greedy on the same seeds.

    python train/generalisation_endgame.py --out docs/results/generalisation_endgame [--episodes 20] [--workers 2]   # from the checkout

Each cell is train/generalisation.py's command (the same settings and seeds 0..episodes-1) with
`--set planners.lane_split=rows --set planners.lawnmower_endgame=E` (and, for the holes variant,
`--set planners.lawnmower_holes_first=true`), one folder per variant (<out>/<variant>/<cell>);
greedy, which reads none of these fields, flies once, in the `nearest` folders. A
rerun skips finished cells. The table (<out>/table.md) gives each endgame's mean search time, its
ratio to greedy's, and its paired difference with greedy and with the nearest-cell endgame.
"""
from __future__ import annotations

import argparse
import runpy
from pathlib import Path

HERE = Path(__file__).resolve().parent
TABLE = runpy.run_path(str(HERE / "generalisation.py"))
# Each variant's settings on top of the rows plan, the default (the nearest cell) first: the
# endgames of planners.lawnmower_endgame (acsla.scenario.LANE_ENDGAMES), and the nearest cell with
# the holes (cells no map has decided) taken first, planners.lawnmower_holes_first, and with them
# the team meeting while its maps are apart and/or each cell the team map leaves open flown by
# the AUV whose map keeps it open (planners.lawnmower_gather meet, owners, meet_owners).
VARIANTS = {
    "nearest": {},
    "lookahead": {"planners.lawnmower_endgame": "lookahead"},
    "greedy": {"planners.lawnmower_endgame": "greedy"},
    "holes": {"planners.lawnmower_holes_first": "true"},
    "meet": {"planners.lawnmower_holes_first": "true", "planners.lawnmower_gather": "meet"},
    "owners": {"planners.lawnmower_holes_first": "true", "planners.lawnmower_gather": "owners"},
    "meet_owners": {"planners.lawnmower_holes_first": "true", "planners.lawnmower_gather": "meet_owners"},
    "early_only": {"planners.lawnmower_holes_first": "true", "planners.lawnmower_holes_early": "true"},
    "early": {"planners.lawnmower_holes_first": "true", "planners.lawnmower_holes_early": "true", "planners.lawnmower_gather": "meet_owners"},
}
ENDGAMES = tuple(VARIANTS)


def policies(endgame: str) -> list[str]:
    return ["lawnmower", "greedy"] if endgame == "nearest" else ["lawnmower"]


def summary(out: Path, endgames: tuple[str, ...] = ENDGAMES) -> str:
    """One row per (cell, team size): greedy, then the lawnmower under each endgame: mean ± s.e.,
    × greedy, − greedy paired, − nearest paired; accuracy where below 100%."""
    from acsla.evaluate import mean_se, read_rows

    head = " | ".join(f"{e}: steps, × greedy, − greedy, − nearest" for e in endgames)
    lines = [f"| terrain | region | AUVs | episodes | greedy | {head} |", "|" + "---|" * (5 + len(endgames))]
    for folder, scenario, region, teams in TABLE["CELLS"]:
        rows = {e: read_rows(out / e / folder / "episodes.csv") for e in endgames}
        for n in teams:
            def times(endgame: str, policy: str) -> dict[int, dict]:
                return {r["seed"]: r for r in rows[endgame] if r["num_auvs"] == n and r["policy"] == policy}

            greedy, nearest = times("nearest", "greedy"), times("nearest", "lawnmower")
            if not greedy:
                continue
            g_mean, g_se = mean_se([r["search_time"] for r in greedy.values()])
            cells = []
            for e in endgames:
                ours = times(e, "lawnmower")
                if not ours:
                    cells.append("–")
                    continue
                mean, se = mean_se([r["search_time"] for r in ours.values()])
                accuracy = mean_se([r["accuracy"] for r in ours.values()])[0]
                d_g = mean_se([r["search_time"] - greedy[s]["search_time"] for s, r in ours.items() if s in greedy])
                d_n = mean_se([r["search_time"] - nearest[s]["search_time"] for s, r in ours.items() if s in nearest])
                against = f", {d_n[0]:+.0f} ± {d_n[1]:.0f}" if e != "nearest" else ""
                cells.append(f"{mean:.0f} ± {se:.0f}{f' ({100 * accuracy:.1f}%)' if accuracy < 1 else ''}, **{mean / g_mean:.2f}**, {d_g[0]:+.0f} ± {d_g[1]:.0f}{against}")
            shown = "/".join(str(c) for c in sorted({len(greedy), *(len(times(e, "lawnmower")) for e in endgames)}))
            lines.append(f"| {TABLE['TERRAIN'][scenario]} | {region} m | {n} | {shown} | {g_mean:.0f} ± {g_se:.0f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    TABLE["cell_arguments"](parser, "docs/results/generalisation_endgame")
    parser.add_argument("--variant", nargs="+", choices=ENDGAMES, default=list(ENDGAMES), help="the variants to fly (nearest holds greedy's episodes too)")
    args = parser.parse_args()
    if TABLE["known_cells"](args.only):
        parser.error(TABLE["known_cells"](args.only))
    out = Path(args.out)
    for variant in args.variant:
        settings = {"planners.lane_split": "rows", "planners.lawnmower_endgame": "nearest", **VARIANTS[variant]}
        TABLE["run_cells"](out / variant, args.episodes, args.workers, policies(variant), settings, args.only)
    text = summary(out, tuple(e for e in ENDGAMES if (out / e).exists()))
    (out / "table.md").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
