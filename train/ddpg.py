"""Train ACSLA-DDPG with the single-asynchronous-sharing framework (SASF, SPEC §7).

    acsla train ddpg --config train/ddpg.yaml key=value ... [--resume]

One shared tanh actor and its critic. The learner AUV acts with the live actor plus annealed
Gaussian exploration noise (clipped after the noise) and only its transitions fill the replay
buffer (or every AUV's, with `sasf.train_on=team`); the other AUVs act with a frozen copy of the actor refreshed every `sasf.sync_every` env
steps. With `sasf.learners=independent` (beyond the paper, the ablation's baseline) every AUV
has its own actor, critic and replay of its own transitions instead. Targets follow by soft updates. Checkpoints, restarts and best.pt as in train/dqn.py, so
a resumed run continues exactly.

With `teacher.policy` set (beyond the paper; acsla/learning/teacher.py) a baseline's
demonstrations come first, as in train/dqn.py: the critic learns their values while the actor
clones the planner's turns (squared gap, weight `teacher.weight`), then RL keeps the cloning term
on `teacher.batch` demonstrations per update, and with `teacher.dagger` on every replayed state.
`ddpg.actor_delay` and `ddpg.actor_every` (beyond the paper) hold the actor while the critic
learns: for the first RL steps, then on all but every k-th update. With `env.variants` (beyond
the paper; acsla/learning/mixture.py) one network trains on several scenario variants at once,
e.g. team sizes: one batched env each, stepped in turn into the one replay.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from acsla.config import ConfigError, to_dict
from acsla.learning.common import BestPolicy, Experience, MetricsWindow, PeriodicEvaluation, evaluate_and_log, make_logger, resumable_state, save_training, torch_threads
from acsla.learning.config import DDPGConfig
from acsla.learning.ddpg import DDPGPolicy, make_learner, noise_at
from acsla.learning.checkpoint import CheckpointError
from acsla.learning.guard import TrainingDiverged, diverged
from acsla.learning.mixture import Mixture
from acsla.learning.networks import TeamActor
from acsla.learning.sasf import IndependentActors, SASFActors, agent_observations, agent_transitions
from acsla.learning.teacher import cloning_error, pretrain


def main(cfg: DDPGConfig, resume: bool = False, progress: bool = True) -> Path:
    torch.manual_seed(cfg.seed)
    with torch_threads(cfg.run.torch_threads), Mixture(cfg, actions="continuous") as envs:  # ends the envs' worker processes (env.processes > 1) however the run ends
        return train(cfg, envs, resume, progress)


def train(cfg: DDPGConfig, envs: Mixture, resume: bool, progress: bool) -> Path:
    """The run itself, on the batched env of each variant (env.variants) `main` made."""
    checkpoint = Path(cfg.run.out) / "checkpoint.pt"

    # --- networks, loss, replay ------------------------------------------------------------------
    # SASF: one learner for the team, its transitions those of training_agents; independent
    # learners: one per AUV, each with its own replay of its own transitions (a 1/N share of
    # ddpg.buffer and of the demonstrations: as many env steps as SASF's under train_on: team).
    # Each waits for ddpg.warmup transitions of its own before its first update.
    shapes = envs.shapes
    independent = cfg.sasf.learners == "independent"
    count = envs.first.num_auvs if independent else 1
    if cfg.ddpg.buffer // count < cfg.ddpg.warmup:
        raise ConfigError("ddpg.warmup", f"must be at most each independent learner's share of ddpg.buffer ({cfg.ddpg.buffer} // {count} AUVs = {cfg.ddpg.buffer // count}), got {cfg.ddpg.warmup}")
    teacher = cfg.teacher
    learners = [make_learner(shapes, cfg.net, cfg.ddpg, teacher, max_abs_q=cfg.run.max_abs_q) for _ in range(count)]
    actor = TeamActor([u.actor for u in learners]) if independent else learners[0].actor  # what flies the team (and is saved)
    actors = IndependentActors(actor) if independent else SASFActors(actor, cfg.sasf.learner)
    experiences = [Experience(cfg.seed + 3 * j, cfg.ddpg.buffer // count, cfg.ddpg.batch, None if independent else actors,
                              demonstrations=envs.demonstrations_capacity(teacher) // count) for j in range(count)]
    acting = experiences[0].generator
    evaluation, best = PeriodicEvaluation(envs.scenario, cfg.run, cfg.seed), BestPolicy(cfg.run)
    max_turn = envs.scenario.team.max_turn
    step = updates = 0

    def policy_state() -> dict:
        """The entries a trained policy needs: what best.pt and `acsla export` keep."""
        team = {"team_size": count} if independent else {}
        return {"algorithm": "ddpg", "config": to_dict(cfg), "step": step, "updates": updates, "actor": actor.state_dict(), "max_turn": max_turn, **team, **shapes.to_dict()}

    def training_state() -> dict:
        parts = [{**u.state_dict(), **e.state_dict()} for u, e in zip(learners, experiences)]
        return {**policy_state(), **({"learners": parts} if independent else parts[0]), **best.state_dict()}

    def update(j: int, batch, shown=None) -> dict[str, torch.Tensor]:
        """One gradient step of learner j's actor and critic on its replayed batch and the
        teacher's `shown` batch, plus the cloning term on whatever carries the teacher's labels.
        While pretraining (no replayed batch) the actor only clones: its critic has not learned
        anything yet. In RL the actor sits out the first ddpg.actor_delay steps and all but every
        ddpg.actor_every-th update. `updates` counts rounds: one once the last learner has made
        its step, so every learner of a round follows the same schedule."""
        nonlocal updates
        try:
            losses = learners[j].step(batch, shown, teacher.weight_at(step), train_actor=batch is None or cfg.ddpg.actor_learns(step, updates))
        except TrainingDiverged as err:
            raise diverged(err, step, updates, checkpoint) from None
        if j == count - 1:
            updates += 1
        return losses

    if resume:
        state = resumable_state(checkpoint, cfg)
        parts = state.get("learners", []) if independent else [state]
        if len(parts) != count:
            raise CheckpointError(f"checkpoint {checkpoint}: holds {len(parts)} learners, the scenario has {count} AUVs (resume with the run's own scenario)")
        for u, e, part in zip(learners, experiences, parts):
            u.load_state_dict(part)
            e.load_state_dict(part)
        best.load_state_dict(state)
        step, updates = state["step"], state["updates"]
    logger = make_logger(cfg.run, "ddpg", to_dict(cfg))
    demos = [e.demonstrations for e in experiences] if teacher.enabled else None

    def imitation() -> float:
        """The cloning error (degrees) of every learner on its own demonstrations, averaged."""
        return float(np.mean([cloning_error(u.actor, d, max_turn) for u, d in zip(learners, demos)]))

    def evaluate(at: int) -> None:
        """The periodic comparison with the baselines; best.pt keeps the best policy so far."""
        evaluate_and_log(evaluation, best, logger, DDPGPolicy(actor, max_turn), policy_state(), at)
        if demos is not None:
            logger.log_scalar("teacher/cloning_error", imitation(), step=at)
        actor.train()

    # --- demonstrations and pretraining (teacher.policy; skipped on resume) ---------------------
    if teacher.enabled and not resume:
        pretrain([(m.env, cfg.seed + m.seed_offset) for m in envs.members], teacher, demos, [lambda batch, shown, j=j: update(j, batch, shown)["loss"] for j in range(count)], [o for u in learners for o in (u.actor_opt, u.critic_opt)],
                 cfg.ddpg.batch, cfg.ddpg.n_step, cfg.ddpg.gamma, logger, measure=lambda: {"cloning_error": imitation()}, progress=progress)
        evaluate(0)  # the imitation alone, before any RL step
        save_training(checkpoint, training_state(), cfg.run)
    envs.prepare(count, cfg.ddpg.n_step, cfg.ddpg.gamma, teacher.policy if teacher.dagger else None)
    envs.restart(cfg.seed + step)
    replays = [e.replay for e in experiences]

    # --- training loop (SASF, or independent learners); env step k steps variant k mod V --------
    bar = tqdm(total=cfg.run.total_steps, initial=step, desc="ddpg", unit="step", disable=not progress)
    window = MetricsWindow(logger, cfg.sasf.learner)  # its reward terms: AUV sasf.learner's (independent learners too)
    while step < cfg.run.total_steps:
        sigma = noise_at(step, cfg.ddpg)
        m = envs.at(step)
        action = actors.act_continuous(agent_observations(m.td), sigma, cfg.sasf.others_noise, acting)
        m.td.set(("agents", "action"), action)
        if m.labeller is not None:
            window.add("teacher/gap_online", np.degrees(max_turn * float((m.labeller.label(m.td) - action).abs().mean())))
        stepped, m.td = m.env.step_and_maybe_reset(m.td)
        if m.labeller is not None:
            m.labeller.stepped(stepped)
        for nstep, replay, agents in zip(m.windows, replays, m.trainers):
            ready = nstep.push(agent_transitions(stepped, agents))
            if ready is not None:
                replay.extend(ready)
        step += 1

        if len(experiences[0].replay) >= cfg.ddpg.warmup:
            for _ in range(cfg.ddpg.updates_per_step):
                for j, e in enumerate(experiences):
                    losses = update(j, e.replay.sample(), e.shown(teacher.batch))
                    window.add("loss_actor", losses["loss_actor"])
                    window.add("loss_value", losses["loss_value"])
            if teacher.weight_end is not None:
                window.add("teacher/weight", teacher.weight_at(step))
        if not independent and step % cfg.sasf.sync_every == 0:
            actors.sync()

        window.add_step(stepped, m.env)
        if step % cfg.run.log_every == 0:
            syncs = {} if independent else {"syncs": actors.syncs}
            figures = window.flush(step, noise=sigma, updates=updates, replay=sum(len(e.replay) for e in experiences), **syncs)
            bar.set_postfix(critic=f"{figures.get('loss_value', float('nan')):.3g}", noise=f"{sigma:.2f}", H=f"{figures['team_entropy']:.0f}")
        if step % cfg.run.eval_every == 0:
            evaluate(step)
        if step % cfg.run.checkpoint_every == 0 or step == cfg.run.total_steps:
            envs.flush_into(replays)  # the episodes restart below: cut the pending windows there
            save_training(checkpoint, training_state(), cfg.run)
            envs.restart(cfg.seed + step)
        bar.update(1)
    bar.close()
    return checkpoint
