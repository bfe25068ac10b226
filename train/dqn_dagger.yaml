# ACSLA-DQN learning from the greedy planner, DQfD + DAgger (acsla/learning/teacher.py,
# docs/learning.md): train/dqn_teacher.yaml, and during RL the planner also labels every state the
# team visits (teacher.dagger), so the supervised term covers the states the network's own flying
# reaches (the endgame it came to differently, AUVs closing in), not only the demonstrated ones.
#   acsla train dqn --config train/dqn_dagger.yaml
seed: 0
env:
  scenario: paper
  overrides: {"episode.k_max": 300, "fusion.mode": exact_once, "reward.credit": own, "reward.beta_eta": 1.0}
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
  policy: greedy
  steps: 1500
  pretrain_updates: 2000
  batch: 16
  loss: cross_entropy
  margin: 0.8
  weight: 1.0
  lr: 1.0e-3
  dagger: true
run:
  total_steps: 3000
  log_every: 50
  eval_every: 500
  eval_episodes: 4
  eval_baselines: [lawnmower, greedy]
  checkpoint_every: 1000
  out: runs/dqn_dagger
  logger: csv
