"""Travel time of a hull with a turn-rate limit, for choosing goals by when they can be reached
rather than by straight-line distance (a goal behind an AUV costs a half turn first)."""
from __future__ import annotations

import numpy as np


def turn_then_straight_time(xy: np.ndarray, heading: float, goals: np.ndarray, speed: float, turn_rate: float) -> np.ndarray:
    """(G,) seconds to reach each goal (G, 2) from `xy` at `heading` (rad) flying at `speed` (m/s):
    the faster of a left or a right arc at the full `turn_rate` (rad/s) until the goal is dead
    ahead, then straight on (the Dubins CS path; radius speed / turn_rate). A goal inside one
    turning circle is reached by the other one (the two circles touch only at the start)."""
    r = speed / turn_rate
    h = np.array([np.cos(heading), np.sin(heading)])
    best = np.full(len(goals), np.inf)
    for side in (1.0, -1.0):  # left (counter-clockwise), right
        centre = xy + side * r * np.array([-h[1], h[0]])
        w = goals - centre
        D = np.hypot(w[:, 0], w[:, 1])
        reach = D >= r * (1 - 1e-9)  # the start itself lies on both circles
        tangent = np.sqrt(np.maximum(D * D - r * r, 0.0))
        final = np.arctan2(w[:, 1], w[:, 0]) + side * np.arcsin(np.minimum(r / np.maximum(D, 1e-12), 1.0))
        arc = np.mod(side * (final - heading), 2 * np.pi)  # the turn flown before the goal is ahead
        arc = np.where(np.isclose(arc, 2 * np.pi), 0.0, arc)
        best = np.minimum(best, np.where(reach, arc / turn_rate + tangent / speed, np.inf))
    return best


def swap_improved(times: np.ndarray, allowed: np.ndarray) -> np.ndarray:
    """(G,) goal of each of G vehicles after pairwise swaps (2-opt) that shorten the summed travel:
    `times` [v, g] is vehicle v's time to goal g, vehicle v starting with goal v; `allowed` [v, g]
    whether v may take g. Swaps until none shortens the sum (a local optimum, not the assignment
    optimum; each swap shortens the sum, so it ends)."""
    goal = np.arange(len(times))
    better = True
    while better:
        better = False
        for v in range(len(goal)):  # a loop over pairs of vehicles (<= 32 AUVs: 496 pairs a pass)
            for w in range(v + 1, len(goal)):
                gv, gw = goal[v], goal[w]
                if allowed[v, gw] and allowed[w, gv] and times[v, gw] + times[w, gv] < times[v, gv] + times[w, gw] - 1e-9:
                    goal[v], goal[w] = gw, gv
                    better = True
    return goal
