"""Cost per act of `lookahead` against `greedy` (docs/planners.md): both planners' act() on the
same recorded decision steps, taking turns, best of --repeats rounds (a shared machine: the ratio
is the figure, the milliseconds move with the load).

    python docs/results/lookahead_cost.py [--episodes 2] [--repeats 7] [--mode exact_once]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from acsla.searchers import make_searcher
from acsla.task import make_env


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--mode", default="exact_once", choices=["consensus", "exact_once"])
    args = parser.parse_args()
    env = make_env("paper", **{"fusion.mode": args.mode})
    task = env.task
    views = []  # the steps lookahead itself flies, episode seeds 0, 1, ...
    for seed in range(args.episodes):
        task.reseed(seed)
        step = env.reset()
        policy = make_searcher("lookahead", np.random.default_rng(seed))
        policy.reset(task)
        while not step.last():
            views.append(task.view(step.observation))
            step = env.step(policy.act(views[-1]))
    planners = {name: make_searcher(name, np.random.default_rng(0)) for name in ("greedy", "lookahead")}
    best = dict.fromkeys(planners, np.inf)
    for _ in range(args.repeats):
        for name, planner in planners.items():
            planner.reset(task)
            start = time.perf_counter()
            for view in views:
                planner.act(view)
            best[name] = min(best[name], (time.perf_counter() - start) / len(views) * 1e3)
    print(f"{len(views)} steps ({args.mode}), best of {args.repeats}: greedy {best['greedy']:.2f} ms, lookahead {best['lookahead']:.2f} ms per act, ratio {best['lookahead'] / best['greedy']:.2f}")


if __name__ == "__main__":
    main()
