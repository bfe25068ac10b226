"""Learning from demonstrations (beyond the paper; DQfD, Hester et al. 2018): a baseline planner
flies the batched scenarios through the DQN's discrete action space before RL starts, and its
transitions teach the Q-network twice over: TD targets, as any replay data, and a large-margin loss
(or a cross-entropy) that makes the teacher's action the greedy one.

Why: on 2 CPU cores a session affords a few hundred training episodes, and ε-greedy exploration
from scratch reaches the endgame (the last open cells) too rarely to learn it. The greedy planner
finishes ~130-step searches, so every demonstration episode shows a whole search, endgame
included. Rewards stay the environment's own; the teacher's actions are data and a prior, and RL
(which keeps a share of them in every batch) may still move away from them.
"""
from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict
from tqdm import tqdm

from acsla.learning.nstep import NStepWindow
from acsla.learning.sasf import agent_observations, agent_transitions

# Demonstration episodes start from seeds this far above the run's seed, away from the training
# restarts (seed + step) and the periodic evaluation (seed + 10,000 ...).
SEED_OFFSET = 1_000_000


class Teacher:
    """One baseline planner per batched scenario, its heading changes snapped to the nearest of
    the env's discrete turns (so the replay holds the actions that were actually flown)."""

    def __init__(self, name: str, env, seed: int):
        from acsla.policies import make_policy

        self.env = env
        self.policies = [make_policy(name, np.random.default_rng(seed + b)) for b in range(len(env.tasks))]

    def restart(self, which: np.ndarray | None = None) -> None:
        """The planners of the scenarios that (re)started an episode begin again."""
        for b, (policy, task) in enumerate(zip(self.policies, self.env.tasks)):
            if which is None or which[b]:
                policy.reset(task)

    def act(self) -> torch.Tensor:
        """(B, N) action indices: each planner's turns, snapped to env.turns."""
        turns = np.stack([p.act(t.view()) for p, t in zip(self.policies, self.env.tasks)])
        return torch.from_numpy(np.abs(turns[..., None] - self.env.turns).argmin(axis=-1))


def demonstrate(env, teacher: Teacher, steps: int, n_step: int, gamma: float, seed: int, progress: bool = False) -> tuple[TensorDict, list[float]]:
    """`steps` batched env steps flown by the teacher: every AUV's n-step transitions (batch
    [steps * B * N]) and the lengths (search times) of the episodes that ended."""
    env.set_seed(seed + SEED_OFFSET)
    td = env.reset()
    teacher.restart()
    window, parts, times = NStepWindow(n_step, gamma), [], []
    agents = list(range(env.num_auvs))
    length = np.zeros(len(env.tasks), dtype=int)  # steps into each scenario's episode
    for _ in tqdm(range(steps), desc="demonstrations", unit="step", disable=not progress):
        td.set(("agents", "action"), teacher.act())
        stepped, td = env.step_and_maybe_reset(td)
        ended = stepped.get(("next", "done")).reshape(-1).numpy()
        length += 1
        times += length[ended].astype(float).tolist()
        length[ended] = 0
        teacher.restart(ended)
        ready = window.push(agent_transitions(stepped, agents))
        if ready is not None:
            parts.append(ready)
    pending = window.flush()
    if pending is not None:
        parts.append(pending)
    return torch.cat(parts), times


def margin_loss(q: torch.Tensor, expert: torch.Tensor, margin: float) -> torch.Tensor:
    """DQfD's supervised term, mean over the batch: max_a [Q(s, a) + l(a_E, a)] - Q(s, a_E), with
    l = `margin` for every a ≠ a_E and 0 for a_E. Zero once the teacher's action leads by the margin."""
    expert = expert.reshape(-1, 1)
    q = q.reshape(expert.shape[0], -1)
    bonus = torch.full_like(q, margin).scatter_(1, expert, 0.0)
    return ((q + bonus).max(dim=1).values - q.gather(1, expert).squeeze(1)).mean()


def imitation_loss(kind: str, q: torch.Tensor, expert: torch.Tensor, margin: float) -> torch.Tensor:
    """The supervised term on demonstrations: DQfD's margin loss, or the cross-entropy of the
    teacher's action under softmax(Q). Measured offline on 24,000 greedy demonstrations (paper
    scenario), cross-entropy imitates better: 49% of held-out actions after 2,000 updates, against
    the margin loss's 35% (straight ahead alone is 29%)."""
    if kind == "margin":
        return margin_loss(q, expert, margin)
    return torch.nn.functional.cross_entropy(q.reshape(expert.numel(), -1), expert.reshape(-1))


def agreement(qnet, demonstrations, size: int = 4096) -> float:
    """Share of demonstration states (about `size`, evenly strided; a TensorDict or a replay
    buffer) where the network's greedy action is the teacher's."""
    part = demonstrations[torch.arange(0, len(demonstrations), max(1, len(demonstrations) // size))]
    with torch.no_grad():
        q = qnet(**agent_observations(part, ("observation",)))
    return float((q.argmax(dim=-1) == part.get("action").reshape(-1)).float().mean())
