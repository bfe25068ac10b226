"""The crowded cells of docs/generalisation.md flown with planners.lane_split: rows, against the
same cells' lane_split: none episodes (docs/results/generalisation, the default plan).

    python train/generalisation_lanes.py --out docs/results/generalisation_lanes [--episodes 20] [--workers 1]   # from the checkout

Each cell is train/generalisation.py's command (the same settings and seeds) with
`--set planners.lane_split=rows` and the policies below; a rerun skips finished cells. The table
(<out>/table.md) pairs every searcher's episodes with greedy's on the same seeds, greedy from the
rows folder (it does not read the lane plan: its episodes are those of the none folder, checked).
"""
from __future__ import annotations

import argparse
import runpy
from pathlib import Path

HERE = Path(__file__).resolve().parent
TABLE = runpy.run_path(str(HERE / "generalisation.py"))
CELLS = [c for c in TABLE["CELLS"] if c[0] in ("paper_25m", "seamount_40m", "trench_60m")]  # the crowded ones (and 3 and 4 AUVs in 25 m)
POLICIES = ["lawnmower", "docs/models/acsla_ddpg_route_pass.pt", "greedy"]
SPLIT = {"planners.lane_split": "rows"}


def summary(out: Path, before: Path, policies: list[str] = POLICIES) -> str:
    """One row per (cell, team size, searcher, plan): mean search time ± s.e., × greedy's mean,
    the paired differences with greedy and (rows) with the same searcher's none episodes ± s.e.,
    accuracy and pair-steps closer than R_a."""
    from acsla.evaluate import mean_se, policy_labels, read_rows

    labels = dict(zip(policies, policy_labels(policies)))
    lines = ["| terrain | region | AUVs | searcher | lane_split | episodes | search time | × greedy | − greedy, paired | rows − none, paired | accuracy | pairs < R_a |", "|" + "---|" * 12]
    for folder, scenario, region, teams in CELLS:
        runs = {"rows": read_rows(out / folder / "episodes.csv"), "none": read_rows(before / folder / "episodes.csv")}
        for n in teams:
            def times(split: str, policy: str) -> dict[int, dict]:
                return {r["seed"]: r for r in runs[split] if r["num_auvs"] == n and r["policy"] == policy}

            greedy = times("rows", "greedy")
            if not greedy:
                continue
            old = times("none", "greedy")
            assert all(old[s]["search_time"] == r["search_time"] for s, r in greedy.items() if s in old), f"{folder}, {n} AUVs: greedy's episodes differ between the folders"
            g_mean = mean_se([r["search_time"] for r in greedy.values()])[0]
            for policy in policies:
                for split in (("none", "rows") if policy != "greedy" else ("rows",)):
                    ours = times(split, policy)
                    if not ours:
                        continue
                    mean, se = mean_se([r["search_time"] for r in ours.values()])
                    diff, diff_se = mean_se([r["search_time"] - greedy[s]["search_time"] for s, r in ours.items() if s in greedy])
                    accuracy = mean_se([r["accuracy"] for r in ours.values()])[0]
                    close = mean_se([r["collisions"] for r in ours.values()])[0]
                    paired = "–" if policy == "greedy" else f"{diff:+.1f} ± {diff_se:.1f}"
                    none = times("none", policy)
                    gain, gain_se = mean_se([r["search_time"] - none[s]["search_time"] for s, r in ours.items() if s in none])
                    against = f"{gain:+.1f} ± {gain_se:.1f}" if split == "rows" and policy != "greedy" and none else "–"
                    lines.append(f"| {TABLE['TERRAIN'][scenario]} | {region} m | {n} | {labels[policy]} | {split if policy != 'greedy' else '(none reads it)'} | {len(ours)} | {mean:.1f} ± {se:.1f} | {mean / g_mean:.2f} | {paired} | {against} | {100 * accuracy:.1f}% | {close:.0f} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    TABLE["cell_arguments"](parser, "docs/results/generalisation_lanes")
    parser.add_argument("--before", default="docs/results/generalisation", help="the lane_split: none folders (train/generalisation.py's)")
    args = parser.parse_args()
    if TABLE["known_cells"](args.only, CELLS):
        parser.error(TABLE["known_cells"](args.only, CELLS))
    out = Path(args.out)
    TABLE["run_cells"](out, args.episodes, args.workers, POLICIES, SPLIT, args.only, CELLS)
    (out / "table.md").write_text(summary(out, Path(args.before)) + "\n")
    print(summary(out, Path(args.before)))


if __name__ == "__main__":
    main()
