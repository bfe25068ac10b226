"""Training on several scenario variants at once (env.variants; beyond the paper): one batched
TorchRL env per variant, each its own overrides on top of env.overrides, stepped in turn (env
step k steps variant k mod V) and feeding one replay.

Why: a policy trained on one team size flies others worse (docs/learning.md, session 17: the
route learner trained on 4 AUVs was 1.26x greedy with 8 and 16). SASF shares one network across
the team and the per-AUV observations keep their shapes across team sizes and starts, so
transitions of every variant can train the same network. Without variants the mixture is the
one env of the scenario, and a run is the same as before, bit for bit.
"""
from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from typing import Any

from acsla.config import ConfigError
from acsla.learning.common import input_shapes, restart_envs
from acsla.learning.networks import InputShapes
from acsla.learning.nstep import NStepWindow
from acsla.learning.sasf import training_agents
from acsla.learning.teacher import Labeller
from acsla.torchrl_env import collection, make_torchrl_env

# Variant v's seeds (its env's, its restarts', its demonstrations') are the run's plus v times
# this, so variants do not fly the same targets; variant 0's are the run's own.
VARIANT_SEED_STRIDE = 7_000_000


@dataclass
class Member:
    """One variant's env and what the loop carries for it between its steps: the current
    TensorDict, the n-step window of each learner, and the DAgger labeller."""

    env: Any
    seed_offset: int  # added to every seed the variant is given (v x VARIANT_SEED_STRIDE)
    trainers: list[list[int]]  # per learner: whose transitions fill its replay
    windows: list[NStepWindow]
    labeller: Labeller | None = None
    td: Any = field(default=None, repr=False)

    def restart(self, seed: int) -> None:
        """Every scenario of this variant starts a new episode from seeds named by `seed`."""
        self.td = restart_envs(self.env, self.seed_offset + seed, self.labeller)

    def flush_into(self, replays: list) -> None:
        """Cut the pending n-step windows into the replays (before the episodes restart)."""
        for window, replay in zip(self.windows, replays):
            window.flush_into(replay)


class Mixture:
    """The variants' envs (env.variants, or the scenario alone), entered as one context: leaving
    it ends every env's worker processes."""

    def __init__(self, cfg, actions: str):
        self.cfg, self.actions = cfg, actions
        self.members: list[Member] = []
        self._stack = contextlib.ExitStack()

    def __enter__(self) -> Mixture:
        cfg, env_cfg = self.cfg, self.cfg.env
        try:
            for v, extra in enumerate(env_cfg.variants or [{}]):
                offset = v * VARIANT_SEED_STRIDE
                try:
                    env = make_torchrl_env(env_cfg.scenario, num_envs=env_cfg.num_envs, seed=cfg.seed + offset, actions=self.actions, num_actions=env_cfg.num_actions,
                                           processes=env_cfg.processes, **collection(cfg.collector), **{**env_cfg.overrides, **extra})
                except ConfigError as err:  # name the variant whose scenario is wrong
                    raise (ConfigError(f"env.variants[{v}] {err.field}", err.rule) if env_cfg.variants else err) from None
                self._stack.enter_context(env)
                self.members.append(Member(env, offset, [], []))
            self._check_alike()
        except BaseException:
            self._stack.close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self._stack.close()

    def _check_alike(self) -> None:
        """One network flies every variant: the same input shapes and turn limit; the learner
        AUV is in every team."""
        first = self.members[0].env
        shapes = input_shapes(first)
        learner = self.cfg.sasf.learner
        for v, m in enumerate(self.members):
            if learner >= m.env.num_auvs:
                where = f" (variant {v})" if self.cfg.env.variants else ""
                raise ConfigError("sasf.learner", f"must be an AUV of the team{where}: below {m.env.num_auvs}, got {learner}")
        for v, m in enumerate(self.members[1:], start=1):
            theirs = input_shapes(m.env)
            if theirs != shapes:
                raise ConfigError("env.variants", f"variant {v} gives network inputs {theirs.to_dict()}, variant 0 {shapes.to_dict()}: one network takes one input shape (keep the region's size and cells)")
            if m.env.scenario.team.max_turn != first.scenario.team.max_turn:
                raise ConfigError("env.variants", f"variant {v} turns at most {m.env.scenario.team.max_turn} rad, variant 0 {first.scenario.team.max_turn}: one policy has one turn limit")

    # --- what the training scripts read off the first variant (all are alike) ------------------
    @property
    def first(self):
        return self.members[0].env

    @property
    def shapes(self) -> InputShapes:
        return input_shapes(self.first)

    @property
    def scenario(self):
        """The periodic evaluation's scenario: the first variant's."""
        return self.first.scenario

    def demonstrations_capacity(self, teacher) -> int:
        """Transitions the teacher's demonstrations hold over every variant."""
        return sum(teacher.capacity(m.env.batch_size[0], m.env.num_auvs) for m in self.members)

    # --- the loop ------------------------------------------------------------------------------
    def prepare(self, learners: int, n_step: int, gamma: float, labeller_policy: str | None) -> None:
        """Each variant's training agents, n-step windows (one per learner) and DAgger labeller.
        Independent learners (one per AUV) need every variant to have as many AUVs as learners."""
        sasf = self.cfg.sasf
        for m in self.members:
            if learners > 1:
                m.trainers = [[i] for i in range(learners)]
            else:
                m.trainers = [training_agents(sasf.train_on, sasf.learner, m.env.num_auvs)]
            m.windows = [NStepWindow(n_step, gamma) for _ in range(learners)]
            m.labeller = Labeller(labeller_policy, m.env) if labeller_policy else None

    def restart(self, seed: int) -> None:
        for m in self.members:
            m.restart(seed)

    def at(self, step: int) -> Member:
        """The variant env step `step` steps (a function of the step, so a resumed run continues
        in turn)."""
        return self.members[step % len(self.members)]

    def flush_into(self, replays: list) -> None:
        for m in self.members:
            m.flush_into(replays)
