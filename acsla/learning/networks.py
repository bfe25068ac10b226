"""Networks per SPEC §5: a convolutional branch for the map (fused belief + own position), one for
the cooperation map, concatenated with the heading; a dueling head for DQN; a tanh actor and a
critic (state branches + action) for DDPG. Beyond the paper, an optional third branch reads the
egocentric view (`ego_channels`; empty = the paper's network). Inputs carry any leading batch
shape, and (with `pool`) any map size: each branch's conv output is pooled to the spatial size the
training shapes gave it, so a policy trained on one region flies another. On the training shapes
the pooling is skipped, which keeps the networks bit for bit those of the paper."""
from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F

OBS_KEYS = ("belief", "position", "cooperation", "heading", "ego")


class ShapeError(ValueError):
    """One line: the shape a network was built for and the shape it was given."""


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
    # How a branch's conv output reaches the size its linear layer was built for when the input has
    # another shape (learning/config.py POOLS): adaptive average or max pooling, or none (fixed shape).
    pool: str = "average"
    # A smaller global map than training's (learning/config.py SMALLER_MAPS): stretch its conv
    # output up to the trained size by the pooling, or pad the map to the trained shape first.
    smaller_map: str = "stretch"


def conv_output_size(size: tuple[int, int], widths: tuple[int, ...]) -> tuple[int, int]:
    """(H, W) after a conv stack: 3x3 kernels, padding 1; the first keeps the size, each later
    one (stride 2) halves it, rounding up."""
    h, w = size
    for _ in widths[1:]:
        h, w = (h + 1) // 2, (w + 1) // 2
    return h, w


class FixedSize(nn.Module):
    """Pools conv features to `size` (H, W) unless they already have it (then they pass through
    untouched: no parameters, so checkpoints from before it load unchanged)."""

    def __init__(self, size: tuple[int, int], pool: str):
        super().__init__()
        self.size, self.pool = tuple(size), pool

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if tuple(x.shape[-2:]) == self.size:
            return x
        return F.adaptive_max_pool2d(x, self.size) if self.pool == "max" else F.adaptive_avg_pool2d(x, self.size)


def pad_map(image: torch.Tensor, shape: tuple[int, int]) -> torch.Tensor:
    """`image` (..., H, W) with zeros appended after its last row and column up to `shape` where it
    is smaller (itself where it is not): on the belief channel 0 is a cell known to hold no
    target, on the position channel no AUV, so a smaller region reads as the corner of a trained
    one whose rest is searched, each cell at the scale the network learnt."""
    dy, dx = max(shape[0] - image.shape[-2], 0), max(shape[1] - image.shape[-1], 0)
    return F.pad(image, (0, dx, 0, dy)) if dy or dx else image


def _conv_stack(in_channels: int, widths: tuple[int, ...], shape: tuple[int, int], pool: str) -> nn.Sequential:
    """Conv layers for a `shape` (H, W) input (small kernels: the first layer keeps the size),
    then pooling to the size that shape gives, then flattening."""
    layers, c = [], in_channels
    for i, w in enumerate(widths):
        layers += [nn.Conv2d(c, w, kernel_size=3, stride=1 if i == 0 else 2, padding=1), nn.ReLU()]
        c = w
    return nn.Sequential(*layers, FixedSize(conv_output_size(shape, widths), pool), nn.Flatten())


def _features(widths: tuple[int, ...], shape: tuple[int, int]) -> int:
    """The flattened width of a conv stack's (pooled) output for inputs of `shape`."""
    h, w = conv_output_size(shape, widths)
    return widths[-1] * h * w


def _cells(shape) -> str:
    return " x ".join(str(v) for v in shape) + "-cell"


class StateEncoder(nn.Module):
    """(belief, position) map branch + cooperation branch + heading [+ egocentric branch] -> features."""

    def __init__(self, shapes: InputShapes, cfg: NetConfig):
        super().__init__()
        self.shapes, self.pool, self.pad = shapes, cfg.pool, cfg.smaller_map == "pad"
        self.map_branch = _conv_stack(2, cfg.map_channels, shapes.map, cfg.pool)
        self.coop_branch = _conv_stack(1, cfg.coop_channels, shapes.cooperation, cfg.pool)
        self.ego_branch = _conv_stack(shapes.ego[0], cfg.ego_channels, shapes.ego[1:], cfg.pool) if cfg.ego_channels else None
        width = _features(cfg.map_channels, shapes.map) + _features(cfg.coop_channels, shapes.cooperation) + 2
        if self.ego_branch is not None:
            width += _features(cfg.ego_channels, shapes.ego[1:])
        self.fuse = nn.Sequential(nn.Linear(width, cfg.hidden), nn.ReLU())

    def check(self, given: InputShapes) -> None:
        """Raise ShapeError (one line, both shapes) if this network cannot read `given`: a fixed
        input shape (pool none) that differs, or an egocentric view with other channels."""
        if self.ego_branch is not None and given.ego[0] != self.shapes.ego[0]:
            raise ShapeError(f"the network reads a {self.shapes.ego[0]}-channel egocentric view, the scenario gives {given.ego[0]} channels")
        if self.pool != "none":
            return
        pairs = [("map", self.shapes.map, given.map), ("cooperation map", self.shapes.cooperation, given.cooperation)]
        if self.ego_branch is not None:
            pairs.append(("egocentric view", self.shapes.ego[1:], given.ego[1:]))
        for what, built, seen in pairs:
            if tuple(built) != tuple(seen):
                raise ShapeError(f"the network was built for a {_cells(built)} {what} and fixes its input shape (net.pool: none), the scenario gives a {_cells(seen)} {what}")

    def forward(self, belief: torch.Tensor, position: torch.Tensor, cooperation: torch.Tensor, heading: torch.Tensor, ego: torch.Tensor) -> torch.Tensor:
        # The images enter the conv stacks channels-last (the same values, laid out (N, H, W, C)):
        # oneDNN's convolutions, above all their backward passes, run faster on that layout than
        # on NCHW at these few channels (measured in `acsla bench train`).
        lead = belief.shape[:-2]
        if self.pool == "none":
            self.check(InputShapes(tuple(belief.shape[-2:]), tuple(cooperation.shape[-2:]), tuple(ego.shape[-3:])))
        if self.pad:
            belief, position = pad_map(belief, self.shapes.map), pad_map(position, self.shapes.map)
        maps = torch.stack([belief, position], dim=-1).reshape(-1, *belief.shape[-2:], 2).permute(0, 3, 1, 2)
        coop = cooperation.reshape(-1, 1, *cooperation.shape[-2:])
        parts = [self.map_branch(maps), self.coop_branch(coop), heading.reshape(-1, 2)]
        if self.ego_branch is not None:
            parts.append(self.ego_branch(ego.reshape(-1, *ego.shape[-3:]).contiguous(memory_format=torch.channels_last)))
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


class TeamActor(nn.Module):
    """Independent learners' policy (sasf.learners: independent): one actor per AUV, actor i
    turning AUV i. Inputs carry the team on the last axis before each observation's own (as the
    shared actor's do: (N, ...) when flying, (B, N, ...) in training); the output is (..., N, 1)."""

    def __init__(self, actors: list[Actor]):
        super().__init__()
        self.actors = nn.ModuleList(actors)

    @property
    def encoder(self) -> StateEncoder:
        """What a policy checks the scenario's shapes against (every actor reads the same)."""
        return self.actors[0].encoder

    def forward(self, belief, position, cooperation, heading, ego) -> torch.Tensor:
        axis = belief.ndim - 3  # the team's axis: belief is (..., N, H, W)
        if belief.shape[axis] != len(self.actors):
            raise ShapeError(f"the policy has one actor per AUV for a team of {len(self.actors)}, the scenario has {belief.shape[axis]} AUVs")
        obs = (belief, position, cooperation, heading, ego)
        return torch.stack([actor(*(v.select(axis, i) for v in obs)) for i, actor in enumerate(self.actors)], dim=axis)
