"""Benchmarks that print figures; ratios are measured against a floor in the same run."""
from __future__ import annotations

import time
from typing import Callable

import mujoco
import numpy as np

from acsla.scenario import Scenario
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


def bench_world(scenario: Scenario, steps: int = 200, repeats: int = 5, seed: int = 0, out=print) -> dict[str, float]:
    """World step (physics substeps + autopilot + sonar) against the raw MuJoCo floor.

    The floor runs on a copy of the same MjData: mj_step for the same substeps, then the same
    rays through mj_multiRay (one call per AUV, as rays from one origin share a call). Both loops
    fly the same random heading changes.
    """
    world = World(scenario, seed=seed)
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

    best = _interleaved({"world": lambda: _world_round(world, commands[:steps]), "floor": floor_round}, repeats)
    w, f = best["world"], best["floor"]
    figures = {"world_ms": w * 1e3, "floor_ms": f * 1e3, "ratio": w / f, "rays": rays, "auvs": world.num_auvs, "substeps": substeps}
    out(f"scenario {scenario.name}: {world.num_auvs} AUVs, {substeps} substeps of {scenario.physics.timestep * 1e3:g} ms, ~{rays} sonar rays per step")
    out(f"world step (physics + autopilot + sonar): {w * 1e3:.3f} ms")
    out(f"floor (mj_step x {substeps} + mj_multiRay over the same rays): {f * 1e3:.3f} ms")
    out(f"world/floor ratio: {w / f:.2f}")
    return figures


TABLE1_TARGETS = (2, 3, 4)  # the paper's Table 1
TABLE1_EPISODES = 500


def bench_env(scenario: Scenario, steps: int = 200, repeats: int = 3, seed: int = 0, table_episodes: int = 2, workers: int = 2, out=print) -> dict[str, float]:
    """The dm-control env step against the world step (the search layer's own cost), and the wall
    time of a Table-1 evaluation (4 baselines x 2/3/4 targets), measured on `table_episodes`
    episodes per cell and projected to 500 (the projection includes the workers' start-up and
    model compilation, a few seconds, once)."""
    import tempfile
    from pathlib import Path

    from acsla.evaluate import evaluate
    from acsla.policies import BASELINES
    from acsla.task import make_env

    rng = np.random.default_rng(seed)
    turn = scenario.team.max_turn
    commands = rng.uniform(-turn, turn, size=(steps, scenario.team.num_auvs))
    world = World(scenario, seed=seed)
    env = make_env(scenario, seed=seed)

    def env_round() -> float:
        env.reset()
        elapsed = 0.0
        for k in range(steps):
            start = time.perf_counter()
            last = env.step(commands[k]).last()
            elapsed += time.perf_counter() - start
            if last:
                env.reset()
        return elapsed / steps

    best = _interleaved({"world": lambda: _world_round(world, commands), "env": env_round}, repeats)
    w, e = best["world"], best["env"]
    out(f"scenario {scenario.name}: {scenario.team.num_auvs} AUVs, fusion {scenario.fusion.mode}")
    out(f"world step: {w * 1e3:.3f} ms   env step: {e * 1e3:.3f} ms   search layer: {(e - w) * 1e3:.3f} ms per step")
    out(f"env/world ratio: {e / w:.2f}")
    bench_search(scenario, steps, repeats, seed, out)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        rows = evaluate(scenario, list(BASELINES), list(TABLE1_TARGETS), [scenario.team.num_auvs], table_episodes, seed, Path(tmp), workers=workers, progress=False)
        wall = time.perf_counter() - start
    episodes = len(rows)
    projected = wall / episodes * len(BASELINES) * len(TABLE1_TARGETS) * TABLE1_EPISODES
    mean_steps = float(np.mean([r["search_time"] for r in rows]))
    out(f"Table-1 evaluation: {episodes} episodes (mean {mean_steps:.0f} steps) in {wall:.1f} s on {workers} workers")
    out(f"projected Table-1 wall time ({len(BASELINES)} baselines x {len(TABLE1_TARGETS)} target counts x {TABLE1_EPISODES} episodes): {projected / 60:.1f} min (goal <= 10 min)")
    return {"world_ms": w * 1e3, "env_ms": e * 1e3, "ratio": e / w, "table_wall_s": wall, "table_projected_min": projected / 60}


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


def bench_train(scenario: Scenario, batches: tuple[int, ...] = (1, 4, 16), steps: int = 20, updates: int = 50, threads: int = 2, out=print) -> dict[str, float]:
    """TorchRL env frames/s for several batch sizes (scenarios inside one env, stepped on
    `threads` threads) and DQN gradient updates/s; ends with the speed-up of the largest batch
    over the smallest."""
    import torch

    from acsla.learning.config import DQNSettings, NetSettings
    from acsla.learning.dqn import make_loss, make_qnet
    from acsla.learning.networks import InputShapes
    from acsla.learning.sasf import agent_transitions
    from acsla.torchrl_env import make_torchrl_env

    torch.set_num_threads(1)
    figures: dict[str, float] = {}
    replay = None
    for b in batches:
        env = make_torchrl_env(scenario, num_envs=b, seed=0, threads=threads)
        td = env.reset()
        generator = torch.Generator().manual_seed(0)
        start = time.perf_counter()
        for _ in range(steps):
            td.set(("agents", "action"), torch.randint(0, env.num_actions, (b, env.num_auvs), generator=generator))
            stepped, td = env.step_and_maybe_reset(td)
        fps = b * steps / (time.perf_counter() - start)
        figures[f"frames_per_s_B{b}"] = fps
        out(f"B = {b:2d}: {fps:7.1f} env frames/s ({steps} steps of {b} scenarios, {threads} threads)")
        replay = agent_transitions(stepped, 0)
    cfg = DQNSettings()
    qnet = make_qnet(InputShapes.of(env.tasks[0]), env.num_actions, NetSettings())
    loss, _ = make_loss(qnet, env.num_actions, cfg)
    optimizer = torch.optim.Adam(loss.parameters(), lr=cfg.lr)
    batch = replay[torch.randint(0, replay.batch_size[0], (cfg.batch,))]
    start = time.perf_counter()
    for _ in range(updates):
        value = loss(batch.clone())["loss"]
        optimizer.zero_grad()
        value.backward()
        optimizer.step()
    ups = updates / (time.perf_counter() - start)
    figures["updates_per_s"] = ups
    out(f"DQN gradient updates: {ups:.1f}/s (batch {cfg.batch}, the paper's network sizes)")
    speedup = figures[f"frames_per_s_B{batches[-1]}"] / figures[f"frames_per_s_B{batches[0]}"]
    figures["speedup"] = speedup
    out(f"B={batches[-1]}/B={batches[0]} frames/s speed-up: {speedup:.2f}")
    return figures
