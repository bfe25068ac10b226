# ACSLA-DDPG as trained for docs/learning.md: the SASF actor-critic plus the same changes as
# train/dqn_tuned.yaml and a saturation penalty on the pre-tanh action. 15,000 env steps x 4 scenarios.
# acsla train ddpg --config train/ddpg_tuned.yaml
seed: 0
env:
  scenario: paper
  overrides: {"episode.k_max": 300, "fusion.mode": exact_once, "reward.credit": own, "reward.beta_eta": 1.0}
  num_envs: 4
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
  noise_start: 0.6
  noise_end: 0.1
  noise_steps: 6000
  warmup: 1000
  updates_per_step: 1
  n_step: 5
  saturation_penalty: 0.01
run:
  total_steps: 15000
  log_every: 100
  eval_every: 5000
  eval_episodes: 4
  eval_baselines: [lawnmower]
  checkpoint_every: 2500
  out: runs/ddpg_tuned
  logger: csv
