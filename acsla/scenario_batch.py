"""A slice of the TorchRL env's B scenarios and what is done to them, in numpy only.

The TorchRL env (acsla/torchrl_env.py) keeps its scenarios in one ScenarioBatch in the driver
(`processes` 1), or splits them into slices, one ScenarioBatch in the driver and one in each
worker process (acsla/env_workers.py). Every slice runs this same code on the same seeds, so the
joined results are the same arrays either way. Scenario b of the env is seeded `seed + b` (its global
index), whichever slice holds it. Besides stepping, a slice runs the planners that label or fly
the scenarios (the teacher, learning/teacher.py) where the task state lives.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from acsla.metrics import team_entropy, team_map
from acsla.reward import TERMS
from acsla.scenario import Scenario
from acsla.task import CooperativeSearch


class ScenarioBatch:
    """The scenarios `indices` of a batch (each a CooperativeSearch), stepped one after another."""

    def __init__(self, scenario: Scenario, indices: range, seed: int):
        self.indices = indices
        self.tasks = [CooperativeSearch(scenario, seed=seed + b) for b in indices]
        self.planners: list | None = None

    def observation_layout(self) -> dict[str, tuple[tuple[int, ...], str]]:
        """(n, N, ...) shape and dtype of each observation array, from the task's spec."""
        spec = self.tasks[0].observation_spec(self.tasks[0].world.physics)
        return {key: ((len(self.tasks), *s.shape), np.dtype(s.dtype).str) for key, s in spec.items()}

    def seed(self, seed: int) -> None:
        """The next reset of scenario b starts the episode `seed + b` names."""
        for b, task in zip(self.indices, self.tasks):
            task.world.seed(seed + b)

    def reset(self, mask: np.ndarray | None = None) -> dict[str, Any]:
        """New episodes in the scenarios `mask` selects (all if None); every scenario's outputs."""
        for k, task in enumerate(self.tasks):
            if mask is None or mask[k]:
                physics = task.world.physics
                with physics.reset_context():  # as control.Environment.reset does
                    task.initialize_episode(physics)
        return self._outputs(after_reset=True)

    def step(self, turns: np.ndarray) -> dict[str, Any]:
        """One decision step of every scenario, (n, N) heading changes in radians."""
        for task, dpsi in zip(self.tasks, turns):
            task.fly(dpsi)
        out = self._outputs(after_reset=False)
        out["reward"] = np.stack([t.get_reward(t.world.physics) for t in self.tasks]).astype(np.float32)
        return out

    def _outputs(self, after_reset: bool) -> dict[str, Any]:
        """Observations (n, N, ...), reward terms (n, N), done flags (n,) and team-map entropies
        (n,). All flags are clear after a reset: a partial reset only resets scenarios that were done."""
        obs = [t.get_observation(t.world.physics) for t in self.tasks]
        flags = np.zeros((2, len(self.tasks)), bool) if after_reset else np.array([[t.done for t in self.tasks], [t.truncated for t in self.tasks]])
        return {
            "observation": {k: np.stack([o[k] for o in obs]) for k in obs[0]},
            "info": {name: np.stack([t.reward_terms[name] for t in self.tasks]).astype(np.float32) for name in TERMS},
            "terminated": flags[0],
            "truncated": flags[1],
            "entropy": np.array([team_entropy(team_map(t.belief.P, t.world.active)) for t in self.tasks]),
        }

    # --- planners (a teacher's: learning/teacher.py) -------------------------------------------
    def start_planners(self, name: str, seed: int) -> None:
        """A baseline planner `name` per scenario, scenario b's drawing from seed + b; they
        replace any earlier ones and begin once `restart_planners` resets them."""
        from acsla.policies import make_policy

        self.planners = [make_policy(name, np.random.default_rng(seed + b)) for b in self.indices]

    def restart_planners(self, which: np.ndarray | None = None) -> None:
        """The planners of the scenarios `which` selects (all if None) begin a new episode."""
        for k, (planner, task) in enumerate(zip(self._planners(), self.tasks)):
            if which is None or which[k]:
                planner.reset(task)

    def planner_turns(self) -> np.ndarray:
        """(n, N) the planners' heading changes (radians) for the scenarios' current states."""
        return np.stack([p.act(t.view()) for p, t in zip(self._planners(), self.tasks)])

    def _planners(self) -> list:
        if self.planners is None:
            raise RuntimeError("no planners: call start_planners first")
        return self.planners
