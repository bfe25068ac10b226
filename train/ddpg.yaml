# ACSLA-DDPG with SASF (SPEC §7). Adam (actor 2.5e-5, the paper's rate; critic 10x), replay 10,000, batch 40,
# Gaussian exploration noise annealed 0.5 -> 0.1, soft target updates. Override: acsla train ddpg key=value.
seed: 0
env:
  scenario: paper
  overrides: {}          # scenario fields, e.g. {"episode.k_max": 300, "fusion.mode": exact_once}
  num_envs: 4            # scenarios batched inside the TorchRL env
  processes: 1           # processes stepping them: this one and processes - 1 workers (2 uses both cores)
sasf:
  learner: 0             # the AUV whose transitions train the policy
  train_on: learner      # learner (the paper) or team: every AUV's transitions fill the replay
  sync_every: 500        # env steps between refreshes of the others' frozen copy (K)
  others_noise: 0.0
net:
  map_channels: [16, 32, 32]
  coop_channels: [8, 16]
  hidden: 256
  ego_channels: []       # beyond the paper: conv widths of an egocentric branch, e.g. [16, 32, 32]
  pool: average          # another region size: conv outputs pooled to the training shapes' sizes (average, max; none: fixed)
  smaller_map: stretch   # a smaller region: stretch (pooled up to the trained size) or pad (zero-filled to the trained shape)
ddpg:
  gamma: 0.99
  actor_lr: 2.5e-5
  critic_lr: 2.5e-4
  buffer: 10000
  batch: 40
  tau: 0.005
  noise_start: 0.5
  noise_end: 0.1
  noise_steps: 5000
  warmup: 200
  updates_per_step: 1
  n_step: 1              # rewards summed per transition (1: one-step targets)
  saturation_penalty: 0.01  # keeps the actor out of tanh's flat ends (beyond the paper)
run:
  total_steps: 20000
  log_every: 100
  eval_every: 5000
  eval_episodes: 4
  eval_baselines: [lawnmower, greedy]
  checkpoint_every: 2000
  out: runs/ddpg
  logger: csv
  torch_threads: 1  # torch threads for the networks in this process (workers keep 1): more use spare cores for the updates
