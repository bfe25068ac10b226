"""The cooperative search as a TorchRL multi-agent environment with B scenarios batched inside.

TorchRL's per-step overhead is larger than our physics, so one env holds B independent searches
(batch_size [B]) rather than B processes. Keys follow TorchRL's multi-agent convention: the AUVs
form the group "agents" — ("agents", "observation", ...), ("agents", "action"),
("agents", "reward"), and every reward term under ("agents", "info", term) for logging — while
"done" / "terminated" / "truncated" are shared by the team (k_max is a truncation).

Actions: "discrete" is a Categorical index into `num_actions` heading changes evenly spaced over
[-θ_max, θ_max] (DQN); "continuous" is a value in [-1, 1] per AUV, scaled by θ_max (DDPG).
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from acsla.config import ConfigError
from acsla.reward import TERMS
from acsla.scenario import Scenario, load_scenario
from acsla.task import CooperativeSearch

ACTIONS = ("discrete", "continuous")


class SearchEnv(EnvBase):
    """B cooperative searches stepped together; see the module doc for keys and actions."""

    def __init__(self, scenario: Scenario, num_envs: int = 1, seed: int | None = None, actions: str = "discrete", num_actions: int = 7, threads: int = 1):
        if actions not in ACTIONS:
            raise ConfigError("actions", f"must be one of {', '.join(ACTIONS)}, got {actions!r}")
        if num_envs < 1:
            raise ConfigError("num_envs", f"must be >= 1, got {num_envs}")
        if actions == "discrete" and num_actions < 2:
            raise ConfigError("num_actions", f"must be >= 2, got {num_actions}")
        if threads < 1:
            raise ConfigError("threads", f"must be >= 1, got {threads}")
        super().__init__(batch_size=torch.Size([num_envs]), device="cpu")
        self.scenario = scenario
        self.actions = actions
        self.num_actions = num_actions
        self.num_auvs = scenario.team.num_auvs
        base = scenario.seed if seed is None else seed
        self.tasks = [CooperativeSearch(scenario, seed=base + b) for b in range(num_envs)]
        theta = scenario.team.max_turn
        self.turns = np.linspace(-theta, theta, num_actions)
        self._make_specs()
        # MuJoCo releases the GIL while it steps, so threads overlap the scenarios' physics; every
        # scenario owns its model, data and generators, so the results do not depend on threads.
        self._pool = ThreadPoolExecutor(max_workers=threads) if threads > 1 and num_envs > 1 else None

    # --- specs ----------------------------------------------------------------------------
    def _make_specs(self) -> None:
        B, N = self.batch_size[0], self.num_auvs
        nx, ny = self.scenario.region.cells
        coop = self.tasks[0].observer.cooperation_shape
        group = (B, N)
        observation = Composite(
            belief=Bounded(0.0, 1.0, shape=(*group, ny, nx), dtype=torch.float32),
            position=Bounded(0.0, 1.0, shape=(*group, ny, nx), dtype=torch.float32),
            cooperation=Unbounded(shape=(*group, *coop), dtype=torch.float32),
            heading=Bounded(-1.0, 1.0, shape=(*group, 2), dtype=torch.float32),
            ego=Bounded(0.0, float("inf"), shape=(*group, *self.tasks[0].observer.ego_shape), dtype=torch.float32),
            shape=group,
        )
        info = Composite({name: Unbounded(shape=(*group, 1), dtype=torch.float32) for name in TERMS}, shape=group)
        self.observation_spec = Composite(agents=Composite(observation=observation, info=info, shape=group), shape=(B,))
        if self.actions == "discrete":
            action = Categorical(self.num_actions, shape=group, dtype=torch.int64)
        else:
            action = Bounded(-1.0, 1.0, shape=(*group, 1), dtype=torch.float32)
        self.full_action_spec = Composite(agents=Composite(action=action, shape=group), shape=(B,))
        self.full_reward_spec = Composite(agents=Composite(reward=Unbounded(shape=(*group, 1), dtype=torch.float32), shape=group), shape=(B,))
        flag = lambda: Categorical(2, shape=(B, 1), dtype=torch.bool)  # noqa: E731
        self.full_done_spec = Composite(done=flag(), terminated=flag(), truncated=flag(), shape=(B,))

    # --- TorchRL hooks ----------------------------------------------------------------------
    def heading_changes(self, action: torch.Tensor) -> np.ndarray:
        """(B, N) radians from a batch of actions."""
        a = action.detach().cpu().numpy()
        if self.actions == "discrete":
            return self.turns[np.clip(a.astype(int), 0, self.num_actions - 1)]
        return self.scenario.team.max_turn * np.clip(a[..., 0], -1.0, 1.0)

    def _observe(self, after_reset: bool = False) -> TensorDict:
        """Observations, reward terms and done flags of every scenario (all flags clear after a
        reset: a partially reset batch only resets scenarios that were done)."""
        B, N = self.batch_size[0], self.num_auvs
        obs = [t.get_observation(t.world.physics) for t in self.tasks]
        observation = {k: torch.from_numpy(np.stack([o[k] for o in obs])) for k in obs[0]}
        info = {name: torch.from_numpy(np.stack([t.reward_terms[name] for t in self.tasks]).astype(np.float32)[..., None]) for name in TERMS}
        out = TensorDict(
            {"agents": TensorDict({"observation": TensorDict(observation, batch_size=(B, N)), "info": TensorDict(info, batch_size=(B, N))}, batch_size=(B, N))},
            batch_size=(B,),
        )
        terminated = np.zeros((B, 1), bool) if after_reset else np.array([[t.done] for t in self.tasks])
        truncated = np.zeros((B, 1), bool) if after_reset else np.array([[t.truncated] for t in self.tasks])
        out.set("terminated", torch.from_numpy(terminated))
        out.set("truncated", torch.from_numpy(truncated))
        out.set("done", torch.from_numpy(terminated | truncated))
        return out

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(-1).cpu().numpy()
        for b, task in enumerate(self.tasks):
            if mask is None or mask[b]:
                physics = task.world.physics
                with physics.reset_context():  # as control.Environment.reset does
                    task.initialize_episode(physics)
        return self._observe(after_reset=True)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        dpsi = self.heading_changes(tensordict.get(("agents", "action")))
        if self._pool is None:
            for b, task in enumerate(self.tasks):
                task.fly(dpsi[b])
        else:
            list(self._pool.map(lambda b: self.tasks[b].fly(dpsi[b]), range(len(self.tasks))))
        out = self._observe()
        reward = np.stack([t.get_reward(t.world.physics) for t in self.tasks]).astype(np.float32)[..., None]
        out.set(("agents", "reward"), torch.from_numpy(reward))
        return out

    def _set_seed(self, seed: int | None) -> None:
        if seed is None:
            return
        for b, task in enumerate(self.tasks):
            task.world.seed(seed + b)


def make_torchrl_env(scenario: str | Scenario = "paper", num_envs: int = 1, seed: int | None = None, actions: str = "discrete", num_actions: int = 7, threads: int = 1, **overrides) -> SearchEnv:
    """A TorchRL EnvBase with `num_envs` scenarios batched inside (batch_size [num_envs]),
    stepped on `threads` threads."""
    return SearchEnv(load_scenario(scenario, overrides), num_envs=num_envs, seed=seed, actions=actions, num_actions=num_actions, threads=threads)
