"""Any searcher by name, for the tools above both layers (the CLI, the evaluator): a baseline from
acsla.policies, or a trained policy from a checkpoint file. acsla.policies sits below the learning
layer and does not know it exists; this is where the two meet."""
from __future__ import annotations

import numpy as np

from acsla.policies import Policy, make_policy


def is_checkpoint(name: str) -> bool:
    """A policy name that is a checkpoint file (`runs/<run>/checkpoint.pt`, an exported policy)."""
    return name.endswith(".pt")


def make_searcher(name: str, rng: np.random.Generator) -> Policy:
    """A trained policy from a checkpoint file, or a baseline by name (`rng` feeds the random ones)."""
    if is_checkpoint(name):
        from acsla.learning.common import load_policy

        return load_policy(name)
    return make_policy(name, rng)
