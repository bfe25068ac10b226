"""What the training scripts share: logging, restarts, the periodic comparison with the baselines,
the best policy so far, and loading a trained policy from its checkpoint for `acsla evaluate` / `acsla render`."""
from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch

from acsla.config import ConfigError, apply_overrides, build
from acsla.learning.checkpoint import CheckpointError, load_checkpoint, policy_entries, save_checkpoint
from acsla.learning.config import NetSettings, RunSettings
from acsla.learning.networks import InputShapes


def make_logger(run: RunSettings, name: str, config: dict[str, Any]):
    """TorchRL's CSV logger (default) or TensorBoard, writing under run.out."""
    from torchrl.record.loggers import CSVLogger, TensorboardLogger

    Path(run.out).mkdir(parents=True, exist_ok=True)
    logger = CSVLogger(exp_name=name, log_dir=run.out) if run.logger == "csv" else TensorboardLogger(exp_name=name, log_dir=run.out)
    logger.log_hparams({k: str(v) for k, v in config.items()})
    return logger


@contextlib.contextmanager
def torch_threads(count: int) -> Iterator[None]:
    """torch's threads for a run (run.torch_threads), the caller's count back afterwards: a run
    called from a longer-lived process (the tests, a notebook) leaves that process as it was."""
    before = torch.get_num_threads()
    torch.set_num_threads(count)
    try:
        yield
    finally:
        torch.set_num_threads(before)


RESUME_MAY_CHANGE = ("run", "collector", "env.processes")  # how long and where a run goes, what it logs, where its scenarios step


def resumable_state(checkpoint: Path, cfg) -> dict[str, Any]:
    """The checkpoint `--resume` continues, refused if its run trained under another config
    (scenario, network, learner, SASF, teacher, seed) than `cfg`: the continued run would be
    neither the one on file nor a new one, and a network of other shapes failed to load as a
    traceback. Fields the checkpoint predates count at their default."""
    from acsla.config import differences, to_dict

    state = load_checkpoint(checkpoint, algorithm=type(cfg).__name__.removesuffix("Config").lower())
    current, recorded = to_dict(cfg), state.get("config")
    if isinstance(recorded, dict):
        differ = [d for d in differences(on_fields(recorded, current, to_dict(type(cfg)())), current) if not any(d == f or d.startswith(f"{f}.") for f in RESUME_MAY_CHANGE)]
        if differ:
            shown = ", ".join(differ[:4]) + (f" and {len(differ) - 4} more" if len(differ) > 4 else "")
            raise CheckpointError(f"checkpoint {checkpoint}: trained under another config ({shown} differ); resume with the run's own config, or train into another run.out")
    return state


def on_fields(recorded: Any, current: Any, defaults: Any) -> Any:
    """`recorded` (a config as some earlier acsla wrote it) on the config sections' fields of
    `current`: a field it lacks at its default, a field it alone has (a retired one) dropped.
    Free mappings (env.overrides) are compared whole."""
    section = isinstance(defaults, dict) and defaults and isinstance(current, dict) and set(current) <= set(defaults)
    if not (section and isinstance(recorded, dict)):
        return recorded
    return {k: on_fields(recorded.get(k, defaults[k]), v, defaults[k]) for k, v in current.items()}


class MetricsWindow:
    """Per-step figures averaged over `run.log_every` steps, then written to the logger: every
    reward term of the learner, the team entropy, the losses, and the caller's extras."""

    def __init__(self, logger, learner: int):
        self.logger, self.learner = logger, learner
        self.values: dict[str, list[float]] = {}

    def add(self, name: str, value: float) -> None:
        self.values.setdefault(name, []).append(float(value))

    def add_step(self, stepped, env) -> None:
        info = stepped.get(("next", "agents", "info"))
        for name in info.keys():
            self.add(f"reward/{name}", info.get(name)[:, self.learner].mean())
        self.add("team_entropy", team_entropy(env))

    def flush(self, step: int, **extra: float) -> dict[str, float]:
        figures = {k: float(np.mean(v)) for k, v in self.values.items()}
        figures.update(extra)
        for name, value in figures.items():
            self.logger.log_scalar(name, value, step=step)
        self.values = {}
        return figures


class Experience:
    """What SASF training carries between steps besides the networks: the replay buffer, the
    random streams (acting, replay sampling, torch's global one) and the others' frozen copy (SASF;
    `actors` None for an independent learner, which has none), saved and restored together so
    that a resumed run continues exactly."""

    def __init__(self, seed: int, capacity: int, batch: int, actors, demonstrations: int = 0):
        from torchrl.data import LazyTensorStorage, ReplayBuffer

        self.actors = actors
        self.generator = torch.Generator().manual_seed(seed)  # exploration draws
        self.sampling = torch.Generator().manual_seed(seed + 1)  # the replay buffer's draws
        self.replay = ReplayBuffer(storage=LazyTensorStorage(capacity), batch_size=batch, generator=self.sampling)
        # A teacher's transitions (learning/teacher.py), kept for the whole run apart from the replay,
        # with their own stream: a buffer restores its generator as a new object, so two buffers
        # sharing one would draw differently after a resume.
        shown = torch.Generator().manual_seed(seed + 2)
        self.demonstrations = ReplayBuffer(storage=LazyTensorStorage(demonstrations), generator=shown) if demonstrations else None

    def shown(self, size: int):
        """`size` demonstrations for an RL update's batch, or None (no teacher, or size 0)."""
        return self.demonstrations.sample(size) if self.demonstrations is not None and size else None

    def state_dict(self) -> dict[str, Any]:
        state = {"replay": self.replay.state_dict(), "replay_rng": self.sampling.get_state(), "rng": self.generator.get_state(), "torch_rng": torch.get_rng_state()}
        if self.actors is not None:
            state.update(frozen=self.actors.frozen.state_dict(), syncs=self.actors.syncs)
        if self.demonstrations is not None:
            state["demonstrations"] = self.demonstrations.state_dict()
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if self.actors is not None:
            self.actors.frozen.load_state_dict(state["frozen"])
            self.actors.syncs = state["syncs"]
        self.replay.load_state_dict(state["replay"])
        if self.demonstrations is not None:
            if "demonstrations" not in state:
                raise CheckpointError("checkpoint: holds no demonstrations, but the config sets teacher.policy (resume with the run's own config)")
            self.demonstrations.load_state_dict(state["demonstrations"])
        self.sampling.set_state(state["replay_rng"])
        self.generator.set_state(state["rng"])
        torch.set_rng_state(state["torch_rng"])


def restart_envs(env, seed: int, labeller=None):
    """Every batched scenario starts a new episode from seeds named by `seed` (and so does the
    labelling teacher's planners, under teacher.dagger)."""
    env.set_seed(seed)
    td = env.reset()
    if labeller is not None:
        labeller.restart(seed)
    return td


def team_entropy(env) -> float:
    """Mean team-map entropy over the batched scenarios (nats)."""
    return float(np.mean(env.team_entropies()))


def input_shapes(env) -> InputShapes:
    """The networks' input shapes, read off the env's observation spec (whichever process holds
    the scenarios)."""
    spec = env.observation_spec["agents", "observation"]
    return InputShapes(tuple(spec["belief"].shape[-2:]), tuple(spec["cooperation"].shape[-2:]), tuple(spec["ego"].shape[-3:]))


class PeriodicEvaluation:
    """Mean search time and accuracy of the learned policy (the current networks, every AUV, no
    exploration) and of the baselines on the same `run.eval_episodes` evaluation seeds. The
    baselines' figures cannot change during a run, so they are measured once and reused: each
    later evaluation costs only the learned policy's episodes. The caller puts its networks back
    in training mode afterwards."""

    def __init__(self, scenario, run: RunSettings, seed: int):
        self.scenario = scenario
        self.dm_env = None  # built at the first evaluation: many short runs never evaluate
        self.seeds = range(10_000 + seed, 10_000 + seed + run.eval_episodes)
        self.baselines = list(run.eval_baselines)
        self._baseline_figures: dict[str, float] | None = None

    def _measure(self, name: str, factory) -> dict[str, float]:
        from acsla.evaluate import play
        from acsla.task import make_env

        if self.dm_env is None:
            self.dm_env = make_env(self.scenario)
        rows = [play(self.dm_env, factory(np.random.default_rng(s)), s) for s in self.seeds]
        return {f"{name}/search_time": float(np.mean([r["search_time"] for r in rows])), f"{name}/accuracy": float(np.mean([r["accuracy"] for r in rows]))}

    def __call__(self, learned) -> dict[str, float]:
        from acsla.policies import make_policy

        figures = self._measure("learned", lambda rng: learned)
        if self._baseline_figures is None:
            self._baseline_figures = {}
            for name in self.baselines:
                self._baseline_figures.update(self._measure(name, lambda rng, n=name: make_policy(n, rng)))
        return {**figures, **self._baseline_figures}


def save_training(checkpoint: Path, state: dict[str, Any], run: RunSettings) -> None:
    """The run's checkpoint; with `run.keep_policies` its policy also as policies/step_<N>.pt, so
    that any checkpoint's policy can be evaluated after the run (the checkpoint itself, replay and
    all, is overwritten at every save)."""
    save_checkpoint(checkpoint, state)
    if run.keep_policies:
        save_checkpoint(Path(run.out) / "policies" / f"step_{int(state['step'])}.pt", policy_entries(state))


class BestPolicy:
    """The policy of the best periodic evaluation so far, kept in `<run.out>/best.pt` (policy only,
    like `acsla export`). Training here is unstable: a later checkpoint can search worse than an
    earlier one, so the last checkpoint is not the one to use. Best = the shortest mean search
    time among evaluations whose mean accuracy reaches `run.best_min_accuracy`."""

    def __init__(self, run: RunSettings):
        self.path = Path(run.out) / "best.pt"
        self.min_accuracy = run.best_min_accuracy
        self.search_time, self.step = float("inf"), -1

    def offer(self, figures: dict[str, float], policy: dict[str, Any]) -> bool:
        """Keep `policy` (a checkpoint's policy entries) if its evaluation beats the best so far."""
        time, accuracy = figures["learned/search_time"], figures["learned/accuracy"]
        if accuracy < self.min_accuracy or time >= self.search_time:
            return False
        self.search_time, self.step = time, int(policy["step"])
        save_checkpoint(self.path, {**policy_entries(policy), "eval_search_time": time, "eval_accuracy": accuracy})
        return True

    def state_dict(self) -> dict[str, Any]:
        return {"best_search_time": self.search_time, "best_step": self.step}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.search_time = float(state.get("best_search_time", float("inf")))  # older checkpoints kept none
        self.step = int(state.get("best_step", -1))


def evaluate_and_log(evaluation: PeriodicEvaluation, best: BestPolicy, logger, learned, policy: dict[str, Any], step: int) -> dict[str, float]:
    """One periodic evaluation of `learned` against the baselines, logged under eval/; best.pt
    keeps `policy` (its checkpoint entries) if it is the best so far."""
    figures = evaluation(learned)
    best.offer(figures, policy)
    for name, value in {**figures, "best_search_time": best.search_time}.items():
        logger.log_scalar(f"eval/{name}", value, step=step)
    return figures


def trained_route(path: str | Path) -> dict[str, Any]:
    """The observation.route* values a checkpoint's policy was trained with ({"observation.route":
    False, ...} for checkpoints from before the field), as scenario overrides."""
    from acsla.scenario import ROUTE_FIELDS, Observation, Scenario

    state = load_checkpoint(path)
    given = apply_overrides({}, Scenario, dict(state["config"].get("env", {}).get("overrides", {}))).get("observation", {})
    return {f"observation.{name}": given.get(name, getattr(Observation(), name)) for name in ROUTE_FIELDS}


def load_policy(path: str | Path):
    """A trained policy with the baselines' interface, from a checkpoint file. Its networks pool
    other map shapes to their training ones (`net.pool`), so it flies any region size."""
    state = load_checkpoint(path)
    try:
        net = build(NetSettings, state["config"]["net"], "net")
    except ConfigError as err:
        raise CheckpointError(f"checkpoint {path}: {err}") from None
    if state["algorithm"] == "dqn":
        from acsla.learning.dqn import DQNPolicy, make_qnet

        turns = state["turns"].numpy()
        qnet = make_qnet(InputShapes.from_dict(state), len(turns), net)
        qnet.load_state_dict(state["qnet"])
        return DQNPolicy(qnet, turns, name="ACSLA-DQN")
    if state["algorithm"] == "ddpg":
        from acsla.learning.ddpg import DDPGPolicy, make_actor_critic

        shapes = InputShapes.from_dict(state)
        if "team_size" in state:  # independent learners: one actor per AUV
            from acsla.learning.networks import TeamActor

            actor = TeamActor([make_actor_critic(shapes, net)[0] for _ in range(int(state["team_size"]))])
        else:
            actor, _ = make_actor_critic(shapes, net)
        actor.load_state_dict(state["actor"])
        return DDPGPolicy(actor, float(state["max_turn"]), name="ACSLA-DDPG")
    raise ValueError(f"checkpoint {path}: no policy loader for algorithm {state['algorithm']!r}")
