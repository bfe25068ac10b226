"""DDPG pieces (SPEC §5, §7): a tanh actor and a critic built from TorchRL modules, the DDPG loss
with soft target updates, the exploration-noise schedule, and a trained policy for evaluation."""
from __future__ import annotations

import numpy as np
import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.objectives import DDPGLoss, SoftUpdate

from acsla.learning.config import DDPGSettings, NetSettings
from acsla.learning.dqn import net_config
from acsla.learning.networks import OBS_KEYS, Actor, Critic, InputShapes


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


def noise_at(step: int, cfg: DDPGSettings) -> float:
    frac = min(step / cfg.noise_steps, 1.0)
    return cfg.noise_start + frac * (cfg.noise_end - cfg.noise_start)


class DDPGPolicy:
    """A trained DDPG actor as a searcher: every AUV acts with the one shared actor, no noise."""

    def __init__(self, actor: nn.Module, max_turn: float, name: str = "ddpg"):
        self.actor = actor.eval()
        self.max_turn = max_turn
        self.name = name

    def reset(self, task) -> None:
        if not np.isclose(task.scenario.team.max_turn, self.max_turn):
            raise ValueError(f"{self.name}: trained for θ_max = {np.degrees(self.max_turn):.1f}°, the scenario has {np.degrees(task.scenario.team.max_turn):.1f}°")

    @torch.no_grad()
    def act(self, view) -> np.ndarray:
        obs = {k: torch.from_numpy(np.asarray(view.observation[k])) for k in OBS_KEYS}
        return self.max_turn * self.actor(**obs)[..., 0].numpy()
