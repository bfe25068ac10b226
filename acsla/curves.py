"""An evaluation folder's per-episode curves in one file, `curves.npz`, instead of one file each.

Keys: `entropy/<name>` (the team entropy per step), and for the episodes that keep their final
map `team_map/<name>` and `targets/<name>`, where `<name>` is evaluate.curve_name(policy, targets,
team size, seed). A run stages each finished episode in `curves/` (one `<name>.npy`, plus
`<name>_map.npz`, written atomically before its row) and merges them into curves.npz when it
ends; a killed run's staged episodes are merged by the next one, and readers see both. The
staging layout is the old per-episode layout, so `consolidate` also converts old folders.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np

STORE = "curves.npz"
STAGING = "curves"
_MAP = "_map.npz"


def _replace_atomically(path: Path, write) -> None:
    """Write through a temporary file, so that `path` is either absent or complete."""
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("wb") as f:
        write(f)
    os.replace(tmp, path)


def stage(out: Path, name: str, entropy: np.ndarray, team_map: np.ndarray | None = None, targets: np.ndarray | None = None) -> None:
    """Keep one finished episode's curve (and final map) until the run merges them."""
    staging = out / STAGING
    staging.mkdir(exist_ok=True)
    _replace_atomically(staging / f"{name}.npy", lambda f: np.save(f, entropy))
    if team_map is not None:
        _replace_atomically(staging / f"{name}{_MAP}", lambda f: np.savez(f, team_map=team_map, targets=targets))


def _staged(out: Path) -> dict[str, np.ndarray]:
    arrays: dict[str, np.ndarray] = {}
    staging = out / STAGING
    if not staging.is_dir():
        return arrays
    for path in sorted(staging.glob("*.npy")):
        arrays[f"entropy/{path.stem}"] = np.load(path)
    for path in sorted(staging.glob(f"*{_MAP}")):
        name = path.name[: -len(_MAP)]
        with np.load(path) as data:
            arrays[f"team_map/{name}"] = data["team_map"]
            arrays[f"targets/{name}"] = data["targets"]
    return arrays


def _stored(out: Path) -> dict[str, np.ndarray]:
    if not (out / STORE).exists():
        return {}
    with np.load(out / STORE) as data:
        return {key: data[key] for key in data.files}


def consolidate(out: Path) -> None:
    """Merge the staged episodes into curves.npz (replaced atomically), then drop the staging."""
    staged = _staged(out)
    if staged:
        merged = {**_stored(out), **staged}
        _replace_atomically(out / STORE, lambda f: np.savez_compressed(f, **dict(sorted(merged.items()))))
    shutil.rmtree(out / STAGING, ignore_errors=True)


class Curves:
    """Read access to a folder's curves: curves.npz and anything a killed run left staged."""

    def __init__(self, out: Path):
        self._arrays = {**_stored(out), **_staged(out)}

    def entropy(self, name: str) -> np.ndarray | None:
        return self._arrays.get(f"entropy/{name}")

    def final_map(self, name: str) -> tuple[np.ndarray, np.ndarray] | None:
        """(team map, true target cells) of an episode that kept them, else None."""
        key = f"team_map/{name}"
        return (self._arrays[key], self._arrays[f"targets/{name}"]) if key in self._arrays else None
