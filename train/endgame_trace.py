"""What a lawnmower search's endgame is made of: per episode, when the lanes end, which cells no
map has decided then, and every `--every` steps the cells open on the team map against those no
map has decided (the rest are decided on some map but not on their mean).

    python train/endgame_trace.py --scenario trench --region 60 --num-auvs 16 --seeds 100 101 102 103   # from the checkout

The settings are train/generalisation.py's (exact-once, k_max 2000, the team started around
(8, 8) m, not all within R_c) with `planners.lane_split: rows`; `--set KEY=VALUE` adds others.
"""
from __future__ import annotations

import argparse
import runpy
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
TABLE = runpy.run_path(str(HERE / "generalisation.py"))


def trace(env, seed: int, every: int) -> dict:
    """One seeded lawnmower episode: the step its lanes end, the cells no map has decided then
    (their centres), the (step, team open, no map decided) trace, and the episode summary."""
    from acsla.belief import undeclared
    from acsla.metrics import team_map
    from acsla.policies import make_policy

    task = env.task
    b = task.scenario.belief
    policy = make_policy("lawnmower", np.random.default_rng(seed))
    task.reseed(seed)
    step = env.reset()
    policy.reset(task)
    lanes_end, holes, rows = None, [], []
    while not step.last():
        step = env.step(policy.act(task.view(step.observation)))
        P = task.belief.P
        nobody = (undeclared(P, b.p_minus, b.p_plus) | ~task.world.active[:, None]).all(axis=0)
        if lanes_end is None and (policy.guide.laps > 0).all():
            lanes_end, holes = task.step, task.world.sonar.cell_xy[nobody].tolist()
        if task.step % every == 0:
            rows.append((task.step, int(undeclared(team_map(P, task.world.active), b.p_minus, b.p_plus).sum()), int(nobody.sum())))
    return {"lanes_end": lanes_end, "holes": holes, "trace": rows, **task.episode_summary()}


def main() -> None:
    from acsla.config import parse_assignment
    from acsla.scenario import load_scenario
    from acsla.task import make_env

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", default="trench")
    parser.add_argument("--region", type=int, default=60, help="square region side, m (1 m cells)")
    parser.add_argument("--num-auvs", type=int, default=16)
    parser.add_argument("--seeds", type=int, nargs="+", default=[100, 101, 102, 103])
    parser.add_argument("--every", type=int, default=25, help="trace every this many steps")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    sets = {**TABLE["SETTINGS"], **TABLE["TERRAIN_SETTINGS"].get(args.scenario, {}), "planners.lane_split": "rows",
            "region.size": f"[{args.region}, {args.region}]", "region.cells": f"[{args.region}, {args.region}]", "team.num_auvs": str(args.num_auvs), "targets.count": "3"}
    overrides = dict(parse_assignment(text) for text in [f"{k}={v}" for k, v in sets.items()] + args.set)
    scenario = load_scenario(args.scenario, overrides)
    env = make_env(scenario)
    margin, size = scenario.team.boundary_margin, np.asarray(scenario.region.size)
    for seed in args.seeds:
        t = trace(env, seed, args.every)
        holes = np.asarray(t["holes"]).reshape(-1, 2)
        edge = int(((holes < margin) | (holes > size - margin)).any(axis=1).sum())
        print(f"seed {seed}: search time {t['search_time']:.0f}, all targets declared at {t['steps_to_all_targets']:.0f}, lanes end at {t['lanes_end']}; "
              f"no map has decided then {len(holes)} cells, {edge} of them within the boundary margin of an edge: {[tuple(round(float(v), 1) for v in c) for c in holes[:8]]}")
        print("   (step, open on the team map, decided on no map):", t["trace"])


if __name__ == "__main__":
    main()
