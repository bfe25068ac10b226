"""Where a search's time goes under each fusion mode: the step at which every cell is decided on at
least one AUV's own map (the team holds the knowledge) against the step at which the team map, the
mean of the AUVs' maps, is decided (the episode ends). The gap is time spent passing decisions
around the team rather than looking (docs/planners.md).

    python train/decision_lag.py --policy greedy --episodes 20 [--mode consensus exact_once] [--targets 3]

A policy is a baseline name or a checkpoint (.pt). Episode e uses seed e, as in `acsla evaluate`.
"""
from __future__ import annotations

import argparse

import numpy as np

from acsla.belief import undeclared
from acsla.evaluate import play
from acsla.searchers import make_searcher, own_overrides
from acsla.task import make_env


def episode(env, policy_name: str, seed: int) -> tuple[int, int]:
    """(search time, first step with every cell decided on some AUV's map) of one episode."""
    task = env.task
    belief = task.scenario.belief
    known: list[int] = []

    def look() -> None:
        active = task.world.active  # a failed AUV's frozen map holds nothing the team can use
        decided = ~undeclared(task.belief.P[active], belief.p_minus, belief.p_plus)
        if not known and decided.any(axis=0).all():
            known.append(task.step)

    play(env, make_searcher(policy_name, np.random.default_rng(seed)), seed, on_step=look)
    return task.step, (known or [task.step])[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", default="greedy")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--mode", nargs="+", default=["consensus", "exact_once"], choices=["consensus", "exact_once"])
    parser.add_argument("--targets", type=int, default=3)
    args = parser.parse_args()
    print(f"{args.policy}, {args.targets} targets, {args.episodes} episodes (seeds 0-{args.episodes - 1}); mean ± s.e.\n")
    print("| fusion | search time | every cell decided on some map | after that, share of the search |")
    print("|---|---|---|---|")
    for mode in args.mode:
        env = make_env("paper", **{"fusion.mode": mode, "targets.count": args.targets, **own_overrides(args.policy)})
        runs = np.array([episode(env, args.policy, seed) for seed in range(args.episodes)], dtype=float)
        share = (runs[:, 0] - runs[:, 1]) / runs[:, 0]
        se = lambda x: x.std(ddof=1) / np.sqrt(len(x)) if len(x) > 1 else 0.0  # noqa: E731
        print(f"| {mode} | {runs[:, 0].mean():.1f} ± {se(runs[:, 0]):.1f} | {runs[:, 1].mean():.1f} ± {se(runs[:, 1]):.1f} | {100 * share.mean():.0f} ± {100 * se(share):.0f}% |")


if __name__ == "__main__":
    main()
