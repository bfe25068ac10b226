"""Reward-term ablation (SPEC §6: "show by ablation that every term earns its place").

    python train/ablate_rewards.py --out docs/results/ablation [--steps 1200] [--seeds 0 1] [--workers 2]

For the full reward and for each term switched off (its weight set to 0), train the short DQN of
train/small.yaml on the small search (acsla/scenarios/small.yaml: 16 m x 16 m, 2 AUVs, k_max 150)
from each seed, then fly the trained team on the same unseen episodes and report the team-map
entropy after 50 steps, the search time, the accuracy and the collisions. Short runs on a small
search: a term whose removal changes nothing here may still matter in longer training.
"""
from __future__ import annotations

import argparse
import csv
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

TERMS = {"declare": "beta1", "all_found": "beta2", "missed": "beta3", "dispersion": "beta4", "collision": "beta5", "time": "beta6", "uncertainty": "beta7"}
EVAL_SEEDS = range(500, 508)


def fly(policy) -> dict[str, float]:
    """Mean figures of a searcher over the evaluation episodes of the small search."""
    from acsla.evaluate import play
    from acsla.task import make_env

    env = make_env("small")
    rows, entropy = [], []
    for seed in EVAL_SEEDS:
        rows.append(play(env, policy(seed), seed))
        entropy.append(env.task.metrics.entropy[min(50, len(env.task.metrics.entropy) - 1)])
    return {"entropy_50": float(np.mean(entropy)), **{k: float(np.mean([r[k] for r in rows])) for k in ("search_time", "accuracy", "collisions", "hit_k_max")}}


def run_variant(job: tuple[str, int, int, str]) -> dict:
    import runpy

    import torch

    from acsla import paths
    from acsla.config import to_dict
    from acsla.learning.checkpoint import load_checkpoint
    from acsla.learning.common import load_policy
    from acsla.learning.config import DQNConfig, load_config

    torch.set_num_threads(1)
    variant, seed, steps, out = job
    overrides = {} if variant == "full" else {f"reward.{TERMS[variant]}": 0.0}
    changes = {"seed": seed, "run.total_steps": steps, "run.checkpoint_every": steps, "dqn.epsilon_steps": steps // 2, "run.out": str(Path(out) / f"{variant}_seed{seed}"), "env.overrides": overrides}
    cfg = load_config(DQNConfig, paths.ROOT / "train" / "small.yaml", changes)
    checkpoint = Path(cfg.run.out) / "checkpoint.pt"
    if not (checkpoint.exists() and load_checkpoint(checkpoint)["config"] == to_dict(cfg)):  # a rerun reuses finished runs
        checkpoint = runpy.run_path(str(paths.ROOT / "train" / "dqn.py"))["main"](cfg, progress=False)
    learned = load_policy(checkpoint)
    return {"variant": variant, "seed": seed, **fly(lambda s: learned)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="runs/ablation")
    parser.add_argument("--steps", type=int, default=1200)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(v, s, args.steps, str(out / "runs")) for v in ("full", *TERMS) for s in args.seeds]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        rows = list(pool.map(run_variant, jobs))
    from acsla.policies import make_policy

    random = fly(lambda s: make_policy("random", np.random.default_rng(s)))
    with (out / "ablation.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    lines = [f"Reward ablation: DQN, {args.steps} env steps x 2 scenarios, seeds {args.seeds}; the means over seeds of the means over {len(EVAL_SEEDS)} unseen episodes.", "",
             "| reward | entropy after 50 steps (nats) | search time (steps) | accuracy | collisions | share hitting k_max |", "|---|---|---|---|---|---|"]
    for variant in ("full", *TERMS):
        group = [r for r in rows if r["variant"] == variant]
        m = {k: np.mean([r[k] for r in group]) for k in ("entropy_50", "search_time", "accuracy", "collisions", "hit_k_max")}
        label = "all terms" if variant == "full" else f"without {variant} ({TERMS[variant]} = 0)"
        lines.append(f"| {label} | {m['entropy_50']:.1f} | {m['search_time']:.1f} | {100 * m['accuracy']:.1f}% | {m['collisions']:.1f} | {100 * m['hit_k_max']:.0f}% |")
    lines.append(f"| random search (no training) | {random['entropy_50']:.1f} | {random['search_time']:.1f} | {100 * random['accuracy']:.1f}% | {random['collisions']:.1f} | {100 * random['hit_k_max']:.0f}% |")
    text = "\n".join(lines) + "\n"
    (out / "ablation.md").write_text(text)
    (out / "settings.json").write_text(json.dumps({"steps": args.steps, "seeds": args.seeds, "scenario": "small", "config": "train/small.yaml"}, indent=1))
    print(text)


if __name__ == "__main__":
    main()
