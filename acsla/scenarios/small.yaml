# A small, quick search for learning checks (tests/test_training.py, train/ablate_rewards.py):
# 16 m x 16 m, two AUVs, 150 steps at most, exact-once sharing, and the learning settings of
# train/demo.yaml (own-scan credit, beta_eta = 1; docs/learning.md). Random search nearly always
# runs out of time here; the greedy planner needs about 90 steps. Everything else as in paper.yaml.
seed: 0
region:
  size: [16.0, 16.0]
  cells: [16, 16]
team:
  num_auvs: 2
  start:
    centre: [5.0, 5.0]
episode:
  k_max: 150
fusion:
  mode: exact_once
reward:
  credit: own
  beta_eta: 1.0
observation:
  ego_cells: 17              # 17 x 2 m: the whole region from anywhere in it
