"""Train ACSLA-DQN with the single-asynchronous-sharing framework (SASF, SPEC §7).

    acsla train dqn --config train/dqn.yaml key=value ... [--resume]

One shared dueling Q-network. The learner AUV acts ε-greedily with the live network and only its
transitions fill the replay buffer (or every AUV's, with `sasf.train_on=team`); the other AUVs act
with a frozen copy refreshed every `sasf.sync_every` env steps. Every `run.checkpoint_every` steps the run saves a checkpoint and
restarts its batched scenarios from seeds named by the step, so a killed run resumed from that
checkpoint continues exactly as if it had not stopped. Every `run.eval_every` steps the greedy
policy is compared with the baselines; the best evaluation so far is kept as `best.pt`.

With `teacher.policy` set (beyond the paper; acsla/learning/teacher.py), a baseline first flies
`teacher.steps` steps of demonstrations, the network pretrains on them (TD + a supervised loss), and
every RL update then mixes `teacher.batch` of them into its batch; with `teacher.dagger` the
baseline also labels every state the team visits, and the supervised term covers the replay too.
The run checkpoints once the pretraining ends, so a resume never repeats it.
With `env.variants` (beyond the paper; acsla/learning/mixture.py) one network trains on several
scenario variants at once, e.g. team sizes: one batched env each, stepped in turn into the one replay.
"""
from __future__ import annotations

from pathlib import Path

import torch
from tqdm import tqdm

from acsla.config import to_dict
from acsla.learning.common import BestPolicy, Experience, MetricsWindow, PeriodicEvaluation, evaluate_and_log, make_logger, resumable_state, save_training, torch_threads
from acsla.learning.config import DQNConfig
from acsla.learning.dqn import DQNPolicy, GradientStep, epsilon_at, make_loss, make_qnet
from acsla.learning.guard import TrainingDiverged, diverged
from acsla.learning.mixture import Mixture
from acsla.learning.sasf import SASFActors, agent_observations, agent_transitions
from acsla.learning.teacher import agreement, pretrain


def main(cfg: DQNConfig, resume: bool = False, progress: bool = True) -> Path:
    torch.manual_seed(cfg.seed)
    with torch_threads(cfg.run.torch_threads), Mixture(cfg, actions="discrete") as envs:  # ends the envs' worker processes (env.processes > 1) however the run ends
        return train(cfg, envs, resume, progress)


def train(cfg: DQNConfig, envs: Mixture, resume: bool, progress: bool) -> Path:
    """The run itself, on the batched env of each variant (env.variants) `main` made."""
    checkpoint = Path(cfg.run.out) / "checkpoint.pt"

    # --- networks, loss, replay ------------------------------------------------------------------
    shapes, turns = envs.shapes, envs.first.turns
    qnet = make_qnet(shapes, cfg.env.num_actions, cfg.net)
    actors = SASFActors(qnet, cfg.sasf.learner)
    loss, target = make_loss(qnet, cfg.env.num_actions, cfg.dqn)
    optimizer = torch.optim.Adam(loss.parameters(), lr=cfg.dqn.lr)
    teacher = cfg.teacher
    gradient_step = GradientStep(loss, target, optimizer, qnet, teacher, max_abs_q=cfg.run.max_abs_q)
    experience = Experience(cfg.seed, cfg.dqn.buffer, cfg.dqn.batch, actors, demonstrations=envs.demonstrations_capacity(teacher))
    replay, demos = experience.replay, experience.demonstrations
    evaluation, best = PeriodicEvaluation(envs.scenario, cfg.run, cfg.seed), BestPolicy(cfg.run)
    step = updates = 0

    def policy_state() -> dict:
        """The entries a trained policy needs: what best.pt and `acsla export` keep."""
        return {"algorithm": "dqn", "config": to_dict(cfg), "step": step, "updates": updates, "qnet": qnet.state_dict(), "turns": torch.as_tensor(turns), **shapes.to_dict()}

    def training_state() -> dict:
        return {**policy_state(), "loss": loss.state_dict(), "optimizer": optimizer.state_dict(), "target_counter": target.counter, **experience.state_dict(), **best.state_dict()}

    def update(batch, shown=None) -> torch.Tensor:
        """One gradient step: the TD loss on the replayed batch and the teacher's `shown` batch,
        plus the supervised term on whatever carries the teacher's labels."""
        nonlocal updates
        try:
            value = gradient_step(batch, shown, teacher.weight_at(step))
        except TrainingDiverged as err:
            raise diverged(err, step, updates, checkpoint) from None
        updates += 1
        return value

    if resume:
        state = resumable_state(checkpoint, cfg)
        loss.load_state_dict(state["loss"])
        optimizer.load_state_dict(state["optimizer"])
        experience.load_state_dict(state)
        best.load_state_dict(state)
        target.counter, step, updates = state["target_counter"], state["step"], state["updates"]
    logger = make_logger(cfg.run, "dqn", to_dict(cfg))

    def evaluate(at: int) -> None:
        """The periodic comparison with the baselines; best.pt keeps the best policy so far."""
        evaluate_and_log(evaluation, best, logger, DQNPolicy(qnet, turns), policy_state(), at)
        if demos is not None:
            logger.log_scalar("teacher/agreement", agreement(qnet, demos), step=at)
        qnet.train()

    # --- demonstrations and pretraining (teacher.policy; skipped on resume) ---------------------
    if teacher.enabled and not resume:
        pretrain([(m.env, cfg.seed + m.seed_offset) for m in envs.members], teacher, [demos], [update], [optimizer], cfg.dqn.batch, cfg.dqn.n_step, cfg.dqn.gamma, logger,
                 measure=lambda: {"agreement": agreement(qnet, demos)}, progress=progress)
        evaluate(0)  # the imitation alone, before any RL step
        save_training(checkpoint, training_state(), cfg.run)
    envs.prepare(1, cfg.dqn.n_step, cfg.dqn.gamma, teacher.policy if teacher.dagger else None)
    envs.restart(cfg.seed + step)

    # --- SASF training loop; env step k steps variant k mod V -------------------------------------
    bar = tqdm(total=cfg.run.total_steps, initial=step, desc="dqn", unit="step", disable=not progress)
    window = MetricsWindow(logger, cfg.sasf.learner)
    while step < cfg.run.total_steps:
        epsilon = epsilon_at(step, cfg.dqn)
        m = envs.at(step)
        action = actors.act_discrete(agent_observations(m.td), epsilon, cfg.sasf.others_epsilon, experience.generator)
        m.td.set(("agents", "action"), action)
        if m.labeller is not None:
            window.add("teacher/agreement_online", (m.labeller.label(m.td) == action).float().mean())
        stepped, m.td = m.env.step_and_maybe_reset(m.td)
        if m.labeller is not None:
            m.labeller.stepped(stepped)
        ready = m.windows[0].push(agent_transitions(stepped, m.trainers[0]))
        if ready is not None:
            replay.extend(ready)
        step += 1

        if len(replay) >= cfg.dqn.warmup:
            for _ in range(cfg.dqn.updates_per_step):
                window.add("loss", update(replay.sample(), experience.shown(teacher.batch)))
            if teacher.weight_end is not None:
                window.add("teacher/weight", teacher.weight_at(step))
        if step % cfg.sasf.sync_every == 0:
            actors.sync()

        window.add_step(stepped, m.env)
        if step % cfg.run.log_every == 0:
            figures = window.flush(step, epsilon=epsilon, updates=updates, syncs=actors.syncs, replay=len(replay))
            bar.set_postfix(loss=f"{figures.get('loss', float('nan')):.3g}", eps=f"{epsilon:.2f}", H=f"{figures['team_entropy']:.0f}")
        if step % cfg.run.eval_every == 0:
            evaluate(step)
        if step % cfg.run.checkpoint_every == 0 or step == cfg.run.total_steps:
            envs.flush_into([replay])  # the episodes restart below: cut the pending windows there
            save_training(checkpoint, training_state(), cfg.run)
            envs.restart(cfg.seed + step)
        bar.update(1)
    bar.close()
    return checkpoint
