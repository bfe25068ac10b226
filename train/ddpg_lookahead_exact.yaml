# train/ddpg_lookahead_critic.yaml under exact-once sharing (issue #16; docs/learning.md): lookahead's
# demonstrations, pretraining that clones its turns and fits the critic, the actor held for the first
# 1,500 RL steps while only the critic learns, then both learn, with the cloning term on
# demonstrations and on DAgger labels of every state visited. Exact-once fusion, where lookahead is
# 0.95x greedy; k_max 300 (exact-once searches take ~120-150 steps, lookahead's longest of Table 1's
# 300 on the fast physics 191), as in ddpg_teacher.yaml. The current lookahead planner teaches
# (courier on: the default, and what docs/results/fast/exact_once's lookahead rows flew).
# 6,000 RL steps, one process; 8 evaluation episodes; checkpoints every 500 steps.
#   acsla train ddpg --config train/ddpg_lookahead_exact.yaml
#   acsla train ddpg --config train/ddpg_lookahead_exact.yaml --resume run.total_steps=9000   # how it was continued
# Result (docs/learning.md, 2026-12-17 session 11): 0.90x its clone's search time, 1.07x greedy's.
seed: 0
env:
  scenario: paper
  overrides: {"episode.k_max": 300, "fusion.mode": exact_once, "reward.credit": own, "reward.beta_eta": 1.0}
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
  total_steps: 6000
  log_every: 50
  eval_every: 500
  eval_episodes: 8
  eval_baselines: [lawnmower, greedy, lookahead]
  checkpoint_every: 500
  out: runs/ddpg_lookahead_exact
  logger: csv
