"""Tiny training runs for the tests (test_training, test_divergence, test_ray_collect, test_sweep):
one network size, one way to write a config's changes and one runner, so that the files differ
only in the settings their assertions need."""
from __future__ import annotations

import contextlib
import copy
import runpy
import shutil
from pathlib import Path
from typing import Any
from unittest import mock

from acsla import paths
from acsla.config import build
from acsla.learning import checkpoint as checkpoints
from acsla.learning import common
from acsla.learning.config import DDPGConfig, DQNConfig

NET = {"map_channels": [4, 8], "coop_channels": [4], "hidden": 32}  # every tiny run's networks
# Replay capacity: more than any tiny run fills (so the runs are the ones a larger buffer gives,
# sampling draws from the filled part only), but small to save: the default 10,000 made every
# checkpoint 325 MB, most of the tiny runs' time.
REPLAY = 500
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


def train(cfg: DQNConfig | DDPGConfig, resume: bool = False, keep: bool = False) -> Path:
    """Run train/<algorithm>.py's main in this process (as `acsla train` does); its checkpoint.
    With `keep`, every checkpoint the run saves is also kept as checkpoint-<step>.pt beside it:
    what a run killed right after that save leaves (see killed_at)."""
    algorithm = "dqn" if isinstance(cfg, DQNConfig) else "ddpg"
    real = checkpoints.save_checkpoint

    def save_and_keep(path: str | Path, payload: dict[str, Any]) -> None:
        real(path, payload)
        if Path(path).name == "checkpoint.pt":  # not best.pt
            shutil.copyfile(path, Path(path).with_name(f"checkpoint-{payload['step']}.pt"))

    # train/<algorithm>.py saves through acsla.learning.common.save_training, which calls the one patched
    with mock.patch.object(common, "save_checkpoint", save_and_keep) if keep else contextlib.nullcontext():
        return runpy.run_path(str(paths.TRAIN / f"{algorithm}.py"))["main"](cfg, resume=resume, progress=False)


def killed_at(run: Path, step: int, out: Path) -> Path:
    """`out` as a run killed right after its checkpoint at `step` leaves it (its checkpoint, the
    one `run` kept, train(keep=True)), to resume from; nothing else in `run` is copied."""
    out.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(run / f"checkpoint-{step}.pt", out / "checkpoint.pt")
    return out
