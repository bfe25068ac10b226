"""Tiny training runs for the tests (test_training, test_divergence, test_ray_collect, test_sweep):
one network size, one way to write a config's changes and one runner, so that the files differ
only in the settings their assertions need."""
from __future__ import annotations

import copy
import runpy
from pathlib import Path
from typing import Any

from acsla import paths
from acsla.config import build
from acsla.learning.config import DDPGConfig, DQNConfig

NET = {"map_channels": [4, 8], "coop_channels": [4], "hidden": 32}  # every tiny run's networks
CONFIGS = {"dqn": DQNConfig, "ddpg": DDPGConfig}


def settings(base: dict[str, Any], out: Path | str | None = None, changes: dict[str, Any] | None = None) -> dict[str, Any]:
    """A copy of `base` with `changes`: a dotted path ("run.total_steps") sets that field; a
    section's name with a dict ("teacher": {...}) updates the section's fields, keeping the rest."""
    data = copy.deepcopy(base)
    for path, value in (changes or {}).items():
        node = data
        *parents, last = path.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        if not parents and isinstance(value, dict):
            node.setdefault(last, {}).update(copy.deepcopy(value))
        else:
            node[last] = copy.deepcopy(value)
    if out is not None:
        data.setdefault("run", {})["out"] = str(out)
    return data


def build_config(algorithm: str, base: dict[str, Any], out: Path | str | None = None, **changes: Any) -> DQNConfig | DDPGConfig:
    """The validated config of `base` with `changes` (see settings), writing into `out`."""
    return build(CONFIGS[algorithm], settings(base, out, changes))


def train(cfg: DQNConfig | DDPGConfig, resume: bool = False) -> Path:
    """Run train/<algorithm>.py's main in this process (as `acsla train` does); its checkpoint."""
    algorithm = "dqn" if isinstance(cfg, DQNConfig) else "ddpg"
    return runpy.run_path(str(paths.TRAIN / f"{algorithm}.py"))["main"](cfg, resume=resume, progress=False)
