# train/ddpg_lawnmower.yaml with the survey plan in the observation (observation.route: the AUV's own
# lawnmower lanes ahead as a fifth egocentric channel; issue #16, docs/learning.md). Without it the
# actor could not clone the lawnmower: its turns depend on the lane assignment and the progress
# along the route, which the map does not show. The lawnmower (re-acquiring) teaches; the actor is
# held for the first 1,500 RL steps while the critic learns (ddpg.actor_delay), as in
# ddpg_lookahead_exact.yaml. Exact-once sharing, k_max 300; checkpoints every 500 steps.
#   acsla train ddpg --config train/ddpg_lawnmower_route.yaml   # to RL step 4,000 (12 min here, 2 processes)
#   acsla train ddpg --config train/ddpg_lawnmower_route.yaml --resume run.total_steps=10000   # how it was continued
# Shipped: step 6,000 (docs/models/acsla_ddpg_route.pt), picked on held-out seeds 20000-20029.
seed: 0
env:
  scenario: paper
  overrides: {"episode.k_max": 300, "fusion.mode": exact_once, "reward.credit": own, "reward.beta_eta": 1.0, "observation.route": true}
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
  actor_delay: 1500
  actor_every: 1
teacher:
  policy: lawnmower
  steps: 1500
  pretrain_updates: 3000
  batch: 16
  weight: 2.5
  lr: 1.0e-3
  dagger: true
run:
  total_steps: 4000
  log_every: 50
  eval_every: 500
  eval_episodes: 8
  eval_baselines: [lawnmower, greedy]
  checkpoint_every: 500
  keep_policies: true
  out: runs/ddpg_lawnmower_route
  logger: csv
