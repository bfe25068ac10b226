"""An evaluation folder's per-episode curves in one file, `curves.npz`, instead of one file each.

`<name>` is evaluate.curve_name(policy, targets, team size, seed). The entropy curves (1-D
float32, one value per decision step) are stacked, as a zip member per curve costs ~300 bytes
and raw float32 barely deflates: `entropy.names` (str, sorted), `entropy.lengths` (int64) and
`entropy.planes` (uint8, (4, total steps)): the float32 bit patterns as uint32, differenced along
each episode's steps (wrapping; an episode's first value kept as is), zigzagged (a small step up
or down gives a small number) and split into byte planes, least significant first. The high
planes then deflate to almost nothing; the low two are noise, so this is near what lossless can
do: docs/results/fast/consensus (15,000 curves) went from 22.7 to 13.3 MB. Stacked plain, delta
or shuffle alone, or no zigzag, were 4-38% larger; lzma 3% smaller at 20x the time. Lossless
(NaN payloads included). Final maps are members `team_map/<name>`, `targets/<name>`, as is any
curve that is not 1-D float32 (`entropy/<name>`), so every array reads back as written.

A run stages each finished episode in `curves/` (one `<name>.npy`, plus `<name>_map.npz`, written
atomically before its row) and merges them into curves.npz when it ends; a killed run's staged
episodes are merged by the next one, and readers see both. Readers also take the old layout
(every curve a member `entropy/<name>`), which `consolidate` rewrites stacked. An older checkout
run on a stacked folder keeps the stacked members and adds its curves as members (it does not
see the stacked ones); these read too, and the next consolidate stacks them.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import BinaryIO, Callable

import numpy as np

STORE = "curves.npz"
STAGING = "curves"
_MAP = "_map.npz"
_ENTROPY = "entropy/"
_NAMES, _LENGTHS, _PLANES = "entropy.names", "entropy.lengths", "entropy.planes"
_F32 = np.dtype("<f4")


def _replace_atomically(path: Path, write: Callable[[BinaryIO], None]) -> None:
    """Write through a temporary file, so that `path` is either absent or complete."""
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("wb") as f:
        write(f)
    os.replace(tmp, path)


def _stack(curves: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The stacked members for {name: 1-D float32 curve} (see the module docstring)."""
    names = sorted(curves)
    lengths = np.array([curves[n].size for n in names], dtype=np.int64)
    bits = np.concatenate([curves[n] for n in names]).view("<u4") if names else np.zeros(0, "<u4")
    starts = (np.cumsum(lengths) - lengths)[lengths > 0]
    previous = np.concatenate([np.zeros(1, "<u4"), bits[:-1]])
    previous[starts] = 0
    step = (bits - previous).view("<i4")
    zigzag = ((step << 1) ^ (step >> 31)).view("<u4")
    planes = np.ascontiguousarray(zigzag.view(np.uint8).reshape(-1, 4).T)
    return {_NAMES: np.array(names, dtype=str), _LENGTHS: lengths, _PLANES: planes}


def _unstack(names: np.ndarray, lengths: np.ndarray, planes: np.ndarray) -> dict[str, np.ndarray]:
    """{`entropy/<name>`: curve} back from the stacked members: the inverse of _stack."""
    zigzag = np.ascontiguousarray(planes.T).view("<u4").ravel()
    step = (zigzag >> 1) ^ (np.uint32(0) - (zigzag & 1))
    total = np.concatenate([np.zeros(1, "<u4"), np.cumsum(step, dtype="<u4")])
    ends = np.cumsum(lengths)
    curves = (total[1:] - np.repeat(total[ends - lengths], lengths)).view(_F32)
    return {_ENTROPY + name: curve for name, curve in zip(names.tolist(), np.split(curves, ends[:-1]))}


def _stackable(key: str, value: np.ndarray) -> bool:
    return key.startswith(_ENTROPY) and value.dtype == _F32 and value.ndim == 1


def _encode(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """curves.npz's members for {key: array}: 1-D float32 curves stacked, the rest as they are."""
    stackable = {k for k, v in arrays.items() if _stackable(k, v)}
    rest = {k: v for k, v in sorted(arrays.items()) if k not in stackable}
    return {**_stack({k[len(_ENTROPY):]: arrays[k] for k in stackable}), **rest}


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
        arrays[f"{_ENTROPY}{path.stem}"] = np.load(path)
    for path in sorted(staging.glob(f"*{_MAP}")):
        name = path.name[: -len(_MAP)]
        with np.load(path) as data:
            arrays[f"team_map/{name}"] = data["team_map"]
            arrays[f"targets/{name}"] = data["targets"]
    return arrays


def _stored(out: Path) -> dict[str, np.ndarray]:
    """Every array in curves.npz by its key (`entropy/<name>`, ...), in either layout; a curve
    that is also a member of its own (added by an older checkout, so newer) wins."""
    if not (out / STORE).exists():
        return {}
    with np.load(out / STORE) as data:
        arrays = _unstack(data[_NAMES], data[_LENGTHS], data[_PLANES]) if _NAMES in data.files else {}
        arrays.update((key, data[key]) for key in data.files if "/" in key)
    return arrays


def _unstacked(out: Path) -> bool:
    """Whether curves.npz holds a curve as a member of its own that could be stacked (an old-layout
    file, or one an older checkout added to); stops at the first, so an old file costs one read."""
    if not (out / STORE).exists():
        return False
    with np.load(out / STORE) as data:
        return any(_stackable(key, data[key]) for key in data.files if key.startswith(_ENTROPY))


def consolidate(out: Path) -> None:
    """Merge the staged episodes into curves.npz (replaced atomically, in the stacked layout;
    an old-layout file is rewritten even with nothing staged), then drop the staging."""
    staged = _staged(out)
    if staged or _unstacked(out):
        merged = {**_stored(out), **staged}
        _replace_atomically(out / STORE, lambda f: np.savez_compressed(f, **_encode(merged)))
    shutil.rmtree(out / STAGING, ignore_errors=True)


class Curves:
    """Read access to a folder's curves: curves.npz and anything a killed run left staged."""

    def __init__(self, out: Path):
        self._arrays = {**_stored(out), **_staged(out)}

    def entropy(self, name: str) -> np.ndarray | None:
        return self._arrays.get(f"{_ENTROPY}{name}")

    def final_map(self, name: str) -> tuple[np.ndarray, np.ndarray] | None:
        """(team map, true target cells) of an episode that kept them, else None."""
        key = f"team_map/{name}"
        return (self._arrays[key], self._arrays[f"targets/{name}"]) if key in self._arrays else None
