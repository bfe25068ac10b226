"""Sharing maps between AUVs within communication range (SPEC §4, formulas 11-18).

Two modes, chosen by the scenario's `fusion.mode`:

- "consensus" (the paper): each AUV adds its own and its neighbours' fresh increments (formula 13),
  then mixes maps with the weights w_ii = 1 - (d_i - 1)/N, w_ij = 1/N (formula 14), only on cells
  where the two AUVs' time stamps differ (Rule 3; where they are equal the weight returns to w_ii).
- "exact_once" (beyond the paper): every AUV keeps, per originating AUV o, the running sum of o's
  increments it holds and the step of the newest one. Neighbours exchange those sums; a receiver
  takes a neighbour's sum for o only when it is newer. Increments form prefixes of o's history, so
  the newer sum contains the older one, and the difference is exactly what the receiver had not
  seen: it adds that to its (clamped) map. Each observation enters every map exactly once, however
  often AUVs meet, and nothing is lost to averaging.

Both keep per-cell time stamps (Rules 1-2). Messages are lost with probability `link_loss` each
(per directed link and step); inactive (dropped-out) AUVs neither send nor receive. All arrays are
(AUVs, cells).

Cost: the work per step goes over heard links only, (links x cells), never (N x N x cells): each
AUV's heard AUVs sit in a padded table (`heard_table`), and sums over them run in ascending AUV
order, the order of the dense formulas (so the results are the same bits).
"""
from __future__ import annotations

import numba
import numpy as np

from acsla.belief import probability
from acsla.grid import pair_distances

MODES = ("consensus", "exact_once")
NEVER = -1  # time stamp of a cell nobody has observed
DENSE_SUM_UP_TO = 8  # team sizes up to which the dense formulas (N x N x cells) are the faster


def neighbours(positions: np.ndarray, radius: float, active: np.ndarray, link_loss: float, rng: np.random.Generator, distances: np.ndarray | None = None) -> np.ndarray:
    """(N, N) bool, [i, j]: AUV i hears AUV j this step (SPEC §4: within R_c, i itself included).
    `distances`: pair_distances(positions) if the caller has them already."""
    d = pair_distances(positions) if distances is None else distances
    draws = rng.random(d.shape) if link_loss > 0 else None  # one draw per directed link (diagonal included), as ever
    return _hearing(d, radius, active, draws, float(link_loss))


@numba.njit(cache=True, nogil=True)
def _hearing(distances, radius, active, draws, link_loss):  # pragma: no cover - compiled
    """d <= radius between active AUVs, each link kept if its draw >= link_loss (draws None: no
    loss); the diagonal True."""
    n = distances.shape[0]
    heard = np.empty((n, n), dtype=np.bool_)
    for i in range(n):
        for j in range(n):
            keep = distances[i, j] <= radius and active[i] and active[j]
            if draws is not None:
                keep = keep and draws[i, j] >= link_loss
            heard[i, j] = keep or i == j
    return heard


def consensus_weights(heard: np.ndarray) -> np.ndarray:
    """Formula 12: w_ij = 1/N for heard neighbours, w_ii = 1 - (d_i - 1)/N; rows sum to 1."""
    n = heard.shape[-1]
    w = heard / n
    np.fill_diagonal(w, 0.0)
    np.fill_diagonal(w, 1.0 - w.sum(axis=1))
    return w


def heard_table(heard: np.ndarray, pad: np.ndarray | int) -> tuple[np.ndarray, np.ndarray]:
    """(N, K) the AUVs each row of `heard` marks, in ascending order, padded with `pad` (per row or
    one index) up to K, the largest row count; and (N, K) bool, which slots are real."""
    count = heard.sum(axis=1)
    k = int(count.max()) if count.size else 0
    order = np.argsort(~heard, axis=1, kind="stable")[:, :k]
    real = np.arange(k) < count[:, None]
    return np.where(real, order, pad), real


class Links:
    """One hearing pattern's tables (teams keep their links for many steps, so TeamBelief builds
    these once per pattern): `heard` as floats for formula 13's product, and the heard others of
    each AUV (`others`, `real`: heard_table padded with the AUV itself)."""

    def __init__(self, heard: np.ndarray):
        n = len(heard)
        self.weights = heard.astype(float)
        self.others, self.real = heard_table(heard & ~np.eye(n, dtype=bool), np.arange(n)[:, None])
        for table in (self.weights, self.others, self.real):
            table.setflags(write=False)


def _clamp(L: np.ndarray, l_max: float) -> np.ndarray:
    """np.clip(L, -l_max, l_max), in place, without np.clip's overhead (the same values)."""
    np.maximum(L, -l_max, out=L)
    return np.minimum(L, l_max, out=L)


def heard_sum(heard: np.ndarray, q: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """(N, C) Σ_j heard[i, j] q_j. Small teams: heard @ q (BLAS, the cheapest there; `weights`:
    heard as floats, if the caller has them). Larger ones: over the nonzero increments only,
    (links x looks) work instead of (N x N x cells), added in ascending j, as BLAS adds them for
    N <= 8."""
    n, c = q.shape
    if n <= DENSE_SUM_UP_TO:
        return (heard.astype(float) if weights is None else weights) @ q
    j, cell = np.nonzero(q)  # by originator j
    value = q[j, cell]
    look, i = np.nonzero(heard[:, j].T)  # every (look, listener), by look: ascending j per target
    return np.bincount(i * c + cell[look], value[look], minlength=n * c).reshape(n, c)


class TeamBelief:
    """The maps and time stamps of one team, updated once per decision step."""

    def __init__(self, num_auvs: int, num_cells: int, mode: str, l_max: float, prior_log_odds: float | np.ndarray = 0.0):
        if mode not in MODES:
            raise ValueError(f"fusion mode must be one of {MODES}, got {mode!r}")
        self.n, self.c = num_auvs, num_cells
        self.mode = mode
        self.l_max = l_max
        self.prior = prior_log_odds  # one value, or one per cell
        self._own = np.arange(num_auvs)
        self._links: dict[bytes, Links] = {}  # hearing pattern -> its tables
        self.reset()

    def reset(self) -> None:
        self.L = np.full((self.n, self.c), self.prior)
        self.stamp = np.full((self.n, self.c), NEVER, dtype=np.int64)
        links = self.links(np.eye(self.n, dtype=bool))
        self.heard_others = links.others, links.real
        if self.mode == "exact_once":
            self.evidence = np.zeros((self.n, self.n, self.c))  # [holder, originator, cell]
            self.evidence_step = np.full((self.n, self.n), NEVER, dtype=np.int64)

    @property
    def P(self) -> np.ndarray:
        return probability(self.L)

    def links(self, heard: np.ndarray) -> Links:
        """The tables of this hearing pattern, built on its first step (at most 64 kept: small teams
        cycle through a few patterns, large ones rarely repeat one)."""
        key = heard.tobytes()
        links = self._links.get(key)
        if links is None:
            if len(self._links) >= 64:
                self._links.clear()
            links = self._links[key] = Links(heard)
        return links

    def update(self, q: np.ndarray, observed: np.ndarray, heard: np.ndarray, step: int) -> None:
        """One step: own observations (Rule 1), then one round of sharing with who was heard."""
        self.stamp[observed] = step  # Rule 1
        # The heard others of each AUV, padded with itself; the observation layer reuses the table.
        links = self.links(heard)
        others = links.others
        self.heard_others = others, links.real
        if self.mode == "consensus":
            self._consensus(q, heard, links)
        elif self.n <= DENSE_SUM_UP_TO:  # small teams: whole arrays beat the bookkeeping
            self._exact_once_dense(q, observed, heard, step)
        else:
            self._exact_once(q, observed, heard, step)
        # Rule 2: the newest stamp among the neighbours that took part (a padded slot is i itself)
        if others.shape[1]:
            self.stamp = _newest_stamps(self.stamp, others)

    def _consensus(self, q: np.ndarray, heard: np.ndarray, links: Links) -> None:
        # formula 13 (own increment included, i in N_i), then formula 14 with Rule 3 (on the stamps
        # after Rule 1; w_ij = 1/N off the diagonal), then the clamp, in one compiled pass
        self.L = _consensus_step(self.L, heard_sum(heard, q, links.weights), self.stamp, links.others, 1.0 / self.n, float(self.l_max))

    def _exact_once_dense(self, q: np.ndarray, observed: np.ndarray, heard: np.ndarray, step: int) -> None:
        """_exact_once over every (holder, originator) pair at once: (N x N x cells) per step,
        compiled (_exact_once_dense_step: the numpy form's operations, in its order)."""
        self.L, self.evidence, self.evidence_step = _exact_once_dense_step(self.L, self.evidence, self.evidence_step, q, observed, heard, step, float(self.l_max))

    def _exact_once(self, q: np.ndarray, observed: np.ndarray, heard: np.ndarray, step: int) -> None:
        n, own = self.n, self._own
        sensed = observed.any(axis=1)
        self.evidence_step[own, own] = np.where(sensed, step, self.evidence_step[own, own])
        # For every (holder i, originator o): the heard neighbour holding o's newest sum.
        offered = np.where(heard[:, :, None], self.evidence_step[None, :, :], NEVER - 1)  # [i, j, o]
        source = offered.argmax(axis=1)  # [i, o]
        self.evidence_step = self.evidence_step[source, own[None, :]]
        # Only the sums that change: taken from a neighbour, or an originator's own that grew. The
        # unclamped running sums only de-duplicate ...
        holder, origin = np.nonzero((source != own[:, None]) | np.eye(n, dtype=bool))  # by holder, then originator
        src = source[holder, origin]
        held = self.evidence[holder, origin]
        new = self.evidence[src, origin]
        grew = src == origin  # the originator's own sum, which takes this step's increments
        new[grew] += q[origin[grew]]
        self.evidence[holder, origin] = new
        # ... the map takes only what is new to it (summed over originators in ascending order), and
        # is clamped as state (SPEC §3), so a saturated belief can still be revised by contrary evidence.
        changed = np.zeros((n, n), dtype=bool)
        changed[holder, origin] = True
        rank = np.cumsum(changed, axis=1) - 1  # slot of each changed sum in its holder's row
        change = np.zeros((n, int(rank[:, -1].max()) + 1, self.c))
        change[holder, rank[holder, origin]] = new - held
        fresh = change.sum(axis=1)  # in slot order, as the dense sum over originators
        self.L = _clamp(self.L + fresh, self.l_max)


# --- formula 14 and Rule 2 over the heard links, compiled: (links x cells) work without the
# (N, K, C) temporaries that cost 80 MB a step for 32 AUVs on 10,000 cells; each sum in the
# order the numpy form took (over the K slots in turn), so the maps are the same bits --------
@numba.njit(cache=True, nogil=True)
def _mix(L, stamp, others, weight):  # pragma: no cover - compiled
    """L_i + sum over i's slots k of weight * (differ * (L_o - L_i)), o = others[i, k] (a padded
    slot is i itself: a zero term, added as the numpy form added it)."""
    n, k = others.shape
    c = L.shape[1]
    out = np.empty_like(L)
    total = np.empty(c)
    for i in range(n):
        for slot in range(k):  # slot by slot over the cells: each cell's sum in slot order
            o = others[i, slot]
            for cell in range(c):
                term = (L[o, cell] - L[i, cell]) * (1.0 if stamp[o, cell] != stamp[i, cell] else 0.0) * weight
                total[cell] = term if slot == 0 else total[cell] + term
        for cell in range(c):
            out[i, cell] = L[i, cell] + total[cell]
    return out


@numba.njit(cache=True, nogil=True)
def _consensus_step(L_prev, increments, stamp, others, weight, l_max):  # pragma: no cover - compiled
    """_clamp(_mix(L_prev + increments, ...)), or without _mix when no AUV heard another: the
    same operations cell by cell (the clamp as np.maximum then np.minimum, NaN kept)."""
    n, k = others.shape
    c = L_prev.shape[1]
    L = L_prev + increments
    out = _mix(L, stamp, others, weight) if k else L
    low = -l_max
    for i in range(n):
        for cell in range(c):
            v = out[i, cell]
            v = low if v < low else v
            out[i, cell] = l_max if v > l_max else v
    return out


@numba.njit(cache=True, nogil=True)
def _exact_once_dense_step(L, evidence, evidence_step, q, observed, heard, step, l_max):  # pragma: no cover - compiled
    """The dense exact_once step as numpy took it: each AUV's own sum (the diagonal) takes its
    increments and, if it sensed, the step; each holder i takes for originator o the sum of the
    first heard j holding o's newest (argmax over j of evidence_step[j, o], NEVER - 1 where not
    heard); the map adds Σ_o (new - held) (numpy's sum over axis 1: o after o, from o = 0) and is
    clamped. Returns the new map, sums and steps (the `evidence_step` passed in takes the own
    steps in place, as the numpy form's did)."""
    n, c = q.shape
    for i in range(n):
        for cell in range(c):
            if observed[i, cell]:
                evidence_step[i, i] = step
                break
    new = np.empty_like(evidence)
    new_step = np.empty_like(evidence_step)
    for i in range(n):
        for o in range(n):
            best, source = NEVER - 1, 0
            for j in range(n):
                offered = evidence_step[j, o] if heard[i, j] else NEVER - 1
                if offered > best or j == 0:
                    best, source = offered, j
            new_step[i, o] = evidence_step[source, o]
            if source == o:
                for cell in range(c):
                    new[i, o, cell] = evidence[o, o, cell] + q[o, cell]
            else:
                for cell in range(c):
                    new[i, o, cell] = evidence[source, o, cell]
    out = np.empty_like(L)
    low = -l_max
    for i in range(n):
        for cell in range(c):
            fresh = new[i, 0, cell] - evidence[i, 0, cell]
            for o in range(1, n):
                fresh += new[i, o, cell] - evidence[i, o, cell]
            v = L[i, cell] + fresh
            v = low if v < low else v
            out[i, cell] = l_max if v > l_max else v
    return out, new, new_step


@numba.njit(cache=True, nogil=True)
def _newest_stamps(stamp, others):  # pragma: no cover - compiled
    """Rule 2: each AUV's stamp per cell, or a slot's newer one."""
    n, k = others.shape
    out = stamp.copy()
    for i in range(n):
        for slot in range(k):
            o = others[i, slot]
            for cell in range(stamp.shape[1]):
                out[i, cell] = max(out[i, cell], stamp[o, cell])
    return out
