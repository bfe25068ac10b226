"""Benchmarks that print figures; ratios are measured against a floor in the same run."""
from __future__ import annotations

import time
from typing import Any, Callable

import mujoco
import numpy as np

from acsla.scenario import Scenario, load_scenario
from acsla.simulation import World
from acsla.world import SONAR_GEOM_GROUPS


def _interleaved(rounds: dict[str, Callable[[], float]], repeats: int) -> dict[str, float]:
    """Each round's best (smallest) time over `repeats`, the rounds taking turns so that they all
    see the same machine load: the least disturbed figures on a shared machine."""
    best = {name: float("inf") for name in rounds}
    for _ in range(repeats):
        for name, run in rounds.items():
            best[name] = min(best[name], run())
    return best


def _world_round(world: World, commands: np.ndarray) -> float:
    """Seconds per decision step of World.step over the given heading changes, from a reset."""
    world.reset()
    start = time.perf_counter()
    for command in commands:
        world.step(command)
    return (time.perf_counter() - start) / len(commands)


def reference_twin(scenario: Scenario) -> Scenario:
    """The same scenario flown with the reference physics (implicitfast at 10 ms), the setting the
    fast default replaced: the benchmarks time both in one run."""
    return load_scenario(scenario, {"physics.preset": "reference"})


def bench_world(scenario: Scenario, steps: int = 200, repeats: int = 5, seed: int = 0, out=print) -> dict[str, float]:
    """World step (physics substeps + autopilot + sonar) of the scenario's physics setting, of the
    reference setting, and the raw MuJoCo floor of the scenario's setting, in one interleaved run.

    The floor runs on a copy of the same MjData: mj_step for the same substeps, then the same
    rays through mj_multiRay (one call per AUV, as rays from one origin share a call). The world
    loops fly the same random heading changes.
    """
    world = World(scenario, seed=seed)
    reference = World(reference_twin(scenario), seed=seed)
    rng = np.random.default_rng(seed)
    turn = scenario.team.max_turn
    commands = rng.uniform(-turn, turn, size=(max(steps, 10), world.num_auvs))
    substeps = scenario.physics.substeps

    # Warm up and record one scan's rays for the floor.
    for k in range(10):
        world.step(commands[k])
    origins = world.physics.sonar_origins()
    auv, cell = world.sonar.candidates(origins)
    delta = world.sonar.cell_points[cell] - origins[auv]
    unit = delta / np.linalg.norm(delta, axis=1, keepdims=True)
    groups = [(i, np.ascontiguousarray(unit[auv == i]).ravel(), int((auv == i).sum())) for i in range(world.num_auvs)]
    model = world.physics.model.ptr
    data = mujoco.MjData(model)
    mujoco.mj_copyData(data, model, world.physics.data.ptr)
    bodies = world.physics.hull_body
    cutoff = world.sonar.cutoff
    rays = sum(n for _, _, n in groups)
    geom = np.zeros(rays, np.int32)
    dist = np.zeros(rays)
    data.ctrl[:] = world.physics.data.ctrl

    def floor_round() -> float:
        start = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(model, data, substeps)
            lo = 0
            for i, vec, n in groups:
                mujoco.mj_multiRay(model, data, origins[i], vec, SONAR_GEOM_GROUPS, 1, int(bodies[i]), geom[lo : lo + n], dist[lo : lo + n], None, n, cutoff)
                lo += n
        return (time.perf_counter() - start) / steps

    rounds = {"world": lambda: _world_round(world, commands[:steps]), "reference": lambda: _world_round(reference, commands[:steps]), "floor": floor_round}
    best = _interleaved(rounds, repeats)
    w, r, f = best["world"], best["reference"], best["floor"]
    figures = {"world_ms": w * 1e3, "reference_ms": r * 1e3, "speedup": r / w, "floor_ms": f * 1e3, "ratio": w / f, "rays": rays, "auvs": world.num_auvs, "substeps": substeps}
    ph, ref = scenario.physics, reference.scenario.physics
    out(f"scenario {scenario.name}: {world.num_auvs} AUVs, ~{rays} sonar rays per step")
    out(f"physics {ph.preset}: {ph.integrator}, {substeps} substeps of {ph.timestep * 1e3:g} ms   reference: {ref.integrator}, {ref.substeps} substeps of {ref.timestep * 1e3:g} ms")
    out(f"world step (physics + autopilot + sonar): {w * 1e3:.3f} ms   reference physics: {r * 1e3:.3f} ms   reference/{ph.preset}: {r / w:.2f}x")
    out(f"floor (mj_step x {substeps} + mj_multiRay over the same rays): {f * 1e3:.3f} ms")
    out(f"world/floor ratio: {w / f:.2f}")
    return figures


def bench_sonar(scenario: Scenario, scans: int = 20, repeats: int = 200, seed: int = 0, out=print) -> dict[str, float]:
    """Sonar.cast (the compiled seabed tracer + MuJoCo near other geoms) against Sonar.cast_mujoco (all
    rays through MuJoCo, seabed mesh included) on the rays of `scans` recorded scans, each call
    timed alone and the two taking turns: the best call of each, per scan."""
    world = World(scenario, seed=seed)
    rng = np.random.default_rng(seed)
    turn = scenario.team.max_turn
    states = []
    for _ in range(scans):
        world.advance(rng.uniform(-turn, turn, world.num_auvs))
        origins = world.physics.sonar_origins()
        states.append((world.physics.data.qpos.copy(), origins, *world.sonar.candidates(origins)))
    best = {"new": np.full(scans, np.inf), "old": np.full(scans, np.inf)}
    casts = {"new": world.sonar.cast, "old": world.sonar.cast_mujoco}
    for k, (qpos, origins, auv, cell) in enumerate(states):
        world.physics.data.qpos[:] = qpos
        world.physics.forward()
        for _ in range(repeats):
            for name, cast in casts.items():
                start = time.perf_counter()
                cast(origins, auv, cell)
                best[name][k] = min(best[name][k], time.perf_counter() - start)
    new, old = best["new"].mean() * 1e3, best["old"].mean() * 1e3
    rays = float(np.mean([s[2].size for s in states]))
    out(f"scenario {scenario.name}: {world.num_auvs} AUVs, {rays:.0f} rays per scan; best call per scan, mean over {scans} scans")
    out(f"cast (compiled tracer): {new:.3f} ms   cast_mujoco: {old:.3f} ms   speed-up {old / new:.2f}x")
    return {"cast_ms": new, "cast_mujoco_ms": old, "speedup": old / new, "rays": rays, "auvs": world.num_auvs}


TABLE1_TARGETS = (2, 3, 4)  # the paper's Table 1
TABLE1_EPISODES = 500


def _env_round(env, commands: np.ndarray) -> float:
    """Seconds per env step over the given heading changes, resetting where an episode ends."""
    env.reset()
    elapsed = 0.0
    for command in commands:
        start = time.perf_counter()
        last = env.step(command).last()
        elapsed += time.perf_counter() - start
        if last:
            env.reset()
    return elapsed / len(commands)


def bench_env(scenario: Scenario, steps: int = 200, repeats: int = 3, seed: int = 0, table_episodes: int = 2, workers: int = 2, out=print) -> dict[str, float]:
    """The dm-control env step against the world step (the search layer's own cost), both in the
    scenario's physics setting and in the reference one (interleaved, so the ratio is of one
    machine state), and the wall time of a Table-1 evaluation (4 baselines x 2/3/4 targets),
    measured on `table_episodes` episodes per cell and projected to 500 (`project_table`: the
    workers' start-up counted once, not once per episode)."""
    import tempfile
    from pathlib import Path

    from acsla.evaluate import evaluate
    from acsla.policies import BASELINES
    from acsla.task import make_env

    rng = np.random.default_rng(seed)
    turn = scenario.team.max_turn
    commands = rng.uniform(-turn, turn, size=(steps, scenario.team.num_auvs))
    reference = reference_twin(scenario)
    world, env = World(scenario, seed=seed), make_env(scenario, seed=seed)
    ref_world, ref_env = World(reference, seed=seed), make_env(reference, seed=seed)
    rounds = {
        "world": lambda: _world_round(world, commands),
        "env": lambda: _env_round(env, commands),
        "ref_world": lambda: _world_round(ref_world, commands),
        "ref_env": lambda: _env_round(ref_env, commands),
    }
    best = _interleaved(rounds, repeats)
    w, e, rw, re_ = best["world"], best["env"], best["ref_world"], best["ref_env"]
    name = scenario.physics.preset
    out(f"scenario {scenario.name}: {scenario.team.num_auvs} AUVs, fusion {scenario.fusion.mode}")
    out(f"physics {name}:      world step {w * 1e3:.3f} ms   env step {e * 1e3:.3f} ms   search layer {(e - w) * 1e3:.3f} ms per step")
    out(f"physics reference: world step {rw * 1e3:.3f} ms   env step {re_ * 1e3:.3f} ms   search layer {(re_ - rw) * 1e3:.3f} ms per step")
    out(f"env step reference/{name}: {re_ / e:.2f}x   env/world ratio ({name}): {e / w:.2f}")
    figures = {"world_ms": w * 1e3, "env_ms": e * 1e3, "ratio": e / w, "reference_env_ms": re_ * 1e3, "speedup": re_ / e}
    figures.update(bench_search(scenario, steps, repeats, seed, out))
    if table_episodes > 0:
        cells = len(BASELINES) * len(TABLE1_TARGETS)
        finished: list[float] = []
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            rows = evaluate(scenario, list(BASELINES), list(TABLE1_TARGETS), [scenario.team.num_auvs], table_episodes, seed, Path(tmp), workers=workers, progress=False,
                            on_row=lambda row: finished.append(time.perf_counter() - start))
            wall = time.perf_counter() - start
        episodes = len(rows)
        # As many episodes done as there are cells: the first round (episode-major order; exactly
        # it on one worker, about it on more), the workers started and their envs built.
        first = finished[cells - 1]
        projected, per_episode = project_table(first, finished[-1], wall, episodes, cells, TABLE1_EPISODES)
        mean_steps = float(np.mean([r["search_time"] for r in rows]))
        on = f"{workers} worker" + ("s" if workers > 1 else "")
        out(f"Table-1 evaluation: {episodes} episodes (mean {mean_steps:.0f} steps) in {wall:.1f} s on {on}, the first {cells} (with the workers' start-up) in {first:.1f} s")
        basis = f"then {per_episode:.2f} s per episode" if episodes > cells else "start-up counted in every episode: use --table-episodes 2 or more to count it once"
        out(f"projected Table-1 wall time ({len(BASELINES)} baselines x {len(TABLE1_TARGETS)} target counts x {TABLE1_EPISODES} episodes) on {on}: {projected / 60:.1f} min ({basis}; #3's goal: <= 10 min on 2 cores)")
        figures.update(table_wall_s=wall, table_first_round_s=first, table_episode_s=per_episode, table_projected_min=projected / 60)
    return figures


def project_table(first_round: float, last_row: float, wall: float, episodes: int, cells: int, per_cell: int) -> tuple[float, float]:
    """(seconds, seconds per episode) for `per_cell` episodes in each of `cells` cells, from a run
    of `episodes` whose first round (one episode per cell, with the workers' start-up and their
    envs' construction) ended at `first_round` s, its last row at `last_row` and the whole call
    (the pool's shutdown and the folder's last writes after the rows) at `wall`: the start-up and
    the tail once, every later episode at the later rounds' rate. With one round only there is
    no later rate, so the start-up stays in every episode's share (an over-estimate)."""
    if episodes <= cells:
        per_episode = wall / episodes
        return per_episode * cells * per_cell, per_episode
    per_episode = (last_row - first_round) / (episodes - cells)
    return first_round + per_episode * cells * (per_cell - 1) + (wall - last_row), per_episode


def scaled_scenario(scenario: Scenario, num_auvs: int, region: float) -> Scenario:
    """The scenario with another team size and a square region of `region` m (1 m cells), the team
    started in a grid at the region's centre (not all within R_c: a large team cannot be)."""
    c = region / 2
    return load_scenario(scenario, {
        "num_auvs": num_auvs, "region.size": [region, region], "region.cells": [int(round(region)), int(round(region))],
        "team.start.positions": None, "team.start.centre": [c, c], "team.start.jitter": 0.0, "team.start.within_communication": False,
        "mission.waypoints": None, "fusion.dropouts": [],
    })


def bench_scaling(scenario: Scenario, team_sizes: list[int], regions: list[float], steps: int = 100, repeats: int = 2, seed: int = 0, out=print) -> list[dict[str, float]]:
    """Env step cost over team sizes and region sizes: ms per step and per AUV-step (the search
    layer and the sonar grow with the team; per AUV-step the cost should stay roughly flat)."""
    from acsla.task import make_env

    rows = []
    out(f"{'AUVs':>5} {'region m':>9} {'cells':>6} {'env ms/step':>12} {'ms per AUV-step':>16}")
    for region in regions:
        for n in team_sizes:
            sized = scaled_scenario(scenario, n, region)
            env = make_env(sized, seed=seed)
            commands = np.random.default_rng(seed).uniform(-sized.team.max_turn, sized.team.max_turn, size=(steps, n))
            ms = min(_env_round(env, commands) for _ in range(repeats)) * 1e3
            rows.append({"auvs": n, "region": region, "cells": sized.region.num_cells, "env_ms": ms, "per_auv_ms": ms / n})
            out(f"{n:>5} {region:>9g} {sized.region.num_cells:>6} {ms:>12.3f} {ms / n:>16.3f}")
    return rows


SEARCH_PARTS = {"belief": "_sense", "fusion": "_fuse", "metrics": "_score", "reward": "_rewards", "observation": "get_observation"}  # part -> CooperativeSearch method


def bench_search(scenario: Scenario, steps: int = 200, repeats: int = 3, seed: int = 0, out=print) -> dict[str, float]:
    """The search layer's cost per decision step split by part (ms), timed inside the env while it
    flies random heading changes: each part's median step (a shared machine's interruptions fall
    in the tails), the least of `repeats` runs. The parts are the task's own methods."""
    from acsla.task import make_env

    env = make_env(scenario, seed=seed)
    task = env.task
    spent: dict[str, float] = {}

    def timed(name: str, method: Callable) -> Callable:
        def run(*args, **kwargs):
            start = time.perf_counter()
            result = method(*args, **kwargs)
            spent[name] = spent.get(name, 0.0) + time.perf_counter() - start
            return result

        return run

    for name, method in SEARCH_PARTS.items():
        setattr(task, method, timed(name, getattr(task, method)))  # on the instance: the class is untouched
    rng = np.random.default_rng(seed)
    turn = scenario.team.max_turn
    commands = rng.uniform(-turn, turn, size=(steps, scenario.team.num_auvs))
    best = {name: float("inf") for name in SEARCH_PARTS}
    for _ in range(repeats):
        env.reset()
        rows = []
        for command in commands:
            spent.clear()
            last = env.step(command).last()
            rows.append([spent.get(name, 0.0) for name in SEARCH_PARTS])
            if last:
                env.reset()
        for name, ms in zip(SEARCH_PARTS, np.median(np.array(rows), axis=0) * 1e3):
            best[name] = min(best[name], float(ms))
    best["total"] = sum(best.values())
    out(f"search layer by part, ms per step ({scenario.team.num_auvs} AUVs, {scenario.region.cells[0]}x{scenario.region.cells[1]} cells, fusion {scenario.fusion.mode}): " + "  ".join(f"{name} {ms:.3f}" for name, ms in best.items()))
    return best


def _frames_round(env, steps: int, generator) -> float:
    """Env frames/s (scenario steps per second) over `steps` batched steps of random actions."""
    import torch

    td = env.reset()
    b = env.batch_size[0]
    start = time.perf_counter()
    for _ in range(steps):
        if env.actions == "discrete":
            td.set(("agents", "action"), torch.randint(0, env.num_actions, (b, env.num_auvs), generator=generator))
        else:
            td.set(("agents", "action"), torch.rand((b, env.num_auvs, 1), generator=generator) * 2 - 1)
        _, td = env.step_and_maybe_reset(td)
    return b * steps / (time.perf_counter() - start)


def count_flops(fn: Callable[[], object]) -> int:
    """Floating-point operations of one call of `fn`: torch's own FLOP formulas (matrix products
    and convolutions, forward and backward; elementwise work is not counted) over every op it
    dispatches. torch's FlopCounterMode cannot be used here: its module tracker calls bool() on
    TensorDicts."""
    import torch
    from torch.utils._python_dispatch import TorchDispatchMode
    from torch.utils._pytree import tree_map
    from torch.utils.flop_counter import flop_registry

    def shape(x):
        return x.shape if isinstance(x, torch.Tensor) else x

    class Counter(TorchDispatchMode):
        total = 0

        def __torch_dispatch__(self, func, types, args=(), kwargs=None):
            kwargs = kwargs or {}
            out = func(*args, **kwargs)
            formula = flop_registry.get(func._overloadpacket)
            if formula is not None:
                self.total += formula(*tree_map(shape, args), **tree_map(shape, kwargs), out_val=tree_map(shape, out))
            return out

    with Counter() as counter:
        fn()
    return int(counter.total)


MATMUL_SIZE = 1024  # the ceiling's square fp32 product


def matmul_round(calls: int = 4) -> Callable[[], float]:
    """A round for _interleaved: seconds per fp32 MATMUL_SIZE x MATMUL_SIZE product on the
    current torch threads, what the BLAS reaches on this core on the shape it likes best (a
    ceiling for networks whose work is matrix products and convolutions; its GFLOP/s is
    2 MATMUL_SIZE^3 over that time)."""
    import torch

    generator = torch.Generator().manual_seed(0)
    a, b = torch.rand((MATMUL_SIZE, MATMUL_SIZE), generator=generator), torch.rand((MATMUL_SIZE, MATMUL_SIZE), generator=generator)
    torch.mm(a, b)

    def run() -> float:
        start = time.perf_counter()
        for _ in range(calls):
            torch.mm(a, b)
        return (time.perf_counter() - start) / calls

    return run


def _learner_round(algorithm: str, updates: int, repeats: int, demonstration_steps: int, threads: tuple[int, ...] = (1,)) -> dict[str, Any]:
    """Gradient updates/s of one learner as its demo config trains it (train/demo.yaml for the DQN,
    train/ddpg_teacher.yaml for the DDPG: the demo's network, batch, n-step and teacher terms):
    the GradientStep the training script calls, on `batch` transitions sampled from the replay
    plus `teacher.batch` from the demonstrations (an RL update), and on `batch` demonstrations
    alone (a pretraining update). Both buffers hold `demonstration_steps` steps of the greedy
    planner's demonstrations (the replay with the teacher's labels only under teacher.dagger).
    Measured on each of `threads` torch threads (run.torch_threads), all the rounds taking turns,
    with the matrix-product ceiling on as many: per count, {"rl", "pretrain", "matmul_gflops"}."""
    import torch

    from acsla import paths
    from acsla.learning import ddpg, dqn
    from acsla.learning.common import Experience, input_shapes
    from acsla.learning.common import torch_threads as running_on
    from acsla.learning.config import DDPGConfig, DQNConfig, load_config
    from acsla.learning.sasf import SASFActors
    from acsla.learning.teacher import Teacher, demonstrate
    from acsla.torchrl_env import make_torchrl_env

    if algorithm == "dqn":
        cfg = load_config(DQNConfig, paths.ROOT / "train" / "demo.yaml")
        settings = cfg.dqn
    else:
        cfg = load_config(DDPGConfig, paths.ROOT / "train" / "ddpg_teacher.yaml")
        settings = cfg.ddpg
    teacher = cfg.teacher
    torch.manual_seed(cfg.seed)
    env = make_torchrl_env(cfg.env.scenario, num_envs=cfg.env.num_envs, seed=cfg.seed, actions="discrete" if algorithm == "dqn" else "continuous", num_actions=cfg.env.num_actions, **cfg.env.overrides)
    shapes = input_shapes(env)
    if algorithm == "dqn":
        net = dqn.make_qnet(shapes, cfg.env.num_actions, cfg.net)
        actors = SASFActors(net, cfg.sasf.learner)
        loss, target = dqn.make_loss(net, cfg.env.num_actions, settings)
        step = dqn.GradientStep(loss, target, torch.optim.Adam(loss.parameters(), lr=settings.lr), net, teacher)
    else:
        learner = ddpg.make_learner(shapes, cfg.net, settings, teacher)
        actors, step = SASFActors(learner.actor, cfg.sasf.learner), learner.step
    shown, _ = demonstrate(env, Teacher(teacher.policy, env, cfg.seed), demonstration_steps, settings.n_step, settings.gamma, cfg.seed)
    experience = Experience(cfg.seed, settings.buffer, settings.batch, actors, demonstrations=len(shown))
    experience.demonstrations.extend(shown)
    experience.replay.extend(shown if teacher.dagger else shown.exclude("expert"))
    weight = teacher.weight_at(0)
    rounds = {
        "rl": lambda: step(experience.replay.sample(), experience.shown(teacher.batch), weight),
        "pretrain": lambda: step(None, experience.demonstrations.sample(settings.batch), weight),
    }

    def timed(update) -> Callable[[], float]:
        def run() -> float:
            start = time.perf_counter()
            for _ in range(updates):
                update()
            return updates / (time.perf_counter() - start)
        return run

    def on(count: int, run: Callable[[], float]) -> Callable[[], float]:
        def on_threads() -> float:
            with running_on(count):
                return run()
        return on_threads

    for count in threads:  # warm-up: the first passes allocate (per thread count, oneDNN's own)
        with running_on(count):
            for update in rounds.values():
                update()
    # the matrix-product ceiling takes turns with the updates: it sees the load they see
    timed_rounds = {}
    for count in threads:
        timed_rounds.update({f"{name}@{count}": on(count, lambda f=timed(u): 1.0 / f()) for name, u in rounds.items()})
        timed_rounds[f"matmul@{count}"] = on(count, matmul_round())
    best = _interleaved(timed_rounds, repeats)
    flops = {f"{name}_flops": count_flops(u) for name, u in rounds.items()}
    by_threads = {count: {**{name: 1.0 / best[f"{name}@{count}"] for name in rounds}, "matmul_gflops": 2 * MATMUL_SIZE**3 / best[f"matmul@{count}"] / 1e9} for count in threads}
    return {"batch": settings.batch, "shown": teacher.batch, **flops, "by_threads": by_threads}


def bench_train(scenario: Scenario, batches: tuple[int, ...] = (1, 4, 16), steps: int = 100, updates: int = 20, processes: int = 2, repeats: int = 3,
                demonstration_steps: int = 10, torch_threads: int = 1, out=print) -> dict[str, float]:
    """TorchRL env frames/s for several batch sizes (scenarios inside one env, in this process)
    with the speed-up of the largest batch over the smallest, and at B = 4 in this process and
    split over `processes` processes with their ratio (best of `repeats` rounds, all taking turns);
    and the gradient updates/s of the DQN and the DDPG as their demo configs train them (see
    _learner_round) on one torch thread, as the training scripts run by default, and with
    `torch_threads` > 1 also on that many (run.torch_threads), taking turns, with their ratio;
    with each update's FLOPs (count_flops) and the updates/s the matrix-product ceiling on as
    many threads (matmul_round, taking turns with the updates) would allow if every FLOP ran at
    it. The frames/s are measured on one thread, as the envs run."""
    import torch

    from acsla.torchrl_env import make_torchrl_env

    torch.set_num_threads(1)
    generator = torch.Generator().manual_seed(0)
    envs = {f"B{b}": make_torchrl_env(scenario, num_envs=b, seed=0) for b in sorted({*batches, 4})}
    envs["split"] = make_torchrl_env(scenario, num_envs=4, seed=0, processes=processes)
    try:
        for env in envs.values():  # warm-up: the first steps allocate, the workers start theirs
            _frames_round(env, 2, generator)
        best = _interleaved({name: (lambda e=e: 1.0 / _frames_round(e, steps, generator)) for name, e in envs.items()}, repeats)
    finally:
        for env in envs.values():
            env.close()
    fps = {name: 1.0 / t for name, t in best.items()}
    figures = {f"frames_per_s_B{b}": fps[f"B{b}"] for b in batches}
    for b in batches:
        out(f"B = {b:2d}: {fps[f'B{b}']:7.1f} env frames/s ({steps} steps of {b} scenarios, in one process; best of {repeats} rounds)")
    speedup = fps[f"B{batches[-1]}"] / fps[f"B{batches[0]}"]
    figures["speedup"] = speedup
    out(f"B={batches[-1]}/B={batches[0]} frames/s speed-up: {speedup:.2f}")
    one, many = fps["B4"], fps["split"]
    figures.update({"frames_per_s_B4_1process": one, f"frames_per_s_B4_{processes}processes": many, "processes_ratio": many / one})
    out(f"B = 4: {one:7.1f} env frames/s in one process, {many:7.1f} on {processes} processes (env.processes={processes}): ratio {many / one:.2f} (best of {repeats} rounds of {steps} steps)")

    threads = (1,) if torch_threads == 1 else (1, torch_threads)
    measured_by = {algorithm: _learner_round(algorithm, updates, repeats, demonstration_steps, threads) for algorithm in ("dqn", "ddpg")}
    for count in threads:
        on = "" if count == 1 else f"_{count}threads"
        ceiling = figures[f"matmul_gflops{on}"] = max(m["by_threads"][count]["matmul_gflops"] for m in measured_by.values())
        words = f"{count} torch thread" + ("s" if count > 1 else "")
        named = words + ("" if count == 1 else f", run.torch_threads={count}")
        bounds = []
        for algorithm, measured in measured_by.items():
            rate = measured["by_threads"][count]
            gflop, pretrain_gflop = measured["rl_flops"] / 1e9, measured["pretrain_flops"] / 1e9
            figures.update({f"updates_per_s_{algorithm}{on}": rate["rl"], f"pretrain_updates_per_s_{algorithm}{on}": rate["pretrain"],
                            f"gflop_per_update_{algorithm}": gflop, f"gflop_per_pretrain_update_{algorithm}": pretrain_gflop})
            gain = ""
            if count > 1:
                single = measured["by_threads"][1]
                figures[f"threads_ratio_{algorithm}"] = rate["rl"] / single["rl"]
                gain = f", {rate['rl'] / single['rl']:.2f}x / {rate['pretrain'] / single['pretrain']:.2f}x the 1-thread rates"
            out(f"{algorithm.upper()} gradient updates (the demo's network, {named}): {rate['rl']:.1f}/s on {measured['batch']} replayed + {measured['shown']} demonstrations "
                f"({gflop:.2f} GFLOP each, {gflop * rate['rl']:.1f} GFLOP/s), {rate['pretrain']:.1f}/s pretraining on {measured['batch']} demonstrations "
                f"({pretrain_gflop:.2f} GFLOP, {pretrain_gflop * rate['pretrain']:.1f} GFLOP/s) (best of {repeats} rounds of {updates}{gain})")
            bounds.append(f"{algorithm.upper()} {ceiling / gflop:.0f}")
        whose = "this core's" if count == 1 else f"{count} threads'"
        out(f"{whose} fp32 ceiling (one {MATMUL_SIZE} x {MATMUL_SIZE} matrix product, {words}, taking turns with the updates): {ceiling:.1f} GFLOP/s; "
            f"at it the updates' matrix products and convolutions alone would allow {' / '.join(bounds)} updates/s")
    return figures
