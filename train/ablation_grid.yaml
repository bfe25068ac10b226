# The reward-term ablation (SPEC §6: "show by ablation that every term earns its place";
# docs/learning.md) as a sweep grid: the short DQN of train/small.yaml on the small search, with
# the full reward and with each term switched off (its weight 0), from two training seeds; each
# trained team then flies the same 8 unseen episodes (seeds 500-507).
#
#   acsla sweep --grid train/ablation_grid.yaml --out runs/ablation/sweep           # the 16 cells and summary.md
#   python train/ablate_rewards.py --out docs/results/ablation                      # ... plus ablation.md (entropy after 50 steps, random search)
run: train
scenario: small
axes:
  reward:              # named variants: the first is the full reward
    full: {}
    declare: {reward.beta1: 0.0}
    all_found: {reward.beta2: 0.0}
    missed: {reward.beta3: 0.0}
    dispersion: {reward.beta4: 0.0}
    collision: {reward.beta5: 0.0}
    time: {reward.beta6: 0.0}
    uncertainty: {reward.beta7: 0.0}
  train.seed: [0, 1]
train:
  algorithm: dqn
  config: small.yaml   # train/small.yaml
  settings:            # 1,200 env steps, one checkpoint at the end, epsilon annealed over the first half
    run.total_steps: 1200
    run.checkpoint_every: 1200
    dqn.epsilon_steps: 600
evaluate:
  episodes: 8
  seed: 500
