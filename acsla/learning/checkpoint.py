"""Checkpoints: everything a killed run needs to continue (networks, optimisers, replay buffer,
RNG states, counters), written atomically and read with torch.load(weights_only=True), so a
checkpoint can never run code. A corrupt, truncated or foreign file gives one clear error line.

Version 2 records the networks' pooling (`config.net.pool`), which lets a policy fly any region
size. Version 1 files load as version 2 with `pool: average`: on the shapes they were trained on
the pooling is the identity, so their weights mean what they meant."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

FORMAT = "acsla-checkpoint"
VERSION = 2
READS = (1, 2)  # the versions load_checkpoint upgrades to VERSION


class CheckpointError(ValueError):
    """One line: which file, and what is wrong with it."""


def save_checkpoint(path: str | Path, payload: dict[str, Any]) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save({"format": FORMAT, "version": VERSION, **payload}, tmp)
    os.replace(tmp, path)  # a kill mid-write leaves the previous checkpoint intact


def load_checkpoint(path: str | Path, algorithm: str | None = None) -> dict[str, Any]:
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path}: no such file")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises many types for truncated or foreign files
        first = str(err).strip().splitlines()[0] if str(err).strip() else err.__class__.__name__
        raise CheckpointError(f"checkpoint {path}: unreadable ({err.__class__.__name__}: {first[:160]})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {path}: not an acsla checkpoint")
    if data.get("version") not in READS:
        raise CheckpointError(f"checkpoint {path}: format version {data.get('version')}, this acsla reads {', '.join(map(str, READS))}")
    if data["version"] == 1:
        data = upgrade_v1(data)
    if algorithm is not None and data.get("algorithm") != algorithm:
        raise CheckpointError(f"checkpoint {path}: holds a {data.get('algorithm')} run, not {algorithm}")
    return data


def upgrade_v1(data: dict[str, Any]) -> dict[str, Any]:
    """A version-1 checkpoint as version 2: its networks, which had no pooling, are the pooled
    networks (`pool: average`) on their training shapes."""
    config = data.get("config")
    if isinstance(config, dict) and isinstance(config.get("net"), dict):
        config["net"] = {**config["net"], "pool": config["net"].get("pool", "average")}
    return {**data, "version": VERSION}


# What a trained policy needs (acsla.learning.common.load_policy), without the replay buffer and
# optimisers that make a training checkpoint large.
POLICY_KEYS = ("algorithm", "config", "step", "updates", "qnet", "actor", "turns", "max_turn", "map_shape", "coop_shape", "ego_shape", "team_size")


def policy_entries(state: dict[str, Any]) -> dict[str, Any]:
    """The entries of a checkpoint that a trained policy needs (no replay buffer, no optimisers)."""
    return {k: state[k] for k in POLICY_KEYS if k in state}


def export_policy(checkpoint: str | Path, out: str | Path, net: dict[str, Any] | None = None) -> Path:
    """A small checkpoint holding only the trained policy; it loads wherever the full one does.
    `net`: config.net fields to set (how the networks read other shapes; the weights stay)."""
    entries = policy_entries(load_checkpoint(checkpoint))
    if net:
        from acsla.config import ConfigError, build
        from acsla.learning.config import NetSettings

        config = entries["config"]
        entries["config"] = {**config, "net": {**config["net"], **net}}
        try:
            build(NetSettings, entries["config"]["net"], "net")
        except ConfigError as err:
            raise CheckpointError(f"checkpoint {checkpoint}: {err}") from None
    save_checkpoint(out, entries)
    return Path(out)
