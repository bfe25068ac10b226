"""Reward-term ablation (SPEC §6: "show by ablation that every term earns its place").

    python train/ablate_rewards.py --out docs/results/ablation [--steps 1200] [--seeds 0 1] [--workers 2] [--backend ray [--address auto]]

A thin wrapper over the sweep of train/ablation_grid.yaml (`acsla sweep`; acsla/sweep.py): for
the full reward and for each term switched off (its weight set to 0), train the short DQN of
train/small.yaml on the small search (acsla/scenarios/small.yaml: 16 m x 16 m, 2 AUVs, k_max 150)
from each seed, then fly the trained team on the same unseen episodes. The cells go to
<out>/sweep (a rerun skips finished ones), random search on the same episodes to <out>/random;
this script writes ablation.csv, ablation.md (the team-map entropy after 50 steps, the search
time, the accuracy, the collisions and the share hitting k_max) and settings.json. Short runs on
a small search: a term whose removal changes nothing here may still matter in longer training.
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

GRID = Path(__file__).resolve().with_name("ablation_grid.yaml")
AXIS, SEED_AXIS = "reward", "train.seed"  # the grid's two axes
ENTROPY_AT = 50  # decision step of the entropy column
FIGURES = ("search_time", "accuracy", "collisions", "hit_k_max")


def figures(folder: Path, rows: list[dict]) -> dict[str, float]:
    """Mean figures of one policy's episodes in an evaluation folder, with its entropy after 50 steps."""
    from acsla.curves import Curves
    from acsla.evaluate import curve_name

    curves = Curves(folder)
    entropy = [curves.entropy(curve_name(r["policy"], r["targets"], r["num_auvs"], r["seed"])) for r in rows]
    return {"entropy_50": float(np.mean([float(e[min(ENTROPY_AT, len(e) - 1)]) for e in entropy])), **{k: float(np.mean([r[k] for r in rows])) for k in FIGURES}}


def variant_label(name: str, fields: dict) -> str:
    if not fields:
        return "all terms"
    return f"without {name} (" + ", ".join(f"{key.split('.')[-1]} = {value:g}" for key, value in fields.items()) + ")"


def main(argv: list[str] | None = None) -> int:
    from acsla import sweep
    from acsla.config import ConfigError, read_yaml

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="runs/ablation")
    parser.add_argument("--steps", type=int, default=1200)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--backend", choices=["local", "ray"], default="local")
    parser.add_argument("--address", default=None)
    args = parser.parse_args(argv)
    out = Path(args.out)
    data = read_yaml(GRID, what="--grid")
    data["axes"][SEED_AXIS] = args.seeds
    data["train"]["settings"].update({"run.total_steps": args.steps, "run.checkpoint_every": args.steps, "dqn.epsilon_steps": args.steps // 2})
    try:
        grid = sweep.grid_from(data, GRID)
        sweep.run(grid, out / "sweep", args.backend, args.address, args.workers)
    except ConfigError as err:
        print(f"acsla: error: {err}", file=sys.stderr)
        return 2
    rows = []
    for cell in grid.cells:
        (episodes,) = sweep.cell_rows(cell, out / "sweep").values()
        rows.append({"variant": cell.axes[AXIS], "seed": cell.axes[SEED_AXIS], **figures(cell.results(out / "sweep"), episodes)})
    random = random_search(grid, out / "random", args.workers)
    with (out / "ablation.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    spec = grid.file
    num_envs = grid.cells[0].job.train["config"]["env"]["num_envs"]
    lines = [f"Reward ablation: DQN, {args.steps} env steps x {num_envs} scenarios, seeds {args.seeds}; the means over seeds of the means over {spec.evaluate.episodes} unseen episodes.", "",
             "| reward | entropy after 50 steps (nats) | search time (steps) | accuracy | collisions | share hitting k_max |", "|---|---|---|---|---|---|"]
    table = [(variant_label(name, fields), [r for r in rows if r["variant"] == name]) for name, fields in spec.axes[AXIS].items()]
    for label, group in [*table, ("random search (no training)", [random])]:
        m = {k: np.mean([r[k] for r in group]) for k in ("entropy_50", *FIGURES)}
        lines.append(f"| {label} | {m['entropy_50']:.1f} | {m['search_time']:.1f} | {100 * m['accuracy']:.1f}% | {m['collisions']:.1f} | {100 * m['hit_k_max']:.0f}% |")
    text = "\n".join(lines) + "\n"
    (out / "ablation.md").write_text(text)
    (out / "settings.json").write_text(json.dumps({"steps": args.steps, "seeds": args.seeds, "scenario": spec.scenario, "config": f"train/{spec.train.config}"}, indent=1))
    print(text)
    return 0


def random_search(grid, out: Path, workers: int) -> dict[str, float]:
    """Random search on the grid's evaluation episodes, in the base scenario (resumable)."""
    from acsla.evaluate import evaluate
    from acsla.scenario import load_scenario

    scenario = load_scenario(grid.file.scenario)
    ev = grid.file.evaluate
    rows = evaluate(scenario, ["random"], [scenario.targets.count], [scenario.team.num_auvs], ev.episodes, ev.seed, out, workers=workers, progress=False)
    return figures(out, rows)


if __name__ == "__main__":
    sys.exit(main())
