"""The single-asynchronous-sharing framework (SASF, SPEC §7): one policy; the learner AUV acts with
the live network and its transitions train it, while the other AUVs act with a frozen copy that is
refreshed only every K env steps, so the learner's world changes slowly."""
from __future__ import annotations

import copy

import torch
from tensordict import TensorDict, TensorDictBase
from torch import nn

from acsla.learning.networks import OBS_KEYS

EXPERT = ("agents", "expert")  # a teacher's action for each AUV's state, beside ("agents", "action")


def agent_observations(td: TensorDictBase, prefix: tuple = ("agents", "observation")) -> dict[str, torch.Tensor]:
    return {k: td.get((*prefix, k)) for k in OBS_KEYS}


class SASFActors:
    """Live network for the learner, frozen copy for the others; `sync` copies live -> frozen."""

    def __init__(self, live: nn.Module, learner: int):
        self.live = live
        self.frozen = copy.deepcopy(live).requires_grad_(False).eval()
        self.learner = learner
        self.syncs = 0

    def sync(self) -> None:
        self.frozen.load_state_dict(self.live.state_dict())
        self.syncs += 1

    @torch.no_grad()
    def outputs(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """(B, N, ...): the frozen copy's output for every AUV, the live network's for the learner
        (Q-values for DQN, actions in [-1, 1] for the DDPG actor)."""
        q = self.frozen(**obs)
        q[:, self.learner] = self.live(**{k: v[:, self.learner] for k, v in obs.items()})
        return q

    q_values = outputs

    @torch.no_grad()
    def act_discrete(self, obs: dict[str, torch.Tensor], epsilon: float, others_epsilon: float, generator: torch.Generator) -> torch.Tensor:
        """(B, N) ε-greedy actions: ε for the learner, others_epsilon for the rest."""
        q = self.q_values(obs)
        greedy = q.argmax(dim=-1)
        b, n, a = q.shape
        eps = torch.full((b, n), others_epsilon)
        eps[:, self.learner] = epsilon
        explore = torch.rand((b, n), generator=generator) < eps
        random = torch.randint(0, a, (b, n), generator=generator)
        return torch.where(explore, random, greedy)

    @torch.no_grad()
    def act_continuous(self, obs: dict[str, torch.Tensor], sigma: float, others_sigma: float, generator: torch.Generator) -> torch.Tensor:
        """(B, N, 1) actions in [-1, 1] with Gaussian exploration noise, clipped after the noise."""
        mu = self.outputs(obs)
        b, n, _ = mu.shape
        scale = torch.full((b, n, 1), others_sigma)
        scale[:, self.learner] = sigma
        return (mu + scale * torch.randn(mu.shape, generator=generator)).clamp(-1.0, 1.0)


class IndependentActors:
    """Independent learners (sasf.learners: independent, the ablation's alternative to SASF):
    every AUV acts with its own live actor (a TeamActor) and explores with the learner's noise;
    there is no frozen copy to refresh."""

    def __init__(self, team):
        self.team = team

    @torch.no_grad()
    def act_continuous(self, obs: dict[str, torch.Tensor], sigma: float, others_sigma: float, generator: torch.Generator) -> torch.Tensor:
        """(B, N, 1) actions in [-1, 1], Gaussian noise σ on every AUV (others_sigma unused)."""
        mu = self.team(**obs)
        return (mu + sigma * torch.randn(mu.shape, generator=generator)).clamp(-1.0, 1.0)


def training_agents(train_on: str, learner: int, num_auvs: int) -> list[int]:
    """Whose transitions fill the replay buffer: the learner's (SASF as the paper has it) or, beyond
    the paper, every AUV's. Q-learning and DDPG are off-policy, so the frozen copy's transitions
    are valid data; they are N times as many per env step."""
    return [learner] if train_on == "learner" else list(range(num_auvs))


def agent_transitions(td: TensorDictBase, agents: int | list[int]) -> TensorDict:
    """The transitions of the given AUVs from one batched env step (a TensorDict of batch
    [B * len(agents)], scenario-major), with the teacher's label as "expert" where the step has one."""
    agents = [agents] if isinstance(agents, int) else list(agents)
    b, m = td.batch_size[0], len(agents)

    def pick(v: torch.Tensor) -> torch.Tensor:
        return v[:, agents].reshape(b * m, *v.shape[2:])

    def flag(key: tuple) -> torch.Tensor:  # the team shares its flags
        return td.get(key).repeat_interleave(m, dim=0)

    obs = {k: pick(v) for k, v in agent_observations(td).items()}
    nxt = {k: pick(v) for k, v in agent_observations(td, ("next", "agents", "observation")).items()}
    out = TensorDict(
        {
            "observation": TensorDict(obs, batch_size=(b * m,)),
            "action": pick(td.get(("agents", "action"))),
            "next": TensorDict(
                {
                    "observation": TensorDict(nxt, batch_size=(b * m,)),
                    "reward": pick(td.get(("next", "agents", "reward"))),
                    "done": flag(("next", "done")),
                    "terminated": flag(("next", "terminated")),
                },
                batch_size=(b * m,),
            ),
        },
        batch_size=(b * m,),
    )
    if EXPERT in td.keys(True):  # a teacher's label for the same state (learning/teacher.py, DAgger)
        out.set("expert", pick(td.get(EXPERT)))
    return out
