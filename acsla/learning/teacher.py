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

from typing import Any, Callable

import numpy as np
import torch
from tensordict import TensorDict
from tqdm import tqdm

from acsla.learning.nstep import NStepWindow
from acsla.learning.sasf import EXPERT, agent_observations, agent_transitions

# Demonstration episodes start from seeds this far above the run's seed, away from the training
# restarts (seed + step) and the periodic evaluation (seed + 10,000 ...).
SEED_OFFSET = 1_000_000


class Teacher:
    """One baseline planner per batched scenario, run by the env where the scenarios live (in this
    process, or in its worker processes, in parallel), its heading changes snapped to the nearest of
    the env's discrete turns (so the replay holds the actions that were actually flown). An env
    runs one teacher's planners at a time: a later Teacher on the same env replaces them, and
    the earlier one then refuses to act."""

    def __init__(self, name: str, env, seed: int):
        self.env = env
        self.generation = env.start_planners(name, seed)

    def _check(self) -> None:
        if self.env.planner_generation != self.generation:
            raise RuntimeError("Teacher: a later Teacher on the same env replaced this one's planners")

    def restart(self, which: np.ndarray | None = None) -> None:
        """The planners of the scenarios that (re)started an episode begin again."""
        self._check()
        self.env.restart_planners(which)

    def act(self) -> torch.Tensor:
        """The planners' turns as the env's actions: (B, N) indices of the nearest of env.turns
        (discrete), or (B, N, 1) turns / θ_max (continuous, DDPG)."""
        self._check()
        turns = self.env.planner_turns()
        if self.env.actions == "discrete":
            return torch.from_numpy(np.abs(turns[..., None] - self.env.turns).argmin(axis=-1))
        return torch.from_numpy(np.clip(turns / self.env.scenario.team.max_turn, -1.0, 1.0)[..., None]).float()


def demonstrate(env, teacher: Teacher, steps: int, n_step: int, gamma: float, seed: int, progress: bool = False) -> tuple[TensorDict, list[float]]:
    """`steps` batched env steps flown by the teacher: every AUV's n-step transitions (batch
    [steps * B * N]) and the lengths (search times) of the episodes that ended."""
    env.set_seed(seed + SEED_OFFSET)
    td = env.reset()
    teacher.restart()
    window, parts, times = NStepWindow(n_step, gamma), [], []
    agents = list(range(env.num_auvs))
    length = np.zeros(env.batch_size[0], dtype=int)  # steps into each scenario's episode
    for _ in tqdm(range(steps), desc="demonstrations", unit="step", disable=not progress):
        shown = teacher.act()
        td.set(("agents", "action"), shown)
        td.set(EXPERT, shown)
        stepped, td = env.step_and_maybe_reset(td)
        ended = episodes_ended(stepped)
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


def pretrain(sources: list[tuple[Any, int]], settings, demonstrations: list, updates: list[Callable], optimizers: list, batch: int, n_step: int, gamma: float, logger,
             measure: Callable[[], dict[str, float]] = dict, progress: bool = False) -> None:
    """The teacher phase before RL: `settings.steps` of demonstrations on each (env, seed) of
    `sources` (the variants of env.variants, or the scenario alone) into the `demonstrations`
    buffers, then `settings.pretrain_updates` calls of each `updates[j](None, shown)` on shown
    rows of its buffer, at Adam's learning rate `settings.lr` (the optimisers get their own rates
    back afterwards). One buffer holds every AUV's transitions (SASF); one per AUV (independent
    learners, one source) holds that AUV's alone. `measure`'s figures (how well the networks
    imitate) are logged as teacher/<name>_before, ahead of the updates."""
    if len(demonstrations) > 1 and len(sources) > 1:
        raise ValueError("pretrain: one buffer per AUV (independent learners) needs a single source env")
    lengths = []
    for env, seed in sources:
        shown, times = demonstrate(env, Teacher(settings.policy, env, seed), settings.steps, n_step, gamma, seed, progress)
        lengths += times
        for agent, buffer in enumerate(demonstrations):  # rows are scenario-major: AUV i's every N-th
            buffer.extend(shown[agent::len(demonstrations)] if len(demonstrations) > 1 else shown)
        del shown  # the buffers hold their own copies
    logger.log_scalar("teacher/episodes", len(lengths), step=0)
    logger.log_scalar("teacher/search_time", float(np.mean(lengths)) if lengths else float("nan"), step=0)
    for name, value in measure().items():
        logger.log_scalar(f"teacher/{name}_before", value, step=0)
    rates = [[g["lr"] for g in o.param_groups] for o in optimizers]
    for o in optimizers:
        for g in o.param_groups:
            g["lr"] = settings.lr
    losses = [update(None, buffer.sample(batch)) for _ in tqdm(range(settings.pretrain_updates), desc="pretrain", unit="update", disable=not progress)
              for update, buffer in zip(updates, demonstrations)]
    for o, lrs in zip(optimizers, rates):
        for g, lr in zip(o.param_groups, lrs):
            g["lr"] = lr
    if losses:
        logger.log_scalar("teacher/pretrain_loss", float(torch.stack(losses[-100:]).mean()), step=0)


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


def joined(parts: list):
    """An update's batch: its parts (the replayed batch, the teacher's shown batch) in one
    TensorDict, rows in the order of `parts`."""
    return torch.cat([p.exclude("expert") for p in parts]) if len(parts) > 1 else parts[0]


def labelled_rows(parts: list) -> tuple[torch.Tensor, torch.Tensor] | None:
    """Which rows of `joined(parts)` carry the teacher's labels ("expert": demonstrations always,
    replayed RL transitions under teacher.dagger) and those labels; None if no part does. The
    supervised terms read the networks' outputs on these rows off the pass the TD loss already
    made over the joined batch, instead of running the network on them a second time."""
    rows, labels, start = [], [], 0
    for p in parts:
        n = p.batch_size[0]
        if "expert" in p.keys():
            rows.append(torch.arange(start, start + n))
            labels.append(p.get("expert"))
        start += n
    if not rows:
        return None
    return torch.cat(rows), torch.cat(labels)


def cloning_loss(action: torch.Tensor, expert: torch.Tensor) -> torch.Tensor:
    """DDPG's supervised term: the mean squared distance between the actor's action and the
    teacher's (both turn / θ_max in [-1, 1])."""
    return (action - expert).pow(2).mean()


class LastOutput:
    """The output of a module's most recent forward pass that built an autograd graph. TorchRL's
    losses compute the batch's Q-values (DQNLoss) and the actor's actions (DDPGLoss.loss_actor)
    with their graphs but return only the losses; the supervised terms take them from here
    rather than running the network over the same observations again (which cost a whole forward
    and backward pass per update: measured in `acsla bench train`). Passes under no_grad (acting,
    target networks, evaluation) are not kept."""

    def __init__(self, module: torch.nn.Module):
        self.value: torch.Tensor | None = None
        module.register_forward_hook(self._keep)

    def _keep(self, module, args, output: torch.Tensor) -> None:
        if output.requires_grad:
            self.value = output

    def take(self) -> torch.Tensor:
        """The kept output (then forgotten, so that its graph can be freed)."""
        value, self.value = self.value, None
        if value is None:
            raise RuntimeError("LastOutput: the module made no forward pass with a graph since the last take()")
        return value


class Labeller:
    """DAgger (Ross et al. 2011; teacher.dagger): during RL the teacher says, for every state the
    team visits, what it would have done; the replayed transitions carry that label, so the
    supervised term teaches the states the network's own flying reaches, which demonstrations
    alone never show (the endgame of a search that went differently, two AUVs closing in)."""

    def __init__(self, name: str, env):
        self.name, self.env = name, env
        self.teacher: Teacher | None = None

    def restart(self, seed: int) -> None:
        """After every batched scenario restarted (restart_envs): fresh planners, seeded by `seed`."""
        self.teacher = Teacher(self.name, self.env, seed + SEED_OFFSET)
        self.teacher.restart()

    def label(self, td) -> torch.Tensor:
        """Set the teacher's (B, N) actions on `td` as ("agents", "expert") and return them."""
        expert = self.teacher.act()
        td.set(EXPERT, expert)
        return expert

    def stepped(self, stepped) -> None:
        """The planners of the scenarios whose episode ended (and restarted) in `stepped` begin again."""
        self.teacher.restart(episodes_ended(stepped))


def episodes_ended(stepped) -> np.ndarray:
    """Which batched scenarios ended an episode in this env step (step_and_maybe_reset restarted them)."""
    return stepped.get(("next", "done")).reshape(-1).numpy()


def _strided(labelled, size: int):
    return labelled[torch.arange(0, len(labelled), max(1, len(labelled) // size))]


def agreement(qnet, demonstrations, size: int = 4096) -> float:
    """Share of labelled states (about `size`, evenly strided; a TensorDict or a replay buffer)
    where the network's greedy action is the teacher's."""
    part = _strided(demonstrations, size)
    with torch.no_grad():
        q = qnet(**agent_observations(part, ("observation",)))
    return float((q.argmax(dim=-1) == part.get("expert").reshape(-1)).float().mean())


def cloning_error(actor, demonstrations, max_turn: float, size: int = 4096) -> float:
    """DDPG's counterpart of `agreement`: the mean |actor's turn - teacher's turn| (degrees) over
    about `size` labelled states."""
    part = _strided(demonstrations, size)
    with torch.no_grad():
        gap = (actor(**agent_observations(part, ("observation",))) - part.get("expert")).abs().mean()
    return float(np.degrees(max_turn * float(gap)))
