"""Cost per act of `lookahead` against `greedy` (docs/planners.md): both planners' act() on the
same recorded decision steps, taking turns, best of --repeats rounds (a shared machine: the ratio
is the figure, the milliseconds move with the load).

    python docs/results/lookahead_cost.py [--episodes 2] [--repeats 7] [--mode exact_once] [--against 0b480a3]

--against REV also times the planner as it was at git revision REV (its lookahead.py loaded
beside today's, on the same steps, in the same rounds).
"""
from __future__ import annotations

import argparse
import importlib.util
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from acsla.searchers import make_searcher
from acsla.task import make_env


def planner_at(rev: str):
    """A LookaheadPlanner built from acsla/policies/lookahead.py as it was at git revision `rev`."""
    root = Path(__file__).resolve().parents[2]
    source = subprocess.run(["git", "-C", str(root), "show", f"{rev}:acsla/policies/lookahead.py"], check=True, capture_output=True, text=True).stdout
    with tempfile.NamedTemporaryFile("w", suffix=".py", delete=False) as f:
        f.write(source)
    spec = importlib.util.spec_from_file_location(f"lookahead_{rev}", f.name)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    Path(f.name).unlink()
    return module.LookaheadPlanner()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--mode", default="exact_once", choices=["consensus", "exact_once"])
    parser.add_argument("--against", help="a git revision whose lookahead to time too")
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
    if args.against:
        planners[f"lookahead@{args.against}"] = planner_at(args.against)
    best = dict.fromkeys(planners, np.inf)
    for _ in range(args.repeats):
        for name, planner in planners.items():
            planner.reset(task)
            start = time.perf_counter()
            for view in views:
                planner.act(view)
            best[name] = min(best[name], (time.perf_counter() - start) / len(views) * 1e3)
    print(f"{len(views)} steps ({args.mode}), ms per act, best of {args.repeats}: " + ", ".join(f"{name} {ms:.2f} ({ms / best['greedy']:.2f}x greedy)" for name, ms in best.items()))


if __name__ == "__main__":
    main()
