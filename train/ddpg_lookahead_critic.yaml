# train/ddpg_lookahead.yaml with a delayed actor (issue #8/16; docs/learning.md): for the first
# 1,500 RL steps only the critic learns, the actor stays the pretrained one; then both learn as in
# ddpg_lookahead.yaml. The first lookahead planner (courier off) teaches, as it taught
# ddpg_lookahead, so pretraining gives the same policy (docs/models/acsla_ddpg_lookahead.pt).
# One process; 8 evaluation episodes; checkpoints every 500 steps.
#   acsla train ddpg --config train/ddpg_lookahead_critic.yaml
#
# ddpg_lookahead.yaml's own header:
# ACSLA-DDPG learning from the lookahead planner (beyond the paper; docs/planners.md, docs/learning.md)
# under the paper's consensus fusion, where lookahead is 0.88x greedy: train/ddpg_teacher.yaml's
# recipe (demonstrations with the planner's unsnapped turns, pretraining that clones them and fits
# the critic, RL that keeps the cloning term on demonstrations and on DAgger labels of every state
# visited), with the stronger teacher, consensus fusion, and k_max 500 (consensus searches take
# ~210-240 steps).
seed: 0
env:
  scenario: paper
  overrides: {"episode.k_max": 500, "fusion.mode": consensus, "reward.credit": own, "reward.beta_eta": 1.0, "planners.lookahead_courier": false}
  num_envs: 4
  processes: 1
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
  policy: lookahead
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
  eval_episodes: 8
  eval_baselines: [lawnmower, greedy, lookahead]
  checkpoint_every: 500
  out: runs/ddpg_lookahead_critic
  logger: csv
