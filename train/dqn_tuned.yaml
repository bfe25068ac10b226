# ACSLA-DQN as trained for docs/learning.md: the paper's dueling DQN with SASF plus what short
# training on 2 CPU cores needed (the egocentric view, 5-step targets, every AUV's transitions, own-scan
# credit, beta_eta = 1). 25,000 env steps x 4 scenarios: about 45 min here. acsla train dqn --config train/dqn_tuned.yaml
seed: 0
env:
  scenario: paper
  overrides: {"episode.k_max": 300, "fusion.mode": exact_once, "reward.credit": own, "reward.beta_eta": 1.0}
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
  epsilon_start: 1.0
  epsilon_end: 0.05
  epsilon_steps: 10000
  target_update: 1000
  double: true
  warmup: 1000
  updates_per_step: 1
  n_step: 5
run:
  total_steps: 25000
  log_every: 100
  eval_every: 5000
  eval_episodes: 4
  eval_baselines: [lawnmower]
  checkpoint_every: 2500
  out: runs/dqn_tuned
  logger: csv
