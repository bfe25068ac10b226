"""Training configs (train/*.yaml), validated when loaded like scenarios: one-line errors."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from acsla.config import ConfigError, apply_overrides, build, read_yaml, require_positive

_positive = require_positive
TRAIN_ON = ("learner", "team")  # whose transitions fill the replay buffer (see learning/sasf.py)
LEARNERS = ("shared", "independent")  # one policy for the team (SASF) or one per AUV (learning/sasf.py)
TEACHER_LOSSES = ("margin", "cross_entropy")  # the supervised term on demonstrations (learning/teacher.py)
POOLS = ("average", "max", "none")  # how the networks meet other input shapes (learning/networks.py)
SMALLER_MAPS = ("stretch", "pad")  # how the map branch reads a region smaller than its training one


@dataclass(frozen=True)
class EnvConfig:
    scenario: str = "paper"  # a shipped name or a YAML path
    overrides: dict[str, Any] = field(default_factory=dict)  # scenario fields, e.g. {"episode.k_max": 300}
    num_envs: int = 4  # scenarios batched in one TorchRL env
    num_actions: int = 7  # DQN: heading changes evenly spaced over [-θ_max, θ_max]
    processes: int = 1  # processes stepping the batched scenarios: this one and processes - 1 workers (acsla/env_workers.py)
    # Beyond the paper: scenario variants trained on at once (acsla/learning/mixture.py), each a
    # mapping of scenario fields on top of `overrides`, e.g. [{"team.num_auvs": 2}, {"team.num_auvs": 6}]:
    # one batched env of num_envs scenarios per variant, stepped in turn, one replay. [] = the scenario alone.
    variants: list[dict[str, Any]] = field(default_factory=list)
    # Removed fields and what replaced them (config.build refuses them with this advice).
    RETIRED: ClassVar[dict[str, str]] = {"threads": "use env.processes (threads could not overlap the Python between MuJoCo's calls; processes = this process and processes - 1 workers)"}

    def check(self, prefix: str) -> None:
        if self.num_envs < 1 or self.num_actions < 2:
            raise ConfigError(f"{prefix}.num_envs" if self.num_envs < 1 else f"{prefix}.num_actions", "num_envs must be >= 1 and num_actions >= 2")
        if not 1 <= self.processes <= self.num_envs:
            raise ConfigError(f"{prefix}.processes", f"must be between 1 and num_envs ({self.num_envs}): each process steps at least one scenario, got {self.processes}")
        for v, variant in enumerate(self.variants):
            if not isinstance(variant, dict) or not variant:
                raise ConfigError(f"{prefix}.variants", f"each variant must be a non-empty mapping of scenario fields, got {variant!r} at index {v}")
            shown = sorted(k for k in variant if str(k).startswith("observation."))
            if shown:
                raise ConfigError(f"{prefix}.variants", f"variant {v} sets {shown[0]}: observation fields belong in env.overrides (one policy sees one kind of observation)")


@dataclass(frozen=True)
class SASFConfig:
    learner: int = 0  # which AUV's transitions train the policy
    sync_every: int = 500  # env steps between refreshes of the other AUVs' frozen copy (K)
    others_epsilon: float = 0.0  # DQN: exploration of the AUVs that act with the frozen copy
    others_noise: float = 0.0  # DDPG: exploration noise σ of the AUVs that act with the frozen copy
    train_on: str = "learner"  # whose transitions train: learner (the paper) or team (every AUV's)
    # shared: SASF, one policy for every AUV (the paper); independent (DDPG only; the ablation's
    # baseline, beyond the paper): each AUV its own actor, critic and replay of its own
    # transitions, every AUV exploring; learner, sync_every, others_noise and train_on then unused.
    learners: str = "shared"

    def check(self, prefix: str) -> None:
        _positive(prefix, sync_every=self.sync_every)
        if self.learners not in LEARNERS:
            raise ConfigError(f"{prefix}.learners", f"must be one of {', '.join(LEARNERS)}, got {self.learners!r}")
        if self.train_on not in TRAIN_ON:
            raise ConfigError(f"{prefix}.train_on", f"must be one of {', '.join(TRAIN_ON)}, got {self.train_on!r}")
        if not 0 <= self.others_epsilon <= 1 or self.learner < 0 or self.others_noise < 0:
            raise ConfigError(f"{prefix}.others_epsilon" if self.learner >= 0 else f"{prefix}.learner", "others_epsilon must be in [0, 1], others_noise >= 0 and learner >= 0")


@dataclass(frozen=True)
class NetSettings:
    map_channels: list[int] = field(default_factory=lambda: [16, 32, 32])
    coop_channels: list[int] = field(default_factory=lambda: [8, 16])
    hidden: int = 256
    ego_channels: list[int] = field(default_factory=list)  # the egocentric branch (beyond the paper); [] = none
    # Another region size than training's: each branch's conv output is pooled (average or max) to
    # the size the training shapes gave, the identity on those shapes; none: the shape is fixed.
    pool: str = "average"
    # A region smaller than training's: stretch (its conv output is pooled up to the trained size,
    # as `pool` says) or pad (the map sits in a corner of the trained shape, the rest known empty,
    # so a cell keeps its trained scale). Regions as large or larger are pooled either way.
    smaller_map: str = "stretch"

    def check(self, prefix: str) -> None:
        if self.pool not in POOLS:
            raise ConfigError(f"{prefix}.pool", f"must be one of {', '.join(POOLS)}, got {self.pool!r}")
        if self.smaller_map not in SMALLER_MAPS:
            raise ConfigError(f"{prefix}.smaller_map", f"must be one of {', '.join(SMALLER_MAPS)}, got {self.smaller_map!r}")
        if self.smaller_map == "pad" and self.pool == "none":
            raise ConfigError(f"{prefix}.smaller_map", "pad needs a pooling network (net.pool average or max): with none the input shape is fixed")
        if not self.map_channels or not self.coop_channels or min(self.map_channels + self.coop_channels) < 1:
            raise ConfigError(f"{prefix}.map_channels", "conv widths must be non-empty lists of positive integers")
        if self.ego_channels and min(self.ego_channels) < 1:
            raise ConfigError(f"{prefix}.ego_channels", "conv widths must be positive integers ([] for no egocentric branch)")
        _positive(prefix, hidden=self.hidden)


@dataclass(frozen=True)
class DQNSettings:
    gamma: float = 0.99
    lr: float = 2.5e-5  # Adam (the paper's value)
    buffer: int = 10000  # replay capacity (transitions)
    batch: int = 40
    epsilon_start: float = 1.0
    epsilon_end: float = 0.2  # the paper's ε
    epsilon_steps: int = 5000  # env steps of linear decay
    target_update: int = 1000  # gradient updates between target-network resets (C)
    double: bool = True
    warmup: int = 200  # transitions before the first update
    updates_per_step: int = 1  # gradient updates per env step
    n_step: int = 1  # rewards summed per transition (1: the paper's one-step DQN)

    def check(self, prefix: str) -> None:
        _positive(prefix, lr=self.lr, buffer=self.buffer, batch=self.batch, epsilon_steps=self.epsilon_steps, target_update=self.target_update, updates_per_step=self.updates_per_step, n_step=self.n_step)
        if not 0 < self.gamma <= 1:
            raise ConfigError(f"{prefix}.gamma", f"must be in (0, 1], got {self.gamma}")
        for name in ("epsilon_start", "epsilon_end"):
            if not 0 <= getattr(self, name) <= 1:
                raise ConfigError(f"{prefix}.{name}", f"must be in [0, 1], got {getattr(self, name)}")
        if self.warmup < self.batch:
            raise ConfigError(f"{prefix}.warmup", f"must be >= batch ({self.batch}), got {self.warmup}")


@dataclass(frozen=True)
class TeacherSettings:
    """Demonstrations before RL (acsla/learning/teacher.py; beyond the paper, off by default)."""

    policy: str = ""  # the baseline that flies the demonstrations ("" = none: the paper's DQN)
    steps: int = 0  # batched env steps of demonstrations (each gives num_envs x num_auvs transitions)
    pretrain_updates: int = 0  # gradient updates on demonstrations alone, before the first RL step
    batch: int = 0  # demonstration transitions added to every RL update's batch (0: pretraining only)
    loss: str = "margin"  # DQN's supervised term: margin (DQfD's) or cross_entropy (Q-values as logits); DDPG's is the squared action gap
    margin: float = 0.8  # DQfD's l(a_E, a) for a != a_E (DQN, loss: margin)
    weight: float = 1.0  # lambda_E: the supervised term's weight next to the TD loss (pretraining and RL step 0)
    weight_end: float | None = None  # lambda_E reached after weight_steps RL steps, linearly (None: weight throughout)
    weight_steps: int = 0  # env steps of that anneal, counted from the first RL step
    lr: float = 1.0e-3  # Adam's learning rate while pretraining (RL then uses dqn.lr)
    dagger: bool = False  # during RL the teacher also labels every state the team visits (DAgger)

    def check(self, prefix: str) -> None:
        from acsla.policies import PLANNERS

        if self.policy and self.policy not in PLANNERS:
            raise ConfigError(f"{prefix}.policy", f"must be empty or one of {', '.join(PLANNERS)}, got {self.policy!r}")
        for name in ("steps", "pretrain_updates", "batch"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{prefix}.{name}", f"must be >= 0, got {getattr(self, name)}")
        if self.policy and self.steps < 1:
            raise ConfigError(f"{prefix}.steps", f"must be >= 1 when a teacher policy is set, got {self.steps}")
        if self.loss not in TEACHER_LOSSES:
            raise ConfigError(f"{prefix}.loss", f"must be one of {', '.join(TEACHER_LOSSES)}, got {self.loss!r}")
        _positive(prefix, lr=self.lr)
        for name in ("margin", "weight", "weight_end"):
            if (getattr(self, name) or 0) < 0:
                raise ConfigError(f"{prefix}.{name}", f"must be >= 0, got {getattr(self, name)}")
        if self.weight_end is not None and self.weight_steps < 1:
            raise ConfigError(f"{prefix}.weight_steps", f"must be >= 1 when weight_end is set, got {self.weight_steps}")
        if self.dagger and not self.policy:
            raise ConfigError(f"{prefix}.dagger", "needs a teacher policy (teacher.policy)")

    @property
    def enabled(self) -> bool:
        return bool(self.policy)

    def weight_at(self, step: int) -> float:
        """lambda_E at an env step: the imitation can hand the policy over to RL (DQfD keeps it fixed)."""
        if self.weight_end is None:
            return self.weight
        return self.weight + min(step / self.weight_steps, 1.0) * (self.weight_end - self.weight)

    def capacity(self, num_envs: int, num_auvs: int) -> int:
        """Transitions the demonstrations hold: every AUV of every scenario, every step."""
        return self.steps * num_envs * num_auvs if self.enabled else 0


@dataclass(frozen=True)
class RunSettings:
    total_steps: int = 20000  # env steps (each steps every batched scenario once)
    log_every: int = 100
    eval_every: int = 5000
    eval_episodes: int = 4
    eval_baselines: list[str] = field(default_factory=lambda: ["lawnmower", "greedy"])
    checkpoint_every: int = 2000
    best_min_accuracy: float = 0.99  # best.pt = the shortest eval search time at or above this accuracy
    keep_policies: bool = False  # every checkpoint's policy also as <out>/policies/step_<N>.pt (policy only, ~2.5 MB)
    out: str = "runs/dqn"
    logger: str = "csv"  # csv or tensorboard
    max_abs_q: float = 1e6  # a gradient update whose |Q| exceeds this stops the run (divergence)
    # torch's threads in the training process (acting and gradient updates, most of a run's time);
    # env and evaluation workers keep one each. More use spare cores; a run's numbers then differ
    # from a 1-thread run's in their last bits, as on another CPU. A resume may change it.
    torch_threads: int = 1

    def check(self, prefix: str) -> None:
        _positive(prefix, total_steps=self.total_steps, log_every=self.log_every, eval_every=self.eval_every, eval_episodes=self.eval_episodes, checkpoint_every=self.checkpoint_every,
                  torch_threads=self.torch_threads)
        if not 0.0 <= self.best_min_accuracy <= 1.0:
            raise ConfigError(f"{prefix}.best_min_accuracy", f"must be in [0, 1], got {self.best_min_accuracy}")
        if self.logger not in ("csv", "tensorboard"):
            raise ConfigError(f"{prefix}.logger", f"must be csv or tensorboard, got {self.logger!r}")
        if not self.max_abs_q > 0 or self.max_abs_q == float("inf"):
            raise ConfigError(f"{prefix}.max_abs_q", f"must be a finite number > 0, got {self.max_abs_q}")


COLLECTOR_BACKENDS = ("local", "ray")


@dataclass(frozen=True)
class CollectorConfig:
    """Where the batched scenarios are stepped: `local` (this process, or it and env.processes - 1
    local worker processes) or `ray` (collector.num_workers Ray actors, acsla/ray_env_workers.py; the
    learner stays in this process). `address`: "" starts a local Ray instance, `auto` joins this
    node's cluster, HOST:PORT a head node (as `acsla evaluate --address`)."""

    backend: str = "local"
    num_workers: int = 1
    address: str = ""

    def check(self, prefix: str) -> None:
        if self.backend not in COLLECTOR_BACKENDS:
            raise ConfigError(f"{prefix}.backend", f"must be one of {', '.join(COLLECTOR_BACKENDS)}, got {self.backend!r}")
        _positive(prefix, num_workers=self.num_workers)
        if self.backend == "local" and (self.num_workers != 1 or self.address):
            raise ConfigError(f"{prefix}.num_workers" if self.num_workers != 1 else f"{prefix}.address", "only with collector.backend ray (local worker processes are env.processes)")


def check_collection(env: EnvConfig, collector: CollectorConfig) -> None:
    """The rules between env and collector: one kind of workers, at least a scenario each."""
    if collector.backend == "ray":
        if env.processes != 1:
            raise ConfigError("env.processes", "must be 1 with collector.backend ray (the Ray workers are collector.num_workers)")
        if collector.num_workers > env.num_envs:
            raise ConfigError("collector.num_workers", f"must be at most env.num_envs ({env.num_envs}): each worker steps at least one scenario, got {collector.num_workers}")


@dataclass(frozen=True)
class DQNConfig:
    seed: int = 0
    env: EnvConfig = field(default_factory=EnvConfig)
    sasf: SASFConfig = field(default_factory=SASFConfig)
    net: NetSettings = field(default_factory=NetSettings)
    dqn: DQNSettings = field(default_factory=DQNSettings)
    teacher: TeacherSettings = field(default_factory=TeacherSettings)
    run: RunSettings = field(default_factory=RunSettings)
    collector: CollectorConfig = field(default_factory=CollectorConfig)

    def check(self, prefix: str) -> None:
        check_collection(self.env, self.collector)
        if self.sasf.learners != "shared":
            raise ConfigError("sasf.learners", f"independent learners are implemented for DDPG (train/ddpg.py), not DQN; got {self.sasf.learners!r}")


@dataclass(frozen=True)
class DDPGSettings:
    gamma: float = 0.99
    actor_lr: float = 2.5e-5
    critic_lr: float = 2.5e-4
    buffer: int = 10000
    batch: int = 40
    tau: float = 0.005  # soft target updates
    noise_start: float = 0.5  # Gaussian exploration σ on the [-1, 1] action, annealed linearly
    noise_end: float = 0.1
    noise_steps: int = 5000
    warmup: int = 200
    updates_per_step: int = 1
    n_step: int = 1  # rewards summed per transition (1: one-step targets)
    # Weight of mean(pre-tanh action²) in the actor's loss: without it the critic's gradient drives
    # the actor into tanh's flat ends, where it turns at θ_max for ever (measured: every AUV
    # circling after 5,000 steps).
    saturation_penalty: float = 0.0
    # Beyond the paper (0 and 1: the paper's DDPG). RL env steps during which only the critic
    # learns, the actor holding what pretraining left (so that it follows a critic fitted to its
    # own behaviour, not to the demonstrations alone; 1,500 steps gained nothing measurable,
    # docs/learning.md); then one actor update per `actor_every` critic updates (TD3's delayed
    # policy update; the targets still follow every update).
    actor_delay: int = 0
    actor_every: int = 1

    def check(self, prefix: str) -> None:
        if self.actor_delay < 0:
            raise ConfigError(f"{prefix}.actor_delay", f"must be >= 0 (RL env steps before the actor's first update), got {self.actor_delay}")
        if self.saturation_penalty < 0:
            raise ConfigError(f"{prefix}.saturation_penalty", f"must be >= 0, got {self.saturation_penalty}")
        _positive(prefix, actor_lr=self.actor_lr, critic_lr=self.critic_lr, buffer=self.buffer, batch=self.batch, tau=self.tau, noise_steps=self.noise_steps, updates_per_step=self.updates_per_step, n_step=self.n_step, actor_every=self.actor_every)
        if not 0 < self.gamma <= 1 or not 0 < self.tau <= 1:
            raise ConfigError(f"{prefix}.gamma" if not 0 < self.gamma <= 1 else f"{prefix}.tau", "must be in (0, 1]")
        if self.noise_start < 0 or self.noise_end < 0:
            raise ConfigError(f"{prefix}.noise_start", "noise scales must be >= 0")
        if self.warmup < self.batch:
            raise ConfigError(f"{prefix}.warmup", f"must be >= batch ({self.batch}), got {self.warmup}")

    def actor_learns(self, step: int, updates: int) -> bool:
        """Whether the RL update after env step `step`, the run's `updates`-th, moves the actor: a
        function of the two counters a checkpoint keeps, so a resumed run skips the same updates."""
        return step >= self.actor_delay and updates % self.actor_every == 0


@dataclass(frozen=True)
class DDPGConfig:
    seed: int = 0
    env: EnvConfig = field(default_factory=EnvConfig)
    sasf: SASFConfig = field(default_factory=SASFConfig)
    net: NetSettings = field(default_factory=NetSettings)
    ddpg: DDPGSettings = field(default_factory=DDPGSettings)
    teacher: TeacherSettings = field(default_factory=TeacherSettings)
    run: RunSettings = field(default_factory=lambda: RunSettings(out="runs/ddpg"))
    collector: CollectorConfig = field(default_factory=CollectorConfig)

    def check(self, prefix: str) -> None:
        check_collection(self.env, self.collector)
        if self.env.variants and self.sasf.learners == "independent":
            raise ConfigError("env.variants", "independent learners (sasf.learners: independent) keep one network per AUV: they train on one team, without variants")


def load_config(cls: type, path: str | Path, assignments: dict[str, Any] | None = None):
    """A validated training config from YAML plus `key=value` overrides (dotted paths)."""
    data = read_yaml(Path(path), what="config")
    apply_overrides(data, cls, assignments or {})
    return build(cls, data)
