# train/ddpg_lawnmower_route_teams.yaml with the teacher's endgame of docs/generalisation.md
# session 19: the holes behind the lanes taken early and the team meeting, each disagreement
# flown by the AUV whose map holds it (planners.lawnmower_holes_early, lawnmower_gather:
# meet_owners; the route channel shows the same goals). 2, 4, 6, 10 and 12 AUVs at once.
#   acsla train ddpg --config train/ddpg_lawnmower_route_teams_early.yaml   # about 20 min on 2 processes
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
  processes: 2
sasf:
  learner: 0
  sync_every: 250
  others_noise: 0.0
  train_on: team
net:
  map_channels: [8, 16, 16]
  coop_channels: [8]
  hidden: 128
  ego_channels: [16, 32, 32]
ddpg:
  gamma: 0.97
  actor_lr: 1.0e-4
  critic_lr: 5.0e-4
  buffer: 40000
  batch: 64
  tau: 0.005
  noise_start: 0.15
  noise_end: 0.05
  noise_steps: 3000
  warmup: 1000
  updates_per_step: 1
  n_step: 5
  saturation_penalty: 0.01
  actor_delay: 1500
  actor_every: 1
teacher:
  policy: lawnmower
  steps: 300  # per variant: 300 x 4 scenarios x 38 AUVs = 45,600 demonstrations
  pretrain_updates: 3000
  batch: 16
  weight: 2.5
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
  out: runs/ddpg_lawnmower_route_teams_early
  logger: csv
