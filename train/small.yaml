# A few minutes of DQN on the small scenario (acsla/scenarios/small.yaml): the configuration of the
# reward ablation (train/ablate_rewards.py), and of the tests that short training from demonstrations
# beats random search (tests/test_training.py: BEATS_RANDOM) and that pretraining on them works.
seed: 0
env:
  scenario: small
  overrides: {}
  num_envs: 2
  num_actions: 5
sasf:
  sync_every: 100
  train_on: team
net:
  map_channels: [4, 8]
  coop_channels: [4]
  hidden: 64
  ego_channels: [8, 16]
dqn:
  gamma: 0.95
  lr: 1.0e-3
  buffer: 5000
  batch: 32
  epsilon_steps: 600
  epsilon_end: 0.05
  target_update: 200
  warmup: 100
  n_step: 3
run:
  total_steps: 1200
  log_every: 100
  eval_every: 1000000000
  eval_episodes: 1
  checkpoint_every: 1200
  out: runs/small
