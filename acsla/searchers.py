"""Any searcher by name, for the tools above both layers (the CLI, the evaluator): a baseline from
acsla.policies, or a trained policy from a checkpoint file. acsla.policies sits below the learning
layer and does not know it exists; this is where the two meet."""
from __future__ import annotations

import functools
from typing import Any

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


@functools.lru_cache(maxsize=64)
def _route_of(name: str) -> tuple[tuple[str, Any], ...]:
    from acsla.learning.common import trained_route

    return tuple(trained_route(name).items())


def own_overrides(name: str) -> dict[str, Any]:
    """The scenario fields a searcher brings with it: a trained policy's observation.route*
    (what its networks were trained to read); none for a baseline."""
    return dict(_route_of(name)) if is_checkpoint(name) else {}


def reads_route(name: str) -> bool:
    """Whether searcher `name` is a trained policy that sees its lanes (observation.route); a
    checkpoint no longer on disk counts as one, as nothing says otherwise."""
    from pathlib import Path

    return is_checkpoint(name) and (not Path(name).is_file() or bool(dict(_route_of(name))["observation.route"]))


def scenario_for(name: str, scenario):
    """`scenario` as searcher `name` flies it (with its own_overrides)."""
    from acsla.scenario import load_scenario

    own = own_overrides(name)
    return load_scenario(scenario, own) if own else scenario
