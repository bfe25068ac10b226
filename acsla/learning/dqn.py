"""DQN pieces (SPEC §5, §7): the dueling network as a TorchRL QValueActor, the DQN loss with a
hard-reset target network, the ε schedule, and a trained policy for evaluation and videos."""
from __future__ import annotations

import numpy as np
import torch
from tensordict.nn import TensorDictModule
from torchrl.data import Categorical
from torchrl.modules import QValueActor
from torchrl.objectives import DQNLoss, HardUpdate

from acsla.learning.config import DQNSettings, NetSettings, TeacherSettings
from acsla.learning.guard import check_update
from acsla.learning.networks import OBS_KEYS, DuelingQNet, InputShapes, NetConfig
from acsla.learning.teacher import LastOutput, imitation_loss, joined, labelled_rows


def net_config(net: NetSettings) -> NetConfig:
    return NetConfig(tuple(net.map_channels), tuple(net.coop_channels), net.hidden, tuple(net.ego_channels), net.pool, net.smaller_map)


def make_qnet(shapes: InputShapes, num_actions: int, net: NetSettings) -> DuelingQNet:
    return DuelingQNet(shapes, num_actions, net_config(net))


class TargetReset:
    """Copies the live Q-network into the target network after every `interval`-th gradient update
    (C, `dqn.target_update`). The schedule is ours, not HardUpdate's: torchrl moved HardUpdate's
    copy by one update between 0.14 (every C + 1) and 0.15 (every C), which changes every seeded
    run; this one copies every C on both."""

    def __init__(self, loss: DQNLoss, interval: int):
        HardUpdate(loss, value_network_update_interval=interval)  # initialises the target and tells the loss it has an updater
        self.loss, self.interval, self.counter = loss, interval, 0

    def step(self) -> None:
        self.counter += 1
        if self.counter % self.interval == 0:
            with torch.no_grad():
                self.loss.target_value_network_params.data.update_(self.loss.value_network_params.data)


def make_loss(qnet: DuelingQNet, num_actions: int, cfg: DQNSettings) -> tuple[DQNLoss, TargetReset]:
    module = TensorDictModule(qnet, in_keys=[("observation", k) for k in OBS_KEYS], out_keys=["action_value"])
    actor = QValueActor(module, spec=Categorical(num_actions), action_space="categorical")
    loss = DQNLoss(actor, double_dqn=cfg.double, delay_value=True, action_space="categorical")
    loss.make_value_estimator(gamma=cfg.gamma)
    return loss, TargetReset(loss, cfg.target_update)


class GradientStep:
    """One gradient update of the Q-network (train/dqn.py's, and what `acsla bench train` times):
    the TD loss on the replayed batch and the teacher's shown batch joined, plus `weight` x the
    supervised term on the rows that carry the teacher's labels, whose Q-values come from the TD
    loss's own pass over the joined batch; gradients clipped to norm 10, then the target schedule.
    A non-finite loss or |Q| beyond `max_abs_q` raises TrainingDiverged before any weight moves."""

    def __init__(self, loss: DQNLoss, target: TargetReset, optimizer: torch.optim.Optimizer, qnet: DuelingQNet, teacher: TeacherSettings, max_abs_q: float = float("inf")):
        self.loss, self.target, self.optimizer, self.teacher = loss, target, optimizer, teacher
        self.max_abs_q = max_abs_q
        self.q = LastOutput(qnet)  # Q(s, .) of the joined batch, as DQNLoss computed it

    def __call__(self, batch, shown, weight: float) -> torch.Tensor:
        parts = [b for b in (batch, shown) if b is not None]
        value = self.loss(joined(parts))["loss"]
        q = self.q.take()
        labelled = labelled_rows(parts) if weight > 0 else None
        if labelled is not None:
            rows, expert = labelled
            value = value + weight * imitation_loss(self.teacher.loss, q[rows], expert, self.teacher.margin)
        check_update(value, q, self.max_abs_q)
        self.optimizer.zero_grad()
        value.backward()
        torch.nn.utils.clip_grad_norm_(self.loss.parameters(), 10.0)
        self.optimizer.step()
        self.target.step()
        return value.detach()


def epsilon_at(step: int, cfg: DQNSettings) -> float:
    """Linear decay from epsilon_start to epsilon_end over epsilon_steps env steps."""
    frac = min(step / cfg.epsilon_steps, 1.0)
    return cfg.epsilon_start + frac * (cfg.epsilon_end - cfg.epsilon_start)


class DQNPolicy:
    """A trained DQN as a searcher with the baselines' interface: every AUV acts greedily with the
    one shared network (at evaluation there is no learner and no frozen copy)."""

    def __init__(self, qnet: DuelingQNet, turns: np.ndarray, name: str = "dqn"):
        self.qnet = qnet.eval()
        self.turns = turns
        self.name = name

    def reset(self, task) -> None:
        self.qnet.encoder.check(InputShapes.of(task))
        theta = task.scenario.team.max_turn
        if not np.isclose(self.turns[-1], theta):
            raise ValueError(f"{self.name}: trained for θ_max = {np.degrees(self.turns[-1]):.1f}°, the scenario has {np.degrees(theta):.1f}°")

    @torch.no_grad()
    def act(self, view) -> np.ndarray:
        obs = {k: torch.from_numpy(np.asarray(view.observation[k])) for k in OBS_KEYS}
        return self.turns[self.qnet(**obs).argmax(dim=-1).numpy()]
