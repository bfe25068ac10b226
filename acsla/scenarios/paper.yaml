# The paper's setting (SPEC §1-2): a 25 m x 25 m region of 1 m cells over a sloping, ridged bottom
# 5-15 m deep; four AUVs start in a tight cluster near the south-west corner.
seed: 0
region:
  size: [25.0, 25.0]
  cells: [25, 25]
seabed:
  heightmap: seabed/slope_ridges.npy
  depth_range: [5.0, 15.0]
  clearance: 1.0
obstacles: []
targets:
  count: 3
  half_size: [0.3, 0.3, 0.15]
team:
  num_auvs: 4
  start:
    positions: null
    centre: [6.0, 6.0]
    spacing: 2.5
    heading_deg: 45.0
    jitter: 0.0
    within_communication: true
  speed: 0.5
  max_turn_deg: 30.0
  depth: 2.0
  sensing_radius: 6.0
  communication_radius: 8.0
  avoidance_radius: 2.0
  boundary_margin: 3.0
sonar:
  d_min: 4.0
  d_max: 15.0
  k1: 0.01
  k2: 0.01
  p_d_best: 0.95
  p_f_best: 0.05
  cone_half_angle_deg: 60.0
  occlusion_tolerance: 0.05
physics:
  preset: fast        # or reference: today's implicitfast at 10 ms (acsla/scenario.py PHYSICS_PRESETS)
  water_density: 1025.0
  water_viscosity: 0.0009
autopilot:
  depth_gain: 0.5
  max_heave_rate: 0.3
  depth_hold: true
mission:
  waypoints: null
  lane_spacing: 5.0
  acceptance_radius: 1.0
  lookahead: 2.0
belief:
  prior: 0.5
  p_plus: 0.99
  p_minus: 0.01
  l_max: 9.210340371976184   # ln 1e4
  rock_cells: empty          # cells under a charted rock start decided empty (prior: P_0 there too, never decided)
fusion:
  mode: consensus            # or exact_once
  link_loss: 0.0
  dropouts: []               # e.g. [{auv: 2, step: 150}]
episode:
  k_max: 1000
reward:
  beta1: 1.0
  beta2: 2.0
  beta3: 2.0
  beta4: 0.05
  beta5: 0.5
  beta6: 0.01
  beta7: 5.0
  gamma1: 0.5
  gamma2: 0.25
  k1: 200
  k2: 400
  beta_eta: 0.5
  collision_floor: 0.5       # m; closer pairs count as this close in 1/d^2
  credit: team               # r_s from the fused map (team) or from the AUV's own scan (own)
observation:
  position_sigma: 1.0
  neighbour_sigma: 1.0
  ego_cells: 25              # egocentric view (beyond the paper): 25 x 25 cells
  ego_resolution: 2.0        # m per view cell
  route: false               # beyond the paper: the AUV's own lawnmower lanes ahead as a fifth ego channel
planners:
  separation_radius: 3.0
  separation_gain: 2.0
  random_turn_probability: 0.1
  lane_quality: 0.8
  lane_overlap: 0.9
  coverage_arrive: 1.0
  greedy_horizon: 3
  greedy_candidates: 7
  greedy_min_gain: 0.05
  lawnmower_reacquire: true  # once its lanes are flown an AUV goes over the cells still undecided
  lookahead_horizon: 4       # the lookahead planner (docs/planners.md): steps per two-turn sequence
  lookahead_candidates: 7
  lookahead_min_value: 1.0   # log-odds; below this it heads for the frontier
  lookahead_cluster_radius: 3.0
  lookahead_team_need: false
  lookahead_swap_goals: false
  lookahead_courier: true
