"""Train ACSLA-DDPG with the single-asynchronous-sharing framework (SASF, SPEC §7).

    acsla train ddpg --config train/ddpg.yaml key=value ... [--resume]

One shared tanh actor and its critic. The learner AUV acts with the live actor plus annealed
Gaussian exploration noise (clipped after the noise) and only its transitions fill the replay
buffer (or every AUV's, with `sasf.train_on=team`); the other AUVs act with a frozen copy of the actor refreshed every `sasf.sync_every` env
steps. Targets follow by soft updates. Checkpoints, restarts and best.pt as in train/dqn.py, so
a resumed run continues exactly.
"""
from __future__ import annotations

from pathlib import Path

import torch
from tqdm import tqdm

from acsla.config import to_dict
from acsla.learning.checkpoint import load_checkpoint, save_checkpoint
from acsla.learning.common import BestPolicy, Experience, MetricsWindow, PeriodicEvaluation, make_logger, restart_envs
from acsla.learning.config import DDPGConfig
from acsla.learning.ddpg import DDPGPolicy, make_actor_critic, make_loss, noise_at, optimizers
from acsla.learning.networks import OBS_KEYS, InputShapes
from acsla.learning.nstep import NStepWindow
from acsla.learning.sasf import SASFActors, agent_observations, agent_transitions, training_agents
from acsla.torchrl_env import make_torchrl_env


def main(cfg: DDPGConfig, resume: bool = False, progress: bool = True) -> Path:
    torch.set_num_threads(1)
    torch.manual_seed(cfg.seed)
    out = Path(cfg.run.out)
    checkpoint = out / "checkpoint.pt"

    # --- environment, networks, loss, replay ---------------------------------------------------
    env = make_torchrl_env(cfg.env.scenario, num_envs=cfg.env.num_envs, seed=cfg.seed, actions="continuous", threads=cfg.env.threads, **cfg.env.overrides)
    shapes = InputShapes.of(env.tasks[0])
    actor, critic = make_actor_critic(shapes, cfg.net)
    trainers = training_agents(cfg.sasf.train_on, cfg.sasf.learner, env.num_auvs)
    actors = SASFActors(actor, cfg.sasf.learner)
    loss, target = make_loss(actor, critic, cfg.ddpg)
    actor_opt, critic_opt = optimizers(loss, cfg.ddpg)
    experience = Experience(cfg.seed, cfg.ddpg.buffer, cfg.ddpg.batch, actors)
    replay = experience.replay
    evaluation, best = PeriodicEvaluation(env.scenario, cfg.run, cfg.seed), BestPolicy(cfg.run)
    step = updates = 0

    def policy_state() -> dict:
        """The entries a trained policy needs: what best.pt and `acsla export` keep."""
        return {"algorithm": "ddpg", "config": to_dict(cfg), "step": step, "updates": updates, "actor": actor.state_dict(), "max_turn": env.scenario.team.max_turn, **shapes.to_dict()}

    if resume:
        state = load_checkpoint(checkpoint, algorithm="ddpg")
        loss.load_state_dict(state["loss"])
        actor_opt.load_state_dict(state["actor_optimizer"])
        critic_opt.load_state_dict(state["critic_optimizer"])
        experience.load_state_dict(state)
        best.load_state_dict(state)
        step, updates = state["step"], state["updates"]
    logger = make_logger(cfg.run, "ddpg", to_dict(cfg))
    td = restart_envs(env, cfg.seed + step)

    # --- SASF training loop ----------------------------------------------------------------------
    nstep = NStepWindow(cfg.ddpg.n_step, cfg.ddpg.gamma)
    bar = tqdm(total=cfg.run.total_steps, initial=step, desc="ddpg", unit="step", disable=not progress)
    window = MetricsWindow(logger, cfg.sasf.learner)
    while step < cfg.run.total_steps:
        sigma = noise_at(step, cfg.ddpg)
        td.set(("agents", "action"), actors.act_continuous(agent_observations(td), sigma, cfg.sasf.others_noise, experience.generator))
        stepped, td = env.step_and_maybe_reset(td)
        ready = nstep.push(agent_transitions(stepped, trainers))
        if ready is not None:
            replay.extend(ready)
        step += 1

        if len(replay) >= cfg.ddpg.warmup:
            for _ in range(cfg.ddpg.updates_per_step):
                batch = replay.sample()
                losses = loss(batch)
                total = losses["loss_actor"] + losses["loss_value"]  # one backward for both
                if cfg.ddpg.saturation_penalty > 0:
                    total = total + cfg.ddpg.saturation_penalty * actor.pre_activation(**{k: batch.get(("observation", k)) for k in OBS_KEYS}).pow(2).mean()
                actor_opt.zero_grad()
                critic_opt.zero_grad()
                total.backward()
                torch.nn.utils.clip_grad_norm_(loss.parameters(), 10.0)
                actor_opt.step()
                critic_opt.step()
                target.step()
                updates += 1
                window.add("loss_actor", losses["loss_actor"].detach())
                window.add("loss_value", losses["loss_value"].detach())
        if step % cfg.sasf.sync_every == 0:
            actors.sync()

        window.add_step(stepped, env)
        if step % cfg.run.log_every == 0:
            figures = window.flush(step, noise=sigma, updates=updates, syncs=actors.syncs, replay=len(replay))
            bar.set_postfix(critic=f"{figures.get('loss_value', float('nan')):.3g}", noise=f"{sigma:.2f}", H=f"{figures['team_entropy']:.0f}")
        if step % cfg.run.eval_every == 0:
            figures = evaluation(DDPGPolicy(actor, env.scenario.team.max_turn))
            best.offer(figures, policy_state())
            for name, value in {**figures, "best_search_time": best.search_time}.items():
                logger.log_scalar(f"eval/{name}", value, step=step)
            actor.train()
        if step % cfg.run.checkpoint_every == 0 or step == cfg.run.total_steps:
            pending = nstep.flush()  # the episodes restart below: cut the pending windows there
            if pending is not None:
                replay.extend(pending)
            save_checkpoint(checkpoint, {
                **policy_state(), "loss": loss.state_dict(),
                "actor_optimizer": actor_opt.state_dict(), "critic_optimizer": critic_opt.state_dict(),
                **experience.state_dict(), **best.state_dict(),
            })
            td = restart_envs(env, cfg.seed + step)
        bar.update(1)
    bar.close()
    return checkpoint
