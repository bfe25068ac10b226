"""The crowded team's lane plan (planners.lane_split: rows): the lanes cut along their length
among the AUVs when a pass of one lane per AUV would not use the team well.

autopilot.lane_routes flies the lanes abreast, one lane per AUV and pass; with more AUVs than
lanes it re-spaces the lanes to one per AUV (16 lanes 1.4 m apart in a 25 m region: their swaths
nearly all overlap, and every AUV flies the region's whole length after its transit), and with a
lane count that the team does not divide it shifts the last pass back onto lanes already flown.
Here instead:

- the passes of n lanes abreast are flown as long as n lanes are left (n AUVs), each AUV in the
  pass slot nearest to its start;
- the lanes left over (all of them when there are more AUVs than lanes) are cut along their length
  into pieces, every AUV flying one piece: the rows of pieces fly abreast in step, a piece's
  length apart along the lanes (within R_c when the pieces are short enough), all in the
  direction away from the team's start; every lane gets as many pieces as the team fills evenly,
  and the lanes whose pieces would finish last (transit from the team's start plus a piece's
  length) one more;
- each AUV takes the piece that the assignment of least summed squared finish (transit plus piece)
  gives it, so no AUV crosses the team to a far lane while a nearer one has it.

Every lane's length is flown exactly once over the team. An AUV whose route is flown goes on to
the lawnmower's re-acquisition (or, with observation.route, sees its route end).
"""
from __future__ import annotations

import numpy as np

from acsla.autopilot import lane_routes
from acsla.scenario import Scenario


def assignment(cost: np.ndarray) -> np.ndarray:
    """(R,) column of each row minimising the summed cost over R <= C distinct columns (the
    Hungarian method with potentials, O(R^2 C); a team is at most 32 AUVs)."""
    rows, cols = cost.shape
    u, v = np.zeros(rows + 1), np.zeros(cols + 1)
    owner = np.zeros(cols + 1, dtype=int)  # owner[j]: the row (1-based) holding column j, 0 free
    way = np.zeros(cols + 1, dtype=int)
    for i in range(1, rows + 1):  # a loop over rows, each augmenting once
        owner[0], j0 = i, 0
        least = np.full(cols + 1, np.inf)
        used = np.zeros(cols + 1, dtype=bool)
        while owner[j0] != 0:
            used[j0] = True
            i0 = owner[j0]
            free = ~used[1:]
            reduced = cost[i0 - 1] - u[i0] - v[1:]
            better = free & (reduced < least[1:])
            least[1:][better] = reduced[better]
            way[1:][better] = j0
            candidates = np.where(free, least[1:], np.inf)
            j1 = int(candidates.argmin()) + 1
            delta = candidates[j1 - 1]
            u[owner[used]] += delta
            v[used] -= delta
            least[1:][free] -= delta
            j0 = j1
        while j0:
            j1 = way[j0]
            owner[j0] = owner[j1]
            j0 = j1
    column = np.empty(rows, dtype=int)
    column[owner[1:][owner[1:] > 0] - 1] = np.flatnonzero(owner[1:] > 0)
    return column


def piece_counts(lanes: np.ndarray, ends: tuple[float, float], team: int, centre: np.ndarray) -> np.ndarray:
    """Pieces per lane, summing to `team` >= len(lanes): team // lanes each (rows of pieces
    abreast), and one more on the lanes whose pieces would finish last (transit from `centre` to a
    piece's start plus its length; the western lane on a tie). More pieces on one far lane would
    not bring its farthest piece nearer, only pack AUVs closer than R_a along it."""
    counts = np.full(len(lanes), team // len(lanes))
    late = [-_finish(x, ends, c, centre) for x, c in zip(lanes, counts)]
    counts[np.argsort(late, kind="stable")[: team % len(lanes)]] += 1
    return counts


def _finish(x: float, ends: tuple[float, float], count: int, centre: np.ndarray) -> float:
    """The latest finish of `count` equal pieces of the lane at x flown from ends[0] to ends[1]."""
    starts = ends[0] + (ends[1] - ends[0]) * np.arange(count) / count
    return float(np.hypot(x - centre[0], starts - centre[1]).max() + abs(ends[1] - ends[0]) / count)


def pieces(lanes: np.ndarray, ends: tuple[float, float], counts: np.ndarray) -> np.ndarray:
    """(sum(counts), 2, 2) legs [start, end] of each lane cut into counts[j] equal pieces, all
    flown from ends[0] towards ends[1]."""
    legs = []
    for x, c in zip(lanes, counts):  # a loop over lanes
        cuts = ends[0] + (ends[1] - ends[0]) * np.arange(c + 1) / c
        legs += [[(x, a), (x, b)] for a, b in zip(cuts[:-1], cuts[1:])]
    return np.array(legs, dtype=float).reshape(-1, 2, 2)


def row_routes(scenario: Scenario, lanes: np.ndarray, starts: np.ndarray) -> list[np.ndarray]:
    """One route per AUV (`starts` (N, 2) where each begins): the module's plan over `lanes`."""
    sx, sy = scenario.region.size
    n, inset = scenario.team.num_auvs, scenario.team.boundary_margin
    lanes = np.sort(np.clip(np.asarray(lanes, dtype=float), inset, sx - inset))
    starts = np.asarray(starts, dtype=float).reshape(n, 2)
    full = len(lanes) // n * n  # the lanes flown in whole passes of n abreast
    routes: list[np.ndarray] = [np.zeros((0, 2))] * n
    if full:
        slots = lane_routes(scenario, lanes[:full])  # slot k: the k-th lane from the west of every pass
        firsts = np.array([slot[0] for slot in slots])
        gap = firsts[:, None] - starts[None]
        order = assignment(np.hypot(gap[..., 0], gap[..., 1]) ** 2)  # [slot, AUV]: squared transit
        routes = [slots[int(np.flatnonzero(order == i)[0])] for i in range(n)]
    left = lanes[full:]
    if len(left) == 0:
        return routes
    here = np.array([r[-1] if len(r) else s for r, s in zip(routes, starts)])  # where each AUV is when the leftovers begin
    north = (inset, sy - inset)  # a lane flown northwards
    if full:  # the next pass of the boustrophedon: from where the last one ended
        ends = north if routes[0][-1, 1] < sy / 2 else north[::-1]
    else:  # away from the team's start
        ends = north if starts[:, 1].mean() <= sy / 2 else north[::-1]
    counts = piece_counts(left, ends, n, starts.mean(axis=0)) if not full else np.ones(len(left), dtype=int)
    legs = pieces(left, ends, counts)
    length = np.linalg.norm(legs[:, 1] - legs[:, 0], axis=1)
    transit = np.linalg.norm(legs[:, None, 0] - here[None], axis=2)  # (pieces, AUVs)
    done = np.array([np.linalg.norm(np.diff(r, axis=0), axis=1).sum() for r in routes])  # route flown so far (0 without passes)
    taker = assignment((done[None] + transit + length[:, None]) ** 2)
    for leg, auv in zip(legs, taker):
        routes[auv] = np.vstack([routes[auv], leg])
    return routes
