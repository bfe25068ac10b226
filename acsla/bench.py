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


def _learner_round(algorithm: str, updates: int, repeats: int, demonstration_steps: int) -> dict[str, float]:
    """Gradient updates/s of one learner as its demo config trains it (train/demo.yaml for the DQN,
    train/ddpg_teacher.yaml for the DDPG: the demo's network, batch, n-step and teacher terms):
    the GradientStep the training script calls, on `batch` transitions sampled from the replay
    plus `teacher.batch` from the demonstrations (an RL update), and on `batch` demonstrations
    alone (a pretraining update). Both buffers hold `demonstration_steps` steps of the greedy
    planner's demonstrations (the replay with the teacher's labels only under teacher.dagger)."""
    import torch

    from acsla import paths
    from acsla.learning import ddpg, dqn
    from acsla.learning.common import Experience
    from acsla.learning.config import DDPGConfig, DQNConfig, load_config
    from acsla.learning.networks import InputShapes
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
    shapes = InputShapes.of(env.tasks[0])
    if algorithm == "dqn":
        net = dqn.make_qnet(shapes, cfg.env.num_actions, cfg.net)
        actors = SASFActors(net, cfg.sasf.learner)
        loss, target = dqn.make_loss(net, cfg.env.num_actions, settings)
        step = dqn.GradientStep(loss, target, torch.optim.Adam(loss.parameters(), lr=settings.lr), net, teacher)
    else:
        net, critic = ddpg.make_actor_critic(shapes, cfg.net)
        actors = SASFActors(net, cfg.sasf.learner)
        loss, target = ddpg.make_loss(net, critic, settings)
        step = ddpg.GradientStep(loss, target, *ddpg.optimizers(loss, settings), net, critic, settings, teacher)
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

    for update in rounds.values():  # warm-up: the first passes allocate
        update()
    worst = _interleaved({name: (lambda f=timed(u): 1.0 / f()) for name, u in rounds.items()}, repeats)
    return {"batch": settings.batch, "shown": teacher.batch, **{name: 1.0 / t for name, t in worst.items()}}


def bench_train(scenario: Scenario, batches: tuple[int, ...] = (1, 4, 16), steps: int = 20, updates: int = 20, threads: int = 2, repeats: int = 3,
                demonstration_steps: int = 10, out=print) -> dict[str, float]:
    """TorchRL env frames/s for several batch sizes (scenarios inside one env, stepped on
    `threads` threads) with the speed-up of the largest batch over the smallest; frames/s at
    B = 4 on 1 thread and on 2 (best of `repeats` interleaved rounds) and their ratio; and the
    gradient updates/s of the DQN and the DDPG as their demo configs train them (see
    _learner_round), measured on one torch thread as the training scripts set it."""
    import torch

    from acsla.torchrl_env import make_torchrl_env

    torch.set_num_threads(1)
    figures: dict[str, float] = {}
    generator = torch.Generator().manual_seed(0)
    for b in batches:
        fps = _frames_round(make_torchrl_env(scenario, num_envs=b, seed=0, threads=threads), steps, generator)
        figures[f"frames_per_s_B{b}"] = fps
        out(f"B = {b:2d}: {fps:7.1f} env frames/s ({steps} steps of {b} scenarios, {threads} threads)")
    speedup = figures[f"frames_per_s_B{batches[-1]}"] / figures[f"frames_per_s_B{batches[0]}"]
    figures["speedup"] = speedup
    out(f"B={batches[-1]}/B={batches[0]} frames/s speed-up: {speedup:.2f}")

    envs = {n: make_torchrl_env(scenario, num_envs=4, seed=0, threads=n) for n in (1, 2)}
    best = _interleaved({n: (lambda e=e: 1.0 / _frames_round(e, steps, generator)) for n, e in envs.items()}, repeats)
    one, two = 1.0 / best[1], 1.0 / best[2]
    figures.update({"frames_per_s_B4_1thread": one, "frames_per_s_B4_2threads": two, "threads_ratio": two / one})
    out(f"B = 4: {one:7.1f} env frames/s on 1 thread, {two:7.1f} on 2 threads: ratio {two / one:.2f} (best of {repeats} rounds of {steps} steps)")

    for algorithm in ("dqn", "ddpg"):
        measured = _learner_round(algorithm, updates, repeats, demonstration_steps)
        figures[f"updates_per_s_{algorithm}"] = measured["rl"]
        figures[f"pretrain_updates_per_s_{algorithm}"] = measured["pretrain"]
        out(f"{algorithm.upper()} gradient updates (the demo's network, 1 torch thread): {measured['rl']:.1f}/s on {measured['batch']} replayed + {measured['shown']} demonstrations, "
            f"{measured['pretrain']:.1f}/s pretraining on {measured['batch']} demonstrations (best of {repeats} rounds of {updates})")
    return figures
