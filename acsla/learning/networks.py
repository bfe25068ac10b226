"""Networks per SPEC §5: a convolutional branch for the map (fused belief + own position), one for
the cooperation map, concatenated with the heading; a dueling head for DQN; a tanh actor and a
critic (state branches + action) for DDPG. Beyond the paper, an optional third branch reads the
egocentric view (`ego_channels`; empty = the paper's network). Inputs carry any leading batch
shape."""
from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

OBS_KEYS = ("belief", "position", "cooperation", "heading", "ego")


@dataclass(frozen=True)
class InputShapes:
    """The observation's image shapes, which fix the networks' layer sizes (saved in checkpoints)."""

    map: tuple[int, int]  # (ny, nx) of the global map
    cooperation: tuple[int, int]
    ego: tuple[int, int, int]  # (channels, S, S) of the egocentric view

    @classmethod
    def of(cls, task) -> InputShapes:
        nx, ny = task.scenario.region.cells
        return cls((ny, nx), task.observer.cooperation_shape, task.observer.ego_shape)

    def to_dict(self) -> dict[str, list[int]]:
        return {"map_shape": list(self.map), "coop_shape": list(self.cooperation), "ego_shape": list(self.ego)}

    @classmethod
    def from_dict(cls, state: dict) -> InputShapes:
        """From a checkpoint (older ones carry no ego shape: their networks have no ego branch)."""
        ego = tuple(state["ego_shape"]) if "ego_shape" in state else (0, 0, 0)
        return cls(tuple(state["map_shape"]), tuple(state["coop_shape"]), ego)


@dataclass(frozen=True)
class NetConfig:
    map_channels: tuple[int, ...] = (16, 32, 32)  # conv widths of the map branch (3x3 kernels)
    coop_channels: tuple[int, ...] = (8, 16)  # conv widths of the cooperation branch
    hidden: int = 256  # width of the fused state features and the heads
    ego_channels: tuple[int, ...] = ()  # conv widths of the egocentric branch (empty: no branch)


def _conv_stack(in_channels: int, widths: tuple[int, ...]) -> nn.Sequential:
    layers, c = [], in_channels
    for i, w in enumerate(widths):  # small kernels: 25 x 25 inputs (the first layer keeps the size)
        layers += [nn.Conv2d(c, w, kernel_size=3, stride=1 if i == 0 else 2, padding=1), nn.ReLU()]
        c = w
    return nn.Sequential(*layers, nn.Flatten())


class StateEncoder(nn.Module):
    """(belief, position) map branch + cooperation branch + heading [+ egocentric branch] -> features."""

    def __init__(self, shapes: InputShapes, cfg: NetConfig):
        super().__init__()
        self.map_branch = _conv_stack(2, cfg.map_channels)
        self.coop_branch = _conv_stack(1, cfg.coop_channels)
        self.map_shape, self.coop_shape = shapes.map, shapes.cooperation
        self.ego_shape = shapes.ego if cfg.ego_channels else None
        self.ego_branch = _conv_stack(shapes.ego[0], cfg.ego_channels) if cfg.ego_channels else None
        with torch.no_grad():
            width = self.map_branch(torch.zeros(1, 2, *self.map_shape)).shape[-1] + self.coop_branch(torch.zeros(1, 1, *self.coop_shape)).shape[-1] + 2
            if self.ego_branch is not None:
                width += self.ego_branch(torch.zeros(1, *self.ego_shape)).shape[-1]
        self.fuse = nn.Sequential(nn.Linear(width, cfg.hidden), nn.ReLU())

    def forward(self, belief: torch.Tensor, position: torch.Tensor, cooperation: torch.Tensor, heading: torch.Tensor, ego: torch.Tensor) -> torch.Tensor:
        # The images enter the conv stacks channels-last (the same values, laid out (N, H, W, C)):
        # oneDNN's convolutions, above all their backward passes, run faster on that layout than
        # on NCHW at these few channels (measured in `acsla bench train`).
        lead = belief.shape[:-2]
        maps = torch.stack([belief, position], dim=-1).reshape(-1, *self.map_shape, 2).permute(0, 3, 1, 2)
        coop = cooperation.reshape(-1, 1, *self.coop_shape)
        parts = [self.map_branch(maps), self.coop_branch(coop), heading.reshape(-1, 2)]
        if self.ego_branch is not None:
            parts.append(self.ego_branch(ego.reshape(-1, *self.ego_shape).contiguous(memory_format=torch.channels_last)))
        return self.fuse(torch.cat(parts, dim=-1)).reshape(*lead, -1)


class DuelingQNet(nn.Module):
    """Q(s, a) = V(s) + A(s, a) - mean_a A(s, a)."""

    def __init__(self, shapes: InputShapes, num_actions: int, cfg: NetConfig):
        super().__init__()
        self.encoder = StateEncoder(shapes, cfg)
        self.value = nn.Sequential(nn.Linear(cfg.hidden, cfg.hidden), nn.ReLU(), nn.Linear(cfg.hidden, 1))
        self.advantage = nn.Sequential(nn.Linear(cfg.hidden, cfg.hidden), nn.ReLU(), nn.Linear(cfg.hidden, num_actions))

    def forward(self, belief, position, cooperation, heading, ego) -> torch.Tensor:
        h = self.encoder(belief, position, cooperation, heading, ego)
        a = self.advantage(h)
        return self.value(h) + a - a.mean(dim=-1, keepdim=True)


class Actor(nn.Module):
    """Deterministic policy in [-1, 1] (scaled by θ_max in the env)."""

    def __init__(self, shapes: InputShapes, cfg: NetConfig):
        super().__init__()
        self.encoder = StateEncoder(shapes, cfg)
        self.head = nn.Sequential(nn.Linear(cfg.hidden, cfg.hidden), nn.ReLU(), nn.Linear(cfg.hidden, 1))

    def pre_activation(self, belief, position, cooperation, heading, ego) -> torch.Tensor:
        """The action before tanh (training penalises its size so the actor cannot saturate)."""
        return self.head(self.encoder(belief, position, cooperation, heading, ego))

    def forward(self, belief, position, cooperation, heading, ego) -> torch.Tensor:
        return torch.tanh(self.pre_activation(belief, position, cooperation, heading, ego))


class Critic(nn.Module):
    """Q(s, a) from the state branches and the action."""

    def __init__(self, shapes: InputShapes, cfg: NetConfig):
        super().__init__()
        self.encoder = StateEncoder(shapes, cfg)
        self.head = nn.Sequential(nn.Linear(cfg.hidden + 1, cfg.hidden), nn.ReLU(), nn.Linear(cfg.hidden, 1))

    def forward(self, belief, position, cooperation, heading, ego, action) -> torch.Tensor:
        return self.head(torch.cat([self.encoder(belief, position, cooperation, heading, ego), action], dim=-1))
