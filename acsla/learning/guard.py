"""Stopping a diverging run before it spoils its weights: every gradient update checks its loss
and the Q-values it computed before the optimiser steps, so the networks (and the checkpoint on
disk, written only at `run.checkpoint_every`) are the last good ones when the run stops."""
from __future__ import annotations

import math
from pathlib import Path

import torch


class TrainingDiverged(RuntimeError):
    """A gradient update met a non-finite loss or Q-values beyond `run.max_abs_q`."""


def check_update(loss: torch.Tensor, q: torch.Tensor, max_abs_q: float) -> None:
    """Raise TrainingDiverged if this update's loss is not finite or its Q-values explode."""
    value = float(loss.detach())
    if not math.isfinite(value):
        raise TrainingDiverged(f"the loss is {value}")
    peak = float(q.detach().abs().max()) if q.numel() else 0.0
    if not math.isfinite(peak):
        raise TrainingDiverged(f"a Q-value is {peak}")
    if peak > max_abs_q:
        raise TrainingDiverged(f"|Q| reached {peak:.3g}, beyond run.max_abs_q = {max_abs_q:g}")


def diverged(err: TrainingDiverged, step: int, updates: int, checkpoint: Path) -> TrainingDiverged:
    """The error for the user, one line: what diverged, where, and the last good checkpoint (the
    run never writes one after the divergence, so whatever is on disk is from before it)."""
    kept = f"the last good checkpoint is {checkpoint}" if checkpoint.exists() else "no checkpoint was written before it"
    return TrainingDiverged(f"training diverged at env step {step} (update {updates + 1}): {err}; {kept}. Lower the learning rates, or raise run.max_abs_q if such values are expected")
