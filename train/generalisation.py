"""The shipped policies on terrains, region sizes and team sizes they were never trained on
(docs/generalisation.md).

    python train/generalisation.py --out docs/results/generalisation [--episodes 20] [--workers 1]   # from the checkout
    python train/generalisation.py --out docs/results/generalisation_consensus --fusion consensus \
        --policy docs/models/acsla_ddpg_lookahead_critic.pt greedy lawnmower --set episode.k_max=4000

The policies were trained on the paper's terrain, a 25 m region of 1 m cells and 4 AUVs
(exact-once sharing by default; `--fusion consensus` for a policy trained under consensus). Each cell below changes one of the three, or all three at once, and is one
`acsla evaluate` run (the command is printed before it starts; a rerun skips finished cells and
resumes an unfinished one). All cells share the fusion mode (exact-once unless `--fusion`), 3 targets, k_max 2000 (`--set` overrides any setting) (a 60 m
region takes greedy ~1,000 steps with 4 AUVs) and the team started around (8, 8) m, without the
all-within-R_c rule (16 AUVs cannot all start within 8 m of each other at 2.5 m spacing). Each folder keeps its
episodes.csv, tables and scenario.json; its plots and curves are removed (they would make the
folders large). The summary table goes to <out>/table.md.
"""
from __future__ import annotations

import argparse
import shlex
from pathlib import Path

CELLS = [  # (folder, scenario, region side in m (1 m cells), team sizes)
    ("paper_25m", "paper", 25, [3, 4, 8, 16]),
    ("canyon_25m", "rocky", 25, [4]),
    ("seamount_25m", "seamount", 25, [4]),
    ("trench_25m", "trench", 25, [4]),
    ("paper_20m", "paper", 20, [4]),
    ("paper_40m", "paper", 40, [4]),
    ("paper_60m", "paper", 60, [4]),
    ("canyon_20m", "rocky", 20, [3]),
    ("seamount_40m", "seamount", 40, [8]),
    ("trench_60m", "trench", 60, [16]),
]
TERRAIN = {"paper": "paper (trained)", "rocky": "canyon", "seamount": "seamount", "trench": "trench"}
# The canyon is the rocky scenario's heightmap without its rocks. When the table was measured the
# cells under the rocks were never decided, so with them every policy ran to k_max (greedy, seed 0:
# 2,000 steps with the rocks, 133 without); belief.rock_cells now starts them decided empty.
TERRAIN_SETTINGS = {"rocky": {"obstacles": "[]"}}
POLICIES = ["docs/models/acsla_ddpg_teacher.pt", "docs/models/acsla_dqn_dagger.pt", "greedy", "lawnmower"]
SETTINGS = {"fusion.mode": "exact_once", "episode.k_max": "2000", "team.start.centre": "[8, 8]", "team.start.within_communication": "false"}
PRUNED = ("curves.npz", "entropy.png", "entropy_by_team_size.png", "final_map.png")
ACCURATE = 0.995  # #8's accuracy bar: the "fastest" column counts only searchers that keep it


def command(folder: str, scenario: str, region: int, teams: list[int], out: Path, episodes: int, workers: int, policies: list[str] = POLICIES, settings: dict[str, str] | None = None) -> list[str]:
    """The `acsla evaluate` arguments of one cell (`settings` override SETTINGS, the cell's own win)."""
    sets = {**SETTINGS, **(settings or {}), **TERRAIN_SETTINGS.get(scenario, {}), "region.size": f"[{region}, {region}]", "region.cells": f"[{region}, {region}]"}
    return [
        "evaluate", "--scenario", scenario, "--policy", *policies, "--num-auvs", *map(str, teams), "--targets", "3",
        "--episodes", str(episodes), "--seed", "0", "--workers", str(workers), "--no-progress", "--out", str(out / folder),
        *[a for k, v in sets.items() for a in ("--set", f"{k}={v}")],
    ]


def cell_arguments(parser: argparse.ArgumentParser, out: str) -> None:
    """The options every cell script takes: where, how many episodes, workers, which cells."""
    parser.add_argument("--out", default=out)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--only", nargs="*", default=None, help="run these cells only (folder names)")


def known_cells(only: list[str] | None, cells: list = CELLS) -> str | None:
    """The error for --only naming a cell that is not among `cells` (None: every name is known)."""
    unknown = sorted(set(only or []) - {c[0] for c in cells})
    return f"--only: no cell {', '.join(unknown)} (cells: {', '.join(c[0] for c in cells)})" if unknown else None


def run_cells(out: Path, episodes: int, workers: int, policies: list[str], settings: dict[str, str] | None = None, only: list[str] | None = None, cells: list = CELLS) -> None:
    """Each of `cells` (or those of `only`) through `acsla evaluate` into out/<cell>, each command
    printed first; a finished cell is skipped (and was pruned: a rerun of `acsla evaluate` would
    find no curves to plot), a new one pruned of its plots and curves. Exits with evaluate's code
    if it fails."""
    from acsla.cli import main as acsla
    from acsla.evaluate import read_rows

    for folder, scenario, region, teams in cells:
        if only is not None and folder not in only:
            continue
        argv = command(folder, scenario, region, teams, out, episodes, workers, policies, settings)
        print("acsla " + shlex.join(argv), flush=True)
        if len(read_rows(out / folder / "episodes.csv")) >= episodes * len(policies) * len(teams):
            continue
        code = acsla(argv)
        for name in PRUNED:
            (out / folder / name).unlink(missing_ok=True)
        if code:
            raise SystemExit(code)


def summary(out: Path, policies: list[str] = POLICIES) -> str:
    """One row per (cell, team size): mean search time ± s.e. per policy (accuracy and k_max hits
    where they are not 100% and 0), the first policy's time minus greedy's, paired on seeds, and
    the fastest policy of the row that keeps ACCURATE accuracy, with its mean as a multiple of
    greedy's (what the best searcher at hand reaches there: a fast one that misses targets does
    not count, #8's bar)."""
    from acsla.evaluate import mean_se, policy_labels, read_rows

    labels = policy_labels(policies)
    lines = [f"| terrain | region | AUVs | episodes | {' | '.join(labels)} | {labels[0]} − greedy, paired | fastest at ≥ {100 * ACCURATE:.1f}% accuracy, × greedy |", "|" + "---|" * (6 + len(policies))]
    for folder, scenario, region, teams in CELLS:
        rows = read_rows(out / folder / "episodes.csv")
        if not rows:  # a cell not run (--only)
            continue
        for n in teams:
            times = {p: {r["seed"]: r["search_time"] for r in rows if r["num_auvs"] == n and r["policy"] == p} for p in policies}
            cells, means, accurate = [], {}, {}
            for p, label in zip(policies, labels):
                ours = [r for r in rows if r["num_auvs"] == n and r["policy"] == p]
                mean, se = mean_se([r["search_time"] for r in ours])
                accuracy, hits = mean_se([r["accuracy"] for r in ours])[0], sum(r["hit_k_max"] for r in ours)
                if ours:
                    means[label] = mean
                    if accuracy >= ACCURATE:
                        accurate[label] = mean
                notes = ([f"{100 * accuracy:.1f}%"] if accuracy < 1 else []) + ([f"{hits:.0f} at k_max"] if hits else [])
                cells.append(f"{mean:.0f} ± {se:.0f}" + (f" ({', '.join(notes)})" if notes else "") if ours else "–")
            first, greedy = times[policies[0]], times["greedy"]
            diff, diff_se = mean_se([first[k] - greedy[k] for k in first.keys() & greedy.keys()])
            shown = "/".join(str(c) for c in sorted({len(t) for t in times.values()}))
            fastest = min(accurate, key=accurate.get) if accurate else None
            best = f" {fastest}, {means[fastest] / means['greedy']:.2f}x |" if fastest and "greedy" in means else " – |"
            lines.append(f"| {TERRAIN[scenario]} | {region} m | {n} | {shown} | " + " | ".join(cells) + (f" | {diff:+.0f} ± {diff_se:.0f} |" if diff == diff else " | – |") + best)
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    cell_arguments(parser, "docs/results/generalisation")
    parser.add_argument("--policy", nargs="+", default=POLICIES, help="policies to fly (the first is paired against greedy, which must be listed)")
    parser.add_argument("--fusion", choices=("exact_once", "consensus"), default="exact_once", help="fusion mode of every cell")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a scenario setting for every cell (after the defaults above)")
    args = parser.parse_args()
    if "greedy" not in args.policy:
        parser.error("--policy: greedy must be among the policies (the last column pairs the first against it)")
    if len(set(args.policy)) != len(args.policy):
        parser.error("--policy: a policy is listed twice")
    if known_cells(args.only):
        parser.error(known_cells(args.only))
    settings = {"fusion.mode": args.fusion}
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep or not key:
            parser.error(f"--set: expected KEY=VALUE, got {item!r}")
        settings[key] = value
    out = Path(args.out)
    run_cells(out, args.episodes, args.workers, args.policy, settings, args.only)
    (out / "table.md").write_text(summary(out, args.policy) + "\n")
    print(summary(out, args.policy))


if __name__ == "__main__":
    main()
