# train/ddpg_lookahead_exact.yaml with the teacher's courier off (issue #8; docs/learning.md): the same
# exact-once recipe (lookahead's demonstrations, pretraining that clones its turns and fits the
# critic, the actor held for the first 1,500 RL steps, DAgger labels of every state visited), but
# the lookahead planner that teaches flies with `planners.lookahead_courier: false` (the first
# version, before the courier). The courier steers an idle AUV towards a teammate whose map differs
# from its own, a decision the network cannot see (its observation holds no teammate's map), so
# cloning it may be noisy; courier off, lookahead is still faster than greedy under exact-once
# (docs/planners.md). The override sits in the env's scenario, which the teacher's planners read
# (ScenarioBatch.start_planners -> LookaheadPolicy.reset reads task.scenario.planners); it changes
# nothing else the env does, and an exported policy carries no scenario into `acsla evaluate`.
# The periodic evaluation's lookahead baseline flies courier off as well.
# 6,000 RL steps, one process; 8 evaluation episodes; checkpoints every 500 steps.
#   acsla train ddpg --config train/ddpg_lookahead_exact_nocourier.yaml
seed: 0
env:
  scenario: paper
  overrides: {"episode.k_max": 300, "fusion.mode": exact_once, "reward.credit": own, "reward.beta_eta": 1.0, "planners.lookahead_courier": false}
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
  out: runs/ddpg_lookahead_exact_nocourier
  logger: csv
