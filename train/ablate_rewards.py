"""Reward-term ablation (SPEC §6: "show by ablation that every term earns its place").

    python train/ablate_rewards.py --out docs/results/ablation [--steps 1200] [--seeds 0 1] [--workers 2] [--backend ray [--address auto]]
    python train/ablate_rewards.py --grid train/ablation_route_grid.yaml --out docs/results/ablation_route --baselines greedy lawnmower

A thin wrapper over a sweep grid (`acsla sweep`; acsla/sweep.py) with an axis `reward` of named
variants, the first the full reward, and an axis `train.seed`. The default grid,
train/ablation_grid.yaml, trains the short DQN of train/small.yaml on the small search
(acsla/scenarios/small.yaml: 16 m x 16 m, 2 AUVs, k_max 150) with the full reward and with each
term switched off (its weight set to 0); train/ablation_route_grid.yaml the DDPG of Table 1
(train/ddpg_lawnmower_route_pass.yaml), with SASF against independent learners beside. Each
trained team then flies the same unseen episodes. The cells go to <out>/sweep (a rerun skips
finished ones), the `--baselines` (untrained searchers) on the same episodes of the full reward's
scenario to <out>/baselines; this script writes ablation.csv, ablation.md (the team-map entropy
after 50 steps, the search time, its paired difference with the full reward, the accuracy, the
collisions and the share hitting k_max; a variant that holds another's fields and more, as
independent learners hold the fields of SASF on their footing, is paired with that one too, in a
column of its own) and settings.json. `--steps` and `--seeds`, when given,
replace the grid's (a DQN grid's epsilon is then annealed over the first half of the steps), and
`--variants` keeps only the named reward variants (the full reward among them).
`--last K` flies each run's last K kept policies (run.keep_policies) on the same episodes, into
<out>/last/<cell>, and every figure is their mean: one checkpoint's search time can move by
several standard errors to the next one's.
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

GRID = Path(__file__).resolve().with_name("ablation_grid.yaml")  # the default grid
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


def paired(rows: list[dict], reference: list[dict]) -> tuple[float, float]:
    """Mean and standard error over episodes of `rows`' search time minus the full reward's
    (`reference`), each side first averaged over its training seeds' flights of that episode.
    The error is the episodes' alone: the spread between training seeds is in ablation.csv."""
    def by_episode(group: list[dict]) -> dict[int, float]:
        episodes = sorted({r["seed"] for r in group})
        return {e: float(np.mean([r["search_time"] for r in group if r["seed"] == e])) for e in episodes}

    a, b = by_episode(rows), by_episode(reference)
    gaps = np.array([a[e] - b[e] for e in a if e in b])
    return float(gaps.mean()), float(gaps.std(ddof=1) / np.sqrt(len(gaps))) if len(gaps) > 1 else float("nan")


def base_variant(name: str, variants: dict) -> str:
    """The variant `name` is also paired with: the one with the most fields that `name` has too,
    with the same values (the full reward, the first, when none has): independent learners are
    compared with SASF trained on their footing, not only with the full reward's."""
    own = variants[name]
    bases = [other for other, fields in variants.items() if fields and len(fields) < len(own) and all(k in own and own[k] == v for k, v in fields.items())]
    return max(bases, key=lambda other: len(variants[other]), default=next(iter(variants)))


def variant_label(name: str, fields: dict) -> str:
    """"all terms", "without <name> (beta4 = 0)", or, for a variant that trains otherwise (a
    train.* field), "all terms, <field> = <value>"."""
    if not fields:
        return "all terms"
    def shown(key: str, value) -> str:
        return f"{key.removeprefix('train.') if key.startswith('train.') else key.split('.')[-1]} = {value:g}" if isinstance(value, (int, float)) else f"{key.removeprefix('train.')} = {value}"

    if all(key.startswith("train.") for key in fields):
        return "all terms, " + ", ".join(shown(key, value) for key, value in fields.items())
    return f"without {name} (" + ", ".join(shown(key, value) for key, value in fields.items()) + ")"


def main(argv: list[str] | None = None) -> int:
    from acsla import sweep
    from acsla.config import ConfigError, read_yaml

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--grid", default=str(GRID), help="the sweep grid (default train/ablation_grid.yaml)")
    parser.add_argument("--out", default="runs/ablation")
    parser.add_argument("--steps", type=int, default=None, help="env steps per run (default: the grid's)")
    parser.add_argument("--seeds", type=int, nargs="+", default=None, help="training seeds (default: the grid's)")
    parser.add_argument("--variants", nargs="+", default=None, help="train and tabulate only these of the grid's reward variants (its first, the full reward, among them: every row is paired with it); the cells keep their names, so a later run of all resumes them")
    parser.add_argument("--baselines", nargs="+", default=["random"], help="untrained searchers flown on the same episodes")
    parser.add_argument("--last", type=int, default=1, help="fly each run's last K kept policies (run.keep_policies) and average over them: one checkpoint's figures move by several standard errors from one to the next")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--backend", choices=["local", "ray"], default="local")
    parser.add_argument("--address", default=None)
    args = parser.parse_args(argv)
    out, path = Path(args.out), Path(args.grid)
    try:
        check_arguments(args)
        data = read_yaml(path, what="--grid")
        check_grid(data)
        if args.variants is not None:
            data["axes"][AXIS] = chosen_variants(data["axes"][AXIS], args.variants)
        if args.seeds is not None:
            data["axes"][SEED_AXIS] = args.seeds
        if args.steps is not None:
            settings = data["train"].setdefault("settings", {})
            settings["run.total_steps"] = args.steps
            if "run.checkpoint_every" in settings:  # a grid that checkpoints at its end (train/ablation_grid.yaml) goes on doing so
                settings["run.checkpoint_every"] = args.steps
            if data["train"].get("algorithm", "dqn") == "dqn":
                settings["dqn.epsilon_steps"] = args.steps // 2
        grid = sweep.grid_from(data, path)
        sweep.run(grid, out / "sweep", args.backend, args.address, args.workers)
        cells = [(cell, *flights(cell, out, args.last, args.workers)) for cell in grid.cells]
        baselines = baseline_rows(grid, args.baselines, out / "baselines", args.workers)
    except ConfigError as err:
        print(f"acsla: error: {err}", file=sys.stderr)
        return 2
    spec = grid.file
    variants = list(spec.axes[AXIS])
    episodes_of = {name: [e for cell, _, episodes, _ in cells if cell.axes[AXIS] == name for e in episodes] for name in variants}
    reference = episodes_of[variants[0]]
    bases = {name: base_variant(name, spec.axes[AXIS]) for name in variants}
    based = any(base != variants[0] for base in bases.values())  # then the table has a column for them
    rows = []
    for cell, folder, episodes, _ in cells:
        gap, se = paired(episodes, reference)
        rows.append({"variant": cell.axes[AXIS], "seed": cell.axes[SEED_AXIS], **figures(folder, episodes), "minus_full": gap, "minus_full_se": se})
        if based:
            base = bases[cell.axes[AXIS]]
            rows[-1].update(zip(("base", "minus_base", "minus_base_se"), (base, *paired(episodes, episodes_of[base]))))
    with (out / "ablation.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    config = grid.cells[0].job.train["config"]
    algorithm, steps, seeds = grid.cells[0].job.train["algorithm"].upper(), config["run"]["total_steps"], list(spec.axes[SEED_AXIS])
    kept = f" x the last {args.last} kept policies of each run (steps {', '.join(map(str, cells[0][3]))})" if args.last > 1 else ""
    lines = [f"Reward ablation: {algorithm}, {steps} env steps x {config['env']['num_envs']} scenarios, training seeds {seeds}; the means over seeds{kept} of the means over {spec.evaluate.episodes} unseen episodes"
             f" (seeds {grid.cells[0].job.seed}-{grid.cells[0].job.seed + spec.evaluate.episodes - 1}); paired: per episode, each side's mean over its flights of it, ± s.e. over the episodes.", "",
             "| reward | entropy after 50 steps (nats) | search time (steps) | − all terms, paired (steps) |" + (" − its base variant, paired (steps) |" if based else "") + " accuracy | collisions | share hitting k_max |",
             "|---|---|---|---|" + ("---|" if based else "") + "---|---|---|"]

    def against_base(name: str) -> str:
        if bases.get(name, variants[0]) == variants[0]:
            return " – |"
        gap, se = paired(episodes_of[name], episodes_of[bases[name]])
        return f" {gap:+.1f} ± {se:.1f} ({bases[name]}) |"

    table = [(variant_label(name, spec.axes[AXIS][name]), [r for r in rows if r["variant"] == name], paired(episodes_of[name], reference), against_base(name)) for name in variants]
    table += [(f"{name} (no training)", [figures(out / "baselines", episodes)], paired(episodes, reference), " – |") for name, episodes in baselines.items()]
    for label, group, (gap, se), base in table:
        m = {k: np.mean([r[k] for r in group]) for k in ("entropy_50", *FIGURES)}
        lines.append(f"| {label} | {m['entropy_50']:.1f} | {m['search_time']:.1f} | {gap:+.1f} ± {se:.1f} |" + (base if based else "") + f" {100 * m['accuracy']:.1f}% | {m['collisions']:.1f} | {100 * m['hit_k_max']:.0f}% |")
    text = "\n".join(lines) + "\n"
    (out / "ablation.md").write_text(text)
    (out / "settings.json").write_text(json.dumps({"grid": str(path), "steps": steps, "seeds": seeds, "scenario": spec.scenario, "config": spec.train.config, "variants": variants, "baselines": args.baselines, "last": args.last}, indent=1))
    print(text)
    return 0


def check_arguments(args) -> None:
    """One-line errors for bad options, before anything trains."""
    from acsla.config import ConfigError
    from acsla.policies import PLANNERS

    if args.last < 1:
        raise ConfigError("--last", f"must be >= 1, got {args.last}")
    unknown = [name for name in args.baselines if name not in PLANNERS]
    if unknown:
        raise ConfigError("--baselines", f"unknown planner {unknown[0]!r} (known: {', '.join(PLANNERS)})")


def check_grid(data: dict) -> None:
    """An ablation grid trains (run: train) over exactly the axes reward (named variants, the
    first the full reward: no fields) and train.seed: its rows are paired on episodes, so every
    cell flies the same scenario."""
    from acsla.config import ConfigError

    axes = data.get("axes") if isinstance(data.get("axes"), dict) else {}
    if data.get("run") != "train" or set(axes) != {AXIS, SEED_AXIS} or not isinstance(axes[AXIS], dict) or not axes[AXIS] or next(iter(axes[AXIS].values())):
        raise ConfigError("--grid", f"an ablation grid has run: train and the axes {AXIS} (named variants, the full reward first, with no fields) and {SEED_AXIS}, nothing else")


def chosen_variants(variants: dict, names: list[str]) -> dict:
    """The grid's reward variants named in `names` (--variants), in the grid's order."""
    from acsla.config import ConfigError

    unknown = [name for name in names if name not in variants]
    if unknown:
        raise ConfigError("--variants", f"no variant {unknown[0]!r} in the grid (its variants: {', '.join(variants)})")
    full = next(iter(variants))
    if full not in names:
        raise ConfigError("--variants", f"must include the grid's first variant, {full!r} (the full reward): every row is paired with it")
    return {name: fields for name, fields in variants.items() if name in names}


def flights(cell, out: Path, last: int, workers: int) -> tuple[Path, list[dict], list[int]]:
    """The evaluation folder and episodes of one cell's run, and the training steps of the
    policies that flew them: the sweep's own (its final policy),
    or with `last` > 1 its last `last` kept policies (<cell>/policies/step_<N>.pt, run.keep_policies)
    flown on the same episodes into <out>/last/<cell> (resumable)."""
    from acsla import sweep
    from acsla.config import ConfigError, build
    from acsla.evaluate import evaluate
    from acsla.scenario import Scenario

    job = cell.job
    if last == 1:
        return cell.results(out / "sweep"), next(iter(sweep.cell_rows(cell, out / "sweep").values())), [job.train["config"]["run"]["total_steps"]]
    steps = {int(p.stem.removeprefix("step_")): p for p in (out / "sweep" / cell.name / "policies").glob("step_*.pt")}
    kept = [steps[k] for k in sorted(steps) if k > 0]  # step 0: a teacher's pretraining alone, no RL
    if len(kept) < last:
        raise ConfigError("--last", f"cell {cell.name} kept {len(kept)} policies after RL steps, fewer than {last} (train with run.keep_policies: true)")
    policies = [str(p.resolve()) for p in kept[-last:]]
    scenario = build(Scenario, json.loads(json.dumps(job.scenario)))
    folder = out / "last" / cell.name
    rows = evaluate(scenario, policies, [scenario.targets.count], [scenario.team.num_auvs], job.episodes, job.seed, folder, workers=workers, progress=False)
    return folder, rows, [int(Path(p).stem.removeprefix("step_")) for p in policies]


def baseline_rows(grid, names: list[str], out: Path, workers: int) -> dict[str, list[dict]]:
    """The untrained searchers on the grid's evaluation episodes, in the full reward's scenario
    (the training config's, with the grid's overrides), by name (resumable)."""
    from acsla.config import build
    from acsla.evaluate import evaluate
    from acsla.scenario import Scenario

    first = grid.cells[0].job
    scenario = build(Scenario, json.loads(json.dumps(first.scenario)))
    rows = evaluate(scenario, names, [scenario.targets.count], [scenario.team.num_auvs], first.episodes, first.seed, out, workers=workers, progress=False)
    return {name: [r for r in rows if r["policy"] == name] for name in names}


if __name__ == "__main__":
    sys.exit(main())
