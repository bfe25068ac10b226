"""The `acsla` command: `acsla render ...`, `acsla bench world ...`.

Every command that takes --scenario reports a bad scenario as one line on stderr and exits 2.
"""
from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

from acsla.config import ConfigError, parse_assignment
from acsla.learning.config import SMALLER_MAPS

EXIT_USAGE = 2


def _scenario_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default="paper", help="a shipped scenario name or a YAML file (default: paper)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help="override one scenario field, e.g. --set sonar.d_max=20 or --set num_auvs=3 (repeatable)")
    parser.add_argument("--seed", type=int, default=None, help="episode seed (default: the scenario's seed; evaluate: episode e uses seed + e)")


def _backend_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--backend", choices=["local", "ray"], default="local", help="local: a process pool on this machine (default); ray: Ray workers (docs/cluster.md)")
    parser.add_argument("--address", default=None, metavar="auto|HOST:PORT", help="with --backend ray: the cluster to join (auto: the one this node is in; default: start a local Ray instance of --workers CPUs)")


def _load(args: argparse.Namespace):
    from acsla.scenario import load_scenario

    overrides = dict(parse_assignment(text) for text in args.overrides)
    return load_scenario(args.scenario, overrides)


def _parse_route(text: str) -> list[tuple[float, float]]:
    try:
        points = [tuple(float(v) for v in pair.split(",")) for pair in text.split()]
    except ValueError:
        points = []
    if not points or any(len(p) != 2 for p in points):
        raise argparse.ArgumentTypeError(f"a route is 'x,y x,y ...', got {text!r}")
    return points


def _check_policy(name: str, known, scenario=None) -> None:
    """A known searcher name, or a checkpoint that loads and (if a scenario is given) can fly it:
    its observation shapes and turns. The error as one line."""
    from acsla.searchers import is_checkpoint

    if is_checkpoint(name):
        from acsla.learning.checkpoint import CheckpointError
        from acsla.learning.common import load_policy
        from acsla.task import CooperativeSearch

        from acsla.searchers import scenario_for

        try:
            policy = load_policy(name)
            if scenario is not None:
                policy.reset(CooperativeSearch(scenario_for(name, scenario)))
        except (CheckpointError, ValueError) as err:
            raise ConfigError("--policy", f"{name}: {err}" if name not in str(err) else str(err)) from None
        return
    if name not in known:
        raise ConfigError("--policy", f"unknown policy {name!r} (known: {', '.join(known)}, or a checkpoint .pt file)")


def cmd_train(args: argparse.Namespace) -> int:
    import runpy

    from acsla import paths
    from acsla.learning.config import DDPGConfig, DQNConfig, load_config

    configs = {"dqn": DQNConfig, "ddpg": DDPGConfig}
    config = Path(args.config) if args.config else paths.TRAIN / f"{args.algorithm}.yaml"
    cfg = load_config(configs[args.algorithm], config, dict(parse_assignment(a) for a in args.assignments))
    script = runpy.run_path(str(paths.TRAIN / f"{args.algorithm}.py"))
    from acsla.folder_lock import hold
    from acsla.learning.checkpoint import CheckpointError
    from acsla.learning.guard import TrainingDiverged

    try:
        with hold(Path(cfg.run.out), "run.out"):  # one run per run folder (checkpoints, logs)
            checkpoint = script["main"](cfg, resume=args.resume, progress=not args.no_progress)
    except CheckpointError as err:
        raise ConfigError("--resume", str(err)) from None
    except TrainingDiverged as err:
        print(f"acsla train: {err}", file=sys.stderr)
        return 1
    curve = ""
    if cfg.run.logger == "csv":  # (TensorBoard draws its own)
        from acsla.plots import run_scalars, training_curves

        try:
            scalars = run_scalars(cfg.run.out)
        except ValueError:  # no periodic evaluation yet: the run stopped before run.eval_every
            scalars = None
        if scalars is not None:
            training_curves({Path(config).stem: scalars}, Path(cfg.run.out) / "training_curve.png")
            curve = f", its training curve {Path(cfg.run.out) / 'training_curve.png'}"
    print(f"trained {args.algorithm}: checkpoint {checkpoint}, metrics in {cfg.run.out}/{curve}")
    return 0


def cmd_curves(args: argparse.Namespace) -> int:
    from acsla.plots import run_scalars, training_curves

    labels = args.label or [Path(r).name for r in args.runs]
    if len(labels) != len(args.runs):
        raise ConfigError("--label", f"one per run: {len(args.runs)} runs, {len(labels)} labels")
    if len(set(labels)) < len(labels):  # one legend entry per label: a repeated one drew one run only
        if args.label:
            raise ConfigError("--label", f"one label per run, each different: got {' '.join(labels)}")
        labels = list(args.runs)  # runs/a/dqn and runs/b/dqn: their paths tell them apart
    out = Path(args.out)
    if out.suffix.lower() != ".png":
        raise ConfigError("--out", f"a .png file, got {args.out}")
    try:
        runs = {label: run_scalars(run) for label, run in zip(labels, args.runs)}
    except ValueError as err:
        raise ConfigError("curves", str(err)) from None
    out.parent.mkdir(parents=True, exist_ok=True)
    training_curves(runs, out)
    print(f"wrote {out}: the periodic evaluations of {len(runs)} run(s) against their baselines")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from acsla.learning.checkpoint import CheckpointError, export_policy

    try:
        out = export_policy(args.checkpoint, args.out, {"smaller_map": args.smaller_map} if args.smaller_map else None)
    except CheckpointError as err:
        raise ConfigError("export", str(err)) from None
    reads = f", reading smaller regions by {args.smaller_map}" if args.smaller_map else ""
    print(f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB): the policy of {args.checkpoint}, without its replay buffer and optimisers{reads}")
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    import numpy as np

    from acsla.policies import POLICIES
    from acsla.render import VideoOptions, render_mission
    from acsla.scenario import load_scenario
    from acsla.searchers import make_searcher, scenario_for
    from acsla.task import CooperativeSearch

    scenario = _load(args)
    options = VideoOptions(
        width=args.width, height=args.height, fps=args.fps, frames_per_step=args.frames_per_step, camera=args.camera,
        chase_auv=args.chase_auv, steps=args.steps, footprints=not args.no_footprints, hud=not args.no_hud, map_panel=not args.no_map,
    )
    _check_policy(args.policy, POLICIES, scenario)
    if args.route and args.policy != "waypoints":
        raise ConfigError("--route", "routes are flown by --policy waypoints")
    if args.route:  # the routes become the scenario's mission, so its validation applies
        n = scenario.team.num_auvs
        if len(args.route) not in (1, n):
            raise ConfigError("--route", f"give one route for all AUVs or one per AUV ({n}), got {len(args.route)}")
        routes = args.route * (n if len(args.route) == 1 else 1)
        scenario = load_scenario(scenario, {"mission.waypoints": [[list(p) for p in r] for r in routes]})
    options.check(scenario.team.num_auvs)
    task = CooperativeSearch(scenario_for(args.policy, scenario), seed=args.seed)
    policy = make_searcher(args.policy, np.random.default_rng(scenario.seed if args.seed is None else args.seed))
    frames = render_mission(task, policy, Path(args.out), options, snapshot=args.snapshot, progress=not args.no_progress)
    seconds = frames / options.fps
    summary = task.episode_summary()
    print(f"wrote {args.out}: {frames} frames, {seconds:.1f} s of video, {task.step} decision steps ({task.step * scenario.decision_period:.0f} s of mission)")
    print(f"{args.policy}: team entropy {summary['final_entropy']:.1f} nats, accuracy {summary['accuracy']:.2f}, " + ("episode finished" if task.done else "episode not finished"))
    if args.snapshot:
        print(f"wrote {args.snapshot}")
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from acsla.bench import bench_env, bench_scaling, bench_train, bench_world
    from acsla.scenario import MAX_AUVS

    for option in ("steps", "repeats", "workers", "table_episodes", "torch_threads"):
        if getattr(args, option) < 1:
            raise ConfigError(f"--{option.replace('_', '-')}", f"must be >= 1, got {getattr(args, option)}")
    if args.what == "train" and not 2 <= args.workers <= 4:
        raise ConfigError("--workers", f"train: must be between 2 and 4 (the processes that split B = 4 scenarios, against one), got {args.workers}")
    scenario = _load(args)
    seed = scenario.seed if args.seed is None else args.seed
    if args.what == "world":
        bench_world(scenario, steps=args.steps, repeats=args.repeats, seed=seed)
    elif args.what == "train":
        bench_train(scenario, steps=max(args.steps // 2, 2), processes=args.workers, repeats=args.repeats, torch_threads=args.torch_threads)
    else:
        if args.num_auvs or args.region:
            for n in args.num_auvs or []:
                if not 1 <= n <= MAX_AUVS:
                    raise ConfigError("--num-auvs", f"each team size must be between 1 and {MAX_AUVS}, got {n}")
            for r in args.region or []:
                if r < 10:
                    raise ConfigError("--region", f"each region size must be >= 10 m (twice the boundary margin plus room to fly), got {r:g}")
            bench_scaling(scenario, args.num_auvs or [scenario.team.num_auvs], args.region or [scenario.region.size[0]], steps=args.steps, repeats=args.repeats, seed=seed)
            return 0
        bench_env(scenario, steps=args.steps, repeats=args.repeats, seed=seed, table_episodes=args.table_episodes, workers=args.workers)
    return 0


def cmd_soak(args: argparse.Namespace) -> int:
    from acsla.scenario import MAX_AUVS
    from acsla.soak import COUNTS, soak

    if args.steps < 1 or args.workers < 1 or args.episode_steps < 1:
        raise ConfigError("--steps" if args.steps < 1 else "--workers" if args.workers < 1 else "--episode-steps", "must be >= 1")
    if not 1 <= args.max_auvs <= MAX_AUVS:
        raise ConfigError("--max-auvs", f"must be between 1 and {MAX_AUVS}, got {args.max_auvs}")
    totals = soak(args.steps, seed=0 if args.seed is None else args.seed, workers=args.workers, steps_per_episode=args.episode_steps, max_auvs=args.max_auvs)
    return 1 if any(totals[k] for k in COUNTS) else 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    import time

    from acsla import cluster
    from acsla.evaluate import check_distinct, evaluate, report
    from acsla.folder_lock import hold
    from acsla.policies import PLANNERS

    scenario = _load(args)
    # The scenario's own team size and target count stand unless an option names others
    targets = args.targets or [scenario.targets.count]
    num_auvs = args.num_auvs or [scenario.team.num_auvs]
    check_distinct(policy=args.policy, targets=targets, num_auvs=num_auvs)
    from acsla.scenario import load_scenario

    for n in num_auvs:  # validate every configuration before any work starts, and that every policy flies every team size
        for t in targets:
            load_scenario(scenario, {"team.num_auvs": n, "targets.count": t})
        for name in args.policy:
            _check_policy(name, PLANNERS, load_scenario(scenario, {"team.num_auvs": n}))
    if args.episodes < 1 or args.workers < 1:
        raise ConfigError("--episodes" if args.episodes < 1 else "--workers", "must be >= 1")
    out = Path(args.out)
    executor = cluster.executor(args.backend, args.address, args.workers)  # None: the local process pool
    start = time.perf_counter()
    seed = scenario.seed if args.seed is None else args.seed
    ran: list[dict] = []
    try:
        with hold(out, "--out"):  # a second run on this folder would count the first one's rows as its own
            rows = evaluate(scenario, args.policy, targets, num_auvs, args.episodes, seed, out, workers=args.workers, progress=not args.no_progress, on_row=ran.append, executor=executor)
            wall = time.perf_counter() - start
            print(report(out, rows, scenario, args.policy, targets, num_auvs, args.episodes, seed))
    finally:
        if executor is not None:  # also when the folder was refused before any episode ran
            executor.shutdown(wait=False, cancel_futures=True)
    resumed = f", {len(rows) - len(ran)} more were already in {out}" if len(rows) > len(ran) else ""
    print(f"wall time {wall:.0f} s for {len(ran)} episodes ({args.workers} workers){resumed}; results in {out}/")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from acsla import sweep

    grid = sweep.load_grid(args.grid)  # every cell validated before anything starts
    sweep.run(grid, Path(args.out), args.backend, args.address, args.workers)
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    """The main job: train the demo config, evaluate it against the baselines, show the team."""
    import contextlib

    from acsla import paths
    from acsla.folder_lock import hold
    from acsla.learning.config import DQNConfig, load_config

    from acsla.evaluate import check_distinct
    from acsla.scenario import load_scenario

    out = Path(args.out)
    cfg = load_config(DQNConfig, paths.TRAIN / "demo.yaml", {"run.out": str(out / "train"), **dict(parse_assignment(a) for a in args.assignments)})
    # The evaluation's options checked before the training, not minutes after it
    for option, value in (("--episodes", args.episodes), ("--workers", args.workers), ("--video-steps", args.video_steps)):
        if value < 1:
            raise ConfigError(option, f"must be >= 1, got {value}")
    check_distinct(targets=args.targets or [])
    scenario = load_scenario(cfg.env.scenario, cfg.env.overrides)
    for t in args.targets or []:
        load_scenario(scenario, {"targets.count": t})
    with contextlib.ExitStack() as held:  # the demo's folder, its run folder and its evaluation folder
        for folder, option in ((out, "--out"), (Path(cfg.run.out), "run.out"), (out / "eval", "--out")):
            held.enter_context(hold(folder, option))
        return _demo(args, cfg, out)


def _demo(args: argparse.Namespace, cfg, out: Path) -> int:
    """cmd_demo's work, while it holds its folders."""
    import runpy
    import time

    from acsla import paths
    from acsla.evaluate import evaluate, report
    from acsla.learning.checkpoint import load_checkpoint
    from acsla.learning.common import load_policy
    from acsla.policies import BASELINES
    from acsla.render import VideoOptions, render_mission
    from acsla.scenario import load_scenario
    from acsla.task import CooperativeSearch

    start = time.perf_counter()
    checkpoint = runpy.run_path(str(paths.TRAIN / "dqn.py"))["main"](cfg, progress=not args.no_progress)
    trained = time.perf_counter() - start
    print(f"trained the demo DQN in {trained / 60:.1f} min: {checkpoint}")
    best = checkpoint.parent / "best.pt"
    if best.exists():  # the policy of the best periodic evaluation, not necessarily the last one
        kept = load_checkpoint(best)
        print(f"evaluating {best}: the networks of step {kept['step']} (evaluation search time {kept['eval_search_time']:.0f})")
        checkpoint = best
    scenario = load_scenario(cfg.env.scenario, cfg.env.overrides)
    policies = [str(checkpoint), *BASELINES]
    targets = args.targets or [scenario.targets.count]  # the trained scenario's, unless asked
    rows = evaluate(scenario, policies, targets, [scenario.team.num_auvs], args.episodes, args.seed, out / "eval", workers=args.workers, progress=not args.no_progress)
    print(report(out / "eval", rows, scenario, policies, targets, [scenario.team.num_auvs], args.episodes, args.seed))
    task = CooperativeSearch(scenario, seed=args.seed)
    video = out / "trained_team.mp4"
    render_mission(task, load_policy(checkpoint), video, VideoOptions(steps=args.video_steps), snapshot=out / "trained_team.png", progress=not args.no_progress)
    print(f"wrote {video}; tables and plots in {out / 'eval'}/; total {(time.perf_counter() - start) / 60:.1f} min")
    return 0


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="acsla", description="Cooperative multi-AUV target search in MuJoCo.")
    sub = parser.add_subparsers(dest="command", required=True)

    render = sub.add_parser("render", help="fly a mission and write an MP4 (off-screen, EGL)")
    _scenario_args(render)
    render.add_argument("--out", default="mission.mp4", help="output video (default: mission.mp4)")
    render.add_argument("--steps", type=int, default=150, help="decision steps to fly (default: 150)")
    render.add_argument("--width", type=int, default=640)
    render.add_argument("--height", type=int, default=480)
    render.add_argument("--fps", type=int, default=20)
    render.add_argument("--frames-per-step", type=int, default=2, help="frames per decision step (default: 2)")
    render.add_argument("--camera", default="oblique", help="top, oblique or chase (default: oblique)")
    render.add_argument("--chase-auv", type=int, default=0, help="which AUV the chase camera follows")
    render.add_argument("--policy", default="waypoints", help="who flies: random, lawnmower, coverage, greedy, lookahead, a checkpoint .pt, or waypoints (the scenario's mission; default)")
    render.add_argument("--route", action="append", type=_parse_route, metavar="'x,y x,y ...'", help="with --policy waypoints: once for all AUVs, or once per AUV")
    render.add_argument("--no-map", action="store_true", help="do not draw the team-map panel")
    render.add_argument("--snapshot", default=None, help="also save the last frame as a PNG")
    render.add_argument("--no-footprints", action="store_true", help="do not draw the sonar footprints")
    render.add_argument("--no-hud", action="store_true", help="do not draw the status line")
    render.add_argument("--no-progress", action="store_true")
    render.set_defaults(func=cmd_render)

    evaluate = sub.add_parser("evaluate", help="run seeded episodes and report the paper's Table 1, entropy curves and maps")
    _scenario_args(evaluate)
    evaluate.add_argument("--policy", nargs="+", default=["random", "lawnmower", "coverage", "greedy"], help="planners (random, lawnmower, coverage, greedy, lookahead) or checkpoint .pt files to evaluate, each once")
    evaluate.add_argument("--targets", nargs="+", type=int, default=None, help="target counts (default: the scenario's targets.count; 2 3 4 gives Table 1)")
    evaluate.add_argument("--num-auvs", nargs="+", type=int, default=None, help="team sizes (default: the scenario's team.num_auvs; 3 4 5 6 7 gives Fig. 7)")
    evaluate.add_argument("--episodes", type=int, default=500, help="episodes per configuration (default: 500)")
    evaluate.add_argument("--out", default="results", help="output folder; a rerun resumes what is there (default: results)")
    evaluate.add_argument("--workers", type=int, default=2, help="worker processes (default: 2)")
    _backend_args(evaluate)
    evaluate.add_argument("--no-progress", action="store_true")
    evaluate.set_defaults(func=cmd_evaluate)

    sweep = sub.add_parser("sweep", help="a grid of scenario overrides (team sizes, fusion modes, reward weights, ...): one evaluate or train folder per cell, and a summary table")
    sweep.add_argument("--grid", required=True, help="the grid's YAML file (or the name of one in train/, e.g. ablation_grid.yaml)")
    sweep.add_argument("--out", default="runs/sweep", help="output folder: one folder per cell, summary.csv and summary.md; a rerun skips finished cells and resumes the others (default: runs/sweep)")
    sweep.add_argument("--workers", type=int, default=2, help="cells run at once, one worker each (default: 2)")
    _backend_args(sweep)
    sweep.set_defaults(func=cmd_sweep)

    demo = sub.add_parser("demo", help="the main job: train the demo DQN, evaluate it against the baselines, render the trained team")
    demo.add_argument("--out", default="runs/demo", help="output folder (default: runs/demo)")
    demo.add_argument("--episodes", type=int, default=10, help="evaluation episodes per policy and target count (default: 10)")
    demo.add_argument("--targets", nargs="+", type=int, default=None, help="target counts to evaluate (default: the training scenario's targets.count)")
    demo.add_argument("--seed", type=int, default=1000, help="first evaluation seed (default: 1000, unseen in training)")
    demo.add_argument("--workers", type=int, default=2)
    demo.add_argument("--video-steps", type=int, default=200, help="decision steps in the video (default: 200)")
    demo.add_argument("assignments", nargs="*", metavar="KEY=VALUE", help="overrides of train/demo.yaml")
    demo.add_argument("--no-progress", action="store_true")
    demo.set_defaults(func=cmd_demo)

    train = sub.add_parser("train", help="train ACSLA (SASF) with a YAML config")
    train.add_argument("algorithm", choices=["dqn", "ddpg"], help="dqn: dueling DQN; ddpg: actor-critic with continuous turns")
    train.add_argument("--config", default=None, help="YAML config (default: train/<algorithm>.yaml)")
    train.add_argument("assignments", nargs="*", metavar="KEY=VALUE", help="config overrides, e.g. run.total_steps=2000 dqn.lr=1e-4")
    train.add_argument("--resume", action="store_true", help="continue from <run.out>/checkpoint.pt")
    train.add_argument("--no-progress", action="store_true")
    train.set_defaults(func=cmd_train)

    curves = sub.add_parser("curves", help="plot training runs: periodic evaluations' search time against the baselines, team entropy, r_s (PNG)")
    curves.add_argument("runs", nargs="+", help="run folders (a run.out, or a scalars folder as in docs/results/learning)")
    curves.add_argument("--label", nargs="+", default=None, help="one legend label per run (default: the folder names)")
    curves.add_argument("--out", required=True, help="the PNG to write")
    curves.set_defaults(func=cmd_curves)

    export = sub.add_parser("export", help="copy a training checkpoint's policy alone into a small file (for sharing, docs, evaluate and render)")
    export.add_argument("checkpoint", help="a training checkpoint, e.g. runs/dqn/checkpoint.pt")
    export.add_argument("out", help="the policy file to write (.pt)")
    export.add_argument("--smaller-map", choices=SMALLER_MAPS, default=None, help="how the policy reads a region smaller than its training one: stretch (the default) or pad (docs/generalisation.md); the weights stay")
    export.set_defaults(func=cmd_export)

    soak = sub.add_parser("soak", help="fly many random scenarios and count MuJoCo warnings, NaN states, seabed contacts and boundary escapes (all must be 0)")
    soak.add_argument("--steps", type=int, default=100_000, help="decision steps in all (default: 100000)")
    soak.add_argument("--episode-steps", type=int, default=250, help="decision steps per episode (default: 250)")
    soak.add_argument("--max-auvs", type=int, default=32, help="team sizes are drawn from 1 to this (default: 32)")
    soak.add_argument("--workers", type=int, default=2, help="worker processes (default: 2)")
    soak.add_argument("--seed", type=int, default=None, help="seed of the episode draw (default: 0)")
    soak.set_defaults(func=cmd_soak)
    bench = sub.add_parser("bench", help="benchmarks that print figures")
    bench.add_argument("what", choices=["world", "env", "train"], help="world: the world step against raw MuJoCo; env: the search layer's cost and the Table-1 wall time; train: TorchRL frames/s for B = 1, 4, 16, B = 4 in one process and split over 2 processes, and the demo learners' gradient updates/s (DQN, DDPG) with their FLOPs and the updates/s this core's fp32 matrix-product ceiling allows")
    _scenario_args(bench)
    bench.add_argument("--steps", type=int, default=200, help="decision steps per round (default: 200); train: half as many batched env steps per round")
    bench.add_argument("--repeats", type=int, default=5, help="rounds; the best is reported (default: 5)")
    bench.add_argument("--table-episodes", type=int, default=2, help="env: episodes per Table-1 cell to time and project to 500 (default: 2)")
    bench.add_argument("--num-auvs", type=int, nargs="+", default=None, help="env: time these team sizes instead (a table of ms per step and per AUV-step)")
    bench.add_argument("--region", type=float, nargs="+", default=None, help="env: ... and these square region sizes in m, 1 m cells (with --num-auvs or alone)")
    bench.add_argument("--workers", type=int, default=2, help="env: worker processes for the Table-1 timing; train: processes stepping B = 4 scenarios (env.processes, 2 to 4), against one (default: 2)")
    bench.add_argument("--torch-threads", type=int, default=1, help="train: torch threads for the gradient updates and their ceiling, as run.torch_threads sets them in training (default: 1)")
    bench.set_defaults(func=cmd_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = make_parser()
    # key=value overrides may stand anywhere after the subcommand (argparse alone would only
    # take them before the first option)
    args, extra = parser.parse_known_args(argv)
    stray = [e for e in extra if e.startswith("-") or "=" not in e or not hasattr(args, "assignments")]
    if stray:
        parser.error(f"unrecognized arguments: {' '.join(stray)}")
    if extra:
        args.assignments = [*args.assignments, *extra]
    # `kill` (SIGTERM) unwinds like Ctrl-C, so an evaluation stops its worker processes with it
    previous = signal.signal(signal.SIGTERM, _exit_on_sigterm) if threading.current_thread() is threading.main_thread() else None
    try:
        return args.func(args)
    except ConfigError as err:
        print(f"acsla: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _exit_on_sigterm(signum: int, frame) -> None:
    raise SystemExit(128 + signum)


if __name__ == "__main__":
    sys.exit(main())
