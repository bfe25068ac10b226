"""A PettingZoo ParallelEnv over the dm_env task (optional extra: pip install -e ".[pettingzoo]"),
so other multi-agent RL libraries can use the search. Agents are "auv_0" ... "auv_{N-1}"; all
leave together when the episode ends (decided: terminated; k_max: truncated)."""
from __future__ import annotations

import functools

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from acsla.task import make_env


class SearchParallelEnv(ParallelEnv):
    metadata = {"name": "acsla_search_v0", "render_modes": []}

    def __init__(self, scenario="paper", seed: int | None = None, actions: str = "continuous", num_actions: int = 7, **overrides):
        if actions not in ("continuous", "discrete"):
            raise ValueError(f"actions must be continuous or discrete, got {actions!r}")
        self.env = make_env(scenario, seed=seed, **overrides)
        self.task = self.env.task
        n = self.task.num_auvs
        self.possible_agents = [f"auv_{i}" for i in range(n)]
        self.agents: list[str] = []
        self.actions = actions
        theta = self.task.scenario.team.max_turn
        self.turns = np.linspace(-theta, theta, num_actions)
        specs = self.task.observation_spec(self.task.world.physics)
        self._obs_space = spaces.Dict({k: spaces.Box(float(s.minimum), float(s.maximum), shape=s.shape[1:], dtype=np.float32) for k, s in specs.items()})
        self._act_space = spaces.Box(-theta, theta, shape=(1,), dtype=np.float32) if actions == "continuous" else spaces.Discrete(num_actions)

    @functools.lru_cache(maxsize=None)  # noqa: B019 (PettingZoo asks for the same object each call)
    def observation_space(self, agent: str) -> spaces.Space:
        return self._obs_space

    @functools.lru_cache(maxsize=None)  # noqa: B019
    def action_space(self, agent: str) -> spaces.Space:
        return self._act_space

    def _split(self, observation: dict[str, np.ndarray]) -> dict[str, dict[str, np.ndarray]]:
        return {a: {k: v[i] for k, v in observation.items()} for i, a in enumerate(self.possible_agents)}

    def reset(self, seed: int | None = None, options=None):
        if seed is not None:
            self.task.reseed(seed)
        step = self.env.reset()
        self.agents = list(self.possible_agents)
        return self._split(step.observation), {a: {} for a in self.agents}

    def step(self, actions: dict[str, np.ndarray]):
        dpsi = np.zeros(len(self.possible_agents))
        for i, a in enumerate(self.possible_agents):
            act = actions.get(a)
            if act is None:
                continue
            dpsi[i] = float(np.asarray(act).reshape(-1)[0]) if self.actions == "continuous" else self.turns[int(act)]
        step = self.env.step(dpsi)
        obs = self._split(step.observation)
        rewards = {a: float(r) for a, r in zip(self.possible_agents, step.reward)}
        ended = step.last()
        terminated = ended and self.task.done
        terms = {a: terminated for a in self.possible_agents}
        truncs = {a: ended and not terminated for a in self.possible_agents}
        infos = {a: {k: float(v[i]) for k, v in self.task.reward_terms.items()} for i, a in enumerate(self.possible_agents)}
        if ended:
            self.agents = []
        return obs, rewards, terms, truncs, infos
