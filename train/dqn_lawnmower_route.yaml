# The DQN counterpart of train/ddpg_lawnmower_route.yaml, for Fig. 6 (DQN against DDPG on one
# recipe; docs/learning.md): train/dqn_dagger.yaml with the lawnmower as teacher (its turns snapped
# to the 7 discrete ones) and the survey plan in the observation (observation.route). Every
# checkpoint's policy is kept (runs/dqn_lawnmower_route/policies/) for the pick on held-out seeds.
#   acsla train dqn --config train/dqn_lawnmower_route.yaml
seed: 0
env:
  scenario: paper
  overrides: {"episode.k_max": 300, "fusion.mode": exact_once, "reward.credit": own, "reward.beta_eta": 1.0, "observation.route": true}
  num_envs: 4
  num_actions: 7
  processes: 1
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
  steps: 1500
  pretrain_updates: 3000
  batch: 16
  loss: cross_entropy
  margin: 0.8
  weight: 1.0
  lr: 1.0e-3
  dagger: true
run:
  total_steps: 6000
  log_every: 50
  eval_every: 500
  eval_episodes: 8
  eval_baselines: [lawnmower, greedy]
  checkpoint_every: 500
  keep_policies: true
  out: runs/dqn_lawnmower_route
  logger: csv
