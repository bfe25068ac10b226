# ACSLA-DDPG learning from the greedy planner (beyond the paper; acsla/learning/teacher.py,
# docs/learning.md): train/ddpg_tuned.yaml's settings, plus 1,500 steps x 4 scenarios of greedy
# demonstrations (its turns unsnapped: DDPG's actions are continuous), 2,000 pretraining updates
# (the critic learns their values, the actor clones the turns), then 3,000 RL steps that keep the
# cloning term on 16 demonstrations per batch and, as the planner labels every state the team
# visits (teacher.dagger), on the replayed transitions too. Little exploration noise.
#   acsla train ddpg --config train/ddpg_teacher.yaml
seed: 0
env:
  scenario: paper
  overrides: {"episode.k_max": 300, "fusion.mode": exact_once, "reward.credit": own, "reward.beta_eta": 1.0}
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
teacher:
  policy: greedy
  steps: 1500
  pretrain_updates: 2000
  batch: 16
  weight: 2.5
  lr: 1.0e-3
  dagger: true
run:
  total_steps: 3000
  log_every: 50
  eval_every: 500
  eval_episodes: 4
  eval_baselines: [lawnmower, greedy]
  checkpoint_every: 1000
  out: runs/ddpg_teacher
  logger: csv
