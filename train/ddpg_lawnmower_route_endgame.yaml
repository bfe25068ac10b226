# train/ddpg_lawnmower_route_pass.yaml with the endgame on the route channel too
# (observation.route_endgame: reacquire): once an AUV's lanes are flown, the route shows the line to
# the cell the teacher's re-acquisition goes for, instead of nothing. 4,000 RL steps.
#   acsla train ddpg --config train/ddpg_lawnmower_route_endgame.yaml   # 16 min on 2 processes
# Result (docs/learning.md, session 17): level with route_pass on the training setting, 0.89x greedy
# with 16 AUVs, far slower with 3 and 4 AUVs from the (8, 8) start; not shipped.
seed: 0
env:
  scenario: paper
  overrides: {"episode.k_max": 300, "fusion.mode": exact_once, "reward.credit": own, "reward.beta_eta": 1.0, "observation.route": true, "observation.route_switch": pass, "planners.lawnmower_switch": pass, "observation.route_endgame": reacquire}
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
  noise_steps: 2000
  warmup: 1000
  updates_per_step: 1
  n_step: 5
  saturation_penalty: 0.01
  actor_delay: 1500
  actor_every: 1
teacher:
  policy: lawnmower
  steps: 1500
  pretrain_updates: 3000
  batch: 16
  weight: 2.5
  lr: 1.0e-3
  dagger: true
run:
  total_steps: 4000
  log_every: 50
  eval_every: 500
  eval_episodes: 8
  eval_baselines: [lawnmower, greedy]
  checkpoint_every: 500
  keep_policies: true
  out: runs/ddpg_lawnmower_route_endgame
  logger: csv
