"""The cooperative search as a dm_control task: `acsla.make_env(...)` returns a dm_env.Environment.

Per decision step: the action (one heading change per AUV) goes to the autopilot; the physics runs
its substeps; the sonar scans; each AUV's map takes its own increments and one round of fusion;
then reward, observation and termination. The episode ends when every cell of the team map is
decided (terminal, discount 0) or at k_max (truncation, discount 1).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs

from acsla import reward as R
from acsla.belief import LogOddsCells, log_odds, scan_increments
from acsla.fusion import TeamBelief, neighbours
from acsla.grid import cells_clear_of
from acsla.metrics import EpisodeMetrics, all_decided, team_map
from acsla.lanes import legs_ahead, reacquisition_goals, survey_guide
from acsla.observation import ObservationBuilder, RouteView
from acsla.scenario import Scenario, load_scenario
from acsla.simulation import World
from acsla.sonar import SonarScan, detection_probabilities


_TERM_ROW = {name: k for k, name in enumerate(R.TERMS)}


@dataclass(frozen=True)
class TeamView:
    """What a planner may know about the team at a decision step (the policies' input)."""

    step: int
    positions: np.ndarray  # (N, 3)
    headings: np.ndarray  # (N,)
    sonars: np.ndarray  # (N, 3) sonar positions (a planner predicts footprints from them)
    active: np.ndarray  # (N,) bool
    L: np.ndarray  # (N, C) fused log-odds maps
    P: np.ndarray  # (N, C)
    observation: dict[str, np.ndarray]


def prior_log_odds(scenario: Scenario) -> np.ndarray:
    """Every cell's starting log-odds: P_{g,0}, or decided empty under a charted rock
    (belief.rock_cells)."""
    b, cells = scenario.belief, scenario.region.num_cells
    L0 = np.full(cells, float(log_odds(b.prior)))
    if b.rock_cells == "empty":
        covered = np.ones(cells, dtype=bool)
        covered[cells_clear_of(scenario.region, scenario.obstacles)] = False
        L0[covered] = b.l_max  # L is the log-odds of absence (SPEC §3): as sure of empty as a map gets
    return L0


class CooperativeSearch(base.Task):
    """SPEC §3-§8 on top of the world layer."""

    def __init__(self, scenario: Scenario, seed: int | None = None):
        super().__init__(random=None)
        self.scenario = scenario
        self.world = World(scenario, seed=seed)
        self.num_auvs = scenario.team.num_auvs
        self.num_cells = scenario.region.num_cells
        b = scenario.belief
        self.belief = TeamBelief(self.num_auvs, self.num_cells, scenario.fusion.mode, b.l_max, prior_log_odds(scenario))
        obs = scenario.observation
        route = RouteView(obs.route_length, obs.route_width, obs.route_fade) if obs.route else None
        self.observer = ObservationBuilder(scenario.region.cells, scenario.region.cell_size, scenario.team.communication_radius, obs.position_sigma, obs.neighbour_sigma, obs.ego_cells, obs.ego_resolution, (b.p_minus, b.p_plus), route)
        self.survey = None  # the lawnmower's guide, flown alongside for observation.route
        self._route: tuple[int, tuple[np.ndarray, np.ndarray]] | None = None  # (step, route ahead)
        self._dropouts: dict[int, list[int]] = {}  # step -> the AUVs failing before it
        for d in scenario.fusion.dropouts:
            self._dropouts.setdefault(d.step, []).append(d.auv)
        # P and η's terms of the fused maps (and of the own-scan maps, if credited), per cell,
        # recomputed where a map changed: one call per step shared by reward, metrics, observation
        beta_eta = scenario.reward.beta_eta  # R.uncertainty_cells' β_η
        self._fused_cells, self._own_cells = LogOddsCells(True, beta_eta), LogOddsCells(False, beta_eta)
        weights = R.weights(scenario.reward)
        self._weights = np.array([[weights[name]] for name in R.TERMS])  # (terms, 1), R.TERMS order
        self._reset_state()
        self.reseed(scenario.seed if seed is None else seed)

    def reseed(self, seed: int) -> None:
        """The next episode (the next reset) is the one this seed names, whoever resets."""
        self.world.seed(seed)

    # --- dm_control hooks ---------------------------------------------------------------------
    def initialize_episode(self, physics) -> None:
        self.world.reset()
        self._reset_state()
        if self.scenario.observation.route:  # the lanes depend on the episode's seabed and depth
            _, self.survey = survey_guide(self.scenario, self.world.seabed, physics.sonar_origins(), self.scenario.observation.route_switch == "pass")
        self._route = None

    def _reset_state(self) -> None:
        self.belief.reset()
        self.step = 0
        self.done = False
        self.truncated = False
        self.last_scan: SonarScan | None = None
        self.heard = np.eye(self.num_auvs, dtype=bool)
        self.P, self._eta_cells = self._fused_cells(self.belief.L)
        self.eta = R.mean_over_cells(self._eta_cells)
        self.raw_terms = {name: np.zeros(self.num_auvs) for name in R.TERMS}
        self.reward_terms = dict(self.raw_terms)
        self._reward = np.zeros(self.num_auvs)
        self.metrics = EpisodeMetrics(self.world.target_cells.copy(), self.scenario.belief.p_plus, self.scenario.team.avoidance_radius)

    def before_step(self, action, physics) -> None:
        action = np.asarray(action, dtype=float).reshape(-1)
        if action.shape != (self.num_auvs,) or not np.isfinite(action).all():
            raise ValueError(f"action must be {self.num_auvs} finite heading changes (rad), got {np.asarray(action).shape}")
        for auv in self._dropouts.get(self.step, ()):
            self.world.fail(auv)
        self.world.begin_step(action)

    def after_step(self, physics) -> None:
        """The search layer's step, in parts (the benchmark times each): belief, fusion, metrics,
        reward. The world's positions and pair distances are read once and shared by all."""
        self.step += 1
        scan = self.last_scan = self.world.end_step()
        positions = physics.auv_positions()
        distances = R.pair_distances(positions)
        active = self.world.active
        q, observed, own = self._sense(scan)
        P_prev = self.P
        self._fuse(q, observed, positions, distances, active)
        self._score(distances, active)
        self._rewards(P_prev, self.P, own, distances, active)

    def _sense(self, scan: SonarScan) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Each AUV's increments and, if the reward credits them, its map after its own scan only."""
        q, observed = scan_increments(scan, self.num_auvs, self.num_cells)
        l_max = self.scenario.belief.l_max
        own = np.clip(self.belief.L + q, -l_max, l_max) if self.scenario.reward.credit == "own" else None
        return q, observed, own

    def _fuse(self, q: np.ndarray, observed: np.ndarray, positions: np.ndarray, distances: np.ndarray, active: np.ndarray) -> None:
        sc = self.scenario
        self.heard = neighbours(positions, sc.team.communication_radius, active, sc.fusion.link_loss, self.world.comms_rng, distances)
        self.belief.update(q, observed, self.heard, self.step)
        # The maps' P, once per step (reward, observation and planners share it; read-only)
        self.P, self._eta_cells = self._fused_cells(self.belief.L)

    def _score(self, distances: np.ndarray, active: np.ndarray) -> None:
        """Metrics and termination, on the team map."""
        sc = self.scenario
        P_bar = team_map(self.P, active)
        self.metrics.record(self.step, P_bar, distances)
        self.done = all_decided(P_bar, sc.belief.p_plus, sc.belief.p_minus)
        self.truncated = not self.done and self.step >= sc.episode.k_max

    def _rewards(self, P_prev: np.ndarray, P: np.ndarray, own: np.ndarray | None, distances: np.ndarray, active: np.ndarray) -> None:
        sc, n = self.scenario, self.num_auvs
        eta = R.mean_over_cells(self._eta_cells)  # R.uncertainty of the fused maps
        credited = eta if sc.reward.credit == "team" else R.mean_over_cells(self._own_cells(own)[0])
        raw = np.zeros((len(R.TERMS), n))  # one row per term, R.TERMS order
        row = _TERM_ROW
        # declare, dispersion, uncertainty and (when no pair is near) collision, in one pass
        if R.step_terms(raw, row["declare"], row["dispersion"], row["uncertainty"], row["collision"], P_prev, P, sc.belief.p_plus, distances, sc.team.communication_radius, sc.team.avoidance_radius, active, self.eta, credited):
            raw[row["collision"]] = R.collision(distances, sc.team.avoidance_radius, sc.reward.collision_floor)
        if self.done or self.truncated:
            raw[row["all_found"]], raw[row["missed"]] = R.end_of_search(P, self.world.target_cells, sc.belief.p_plus)
            raw[row["time"]] = R.time_bonus(self.step, sc.episode.k_max, sc.reward)
        weighed, self._reward = R.weigh_rows(self._weights, raw, active)  # a failed AUV's terms zeroed, then R.weigh and the sum, term by term in R.TERMS order
        self.eta = eta
        self.raw_terms = dict(zip(R.TERMS, raw))
        self.reward_terms = dict(zip(R.TERMS, weighed))

    def get_reward(self, physics) -> np.ndarray:
        return self._reward.copy()

    def get_termination(self, physics):
        """The task decides both endings (the env has no time limit of its own): decided -> terminal
        (discount 0); k_max -> truncation (discount 1)."""
        if self.done:
            return 0.0
        return 1.0 if self.truncated else None

    def get_observation(self, physics) -> dict[str, np.ndarray]:
        positions = physics.auv_positions()
        headings = physics.auv_headings()
        return self.observer.build(self.P, positions, headings, self.heard, self.belief.heard_others, self._route_ahead(positions, headings))

    def _route_ahead(self, positions: np.ndarray, headings: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Each AUV's lanes ahead (observation.route), the guide advanced once per decision step
        as the lawnmower advances its own; once its lanes are flown (if it then re-acquires)
        nothing, or with observation.route_endgame reacquire the line to the cell the lawnmower's
        re-acquisition would go for; nothing for a failed AUV."""
        if self.survey is None:
            return None
        if self._route is None or self._route[0] != self.step:
            o = self.scenario.observation
            xy = positions[:, :2]
            vertices, real = self.survey.ahead(self.survey.aim_points(xy), o.route_length)
            endgame = self.world.active & (self.survey.laps > 0) & self.scenario.planners.lawnmower_reacquire
            real &= (self.world.active & ~endgame)[:, None]
            if o.route_endgame == "reacquire" and endgame.any():
                still = np.flatnonzero(self.world.active & (self.survey.laps == 0))
                ahead = legs_ahead(self.survey, positions, still) if still.size and self.scenario.planners.lawnmower_holes_early else None
                goals = reacquisition_goals(self.scenario, self.world.sonar.cell_xy, self.P, positions, headings, self.world.active, np.flatnonzero(endgame), ahead)
                vertices[endgame, 0] = xy[endgame]
                vertices[endgame, 1:] = goals[endgame][:, None]
                real[endgame, :2] = True
            self._route = (self.step, (vertices, real))
        return self._route[1]

    def action_spec(self, physics) -> specs.BoundedArray:
        theta = self.scenario.team.max_turn
        return specs.BoundedArray((self.num_auvs,), float, -theta, theta, name="heading_change")

    def observation_spec(self, physics) -> dict[str, specs.Array]:
        n, (nx, ny) = self.num_auvs, self.scenario.region.cells
        m = self.observer.cooperation_shape
        return {
            "belief": specs.BoundedArray((n, ny, nx), np.float32, 0.0, 1.0, name="belief"),
            "position": specs.BoundedArray((n, ny, nx), np.float32, 0.0, 1.0, name="position"),
            "cooperation": specs.BoundedArray((n, *m), np.float32, 0.0, np.inf, name="cooperation"),
            "heading": specs.BoundedArray((n, 2), np.float32, -1.0, 1.0, name="heading"),
            "ego": specs.BoundedArray((n, *self.observer.ego_shape), np.float32, 0.0, np.inf, name="ego"),
        }

    def reward_spec(self) -> specs.Array:
        return specs.Array((self.num_auvs,), float, name="reward")

    # --- for planners, videos and evaluation ----------------------------------------------------
    def fly(self, action: np.ndarray, pauses: int = 1, on_pause: Callable[[], None] | None = None) -> None:
        """One decision step as control.Environment.step runs it, with pauses inside the physics
        for a video's frames."""
        physics = self.world.physics
        self.before_step(action, physics)
        self.world.run_physics(pauses, on_pause)
        self.after_step(physics)

    def view(self, observation: dict[str, np.ndarray] | None = None) -> TeamView:
        physics = self.world.physics
        return TeamView(self.step, physics.auv_positions(), physics.auv_headings(), physics.sonar_origins(), self.world.active.copy(), self.belief.L.copy(), self.P, observation or {})

    def expected_footprint(self, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The sonar model without rays, for planning: (which origin, cell, p_d, p_f) at hypothetical
        sonar positions (M, 3). Occlusion is not predicted."""
        origin, cell, ranges = self.world.sonar.footprint(positions)
        p_d, p_f = detection_probabilities(ranges, self.scenario.sonar)
        return origin, cell, p_d, p_f

    def episode_summary(self) -> dict[str, float]:
        P_bar = team_map(self.belief.P, self.world.active)
        return self.metrics.summary(self.step, self.truncated, P_bar)


class SearchEnvironment(control.Environment):
    """control.Environment with the task's per-AUV reward spec (dm_control's default is a scalar)."""

    def reward_spec(self) -> specs.Array:
        return self.task.reward_spec()


def make_env(scenario: str | Scenario = "paper", seed: int | None = None, **overrides) -> SearchEnvironment:
    """The search task as a dm_env.Environment (one decision step per env step)."""
    scenario = load_scenario(scenario, overrides)
    task = CooperativeSearch(scenario, seed=seed)
    return SearchEnvironment(task.world.physics, task, n_sub_steps=scenario.physics.substeps)
