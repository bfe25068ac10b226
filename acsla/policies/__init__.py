"""Searchers with one interface (see base.Policy): random, lawnmower, coverage, greedy, lookahead, waypoints."""
from __future__ import annotations

from dataclasses import fields

import numpy as np

from acsla.lanes import ROUTE_PLANNER_FIELDS
from acsla.policies.base import Policy
from acsla.policies.coverage import CoverageControl
from acsla.policies.greedy import GreedyInformation
from acsla.policies.lawnmower import Lawnmower
from acsla.policies.lookahead import LookaheadPlanner
from acsla.policies.random_search import RandomSearch
from acsla.policies.waypoints import Waypoints
from acsla.scenario import Planners

BASELINES = ("random", "lawnmower", "coverage", "greedy")  # Table 1's: what acsla demo and bench run by default
PLANNERS = (*BASELINES, "lookahead")  # every searcher evaluate, sweep and teacher.policy accept (lookahead: docs/planners.md)
POLICIES = (*PLANNERS, "waypoints")  # waypoints: the scenario's mission routes, for videos
# The `planners.*` fields that only this searcher reads: a results folder without its rows does
# not depend on them (acsla.evaluate resumes such a folder after they change).
OWN_FIELDS = {
    "random": ("random_turn_probability",),
    "lawnmower": (*ROUTE_PLANNER_FIELDS, "lawnmower_switch", "lawnmower_endgame"),  # the lane plan's fields (also observation.route's) and its switching
    "coverage": ("coverage_arrive",),
    "greedy": ("greedy_horizon", "greedy_candidates", "greedy_min_gain"),
    "lookahead": tuple(f.name for f in fields(Planners) if f.name.startswith("lookahead_")),
}


def make_policy(name: str, rng: np.random.Generator) -> Policy:
    """A baseline by name (`rng` feeds the random ones). Trained policies live in the learning
    layer above this package: acsla.searchers.make_searcher loads those too."""
    if name == "random":
        return RandomSearch(rng)
    if name == "lawnmower":
        return Lawnmower()
    if name == "coverage":
        return CoverageControl()
    if name == "greedy":
        return GreedyInformation()
    if name == "lookahead":
        return LookaheadPlanner()
    if name == "waypoints":
        return Waypoints()
    raise ValueError(f"unknown policy {name!r} (known: {', '.join(POLICIES)}; a checkpoint .pt file loads through acsla.searchers)")


__all__ = ["BASELINES", "OWN_FIELDS", "PLANNERS", "POLICIES", "Policy", "make_policy"]
