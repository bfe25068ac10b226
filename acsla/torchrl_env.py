"""The cooperative search as a TorchRL multi-agent environment with B scenarios batched inside.

TorchRL's per-step overhead is larger than our physics, so one env holds B independent searches
(batch_size [B]). With `processes` 1 they live in this process (acsla/scenario_batch.py); with
K > 1 they are split over this process and K - 1 worker processes (acsla/env_workers.py), which
step them in parallel and give the same arrays bit for bit. Keys follow TorchRL's multi-agent convention: the AUVs
form the group "agents" — ("agents", "observation", ...), ("agents", "action"),
("agents", "reward"), and every reward term under ("agents", "info", term) for logging — while
"done" / "terminated" / "truncated" are shared by the team (k_max is a truncation).

Actions: "discrete" is a Categorical index into `num_actions` heading changes evenly spaced over
[-θ_max, θ_max] (DQN); "continuous" is a value in [-1, 1] per AUV, scaled by θ_max (DDPG).

What the training code needs of the scenarios beyond TorchRL's interface goes through the env's
methods, which work with either backend: `team_entropies`, and the planners of a teacher
(`start_planners`, `restart_planners`, `planner_turns`), run where the tasks are.
"""
from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from acsla.config import ConfigError
from acsla.reward import TERMS
from acsla.scenario import Scenario, load_scenario
from acsla.scenario_batch import ScenarioBatch

ACTIONS = ("discrete", "continuous")


class SearchEnv(EnvBase):
    """B cooperative searches stepped together; see the module doc for keys, actions and backends.
    Close it (or use it as a context manager) to end its worker processes."""

    def __init__(self, scenario: Scenario, num_envs: int = 1, seed: int | None = None, actions: str = "discrete", num_actions: int = 7, processes: int = 1,
                 ray_workers: int = 0, ray_address: str | None = None):
        if actions not in ACTIONS:
            raise ConfigError("actions", f"must be one of {', '.join(ACTIONS)}, got {actions!r}")
        if num_envs < 1:
            raise ConfigError("num_envs", f"must be >= 1, got {num_envs}")
        if actions == "discrete" and num_actions < 2:
            raise ConfigError("num_actions", f"must be >= 2, got {num_actions}")
        if not 1 <= processes <= num_envs:
            raise ConfigError("processes", f"must be between 1 and num_envs ({num_envs}): each process steps at least one scenario, got {processes}")
        if ray_workers and (processes != 1 or ray_workers > num_envs):
            raise ConfigError("ray_workers", f"needs processes 1 and at most num_envs ({num_envs}) workers, got {ray_workers} (processes {processes})")
        super().__init__(batch_size=torch.Size([num_envs]), device="cpu")
        self.scenario = scenario
        self.actions = actions
        self.num_actions = num_actions
        self.num_auvs = scenario.team.num_auvs
        self.processes, self.ray_workers = processes, ray_workers
        base = scenario.seed if seed is None else seed
        if ray_workers:
            from acsla.ray_env_workers import RayEnvWorkers

            self._local, self._split = None, RayEnvWorkers(scenario, num_envs, base, ray_workers, ray_address)
        elif processes == 1:
            self._local, self._split = ScenarioBatch(scenario, range(num_envs), base), None
        else:
            from acsla.env_workers import SplitBatch

            self._local, self._split = None, SplitBatch(scenario, num_envs, base, processes)
        layout = (self._split or self._local).observation_layout()
        self._entropies = np.full(num_envs, np.nan)  # the team maps' entropies, as of the last reset or step
        self.planner_generation = 0  # start_planners calls so far
        theta = scenario.team.max_turn
        self.turns = np.linspace(-theta, theta, num_actions)
        self._make_specs(layout)

    def _call(self, method: str, *args):
        """ScenarioBatch.`method` over the whole batch, in this process or split over processes."""
        if self._split is None:
            return getattr(self._local, method)(*args)
        return self._split.call(method, *args)

    @property
    def tasks(self) -> list:
        """The CooperativeSearch tasks themselves: in-process envs only (for tests and tools that
        inspect a scenario; the training code uses the env's methods)."""
        if self._split is not None:
            where = f"{self.ray_workers} Ray workers" if self.ray_workers else f"{self.processes} processes (processes={self.processes})"
            raise RuntimeError(f"env.tasks: the scenarios are split over {where}; use the env's methods (team_entropies, start_planners, ...)")
        return self._local.tasks

    @property
    def worker_pids(self) -> list[int]:
        """The worker processes' ids (processes - 1 of them)."""
        return [] if self._split is None else self._split.pids

    def close(self, *, raise_if_closed: bool = True) -> None:
        split = self.__dict__.get("_split")  # None in-process, absent if __init__ failed early
        if split is not None:
            split.close()
        super().close(raise_if_closed=raise_if_closed)

    def __enter__(self) -> SearchEnv:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- what the training code asks of the scenarios --------------------------------------
    def team_entropies(self) -> np.ndarray:
        """(B,) team-map entropies (nats) of the scenarios' current states."""
        return self._entropies.copy()

    def start_planners(self, name: str, seed: int) -> int:
        """A baseline planner per scenario (scenario b's seeded seed + b), replacing any earlier
        ones; returns their generation (`planner_generation` until the next call)."""
        self._call("start_planners", name, seed)
        self.planner_generation += 1
        return self.planner_generation

    def restart_planners(self, which: np.ndarray | None = None) -> None:
        """The planners of the scenarios `which` (B,) selects (all if None) begin a new episode."""
        self._call("restart_planners", None if which is None else np.asarray(which, bool))

    def planner_turns(self) -> np.ndarray:
        """(B, N) the planners' heading changes (radians) for the current states."""
        return self._call("planner_turns")

    # --- specs ----------------------------------------------------------------------------
    def _make_specs(self, layout: dict[str, tuple[tuple[int, ...], str]]) -> None:
        """Specs from the observation layout (ScenarioBatch.observation_layout, whole batch)."""
        B, N = self.batch_size[0], self.num_auvs
        group = (B, N)
        shape = {key: shape for key, (shape, _) in layout.items()}
        observation = Composite(
            belief=Bounded(0.0, 1.0, shape=shape["belief"], dtype=torch.float32),
            position=Bounded(0.0, 1.0, shape=shape["position"], dtype=torch.float32),
            cooperation=Unbounded(shape=shape["cooperation"], dtype=torch.float32),
            heading=Bounded(-1.0, 1.0, shape=shape["heading"], dtype=torch.float32),
            ego=Bounded(0.0, float("inf"), shape=shape["ego"], dtype=torch.float32),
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

    def _tensordict(self, out: dict) -> TensorDict:
        """A ScenarioBatch's outputs for the whole batch as TorchRL's TensorDict."""
        B, N = self.batch_size[0], self.num_auvs
        self._entropies = out["entropy"]
        observation = {k: torch.from_numpy(v) for k, v in out["observation"].items()}
        info = {name: torch.from_numpy(v[..., None]) for name, v in out["info"].items()}
        agents = {"observation": TensorDict(observation, batch_size=(B, N)), "info": TensorDict(info, batch_size=(B, N))}
        if "reward" in out:
            agents["reward"] = torch.from_numpy(out["reward"][..., None])
        td = TensorDict({"agents": TensorDict(agents, batch_size=(B, N))}, batch_size=(B,))
        terminated, truncated = out["terminated"][:, None], out["truncated"][:, None]
        td.set("terminated", torch.from_numpy(terminated))
        td.set("truncated", torch.from_numpy(truncated))
        td.set("done", torch.from_numpy(terminated | truncated))
        return td

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(-1).cpu().numpy()
        return self._tensordict(self._call("reset", mask))

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        return self._tensordict(self._call("step", self.heading_changes(tensordict.get(("agents", "action")))))

    def _set_seed(self, seed: int | None) -> None:
        if seed is not None:
            self._call("seed", seed)


def make_torchrl_env(scenario: str | Scenario = "paper", num_envs: int = 1, seed: int | None = None, actions: str = "discrete", num_actions: int = 7, processes: int = 1,
                     ray_workers: int = 0, ray_address: str | None = None, **overrides) -> SearchEnv:
    """A TorchRL EnvBase with `num_envs` scenarios batched inside (batch_size [num_envs]), in this
    process, split over it and `processes` - 1 worker processes, or over `ray_workers` Ray actors."""
    return SearchEnv(load_scenario(scenario, overrides), num_envs=num_envs, seed=seed, actions=actions, num_actions=num_actions, processes=processes,
                     ray_workers=ray_workers, ray_address=ray_address)


def collection(collector) -> dict:
    """make_torchrl_env's keywords for a training config's `collector` section."""
    if collector.backend != "ray":
        return {}
    return {"ray_workers": collector.num_workers, "ray_address": collector.address or None}
