"""DDPG pieces (SPEC §5, §7): a tanh actor and a critic built from TorchRL modules, the DDPG loss
with soft target updates, the exploration-noise schedule, and a trained policy for evaluation."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.objectives import DDPGLoss, SoftUpdate

from acsla.learning.config import DDPGSettings, NetSettings, TeacherSettings
from acsla.learning.guard import check_update
from acsla.learning.dqn import net_config
from acsla.learning.networks import OBS_KEYS, Actor, Critic, InputShapes, ShapeError, TeamActor
from acsla.learning.sasf import agent_observations
from acsla.learning.teacher import LastOutput, cloning_loss, joined, labelled_rows


def make_actor_critic(shapes: InputShapes, net: NetSettings) -> tuple[Actor, Critic]:
    return Actor(shapes, net_config(net)), Critic(shapes, net_config(net))


def make_loss(actor: Actor, critic: Critic, cfg: DDPGSettings) -> tuple[DDPGLoss, SoftUpdate]:
    keys = [("observation", k) for k in OBS_KEYS]
    actor_module = TensorDictModule(actor, in_keys=keys, out_keys=["action"])
    value_module = TensorDictModule(critic, in_keys=[*keys, "action"], out_keys=["state_action_value"])
    loss = DDPGLoss(actor_module, value_module, delay_actor=True, delay_value=True)
    loss.make_value_estimator(gamma=cfg.gamma)
    return loss, SoftUpdate(loss, tau=cfg.tau)


def optimizers(loss: DDPGLoss, cfg: DDPGSettings) -> tuple[torch.optim.Adam, torch.optim.Adam]:
    """Actor and critic optimisers; one backward of the summed losses feeds both (the actor loss
    sees the critic detached)."""
    return torch.optim.Adam(loss.actor_network_params.values(True, True), lr=cfg.actor_lr), torch.optim.Adam(loss.value_network_params.values(True, True), lr=cfg.critic_lr)


class GradientStep:
    """One gradient update of actor and critic (train/ddpg.py's, and what `acsla bench train`
    times) on the replayed batch and the teacher's shown batch joined: the critic's TD loss
    (DDPGLoss.loss_value), the actor's loss -mean Q(s, π(s)) through the critic held fixed (not
    while pretraining, `batch` None: the critic has not learned anything yet), the saturation
    penalty on the actor's pre-tanh output and `weight` x the cloning term on the rows that
    carry the teacher's labels. The actor runs once over the joined batch for all three, and the
    actor's loss reads the critic's state features off loss_value's pass (the same observations
    and weights: DDPGLoss.loss_actor runs the critic's encoder over them again, for the same
    value). One backward for all; gradients clipped to norm 10 for actor and critic apart (a
    large critic gradient must not shrink the actor's), then the soft target update. A non-finite
    loss or a critic |Q| beyond `max_abs_q` raises TrainingDiverged before any weight moves.
    With `train_actor` False (ddpg.actor_delay, ddpg.actor_every) only the critic learns: the
    actor's terms are left out and its optimiser does not step (Adam's momentum alone would move
    it), and loss_actor is still reported, from an actor pass without gradients."""

    def __init__(self, loss: DDPGLoss, target: SoftUpdate, actor_opt: torch.optim.Optimizer, critic_opt: torch.optim.Optimizer, actor: Actor, critic: Critic, cfg: DDPGSettings, teacher: TeacherSettings, max_abs_q: float = float("inf")):
        self.loss, self.target, self.optimizers, self.actor, self.critic = loss, target, (actor_opt, critic_opt), actor, critic
        self.max_abs_q = max_abs_q
        self.saturation_penalty = cfg.saturation_penalty
        self.features = LastOutput(critic.encoder)  # the critic's state features, as loss_value computed them

    def actor_loss(self, features: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """DDPGLoss.loss_actor's value: -mean Q(s, a) of the critic with its weights detached (the
        actor's loss trains the actor only), from the critic's state features of s."""
        head = {name: p.detach() for name, p in self.critic.head.named_parameters()}
        return -torch.func.functional_call(self.critic.head, head, (torch.cat([features.detach(), action], dim=-1),)).squeeze(-1).mean()

    def __call__(self, batch, shown, weight: float, train_actor: bool = True) -> dict[str, torch.Tensor]:
        parts = [b for b in (batch, shown) if b is not None]
        both = joined(parts)
        loss_value, values = self.loss.loss_value(both)
        features = self.features.take()
        with torch.set_grad_enabled(train_actor):
            pre = self.actor.pre_activation(**agent_observations(both, ("observation",)))
        total, out = loss_value, {"loss_value": loss_value.detach()}
        if batch is not None:
            loss_actor = self.actor_loss(features, torch.tanh(pre))
            total = total + loss_actor if train_actor else total
            out["loss_actor"] = loss_actor.detach()
        if train_actor:
            total = total + self.actor_terms(parts, pre, weight)
        check_update(total, values["pred_value"], self.max_abs_q)
        stepping = self.optimizers if train_actor else self.optimizers[1:]
        for opt in self.optimizers:
            opt.zero_grad()
        total.backward()
        for opt in stepping:
            torch.nn.utils.clip_grad_norm_([p for g in opt.param_groups for p in g["params"]], 10.0)
        for opt in stepping:
            opt.step()
        self.target.step()
        return {"loss": total.detach(), **out}

    def actor_terms(self, parts: list, pre: torch.Tensor, weight: float) -> torch.Tensor | float:
        """The actor's terms besides -Q: the saturation penalty and the weighted cloning term."""
        total = self.saturation_penalty * pre.pow(2).mean() if self.saturation_penalty > 0 else 0.0
        labelled = labelled_rows(parts) if weight > 0 else None
        if labelled is not None:
            rows, expert = labelled
            total = total + weight * cloning_loss(torch.tanh(pre[rows]), expert)
        return total


@dataclass
class Learner:
    """One actor-critic pair with its loss, optimisers and gradient step: SASF trains one for the
    whole team, independent learners (sasf.learners) one per AUV."""

    actor: Actor
    critic: Critic
    loss: DDPGLoss
    actor_opt: torch.optim.Optimizer
    critic_opt: torch.optim.Optimizer
    step: GradientStep

    def state_dict(self) -> dict:
        return {"loss": self.loss.state_dict(), "actor_optimizer": self.actor_opt.state_dict(), "critic_optimizer": self.critic_opt.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.loss.load_state_dict(state["loss"])
        self.actor_opt.load_state_dict(state["actor_optimizer"])
        self.critic_opt.load_state_dict(state["critic_optimizer"])


def make_learner(shapes: InputShapes, net: NetSettings, cfg: DDPGSettings, teacher: TeacherSettings, max_abs_q: float = float("inf")) -> Learner:
    actor, critic = make_actor_critic(shapes, net)
    loss, target = make_loss(actor, critic, cfg)
    actor_opt, critic_opt = optimizers(loss, cfg)
    return Learner(actor, critic, loss, actor_opt, critic_opt, GradientStep(loss, target, actor_opt, critic_opt, actor, critic, cfg, teacher, max_abs_q=max_abs_q))


def noise_at(step: int, cfg: DDPGSettings) -> float:
    frac = min(step / cfg.noise_steps, 1.0)
    return cfg.noise_start + frac * (cfg.noise_end - cfg.noise_start)


class DDPGPolicy:
    """A trained DDPG actor as a searcher: every AUV acts with the one shared actor (or, trained as
    independent learners, with its own: a TeamActor), no noise."""

    def __init__(self, actor: nn.Module, max_turn: float, name: str = "ddpg"):
        self.actor = actor.eval()
        self.max_turn = max_turn
        self.name = name

    def reset(self, task) -> None:
        self.actor.encoder.check(InputShapes.of(task))
        if isinstance(self.actor, TeamActor) and task.scenario.team.num_auvs != len(self.actor.actors):
            raise ShapeError(f"{self.name}: trained as independent learners, one actor per AUV of a team of {len(self.actor.actors)}; the scenario has {task.scenario.team.num_auvs} AUVs")
        if not np.isclose(task.scenario.team.max_turn, self.max_turn):
            raise ValueError(f"{self.name}: trained for θ_max = {np.degrees(self.max_turn):.1f}°, the scenario has {np.degrees(task.scenario.team.max_turn):.1f}°")

    @torch.no_grad()
    def act(self, view) -> np.ndarray:
        obs = {k: torch.from_numpy(np.asarray(view.observation[k])) for k in OBS_KEYS}
        return self.max_turn * self.actor(**obs)[..., 0].numpy()
