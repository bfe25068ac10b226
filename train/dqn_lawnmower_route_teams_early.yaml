# The DQN counterpart of train/ddpg_lawnmower_route_teams_early.yaml, for Fig. 6 (DQN against
# DDPG on one recipe; docs/learning.md session 20): the same scenario overrides, the same six
# variants (4 AUVs from the paper's start; 4, 2, 6, 10 and 12 from (8, 8)), the same teacher
# (the lawnmower on rows, holes first and early, meet_owners; its turns snapped to the 7 discrete
# ones) with DAgger, and the hyper-parameters of train/dqn_lawnmower_route.yaml.
#   acsla train dqn --config train/dqn_lawnmower_route_teams_early.yaml
seed: 0
env:
  scenario: paper
  overrides: {"episode.k_max": 300, "fusion.mode": exact_once, "reward.credit": own, "reward.beta_eta": 1.0, "observation.route": true, "observation.route_switch": pass, "planners.lawnmower_switch": pass, "observation.route_endgame": reacquire, "planners.lane_split": rows, "planners.lawnmower_holes_first": true, "planners.lawnmower_holes_early": true, "planners.lawnmower_gather": meet_owners}
  variants:  # the first is the periodic evaluation's (the paper's start, 4 AUVs)
    - {"team.num_auvs": 4}
    - {"team.num_auvs": 4, "team.start.centre": [8, 8], "team.start.within_communication": false}
    - {"team.num_auvs": 2, "team.start.centre": [8, 8], "team.start.within_communication": false}
    - {"team.num_auvs": 6, "team.start.centre": [8, 8], "team.start.within_communication": false}
    - {"team.num_auvs": 10, "team.start.centre": [8, 8], "team.start.within_communication": false}
    - {"team.num_auvs": 12, "team.start.centre": [8, 8], "team.start.within_communication": false}
  num_envs: 4
  num_actions: 7
  processes: 2
sasf:
  learner: 0
  sync_every: 250
  others_epsilon: 0.0
  train_on: team
net:
  map_channels: [8, 16, 16]
  coop_channels: [8]
  hidden: 128
  ego_channels: [16, 32, 32]
dqn:
  gamma: 0.97
  lr: 2.5e-4
  buffer: 40000
  batch: 64
  epsilon_start: 0.1
  epsilon_end: 0.02
  epsilon_steps: 2000
  target_update: 1000
  double: true
  warmup: 1000
  updates_per_step: 1
  n_step: 5
teacher:
  policy: lawnmower
  steps: 300  # per variant: 300 x 4 scenarios x 38 AUVs = 45,600 demonstrations
  pretrain_updates: 3000
  batch: 16
  loss: cross_entropy
  margin: 0.8
  weight: 1.0
  lr: 1.0e-3
  dagger: true
run:
  total_steps: 6000
  log_every: 60
  eval_every: 500
  eval_episodes: 8
  eval_baselines: [lawnmower, greedy]
  checkpoint_every: 500
  keep_policies: true
  out: runs/dqn_lawnmower_route_teams_early
  logger: csv
