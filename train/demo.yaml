# The README's main job (acsla demo): a DQN run that starts from the greedy planner's demonstrations.
# A smaller search (k_max 300, exact-once sharing so that episodes end), and the changes beyond the
# paper that make short training work (docs/learning.md): the egocentric view, 5-step targets,
# every AUV's transitions in the replay, own-scan credit for r_s, beta_eta = 1, and 500 steps x 4
# scenarios of greedy demonstrations with 1,000 pretraining updates (TD + cross-entropy) before RL.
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
  epsilon_steps: 500
  target_update: 1000
  double: true
  warmup: 1000
  updates_per_step: 1
  n_step: 5
teacher:
  policy: greedy
  steps: 500
  pretrain_updates: 1000
  batch: 16
  loss: cross_entropy
  lr: 1.0e-3
run:
  total_steps: 1000
  log_every: 50
  eval_every: 500
  eval_episodes: 2
  eval_baselines: [lawnmower, greedy]
  checkpoint_every: 1000
  out: runs/demo/train
  logger: csv
