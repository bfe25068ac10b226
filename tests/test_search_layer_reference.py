"""The search layer over whole episodes against its straightforward reference: every step's maps,
stamps, P, η, entropy, reward terms and observation, recomputed from the step's own inputs (scan,
hearing, positions) with the dense formulas and compared byte for byte (signed zeros included).
This pins the fast paths (link tables per hearing pattern, cell caches, framed ego maps) to the
results the plain formulas give."""
import numpy as np
import pytest
from test_fusion_tables import DenseTeam
from test_observation_paths import dense_build

from acsla import reward as R
from acsla.belief import entropy, log_odds, probability, scan_increments
from acsla.bench import scaled_scenario
from acsla.grid import pair_distances
from acsla.scenario import load_scenario
from acsla.task import make_env


def reference_rewards(task, P_prev, P, L_own, eta_prev, eta, distances, active):
    """SPEC §6's terms as first written (np.where sums, np.mean), weighted and summed as the task does."""
    sc, n = task.scenario, task.num_auvs
    credited = eta if L_own is None else np.exp(-sc.reward.beta_eta * np.abs(L_own)).mean(axis=-1)
    raw = {name: np.zeros(n) for name in R.TERMS}
    raw["declare"] = ((P >= sc.belief.p_plus) & (P_prev < sc.belief.p_plus)).sum(axis=-1).astype(float)
    others = max(int(active.sum()) - 1, 0)
    raw["dispersion"] = np.ones(n) if others == 0 else 1.0 - ((distances <= sc.team.communication_radius) & active[None, :]).sum(axis=1) / others
    near = distances < sc.team.avoidance_radius
    raw["collision"] = -np.where(near, 1.0 / np.maximum(distances, sc.reward.collision_floor) ** 2, 0.0).sum(axis=1)
    raw["uncertainty"] = (eta_prev - credited) / np.maximum(eta_prev, 1e-12)
    if task.done or task.truncated:
        raw["all_found"], raw["missed"] = R.end_of_search(P, task.world.target_cells, sc.belief.p_plus)
        raw["time"] = np.full(n, R.time_bonus(task.step, sc.episode.k_max, sc.reward))
    table = np.array([raw[name] for name in R.TERMS])
    table[:, ~active] = 0.0
    return table


SCENARIOS = {  # name -> (scenario, steps)
    "consensus": (lambda: load_scenario("paper", {"fusion.mode": "consensus"}), 150),
    "exact_once, lossy links, a dropout, own credit": (lambda: load_scenario("paper", {"fusion.mode": "exact_once", "fusion.link_loss": 0.3, "fusion.dropouts": [{"auv": 1, "step": 30}], "reward.credit": "own"}), 150),
    "small region: episodes end decided": (lambda: scaled_scenario(load_scenario("paper"), 3, 14.0), 250),
}


def same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("name", SCENARIOS)
def test_search_layer_matches_the_dense_reference_step_by_step(name):
    make, steps = SCENARIOS[name]
    scenario = make()
    env = make_env(scenario, seed=3)
    task = env.task
    n, c = task.num_auvs, task.num_cells
    rng = np.random.default_rng(1)
    b = scenario.belief
    fresh = lambda: DenseTeam(n, c, scenario.fusion.mode, b.l_max, float(log_odds(b.prior)))  # noqa: E731
    ts, team = env.reset(), fresh()
    P_prev, eta_prev = probability(team.L), np.exp(-scenario.reward.beta_eta * np.abs(team.L)).mean(axis=-1)
    endings = 0
    for _ in range(steps):
        L_before = team.L.copy()
        ts = env.step(rng.uniform(-scenario.team.max_turn, scenario.team.max_turn, n))
        q, observed = scan_increments(task.last_scan, n, c)
        team.update(q, observed, task.heard, task.step)
        assert same(task.belief.L, team.L) and same(task.belief.stamp, team.stamp)
        P = probability(team.L)
        eta = np.exp(-scenario.reward.beta_eta * np.abs(team.L)).mean(axis=-1)
        assert same(task.P, P) and same(task.eta, eta)
        active = task.world.active
        P_bar = P.mean(axis=0) if active.all() else P[active].mean(axis=0)
        assert same(task.metrics.entropy[-1], float(entropy(P_bar).sum()))
        physics = env.physics
        distances = pair_distances(physics.auv_positions())
        L_own = np.clip(L_before + q, -b.l_max, b.l_max) if scenario.reward.credit == "own" else None
        raw = reference_rewards(task, P_prev, P, L_own, eta_prev, eta, distances, active)
        assert all(same(task.raw_terms[term], raw[k]) for k, term in enumerate(R.TERMS))
        weighed = task._weights * raw
        assert same(ts.reward, weighed.sum(axis=0))
        expected = dense_build(task.observer, P, physics.auv_positions(), physics.auv_headings(), task.heard, scenario.observation.ego_resolution)
        assert all(same(ts.observation[key], expected[key]) for key in expected)
        P_prev, eta_prev = P, eta
        if ts.last():
            endings += 1
            ts, team = env.reset(), fresh()
            P_prev, eta_prev = probability(team.L), np.exp(-scenario.reward.beta_eta * np.abs(team.L)).mean(axis=-1)
    if name.startswith("small"):
        assert endings >= 2  # terminal steps (all decided) and resets are covered
