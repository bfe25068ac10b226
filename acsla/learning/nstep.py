"""n-step transitions for the replay buffer: a reward that reaches the learner n steps sooner.

The loop hands over one batched step of single-step transitions at a time (batch [M], one row per
scenario and training AUV). A window keeps the last n of them; once it is full, the oldest becomes
an n-step transition: the discounted sum of the rewards up to the first episode end inside the
window, the next observation at that horizon, and `steps_to_next_obs` so that TorchRL's TD(0)
target discounts the bootstrap by γ^steps. With n = 1 every transition passes through unchanged.
"""
from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase


class NStepWindow:
    def __init__(self, n: int, gamma: float):
        if n < 1:
            raise ValueError(f"n_step must be >= 1, got {n}")
        self.n, self.gamma = n, gamma
        self.window: list[TensorDictBase] = []

    def push(self, step: TensorDictBase) -> TensorDict | None:
        """Add one batched step; returns the n-step transitions now complete (or None)."""
        self.window.append(step)
        if len(self.window) < self.n:
            return None
        out = self._fold(self.window)
        self.window.pop(0)
        return out

    def flush(self) -> TensorDict | None:
        """Every pending transition, each cut at the window's end (before the episodes restart:
        a cut is a truncation, so the target bootstraps from the last next observation)."""
        pending = [self._fold(self.window[i:]) for i in range(len(self.window))]
        self.window = []
        return torch.cat(pending) if pending else None

    def flush_into(self, replay) -> None:
        """flush(), straight into a replay buffer."""
        pending = self.flush()
        if pending is not None:
            replay.extend(pending)

    def _fold(self, steps: list[TensorDictBase]) -> TensorDict:
        first = steps[0]
        k = len(steps)
        reward = torch.stack([s.get(("next", "reward")) for s in steps])  # [k, M, 1]
        done = torch.stack([s.get(("next", "done")) for s in steps]).reshape(k, -1)  # [k, M]
        # alive[t]: no episode end before step t of the window
        ended = torch.cumsum(done.int(), dim=0)
        alive = torch.cat([torch.ones_like(ended[:1]), (ended[:-1] == 0).int()]).bool()
        discount = self.gamma ** torch.arange(k, dtype=reward.dtype)
        ret = (reward * (discount[:, None] * alive)[..., None]).sum(0)
        horizon = alive.sum(0)  # steps until (and including) the first end, else k
        last = horizon - 1
        rows = torch.arange(done.shape[1])
        nxt = torch.stack([s.get("next") for s in steps])[last, rows]
        out = first.clone(False)
        nxt.set("reward", ret)
        out.set("next", nxt)
        out.set("steps_to_next_obs", horizon[:, None])
        return out
