"""Soak test of the physics: many decision steps over random scenarios, counting what must never
happen (MuJoCo warnings, NaN states, seabed contacts, boundary escapes, unstable-physics errors).

Not part of the test suite (it runs for many minutes): `acsla soak --steps 100000 --workers 2`.
Each episode draws a shipped scenario (terrain), a team size in 1..max_auvs (the region grows
with the team so that the start cluster fits), random or greedy heading changes, 20% message
loss and one AUV dropping out; everything from one seed, so a count that is not zero can be
replayed episode by episode.
"""
from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from acsla.scenario import MAX_AUVS, Scenario, load_scenario, shipped_scenarios

COUNTS = ("warnings", "nan_states", "seabed_contacts", "boundary_escapes", "unstable")


@dataclass(frozen=True)
class SoakEpisode:
    seed: int
    scenario: str
    num_auvs: int
    policy: str
    steps: int


def draw_episodes(count: int, seed: int, steps_per_episode: int, max_auvs: int, scenarios: list[str]) -> list[SoakEpisode]:
    """`count` episodes, episode k seeded seed + k (a draw replays from its seed alone)."""
    episodes = []
    for k in range(count):
        rng = np.random.default_rng([seed, k])
        episodes.append(SoakEpisode(seed + k, str(rng.choice(scenarios)), int(rng.integers(1, max_auvs + 1)), str(rng.choice(["random", "greedy"])), steps_per_episode))
    return episodes


def soak_scenario(episode: SoakEpisode) -> Scenario:
    """The shipped scenario with this team in a square region large enough for its start grid
    (cells of the scenario's size), faults on, and no episode end before `steps`."""
    base = load_scenario(episode.scenario)
    n = episode.num_auvs
    spacing = base.team.start.spacing
    side = math.ceil(math.sqrt(n)) * spacing + 2 * base.team.boundary_margin + 4.0
    region = max(base.region.size[0], base.region.size[1], side)
    cell = base.region.cell_size[0]
    overrides = {
        "num_auvs": n, "region.size": [region, region], "region.cells": [round(region / cell)] * 2,
        "team.start.positions": None, "team.start.centre": [region / 2, region / 2], "team.start.within_communication": False,
        "mission.waypoints": None,
        "fusion.link_loss": 0.2, "fusion.dropouts": [{"auv": n - 1, "step": episode.steps // 3}] if n > 1 else [],
        "episode.k_max": episode.steps, "seed": episode.seed,
    }
    return load_scenario(base, overrides)


def run_soak_episode(episode: SoakEpisode) -> dict[str, int]:
    """Fly one episode to its end (or k_max) and count the faults after every decision step."""
    from acsla.policies import make_policy
    from acsla.task import make_env
    from acsla.world import UnstablePhysics

    scenario = soak_scenario(episode)
    env = make_env(scenario, seed=episode.seed)
    policy = make_policy(episode.policy, np.random.default_rng(episode.seed))
    physics = env.task.world.physics
    size = np.array(scenario.region.size)
    counts = dict.fromkeys(COUNTS, 0)
    steps = 0
    step = env.reset()
    policy.reset(env.task)
    try:
        while not step.last():
            step = env.step(policy.act(env.task.view(step.observation)))
            steps += 1
            xy = physics.auv_positions()[:, :2]
            counts["nan_states"] += int(not (np.isfinite(physics.data.qpos).all() and np.isfinite(physics.data.qvel).all()))
            counts["seabed_contacts"] += int(physics.seabed_contacts() > 0)
            counts["boundary_escapes"] += int(((xy < 0) | (xy > size)).any())
    except UnstablePhysics:
        counts["unstable"] += 1
    counts["warnings"] = physics.warnings()
    return {"steps": steps, **counts}


def soak(total_steps: int = 100_000, seed: int = 0, workers: int = 2, steps_per_episode: int = 250, max_auvs: int = MAX_AUVS, out=print) -> dict[str, int]:
    """Fly the episodes on `workers` processes and print the totals (all of COUNTS must be 0)."""
    from tqdm import tqdm

    totals = dict.fromkeys(("episodes", "steps", *COUNTS), 0)
    faulty: list[SoakEpisode] = []
    wave = 4 * workers  # episodes end early when their maps are decided: draw waves until the steps add up
    with ProcessPoolExecutor(max_workers=workers) as pool, tqdm(total=total_steps, desc="soak steps") as bar:
        while totals["steps"] < total_steps:
            episodes = draw_episodes(totals["episodes"] + wave, seed, steps_per_episode, max_auvs, shipped_scenarios())[totals["episodes"]:]
            for episode, result in zip(episodes, pool.map(run_soak_episode, episodes)):
                totals["episodes"] += 1
                for key, value in result.items():
                    totals[key] += value
                bar.update(result["steps"])
                if any(result[k] for k in COUNTS):
                    faulty.append(episode)
    out(f"soak: {totals['episodes']} episodes, {totals['steps']} decision steps, team sizes 1-{max_auvs}, terrains {', '.join(shipped_scenarios())}, random and greedy, 20% message loss and a drop-out")
    out("  ".join(f"{k} {totals[k]}" for k in COUNTS))
    for episode in faulty[:10]:
        out(f"faulty: {episode}")
    return totals
